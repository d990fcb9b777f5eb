"""From a path job to a verified joint program: plan, IK, time parameterization.

``build_motion`` exposes the intermediate joint path (IK of every plan sample) so it
can be inspected and benchmarked; ``compile_job`` turns it into a :class:`Program`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

import cells
from compiler.errors import PlanError, WireloomError
from compiler.jobs import PathJob
from compiler.kinematics import (
    ArmModel,
    JointLimits,
    load_arms,
    solve_first,
    solve_stream,
    tool_poses,
)
from compiler.kinematics.ik import UnreachableError
from compiler.kinematics.timing import TimedStream, time_parameterize_batch
from compiler.labels import RuleTable
from compiler.plan import Plan, build_plan
from compiler.program import ArmLimits, Program, Segments, current_versions
from compiler.verify import ForwardKinematics

__all__ = [
    "Motion",
    "MotionParams",
    "arm_limits",
    "build_motion",
    "cell_checks",
    "compile_job",
    "motion_params",
    "plan_at",
]

_STOP_KINDS = ("fix", "cornerfix", "uclip")
"""Operations whose last key (the bottom of an insertion) is an exact stop."""


@dataclass(frozen=True)
class MotionParams:
    """A cell's ``motion:`` section.

    Attributes:
        rate_hz: the controller's streaming rate [Hz].
        tool_tolerance_m: largest allowed tool deviation from the plan [m].
        tension_setpoint_N: default cable tension while sliding [N].
        squeeze_m: how much narrower than the cable diameter the fingers close
            while the cable slides through them: W_target = diameter - squeeze,
            the tension controller's feedforward (switchgear sec. IV.A) [m].
        margin: fraction of each joint limit the time parameterization plans to.
        max_tool_speed_m_s: the robot's top tool speed [m/s] (its data sheet's).
        max_cable_speed_m_s: top tool speed while its gripper holds the cable [m/s]:
            how fast the cell drags a cable through fingers and fixtures.
        cable_margin: fraction of each joint limit planned to while a gripper holds
            the cable (a gentler pull and swing of the cable); ``margin`` when unset.
    """

    rate_hz: float
    tool_tolerance_m: float = 0.001
    tension_setpoint_N: float = 3.0
    squeeze_m: float = 0.0005
    margin: float = 0.95
    max_tool_speed_m_s: float = math.inf
    max_cable_speed_m_s: float = math.inf
    cable_margin: float = math.nan

    def top_speed(self, holding: bool) -> float:
        """A tool's top speed [m/s]: the robot's, or the cable's while it holds the cable."""
        if holding:
            return min(self.max_tool_speed_m_s, self.max_cable_speed_m_s)
        return self.max_tool_speed_m_s

    def planned_margin(self, holding: bool) -> float:
        """The fraction of the joint limits planned to: ``cable_margin`` while holding."""
        return self.cable_margin if holding else self.margin


