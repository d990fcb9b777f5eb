"""The MuJoCo scene of a cell and a job: robot, grippers, fixtures and the cable.

:func:`build_scene` lays out an MJCF model from data alone:

- the arms from the cell's robot model (the pinocchio models the compiler plans with,
  so joint frames, axes and inertias are the same), each joint driven by a PD servo
  with velocity feed-forward and gravity compensation, their collision shapes drawn;
- a gripper at each arm's tool frame (x along the cable, y the closing axis, z out of
  the flange): a ``cage`` of capsule bars the cable slides through (the CRAFT
  gripper's rollers) or two ``fingers`` that pinch it (a PG70-like parallel gripper),
  both on actuated slide joints, their geoms given priority so their friction wins;
- the fixtures of a board job (pegs, C-clips, U-clips with two walls, Y-clips with a
  flared mouth, connectors) or, for a path job, the switchgear track's snap-in clamps
  (a snap-in slot: a throat narrower than the cable over a seat a little wider), corner
  pegs and U-clips;
- the cable as a 1D ``flexcomp`` pinned at its anchor, with edge equalities and
  elasticity, starting in the state :mod:`runtime.sim.cable` draws.

The world frame is the robot's base frame. Fixture geometry is reported in the work
frame (:class:`SceneFixture`) for the evaluator.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

import cells
from compiler.errors import SimError
from compiler.jobs import BoardJob, PathJob
from compiler.jobs.board import Board
from compiler.kinematics.frames import T_base_work
from compiler.kinematics.model import load_arms, model_file
from runtime.sim.cable import Obstacle, at_equal_arc, beside_route, ramp_m, start_curve
from runtime.sim.params import SKIN_MASS_KG, SimParams, sim_params

__all__ = ["ArmHandles", "Scene", "SceneFixture", "build_scene"]

CABLE_BIT, SOLID_BIT, FINGER_BIT = 1, 2, 4
"""Contact bits: the cable touches solids (fixtures, table, grippers), nothing else,
except that a path job's fixtures (the switchgear track's clamps, pegs and U-clips)
also touch the gripper's fingers (``FINGER_BIT``: in the fingers' contype and those
fixtures' conaffinity), so a tool path through a fixture is a collision, as on a real
cell. A board job's fixtures do not: the board planners press the cable into a
connector with the fingers going down into it (582 N on the connector of
``examples/boards/11-board-tier1-short.yaml`` with the bit, and the insertion fails).
The fingers pass through the table; the robot's links collide with nothing."""


@dataclass(frozen=True)
class SceneFixture:
    """One fixture of the scene, as the evaluator sees it (work frame).

    Attributes:
        id: the fixture's id (a path job: the point index).
        type: ``connector``, ``peg``, ``cclip``, ``uclip``, ``yclip`` or ``clamp``.
        xyz: its mounting point on the board [m], shape (3,).
        yaw_rad: the channel's direction (clips, clamps, connectors) [rad].
        radius_m: a peg's radius [m]; for channels, half the inner gap [m].
        height_m: height of its top above the board [m].
        half_length_m: half the channel's length along ``yaw_rad`` [m].
    """

    id: int
    type: str
    xyz: np.ndarray
    yaw_rad: float
    radius_m: float
    height_m: float
    half_length_m: float = 0.0


@dataclass(frozen=True)
class ArmHandles:
    """The names of one arm's parts in the MuJoCo model.

    Attributes:
        joints: joint names in the program's order.
        actuators: the joints' servo actuator names, same order.
        jaws: the gripper's two slide joints.
        jaw_actuators: their position actuators.
        pads: geom names of the gripper's contact surfaces (tactile, grip checks).
        tcp_site: the site at the tool centre point.
        opening_offset_m: jaw half-width = (commanded opening + offset) / 2, held at
            or above ``min_half_width_m`` (a cage's stop).
        min_half_width_m: the jaws' closed stop [m].
    """

    joints: tuple[str, ...]
    actuators: tuple[str, ...]
    jaws: tuple[str, str]
    jaw_actuators: tuple[str, str]
    pads: tuple[str, ...]
    tcp_site: str
    opening_offset_m: float
    min_half_width_m: float


@dataclass(frozen=True)
class Scene:
    """A built scene: the MJCF text and what the backend and evaluator need.

    Attributes:
        xml: the MJCF model.
        cell: the cell's name.
        job: the job's id.
        arms: handles per arm, in the cell's order.
        kp: each arm's servo stiffness [N m/rad], shape (n,).
        kv: each arm's servo damping [N m s/rad], shape (n,).
        q_home: each arm's starting joint positions [rad].
        cable_start_work: the cable's start nodes in the work frame [m], (N, 3),
            from the anchor.
        cable_diameter_m: the cable's diameter [m].
        fixtures: the fixtures, in the job's order.
        T_base_work: the work frame in the world (= robot base) frame, (4, 4).
        params: the cell's simulation parameters.
    """

    xml: str
    cell: str
    job: str
    arms: dict[str, ArmHandles]
    kp: dict[str, np.ndarray]
    kv: dict[str, np.ndarray]
    q_home: dict[str, np.ndarray]
    cable_start_work: np.ndarray
    cable_diameter_m: float
    fixtures: tuple[SceneFixture, ...]
    T_base_work: np.ndarray
    params: SimParams

    def to_work(self, p_base: np.ndarray) -> np.ndarray:
        """Points from the world (= base) frame into the work frame [m], (..., 3)."""
        R, t = self.T_base_work[:3, :3], self.T_base_work[:3, 3]
        return (np.asarray(p_base) - t) @ R

    def to_base(self, p_work: np.ndarray) -> np.ndarray:
        """Points from the work frame into the world (= base) frame [m], (..., 3)."""
        R, t = self.T_base_work[:3, :3], self.T_base_work[:3, 3]
        return np.asarray(p_work) @ R.T + t