def motion_params(cell: cells.Cell) -> MotionParams:
    """Read a cell's rate (``robot.rate_hz``) and ``motion:`` section."""
    robot = cell.section("robot")
    motion = cell.section("motion")
    try:
        params = MotionParams(
            rate_hz=float(robot["rate_hz"]), **{k: float(v) for k, v in motion.items()}
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise cells.CellError(
            f"cell {cell.name}: motion: {exc}", cell=cell.name, field="motion"
        ) from exc
    if math.isnan(params.cable_margin):
        params = dataclasses.replace(params, cable_margin=params.margin)
    if not 0.0 < params.cable_margin <= params.margin:
        raise cells.CellError(
            f"cell {cell.name}: motion.cable_margin: must be in (0, margin]",
            cell=cell.name,
            field="motion.cable_margin",
        )
    for key in ("max_tool_speed_m_s", "max_cable_speed_m_s"):
        if not getattr(params, key) > 0.0:
            raise cells.CellError(
                f"cell {cell.name}: motion.{key}: must be > 0",
                cell=cell.name,
                field=f"motion.{key}",
            )
    return params


SPEED_SHARE = 0.98
"""Share of a tool's top speed the path speed is capped to: the jerk filter's ramps
and the chords between samples leave the stream's tool speed within about 1 % of the
capped profile's."""


def path_speed_cap(q_path: np.ndarray, arms: Sequence[tuple[ArmModel, float]]) -> np.ndarray | None:
    """The largest path speed per sample interval that keeps every tool within its speed.

    Args:
        q_path: the joint path, the arms' joints side by side (N, sum n) [rad].
        arms: per arm in ``q_path``'s column order, its model and its top tool speed
            [m/s] (``max_tool_speed_m_s``, or ``max_cable_speed_m_s`` where it holds the
            cable).

    Returns:
        (N - 1,) [rad/s of the joint path's arc length]: :data:`SPEED_SHARE` of each
        tool's speed cap over its distance per radian there (forward kinematics at the
        samples), the least over the arms; ``None`` when no arm has a cap.
    """
    if all(math.isinf(v) for _, v in arms):
        return None
    dsigma = np.linalg.norm(np.diff(q_path, axis=0), axis=1)
    cap = np.full(len(dsigma), np.inf)
    col = 0
    for arm, v in arms:
        cols = slice(col, col + arm.n)
        col += arm.n
        if math.isinf(v):
            continue
        dp = np.linalg.norm(np.diff(arm.tool_positions(q_path[:, cols]), axis=0), axis=1)
        moved = dp > 1e-9
        arm_cap = np.full(len(dp), np.inf)
        arm_cap[moved] = SPEED_SHARE * v * dsigma[moved] / dp[moved]
        np.minimum(cap, arm_cap, out=cap)
    return cap


def timed_within_speed(
    q_path: np.ndarray,
    limits: JointLimits,
    params: MotionParams,
    arms: Sequence[tuple[ArmModel, float]],
    *,
    stops: Sequence[int] = (),
    tolerance: float,
    holding: bool = False,
) -> tuple[TimedStream, np.ndarray | None]:
    """:func:`time_parameterize` at the cell's margin, its path speed capped by the tools'.

    The cap is planned for, not checked afterwards: the stream's tool speeds stay
    within about 1 % of :data:`SPEED_SHARE` of each top speed (the tests measure it).

    ``arms`` as for :func:`path_speed_cap`; ``stops`` and ``tolerance`` as for
    :func:`time_parameterize`; ``holding``: a gripper holds the cable (the motion is
    planned to ``cable_margin`` of the limits). Returns the stream and the path speed
    cap it was timed under (``None``: none).

    Raises:
        ValueError: as :func:`time_parameterize`.
    """
    return timed_within_speed_batch(
        [q_path], limits, params, [arms], stops=[stops], tolerances=[tolerance], holding=holding
    )[0]


def timed_within_speed_batch(
    q_paths: Sequence[np.ndarray],
    limits: JointLimits,
    params: MotionParams,
    arms: Sequence[Sequence[tuple[ArmModel, float]]],
    *,
    stops: Sequence[Sequence[int]] | None = None,
    tolerances: Sequence[float],
    holding: bool = False,
) -> list[tuple[TimedStream, np.ndarray | None]]:
    """:func:`timed_within_speed` of several paths of the same arms at once.

    One :func:`time_parameterize_batch` for all (see there for how its streams
    compare with paths timed one by one); per path its ``arms``, ``stops`` and
    tolerance; ``holding`` for all.

    Raises:
        PathTimingError: a path cannot be timed (``index`` names it).
        ValueError: as :func:`time_parameterize_batch`.
    """
    caps = [path_speed_cap(q, a) for q, a in zip(q_paths, arms, strict=True)]
    streams = time_parameterize_batch(
        q_paths,
        limits,
        params.rate_hz,
        stops=stops,
        margin=params.planned_margin(holding),
        tolerances=tolerances,
        speed_caps=caps,
    )
    return list(zip(streams, caps, strict=True))


CORNER_SHARE = 0.5
"""Share of the cell's tool tolerance the timed curve may use to cut a corner of the
joint path (the rest is left for the path between samples)."""


def corner_tolerance(
    paths: Sequence[tuple[ArmModel, np.ndarray]], tool_tolerance_m: float
) -> float:
    """How far [rad] the timed curve may cut the corners of these arms' joint paths.

    A joint-space deviation dq moves an arm's tool by at most its reach (see
    :meth:`ArmModel.reach_m`) times |dq|, so ``CORNER_SHARE * tool_tolerance_m`` over
    the largest reach along the paths keeps each tool that close to its plan at the
    corners (to first order); arms timed together share one deviation vector, and each
    arm's part of it is no longer than the whole.
    """
    reach = max(arm.reach_m(q) for arm, q in paths)
    return CORNER_SHARE * tool_tolerance_m / reach


@dataclass(frozen=True)
class Motion:
    """The joint path of a plan, before timing.

    Attributes:
        plan: the Cartesian plan.
        arm: the arm that follows it.
        T_base_tool: tool pose of every plan sample, shape (N, 4, 4).
        q_path: IK of every plan sample [rad], shape (N, n).
        stops: plan sample indices where the motion stops exactly.
        tolerance_rad: how far the timed curve may cut the path's corners [rad]
            (:func:`corner_tolerance`).
    """

    plan: Plan
    arm: ArmModel
    T_base_tool: np.ndarray
    q_path: np.ndarray
    stops: tuple[int, ...]
    tolerance_rad: float


def _where(plan: Plan) -> list[str]:
    labels = []
    for seg in plan.path.segment:
        op = plan.operations[int(seg)]
        labels.append(f"segment {int(seg)} ({op.kind}), point {op.indices[-1]}")
    return labels


def build_motion(
    job: PathJob, cell: cells.Cell | None = None, rules: RuleTable | None = None
) -> Motion:
    """Plan a path job and solve the IK of every plan sample.

    Raises:
        UnreachableError: a sample's pose is out of reach (names segment, point, pose).
    """
    cell = cells.load(job.cell) if cell is None else cell
    plan = build_plan(job, cell, rules)
    arms = load_arms(cell)
    if len(arms) != 1:
        raise PlanError(f"path jobs run on one arm; cell {cell.name} has {len(arms)}", field="cell")
    arm = next(iter(arms.values()))
    T = tool_poses(cell, plan.path.p, plan.path.q)
    try:
        q0, ok = solve_first(arm, T[0])
        if not ok:
            raise UnreachableError(
                f"segment 0 (start), point 0: tool pose at {np.round(T[0, :3, 3], 4).tolist()} m "
                f"is unreachable for arm {arm.name}"
            )
        q_path = solve_stream(arm, T, q0, where=_where(plan))
    except WireloomError as exc:
        raise type(exc)(
            exc.reason, file=job.source, job=job.id, item=exc.item, field=exc.field
        ) from exc
    stops = []
    for k, op in enumerate(plan.operations):
        if op.kind in _STOP_KINDS:
            idx = np.flatnonzero(plan.path.segment == k)
            if len(idx):
                stops.append(int(idx[-1]))
    tolerance = corner_tolerance([(arm, q_path)], motion_params(cell).tool_tolerance_m)
    return Motion(
        plan=plan,
        arm=arm,
        T_base_tool=T,
        q_path=q_path,
        stops=tuple(stops),
        tolerance_rad=tolerance,
    )


@dataclass(frozen=True)
class GripperWidths:
    """How wide a program opens and closes a cell's gripper on a job's cable [m].

    Attributes:
        open_m: the opening a release opens to and a grasp starts from: the cell's
            ``gripper.open_m``, or its whole ``stroke_m`` when it gives none.
        closed_m: closed on the cable: its diameter less the cell's squeeze.
        speed_m_s: how fast the fingers move (``gripper.speed_m_s``).
    """

    open_m: float
    closed_m: float
    speed_m_s: float

    def ticks(self, rate_hz: float) -> int:
        """Periods a grasp or a release takes from one width to the other."""
        return int(np.ceil((self.open_m - self.closed_m) / self.speed_m_s * rate_hz))


def gripper_widths(
    cell: cells.Cell, diameter_m: float, squeeze_m: float, *, file: str | None, job: str
) -> GripperWidths:
    """The gripper's open and closed widths on a cable of ``diameter_m``.

    Raises:
        PlanError: an ``open_m`` above the stroke, or not wider than the cable (the
            gripper could neither take the cable in nor let it go).
    """
    gripper = cell.section("gripper")
    stroke = float(gripper.get("stroke_m", 0.07))
    speed = float(gripper.get("speed_m_s", 0.05))
    opened = float(gripper.get("open_m", stroke))
    if not (diameter_m < opened <= stroke):
        raise PlanError(
            f"{opened:g} m in cell {cell.name} must be wider than the cable "
            f"({diameter_m * 1000:g} mm) and at most the stroke ({stroke:g} m)",
            file=file,
            job=job,
            field="gripper.open_m",
        )
    closed = min(opened, max(0.0, diameter_m - squeeze_m))
    return GripperWidths(open_m=opened, closed_m=closed, speed_m_s=speed)


def _ramp(m: int, rate_hz: float, start: float, end: float, speed: float) -> np.ndarray:
    """A gripper command moving from ``start`` to ``end`` [m] at ``speed`` [m/s], then holding."""
    n = max(1, int(np.ceil(abs(end - start) / speed * rate_hz)))
    out = np.full(m, end)
    k = np.arange(min(n, m))
    out[: len(k)] = start + (end - start) * (k + 1) / n
    return out


def arm_limits(limits: JointLimits) -> ArmLimits:
    """The program file's record of an arm's joint limits."""
    return ArmLimits(
        position_lo_rad=limits.position_lo,
        position_hi_rad=limits.position_hi,
        velocity_rad_s=limits.velocity,
        acceleration_rad_s2=limits.acceleration,
        jerk_rad_s3=limits.jerk,
    )


def plan_at(p_samples: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Planned positions (N, 3) at path parameters ``s`` in sample units: shape (M, 3)."""
    s = np.clip(s, 0.0, len(p_samples) - 1.0)
    i0 = np.floor(s).astype(int)
    i1 = np.minimum(i0 + 1, len(p_samples) - 1)
    w = (s - i0)[:, None]
    return (1.0 - w) * p_samples[i0] + w * p_samples[i1]


SLIDING_COS = math.cos(math.radians(35.0))
"""The tool slides along the cable where its motion is within 35 deg of the wiring."""


def sliding_samples(p: np.ndarray, q_xyzw: np.ndarray) -> np.ndarray:
    """Per interval of a path's samples, whether the tool slides along the cable, (N - 1,).

    The cable runs through the fingers along the point frame's x axis (the wiring
    direction); the tool slides along it where it moves forward within
    :data:`SLIDING_COS` of that axis. Elsewhere (a Fix's lift and arc over the clamp,
    the lowering into it, a turn about a corner) the cable is not pulled through the
    fingers, and its pull along the motion says nothing about its tension.
    """
    from scipy.spatial.transform import Rotation

    d = np.diff(p, axis=0)
    x = Rotation.from_quat(q_xyzw[:-1]).apply([1.0, 0.0, 0.0])
    along = np.einsum("ij,ij->i", d, x)
    return along >= SLIDING_COS * np.linalg.norm(d, axis=1)


def compile_job(
    job: PathJob,
    cell: cells.Cell | None = None,
    rules: RuleTable | None = None,
    warnings: list[str] | None = None,
) -> Program:
    """Compile a path job into a program: grasp, the timed joint stream, release.

    The gripper closes on the cable at the start pose (to W_target, the cable
    diameter less the squeeze: the tension controller's feedforward), the arm follows the
    plan at the cell's rate within its joint limits, and the gripper opens at the
    end. Tension control is on where the tool slides along the cable (:func:`sliding_samples`).
    When ``warnings`` is given, the plan's warnings are appended to it
    (:attr:`compiler.plan.Plan.warnings`).

    Raises:
        UnreachableError, PlanError: the job cannot be compiled on this cell.
    """
    cell = cells.load(job.cell) if cell is None else cell
    params = motion_params(cell)
    motion = build_motion(job, cell, rules)
    arm, plan = motion.arm, motion.plan
    if warnings is not None:
        warnings.extend(plan.warnings)
    rate = params.rate_hz
    try:
        # the gripper holds the cable all along the motion
        stream, _ = timed_within_speed(
            motion.q_path,
            arm.limits,
            params,
            [(arm, params.top_speed(holding=True))],
            stops=motion.stops,
            tolerance=motion.tolerance_rad,
            holding=True,
        )
    except ValueError as exc:
        raise PlanError(f"time parameterization: {exc}", file=job.source, job=job.id) from exc
    widths = gripper_widths(
        cell, job.cable.diameter_m, params.squeeze_m, file=job.source, job=job.id
    )
    opened, closed, speed = widths.open_m, widths.closed_m, widths.speed_m_s
    grasp = _ramp(widths.ticks(rate) + 1, rate, opened, closed, speed)
    release = _ramp(len(grasp), rate, closed, opened, speed)
    n_g, n_m, n_r = len(grasp), len(stream.t), len(release)
    m = n_g + n_m + n_r
    q = np.vstack([np.tile(stream.q[0], (n_g, 1)), stream.q, np.tile(stream.q[-1], (n_r, 1))])
    t = np.arange(m) / rate
    fingers = np.concatenate([grasp, np.full(n_m, closed), release])
    active = np.zeros(m, dtype=bool)
    active[n_g : n_g + n_m] = sliding_samples(plan.path.p, plan.path.q)[
        np.minimum(np.floor(stream.s).astype(int), plan.path.samples - 2)
    ]
    tension = np.where(active, job.tension_N or params.tension_setpoint_N, 0.0)

    # planned tool position at every tick: the plan sample at the stream's path parameter
    p_plan = plan_at(motion.T_base_tool[:, :3, 3], stream.s)
    tool_plan = np.vstack([np.tile(p_plan[0], (n_g, 1)), p_plan, np.tile(p_plan[-1], (n_r, 1))])

    kinds, fixtures, t0s, t1s = ["grasp"], [0], [0.0], [(n_g - 1) / rate]
    for k, op in enumerate(plan.operations):
        idx = np.flatnonzero(plan.path.segment == k)
        if op.kind == "start" or len(idx) == 0:
            continue
        lo_s, hi_s = float(idx[0]) - 1.0, float(idx[-1])
        ticks = np.flatnonzero((stream.s > lo_s) & (stream.s <= hi_s + 1e-9))
        if len(ticks) == 0:
            continue
        kinds.append(op.kind)
        fixtures.append(op.indices[-1])
        t0s.append((n_g + int(ticks[0])) / rate)
        t1s.append((n_g + int(ticks[-1])) / rate)
    kinds.append("release")
    fixtures.append(len(job.points) - 1)
    t0s.append((n_g + n_m) / rate)
    t1s.append((m - 1) / rate)
    segments = Segments(
        kind=np.array(kinds),
        arm=np.array([arm.name] * len(kinds)),
        fixture=np.array(fixtures, dtype=np.int64),
        t0=np.array(t0s),
        t1=np.array(t1s),
    )
    return Program(
        job=job.id,
        job_digest=job.digest,
        cell=cell.name,
        rate_hz=rate,
        arms=(arm.name,),
        joints={arm.name: arm.joints},
        limits={arm.name: arm_limits(arm.limits)},
        tool_tolerance_m=params.tool_tolerance_m,
        versions=current_versions(),
        t=t,
        q={arm.name: q},
        gripper={arm.name: fingers},
        tension_setpoint_N=tension,
        tension_active=active,
        tool_plan={arm.name: tool_plan},
        segments=segments,
    )


def cell_checks(cell: cells.Cell) -> tuple[dict[str, dict[str, list[float]]], ForwardKinematics]:
    """The limits and forward kinematics a program of this cell is verified against.

    The limits are the cell file's, per arm, not the program's own record of them.
    """
    arms = load_arms(cell)
    limits = {
        name: {
            "position_lo_rad": arm.limits.position_lo.tolist(),
            "position_hi_rad": arm.limits.position_hi.tolist(),
            "velocity_rad_s": arm.limits.velocity.tolist(),
            "acceleration_rad_s2": arm.limits.acceleration.tolist(),
            "jerk_rad_s3": arm.limits.jerk.tolist(),
        }
        for name, arm in arms.items()
    }

    def fk(arm: str, q: np.ndarray) -> np.ndarray:
        return arms[arm].tool_positions(q)

    return limits, fk