# -- small MJCF writers ---------------------------------------------------------------


def _f(values: Any) -> str:
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    return " ".join(f"{v:.9g}" for v in arr)


def _attrs(**kw: Any) -> str:
    parts = []
    for key, value in kw.items():
        if value is None:
            continue
        text = value if isinstance(value, str) else _f(value)
        parts.append(f'{key.rstrip("_")}="{text}"')
    return " ".join(parts)


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    q = pin.Quaternion(np.asarray(R, dtype=float))
    return np.array([q.w, q.x, q.y, q.z])


def _yaw_R(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# -- the robot -------------------------------------------------------------------------


@functools.cache
def _geometry(urdf: str) -> tuple[Any, Any]:
    full = pin.buildModelFromUrdf(urdf)
    share = [p for p in Path(urdf).parents if p.name == "share"]
    dirs = [str(share[0])] if share else [str(Path(urdf).parent)]
    geom = pin.buildGeomFromUrdf(full, urdf, pin.GeometryType.COLLISION, package_dirs=dirs)
    return full, geom


def _geom_xml(obj: Any, assets: dict[str, str], material: str) -> str:
    """An MJCF geom (visual only) for a pinocchio geometry object."""
    M = obj.placement
    pos, quat = M.translation, _quat_wxyz(M.rotation)
    g = obj.geometry
    kind = type(g).__name__
    common = dict(pos=pos, quat=quat, contype="0", conaffinity="0", group="1", material=material)
    if kind == "Box":
        return f"<geom {_attrs(type='box', size=g.halfSide, **common)}/>"
    if kind == "Cylinder":
        return f"<geom {_attrs(type='cylinder', size=[g.radius, g.halfLength], **common)}/>"
    if kind == "Capsule":
        return f"<geom {_attrs(type='capsule', size=[g.radius, g.halfLength], **common)}/>"
    if kind == "Sphere":
        return f"<geom {_attrs(type='sphere', size=[g.radius], **common)}/>"
    path = str(getattr(obj, "meshPath", ""))
    if path.lower().endswith((".stl", ".obj")) and Path(path).is_file():
        name = f"mesh{len(assets)}"
        assets[name] = f'<mesh name="{name}" file="{path}" scale="{_f(obj.meshScale)}"/>'
        return f"<geom {_attrs(type='mesh', mesh=name, **common)}/>"
    return ""  # a shape MuJoCo cannot take is left out of the picture


def _servo_gains(arm: Any, params: SimParams) -> tuple[np.ndarray, np.ndarray]:
    """PD gains per joint from the arm's inertia at home: kp = I w^2, kv = 2 zeta I w."""
    data = arm.model.createData()
    M = pin.crba(arm.model, data, np.asarray(arm.q_home, dtype=float))
    inertia = np.diag(M) + params.servo.armature + 0.05  # + the gripper's share, roughly
    w = 2.0 * math.pi * params.servo.bandwidth_hz
    return inertia * w * w, 2.0 * params.servo.damping_ratio * inertia * w


def _arm_xml(
    name: str,
    arm: Any,
    geom: Any,
    tool: pin.SE3,
    gripper_xml: str,
    assets: dict[str, str],
    params: SimParams,
    gripper_kg: float,
) -> tuple[str, str]:
    """Nested bodies of one arm (a serial chain), the gripper at the tool frame.

    ``gripper_kg`` is the mass of the simulated gripper's moving parts (at the tool).

    Returns:
        (geoms of the robot's fixed base, the arm's bodies).
    """
    model = arm.model
    by_joint: dict[int, list[str]] = {}
    for obj in geom.geometryObjects:
        by_joint.setdefault(int(obj.parentJoint), []).append(
            _geom_xml(obj, assets, "robot" if obj.parentJoint else "body")
        )
    lines: list[str] = []
    depth = 0
    for j in range(1, model.njoints):
        if model.parents[j] != j - 1:
            raise SimError(f"arm {name}: the scene builder takes serial chains only", field="arms")
        M = model.jointPlacements[j]
        joint = model.joints[j]
        short = joint.shortname()
        axis = {"X": (1, 0, 0), "Y": (0, 1, 0), "Z": (0, 0, 1)}.get(short[-1], None)
        if axis is None:
            axis = tuple(joint.extract().axis)
        inertia = model.inertias[j]
        inertia_3 = inertia.inertia  # (3, 3) about the centre of mass
        mass, lever = inertia.mass, np.asarray(inertia.lever, dtype=float)
        if j == model.njoints - 1 and mass > 1.25 * gripper_kg:
            # the model's last link carries the hand: the simulated jaws take their mass
            # out of it, so that the arm weighs what the controllers' model says
            c_jaws = np.asarray(tool.translation, dtype=float)
            lever = (mass * lever - gripper_kg * c_jaws) / (mass - gripper_kg)
            mass -= gripper_kg
        lo, hi = arm.limits.position_lo[j - 1], arm.limits.position_hi[j - 1]
        jname = f"{name}/{arm.joints[j - 1]}"
        lines.append(
            f"<body {_attrs(name=f'{name}/link{j}', pos=M.translation, quat=_quat_wxyz(M.rotation), gravcomp='1')}>"
        )
        lines.append(
            f"<inertial {_attrs(pos=lever, mass=max(mass, 1e-3), fullinertia=[inertia_3[0, 0], inertia_3[1, 1], inertia_3[2, 2], inertia_3[0, 1], inertia_3[0, 2], inertia_3[1, 2]])}/>"
        )
        lines.append(
            f"<joint {_attrs(name=jname, type='hinge', axis=axis, range=[lo, hi], armature=params.servo.armature, limited='true')}/>"
        )
        lines.extend(g for g in by_joint.get(j, []) if g)
        depth += 1
    lines.append(
        f"<body {_attrs(name=f'{name}/gripper', pos=tool.translation, quat=_quat_wxyz(tool.rotation), gravcomp='1')}>"
    )
    lines.append(gripper_xml)
    lines.append("</body>")
    lines.extend("</body>" for _ in range(depth))
    base = [g for g in by_joint.get(0, []) if g]
    return "\n".join(base), "\n".join(lines)


def _gripper_xml(
    arm: str, cell: cells.Cell, params: SimParams, diameter: float
) -> tuple[str, ArmHandles, dict[str, Any]]:
    """The gripper's bodies (in the tool frame) and the numbers of its jaws."""
    g = params.gripper
    spec = cell.section("gripper")
    stroke = float(spec.get("stroke_m", 0.05))
    force = float(spec.get("force_N", 20.0))
    L = g.length_m
    rb = g.bar_radius_m
    rbb = g.bottom_bar_radius_m
    friction = f"{g.friction} 0.005 0.0001"
    pad_kw = dict(
        contype=str(SOLID_BIT | FINGER_BIT),
        conaffinity=str(CABLE_BIT),
        priority="1",
        friction=friction,
        condim="3",
        material="gripper",
    )
    w = 2.0 * math.pi * g.servo_hz
    kp = g.jaw_mass_kg * w * w
    kv = 2.0 * g.jaw_mass_kg * w
    pads: list[str] = []
    parts = [f'<site name="{arm}/tcp" size="0.002" rgba="1 0 0 1"/>']
    if g.kind == "cage":
        c = g.clearance_ratio * diameter  # inner width when closed
        half_min = 0.5 * c
        half_max = 0.5 * (stroke + c - diameter)  # the commanded opening's full stroke
        # the palm: one fat bar over the cable
        rt = 0.5 * c
        parts.append(
            f"<geom {_attrs(name=f'{arm}/palm', type='capsule', fromto=[-L / 2, 0, -(half_min + rt), L / 2, 0, -(half_min + rt)], size=[rt], **pad_kw)}/>"
        )
        pads.append(f"{arm}/palm")
        gap = 0.1 * diameter  # between the two bottom bars when closed
        side_top, side_bottom = -(half_min + rt), half_min + rbb  # the side's extent in z
        for side, sign in (("a", 1.0), ("b", -1.0)):
            body = [
                f"<body {_attrs(name=f'{arm}/jaw_{side}', gravcomp='1')}>",
                f"<inertial {_attrs(pos=[0, sign * half_min, 0], mass=g.jaw_mass_kg, diaginertia=[1e-5, 1e-5, 1e-5])}/>",
                # the closed stop is as stiff as the contacts: with the joint limit's
                # default softness the gripper's force pushed the jaws 1.3 mm past it,
                # squeezing the cage to the cable's width
                f"<joint {_attrs(name=f'{arm}/jaw_{side}', type='slide', axis=[0, sign, 0], range=[half_min, half_max], damping=0.5, solreflimit=[params.contact_solref_s, 1.0], solimplimit=[0.95, 0.99, 0.001])}/>",
                # the side (CRAFT's vertical roller): its inner face at the jaw's
                # half-width, from the palm's axis down to the bottom bar's, so the
                # closed cage leaves no gap the cable could be pulled through
                f"<geom {_attrs(name=f'{arm}/side_{side}', type='box', pos=[0, sign * rb, 0.5 * (side_top + side_bottom)], size=[L / 2, rb, 0.5 * (side_bottom - side_top)], **pad_kw)}/>",
                # the bottom bar under the cable, reaching to the middle when closed
                f"<geom {_attrs(name=f'{arm}/bottom_{side}', type='capsule', fromto=[-L / 2, sign * (rbb + gap / 2 - half_min), half_min + rbb, L / 2, sign * (rbb + gap / 2 - half_min), half_min + rbb], size=[rbb], **pad_kw)}/>",
                # the jaw's frame joining the bars (drawn, not colliding)
                f"<geom {_attrs(type='box', pos=[0, sign * (rb + 0.002), -0.01], size=[L / 2, 0.0015, 0.012], contype='0', conaffinity='0', material='gripper')}/>",
                "</body>",
            ]
            parts.extend(body)
            pads += [f"{arm}/side_{side}", f"{arm}/bottom_{side}"]
        offset = c - diameter
    else:
        half_min = 0.0
        half_max = 0.5 * stroke
        pad = 0.004  # pad thickness
        lip = 0.3 * diameter  # the lip's radius: how far it reaches in
        finger = 0.012  # finger length above the pad [m]
        k_skin = g.pad_stiffness_N_m
        m_skin = SKIN_MASS_KG

        def skin_open(side: str, sign: float) -> list[str]:
            # the pad on the tactile sensor's silicone skin: a spring on the jaw that
            # yields up to pad_travel_m, then the jaw takes the load. With rigid pads
            # the grip's friction fell from 4 N to nothing within 0.2 mm of opening,
            # too steep a plant for the tension PID; the lip stays on the rigid jaw,
            # so a cable pulled down onto it cannot spread the skins and slip through
            if k_skin <= 0.0:
                return []
            return [
                f"<body {_attrs(name=f'{arm}/skin_{side}', gravcomp='1')}>",
                f"<inertial {_attrs(pos=[0, sign * pad / 2, 0], mass=m_skin, diaginertia=[1e-7, 1e-7, 1e-7])}/>",
                f"<joint {_attrs(name=f'{arm}/skin_{side}', type='slide', axis=[0, sign, 0], range=[0.0, g.pad_travel_m], stiffness=k_skin, damping=2.0 * math.sqrt(k_skin * m_skin), solreflimit=[params.contact_solref_s, 1.0], solimplimit=[0.95, 0.99, 0.001])}/>",
            ]

        def skin_close() -> list[str]:
            return ["</body>"] if k_skin > 0.0 else []

        for side, sign in (("a", 1.0), ("b", -1.0)):
            body = [
                f"<body {_attrs(name=f'{arm}/jaw_{side}', gravcomp='1')}>",
                f"<inertial {_attrs(pos=[0, sign * 0.01, 0], mass=g.jaw_mass_kg, diaginertia=[1e-5, 1e-5, 1e-5])}/>",
                f"<joint {_attrs(name=f'{arm}/jaw_{side}', type='slide', axis=[0, sign, 0], range=[half_min, half_max], damping=0.5)}/>",
                *skin_open(side, sign),
                # a square pad centred on the tool point: the tactile sensor's face
                f"<geom {_attrs(name=f'{arm}/pad_{side}', type='box', pos=[0, sign * pad / 2, 0], size=[L / 2, pad / 2, L / 2], **pad_kw)}/>",
                *skin_close(),
                # a lip along the pad's lower edge, as cable-sliding fingers have: the
                # closed fingers' lips leave a gap narrower than the cable below it
                f"<geom {_attrs(name=f'{arm}/lip_{side}', type='capsule', fromto=[-L / 2, 0, L / 2 - lip, L / 2, 0, L / 2 - lip], size=[lip], **pad_kw)}/>",
                # the finger above the pad, up to the palm
                f"<geom {_attrs(name=f'{arm}/finger_{side}', type='box', pos=[0, sign * pad / 2, -(L / 2 + finger / 2)], size=[L / 2, pad / 2, finger / 2], **pad_kw)}/>",
                "</body>",
            ]
            parts.extend(body)
            pads += [f"{arm}/pad_{side}", f"{arm}/lip_{side}", f"{arm}/finger_{side}"]
        # the palm between the fingers' roots: a cable pushed up between them stops here
        palm_r = 0.001
        parts.append(
            f"<geom {_attrs(name=f'{arm}/palm', type='capsule', fromto=[-L / 2, 0, -(L / 2 + finger - palm_r), L / 2, 0, -(L / 2 + finger - palm_r)], size=[palm_r], **pad_kw)}/>"
        )
        pads.append(f"{arm}/palm")
        offset = 0.0
    parts.append(
        # the housing, drawn only: its mass is the arm model's
        f"<geom {_attrs(type='box', pos=[0, 0, -0.04], size=[0.012, 0.03, 0.015], contype='0', conaffinity='0', material='gripper', mass=0)}/>"
    )
    numbers = dict(kp=kp, kv=kv, force=force, half_min=half_min, offset=offset)
    handles = ArmHandles(
        joints=(),
        actuators=(),
        jaws=(f"{arm}/jaw_a", f"{arm}/jaw_b"),
        jaw_actuators=(f"{arm}/jaw_a", f"{arm}/jaw_b"),
        pads=tuple(pads),
        tcp_site=f"{arm}/tcp",
        opening_offset_m=offset,
        min_half_width_m=half_min,
    )
    return "\n".join(parts), handles, numbers


# -- fixtures --------------------------------------------------------------------------


def _route_yaws(xyz: list[np.ndarray]) -> list[float]:
    """The route's direction at each of its points (from the previous to the next) [rad]."""
    out = []
    for i in range(len(xyz)):
        a = xyz[max(i - 1, 0)]
        b = xyz[min(i + 1, len(xyz) - 1)]
        d = b[:2] - a[:2]
        out.append(math.atan2(d[1], d[0]) if np.linalg.norm(d) > 1e-9 else 0.0)
    return out


def _board_fixtures(job: BoardJob, cell: cells.Cell, params: SimParams) -> list[SceneFixture]:
    d = job.cable.diameter_m
    board = cell.section("board")
    r = float(board.get("peg_radius_m", 0.01))
    H = params.fixture_height_m
    route = job.route_fixtures()
    yaws_on_route = dict(
        zip([f.id for f in route], _route_yaws([f.xyz for f in route]), strict=False)
    )
    out = []
    for f in job.fixtures:
        yaw = math.radians(f.yaw_deg) if f.yaw_deg is not None else yaws_on_route.get(f.id, 0.0)
        if f.type in ("peg", "cclip"):
            out.append(SceneFixture(f.id, f.type, f.xyz, yaw, r, H))
        elif f.type in ("uclip", "yclip"):
            out.append(SceneFixture(f.id, f.type, f.xyz, yaw, 0.8 * d, H, 0.012))
        else:
            out.append(SceneFixture(f.id, f.type, f.xyz, yaw, 0.8 * d, 0.6 * H, 0.008))
    return out


def _heading_yaws(job: PathJob) -> list[float]:
    """Each path point's wiring direction as the compiler takes it [rad].

    :func:`compiler.plan.wiring_yaw`: the point's own frame, else the leg into it.
    """
    from compiler.plan import wiring_yaw

    return [wiring_yaw(job, i) for i in range(len(job.points))]


def _path_fixtures(job: PathJob, params: SimParams) -> list[SceneFixture]:
    d = job.cable.diameter_m
    H = params.fixture_height_m
    # clamps and U-clips lie along the wiring the compiler inserts the cable along
    yaws = _heading_yaws(job)
    out = []
    for p, yaw in zip(job.points, yaws, strict=True):
        base = np.array([p.xyz[0], p.xyz[1], 0.0])
        if p.label in ("fix", "cornerfix"):
            # the clamp's throat 0.94 of the cable's diameter wide; the seated cable's
            # centre at the point's height
            out.append(SceneFixture(p.index, "clamp", base, yaw, 0.47 * d, float(p.xyz[2]), 0.01))
        elif p.label in ("corner", "peg"):
            out.append(SceneFixture(p.index, "peg", base, yaw, 0.008, H + float(p.xyz[2])))
        elif p.label == "uclip":
            out.append(SceneFixture(p.index, "uclip", base, yaw, 0.8 * d, float(p.xyz[2]), 0.012))
    return out


def _fixture_xml(f: SceneFixture, T_base_work: np.ndarray, d: float, fingers: bool) -> str:
    """Bodies for one fixture, placed in the world; ``fingers``: the fingers touch it."""
    p = T_base_work[:3, :3] @ f.xyz + T_base_work[:3, 3]
    R = T_base_work[:3, :3] @ _yaw_R(f.yaw_rad)
    head = f"<body {_attrs(name=f'fixture{f.id}', pos=[p[0], p[1], T_base_work[2, 3]], quat=_quat_wxyz(R))}>"
    touched_by = CABLE_BIT | FINGER_BIT if fingers else CABLE_BIT
    solid = dict(contype=str(SOLID_BIT), conaffinity=str(touched_by), condim="3")
    H = f.height_m
    out = [head]
    if f.type in ("peg", "cclip"):
        mat = "peg" if f.type == "peg" else "cclip"
        out.append(
            f"<geom {_attrs(type='cylinder', pos=[0, 0, H / 2], size=[f.radius_m, H / 2], material=mat, **solid)}/>"
        )
    elif f.type in ("uclip", "yclip", "connector", "clamp"):
        wall = 0.004
        half = f.half_length_m
        gap = f.radius_m
        base_h = 0.0
        if f.type == "clamp":
            # a snap-in slot: a seat a little wider than the cable, under a throat
            # narrower than it (``radius_m``); pressed through the throat the cable
            # snaps into the seat and a pull has to squeeze it back out
            base_h = max(H - 0.5 * d, 0.0)
            gap = 0.5 * d + _SEAT_PLAY_M
        mat = {"uclip": "uclip", "yclip": "yclip", "connector": "connector", "clamp": "clamp"}[
            f.type
        ]
        top = H + 0.5 * d if f.type == "clamp" else H
        for sign in (1.0, -1.0):
            y = sign * (gap + wall / 2)
            out.append(
                f"<geom {_attrs(type='box', pos=[0, y, top / 2], size=[half, wall / 2, top / 2], material=mat, **solid)}/>"
            )
            if f.type == "clamp":
                # the throat: a ramp from the seat's top edge up and out, narrower
                # than the cable at its foot; the cable slides down it, is squeezed
                # through the foot and snaps into the seat, whose square edge then
                # holds it against a pull up
                a, b, tilt = 0.001, 0.0025, _RAMP_TILT_RAD
                cy = f.radius_m + a * math.cos(tilt) + b * math.sin(tilt)
                cz = top - a * math.sin(tilt) + b * math.cos(tilt)
                out.append(
                    f"<geom {_attrs(type='box', pos=[0, sign * cy, cz], euler=[-sign * tilt, 0, 0], size=[half, a, b], material=mat, **solid)}/>"
                )
            elif f.type == "yclip":
                # a flared mouth above the walls
                flare = 0.006
                tilt = sign * math.radians(35.0)
                out.append(
                    f"<geom {_attrs(type='box', pos=[0, y + sign * flare * math.sin(abs(tilt)), top + flare * math.cos(tilt) * 0.9], euler=[tilt, 0, 0], size=[half, wall / 2, flare], material=mat, **solid)}/>"
                )
        if base_h > 0.0:
            out.append(
                f"<geom {_attrs(type='box', pos=[0, 0, base_h / 2], size=[half, gap + wall, base_h / 2], material=mat, **solid)}/>"
            )
    out.append("</body>")
    return "\n".join(out)


# -- the whole scene -------------------------------------------------------------------


_MATERIALS = """
<texture name="grid" type="2d" builtin="checker" rgb1=".82 .80 .74" rgb2=".78 .76 .70" width="300" height="300"/>
<material name="table" texture="grid" texrepeat="8 8" reflectance="0.05"/>
<material name="board" rgba=".55 .42 .28 1"/>
<material name="body" rgba=".85 .85 .85 1"/>
<material name="robot" rgba=".62 .64 .68 1"/>
<material name="gripper" rgba=".25 .25 .28 1"/>
<material name="peg" rgba=".15 .35 .75 1"/>
<material name="cclip" rgba=".15 .6 .6 1"/>
<material name="uclip" rgba=".85 .55 .1 1"/>
<material name="yclip" rgba=".75 .25 .6 1"/>
<material name="connector" rgba=".2 .2 .2 1"/>
<material name="clamp" rgba=".3 .55 .3 1"/>
<material name="cable" rgba=".85 .15 .1 1"/>
"""


_SEAT_PLAY_M = 0.0002
"""A clamp's seat is this much wider than the cable on each side [m]."""

_RAMP_TILT_RAD = math.radians(20.0)
"""A clamp's throat ramp leans this far out from the vertical [rad]."""

_PATH_BEHIND_M = 0.04
"""A path job's cable is fixed this far behind its start point [m]."""
_PATH_AHEAD_M = 0.03
"""... and runs on level through the start point this far [m] before it drops."""
_PATH_CLEAR_M = 0.06
"""... and lies this far from the route [m]."""


def _keep_out_m(f: SceneFixture, d: float) -> float:
    """How near a cable of diameter ``d`` may lie to a fixture's centre at the start [m]."""
    body = f.radius_m if f.type in ("peg", "cclip") else f.half_length_m + f.radius_m
    return body + d + 0.01


def _cable_start(
    job: BoardJob | PathJob,
    cell: cells.Cell,
    fixtures: Sequence[SceneFixture],
    nodes: int,
    seed: int,
) -> np.ndarray:
    """The cable's start nodes in the work frame [m], (nodes, 3), from the anchor."""
    if isinstance(job, PathJob):
        return _path_cable_start(job, cell, fixtures, nodes, seed)
    d = job.cable.diameter_m
    L = job.cable.length_m
    board = cell.section("board")
    pitch = float(board.get("pitch_m", 0.01))
    w = (int(board.get("columns", 30)) - 1) * pitch
    h = (int(board.get("rows", 40)) - 1) * pitch
    anchor = job.route_fixtures()[0]
    a_xy = anchor.xyz[:2]
    # lie across the board, away from the robot (+x) when the cable is long
    region = ((-0.04, -0.04), (w + 0.04 + max(0.0, 0.2 * L - 0.2), h + 0.04))
    # out of the anchor along its channel (a connector) or towards the free space
    if anchor.type == "connector":
        heading = next(f.yaw_rad for f in fixtures if f.id == anchor.id)
    else:
        centre = 0.5 * (np.asarray(region[0]) + np.asarray(region[1]))
        to_c = centre - a_xy
        heading = math.atan2(to_c[1], to_c[0])
    obstacles = [
        Obstacle(
            (float(f.xyz[0]), float(f.xyz[1])), _keep_out_m(f, d), 3 if f.id == anchor.id else 0
        )
        for f in fixtures
    ]
    xy = start_curve(
        (float(a_xy[0]), float(a_xy[1])),
        heading,
        L,
        nodes,
        region,
        obstacles,
        seed=seed,
        spacing_m=max(4.0 * d, 0.02),
    )
    return np.column_stack([xy, np.full(len(xy), 0.5 * d)])


def _path_cable_start(
    job: PathJob,
    cell: cells.Cell,
    fixtures: Sequence[SceneFixture],
    nodes: int,
    seed: int,
) -> np.ndarray:
    """A path job's cable: through the start point along the route, then beside it.

    Its end is clamped by a terminal a little behind the start point and it runs on
    level through it along the route, where the gripper closes and slides from; then
    it drops to the table and lies beside the route on the side the Fix moves approach
    the clamps from. A gripper sliding along the route pulls such a cable in from ahead
    and the part hanging from the gripper passes beside the clamps (a free end lying
    anywhere else ends up behind the gripper, or is dragged across the fixtures ahead).
    """
    from compiler.plan import cell_params

    d = job.cable.diameter_m
    L = job.cable.length_m
    step = L / (nodes - 1)
    route = np.array([p.xyz[:2] for p in job.points])
    run = route[1] - route[0]
    run = run / max(float(np.linalg.norm(run)), 1e-9)
    a_xy = route[0] - _PATH_BEHIND_M * run
    level = min(nodes - 3, math.ceil((_PATH_BEHIND_M + _PATH_AHEAD_M) / step))
    drop = 3  # segments down to the table, still along the route
    # off the route before the first fixture, or as soon as it has reached the table
    first_at = min((float(np.linalg.norm(f.xyz[:2] - a_xy)) for f in fixtures), default=L)
    on_table = (level + drop) * step
    along = max(on_table, min(on_table + 0.2, first_at - ramp_m(_PATH_CLEAR_M)))
    xy = beside_route(
        route,
        a_xy,
        L,
        nodes,
        side=float(cell_params(cell).approach_side),
        offset_m=_PATH_CLEAR_M,
        along_m=along,
        seed=seed,
    )
    for f in fixtures:  # none of the route's fixtures in the cable's way
        if np.linalg.norm(xy - f.xyz[:2], axis=1).min() < _keep_out_m(f, d) - 0.01:
            raise SimError(
                f"job {job.id}: the cable's start beside the route runs through fixture "
                f"{f.id} at {f.xyz[0]:.3f}, {f.xyz[1]:.3f} m; move the first fixture "
                "further from the start point"
            )
    z = np.full(len(xy), 0.5 * d)
    z[: level + 1] = float(job.points[0].xyz[2])
    drop = min(drop, len(z) - level - 1)
    z[level : level + drop + 1] = np.linspace(float(job.points[0].xyz[2]), 0.5 * d, drop + 1)
    # the drop's segments are longer than their run on the table: the nodes again at
    # equal steps along the curve, so that the cable is the job's length
    return at_equal_arc(np.column_stack([xy, z]), step, nodes)


def build_scene(
    job: BoardJob | PathJob,
    cell: cells.Cell | None = None,
    *,
    seed: int = 0,
    cable_start_work: np.ndarray | None = None,
) -> Scene:
    """The scene of a job on its cell; the cable starts as ``seed`` draws it.

    Args:
        job: a validated board or path job.
        cell: its cell (loaded by name when ``None``).
        seed: the seed of the cable's start state.
        cable_start_work: the cable's start nodes in the work frame [m], (N, 3), from
            the anchor, instead of a drawn one (tests, replays).

    Raises:
        SimError: a bad ``sim:`` section, or no start state fits.
    """
    cell = cells.load(job.cell) if cell is None else cell
    params = sim_params(cell)
    cable = params.cable()
    arms = load_arms(cell)
    Tbw = T_base_work(cell)
    d = job.cable.diameter_m
    L = job.cable.length_m
    fixtures = (
        _board_fixtures(job, cell, params)
        if isinstance(job, BoardJob)
        else _path_fixtures(job, params)
    )
    if cable_start_work is None:
        nodes = max(21, math.ceil(L / cable.segment_m) + 1)
        start = _cable_start(job, cell, fixtures, nodes, seed)
    else:
        start = np.asarray(cable_start_work, dtype=float)
        if start.ndim != 2 or start.shape[1] != 3 or len(start) < 3:
            raise SimError(f"cable start state: expected shape (N >= 3, 3), got {start.shape}")
    start_base = start @ Tbw[:3, :3].T + Tbw[:3, 3]

    urdf = str(model_file(cell))
    full, geom_full = _geometry(urdf)
    assets: dict[str, str] = {}
    bodies: list[str] = []
    base_geoms = ""
    handles: dict[str, ArmHandles] = {}
    actuators: list[str] = []
    kps: dict[str, np.ndarray] = {}
    kvs: dict[str, np.ndarray] = {}
    torque_spec = cell.section("arms")
    for name, arm in arms.items():
        keep = {full.getJointId(j) for j in arm.joints}
        lock = [jid for jid in range(1, full.njoints) if jid not in keep]
        _, geom = pin.buildReducedModel(full, geom_full, lock, pin.neutral(full))
        tool = arm.model.frames[arm.tool_frame].placement
        if arm.model.frames[arm.tool_frame].parentJoint != arm.model.njoints - 1:
            raise SimError(f"arm {name}: the tool must sit on the last joint", field="arms")
        gxml, ghandles, gnum = _gripper_xml(name, cell, params, d)
        base, chain = _arm_xml(name, arm, geom, tool, gxml, assets, params, params.gripper.jaws_kg)
        if not base_geoms:
            base_geoms = base
        bodies.append(chain)
        kp, kv = _servo_gains(arm, params)
        kps[name], kvs[name] = kp, kv
        torque = np.asarray(
            torque_spec[name].get("limits", {}).get("torque_Nm", [300.0] * arm.n), dtype=float
        )
        names = []
        for k, j in enumerate(arm.joints):
            act = f"{name}/{j}"
            names.append(act)
            actuators.append(
                f"<general {_attrs(name=act, joint=act, gaintype='fixed', biastype='affine', gainprm=[kp[k]], biasprm=[0.0, -kp[k], -kv[k]], ctrlrange=[-10.0, 10.0], forcerange=[-torque[k], torque[k]])}/>"
            )
        for jaw in ghandles.jaws:
            actuators.append(
                f"<position {_attrs(name=jaw, joint=jaw, kp=gnum['kp'], kv=gnum['kv'], ctrlrange=[0.0, 0.2], forcerange=[-gnum['force'], gnum['force']])}/>"
            )
        handles[name] = replace(
            ghandles, joints=tuple(f"{name}/{j}" for j in arm.joints), actuators=tuple(names)
        )

    fingers = isinstance(job, PathJob)  # see FINGER_BIT
    fixtures_xml = [_fixture_xml(f, Tbw, d, fingers) for f in fixtures]
    board_xml = ""
    if isinstance(job, BoardJob):
        board = Board.from_cell(cell)
        w = (board.columns - 1) * board.pitch_m
        h = (board.rows - 1) * board.pitch_m
        c = Tbw[:3, :3] @ np.array([w / 2, h / 2, -0.003]) + Tbw[:3, 3]  # top 0.5 mm up
        rim = board.rim_m
        board_xml = f"<geom {_attrs(name='board', type='box', pos=c, size=[w / 2 + rim, h / 2 + rim, 0.0035], material='board', contype='0', conaffinity='0')}/>"
    else:
        # the switchgear track the clamps snap into, along the path's bounding box
        xy = np.array([p.xyz[:2] for p in job.points])
        lo, hi = xy.min(axis=0) - 0.02, xy.max(axis=0) + 0.02
        c = Tbw[:3, :3] @ np.array([*(0.5 * (lo + hi)), -0.003]) + Tbw[:3, 3]
        board_xml = f"<geom {_attrs(name='board', type='box', pos=c, size=[*(0.5 * (hi - lo)), 0.0035], material='board', contype='0', conaffinity='0')}/>"

    mass = cable.mass_per_m_kg * L
    radius = 0.5 * d
    points = _f(start_base.ravel())
    elements = " ".join(f"{i} {i + 1}" for i in range(len(start_base) - 1))
    # a board's connector holds the cable's end at a point; a path job's terminal
    # clamps it along its first segment
    pins = "0 1" if isinstance(job, PathJob) else "0"
    solref = f"{params.contact_solref_s:g} 1"
    solimp = "0.95 0.99 0.001"
    cable_xml = (
        f'<flexcomp name="cable" type="direct" dim="1" radius="{radius:.6g}" mass="{mass:.6g}" '
        f'point="{points}" element="{elements}" rgba=".85 .15 .1 1">\n'
        f'  <edge equality="true" solref="{solref}"/>\n'
        f'  <elasticity young="{cable.young_Pa:g}" poisson="0.3" damping="{cable.damping:g}"/>\n'
        f'  <contact contype="{CABLE_BIT}" conaffinity="{SOLID_BIT}" condim="3" selfcollide="none" '
        f'friction="{cable.friction:g} 0.005 0.0001" solref="{solref}" solimp="{solimp}"/>\n'
        f'  <pin id="{pins}"/>\n'
        "</flexcomp>"
    )
    table_z = Tbw[2, 3]
    xml = f"""<mujoco model="wireloom {cell.name} {job.id}">
<compiler angle="radian" autolimits="true"/>
<option timestep="{params.timestep_s:g}" integrator="discrete" cone="elliptic" impratio="{params.impratio:g}" gravity="0 0 -9.81"/>
<size memory="64M"/>
<visual><global offwidth="1280" offheight="720" azimuth="180" elevation="-60"/><quality shadowsize="1024"/><headlight ambient=".25 .25 .25" diffuse=".3 .3 .3" specular="0 0 0"/></visual>
<default><geom solref="{solref}" solimp="{solimp}"/></default>
<asset>{_MATERIALS}{"".join(assets.values())}</asset>
<worldbody>
<light pos="0.4 0 1.5" dir="0 0 -1" directional="true" diffuse=".55 .55 .55" specular=".1 .1 .1" castshadow="false"/>
<light pos="1.2 0.6 1.2" dir="-0.6 -0.3 -1" diffuse=".35 .35 .35" specular=".05 .05 .05"/>
<geom name="table" type="plane" pos="0 0 {table_z:.6g}" size="2 2 0.05" material="table" contype="{SOLID_BIT}" conaffinity="{CABLE_BIT}" friction="{cable.friction:g} 0.005 0.0001"/>
{board_xml}
{base_geoms}
{chr(10).join(bodies)}
{chr(10).join(fixtures_xml)}
{cable_xml}
</worldbody>
<actuator>
{chr(10).join(actuators)}
</actuator>
</mujoco>
"""
    return Scene(
        xml=xml,
        cell=cell.name,
        job=job.id,
        arms=handles,
        kp=kps,
        kv=kvs,
        q_home={a: np.asarray(m.q_home, dtype=float).copy() for a, m in arms.items()},
        cable_start_work=start,
        cable_diameter_m=d,
        fixtures=tuple(fixtures),
        T_base_work=Tbw,
        params=params,
    )
