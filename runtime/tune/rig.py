"""The tension rig: a short cable sliding through PG70-like pads, in MuJoCo, in closed loop.

The plant of the grip-tension loop (switchgear sec. IV.A, Fig. 10) without the arm:

- a cable, a 1D ``flexcomp`` pinned at x = 0 and lying along +x (the cell's
  ``sim.cables.default``: node spacing, density, Young's modulus, damping, friction;
  the scenario's diameter), with the scene's contact choices (solref of
  ``sim.contact_solref_s``, solimp 0.95 0.99 0.001, elliptic cones, ``sim.impratio``);
- a carriage on three prismatic joints (x along the cable, y across, z up), each
  driven by a PD position servo computed at the physics rate from the measured state
  (a motor, so ``qfrc_actuator`` is the force the servo applies: MuJoCo's discrete
  integrator treats a position actuator's stiffness implicitly and reports a force
  that differs from the applied one by kp h qd), at the cell's ``sim.servo``
  bandwidth and damping ratio, with gravity compensation;
- on it, the two PG70-like pads of :mod:`runtime.sim.scene` (boxes ``sim.gripper.
  length_m`` long, friction ``sim.gripper.friction`` with priority, each on its
  silicone skin, ``sim.gripper.pad_stiffness_N_m`` and ``pad_travel_m``) on slide
  joints with position servos (``sim.gripper.jaw_mass_kg``, ``servo_hz``, the
  gripper's ``force_N``), each jaw at half the commanded opening W, and between them, under
  the cable, a narrow low-friction palm. The palm stands in for the tactile
  centering (sec. IV.C): while the cable slides, the friction cone is used up along
  the sliding direction and nothing holds the cable vertically, so without it the
  cable creeps out of the pads under its weight, which the rig would confuse with a
  drop caused by the opening.

The carriage rests while the pads close on the cable at W_target, then accelerates
smoothly (a half-cosine velocity ramp) to the scenario's speed along +x, away from
the pin, so that the friction in the grip pulls the cable taut: the tension between
the pin and the grip is what the PID controls, from the start of the motion.

What the controller sees comes the way it does on the robot: the carriage's joint
forces (``qfrc_actuator + qfrc_gravcomp``, as a torque sensor measures them) plus
white measurement noise, through :class:`~controllers.WrenchEstimator` (eq. 6-7) on a
pinocchio model of the carriage (three prismatic joints, the same masses, the jaws
lumped into the last body), the force along the sliding direction, the cell's filter
at the physics rate and :class:`~controllers.TensionPID` at its own rate. The ground
truth is the force the gripper (pads and palm) exerts on the cable along the sliding
direction, from MuJoCo's contact forces: the cable's tension at the grip.

A drop: the pads' pinch on the cable stays below ``drop_pinch_N`` for
``drop_time_s`` (the time a cable released mid-pad takes to fall out of the 30 mm
pad, sqrt(2 * 0.015 m / g) = 55 ms) while tension control is on; the run stops there
and the rest of its controlled time counts as zero tension.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import cells
from controllers import (
    OpeningLimits,
    OpeningParams,
    TensionParams,
    TensionPID,
    WrenchEstimator,
    WrenchParams,
    make_filter,
    w_target,
)
from runtime.sim.params import SKIN_MASS_KG, CableParams, jaws_mass_kg, sim_params
from runtime.tune.errors import TuneError

__all__ = [
    "LoopConfig",
    "RigParams",
    "RigScenario",
    "RunTrace",
    "ScenarioMetrics",
    "carriage_model",
    "rig_params",
    "rig_xml",
    "simulate",
]

_CABLE_BIT, _SOLID_BIT = 1, 2  # as runtime.sim.scene: the cable touches solids only
_PAD_THICKNESS_M = 0.004  # runtime.sim.scene's finger pads
_PAD_HALF_HEIGHT_M = 0.015
_CABLE_Z_M = 0.1  # height of the cable's axis in the rig's world [m]
_FRAME_ROWS = np.arange(3)


@dataclass(frozen=True)
class LoopConfig:
    """The controllers the rig runs (what a cell's ``controllers:`` section sets).

    Attributes:
        wrench: the wrench estimate's parameters (its rate, joint damping and
            ``svd_every`` are replaced by the rig's: the carriage has its own joints,
            and with three joints J J^T (6, 6) is singular, so every step takes
            the SVD).
        filter: the filter's spec ``{kind, <parameters>}``.
        tension: the PID's gains, rate and anti-windup.
        opening: how the opening range follows from the cable's diameter.
        squeeze_m: W_target = diameter - squeeze [m] (the cell's ``motion.squeeze_m``).
    """

    wrench: WrenchParams = field(default_factory=WrenchParams)
    filter: Mapping[str, Any] = field(default_factory=lambda: {"kind": "moving_average"})
    tension: TensionParams = field(default_factory=TensionParams)
    opening: OpeningParams = field(default_factory=OpeningParams)
    squeeze_m: float = 0.0005


@dataclass(frozen=True)
class RigParams:
    """The rig's physics, from the cell's ``sim:`` and ``gripper:`` sections.

    Attributes:
        cable: the cable type (node spacing, density, stiffness, damping, friction).
        timestep_s: the physics step [s]; the estimate and the filter run every step.
        contact_solref_s: contact time constant [s].
        impratio: frictional to normal impedance ratio (``sim.impratio``).
        pad_length_m: the pads' length along the cable [m].
        pad_friction: the pads' friction coefficient.
        jaw_mass_kg: mass of one jaw [kg].
        jaw_servo_hz: bandwidth of the jaws' position servos [Hz].
        grip_force_N: the jaw servos' force limit [N].
        pad_stiffness_N_m: each pad's silicone skin between the cable and the jaw
            [N/m]; 0: rigid pads (``sim.gripper.pad_stiffness_N_m``).
        pad_travel_m: how far the skin yields before the jaw takes the load [m].
        stroke_m: the gripper's full opening range [m].
        servo_hz: bandwidth of the carriage's position servos [Hz].
        servo_damping_ratio: their damping ratio.
        carriage_masses_kg: masses of the x stage, the y stage and the z stage with
            the palm [kg] (the jaws come on top of the last).
        guide_damping_Ns_m: viscous damping of the carriage's guides [N s/m] (the
            estimate's D).
        palm_friction: friction of the palm under the cable (PTFE-like).
        grip_x_m: distance from the pin to the grip at the start [m].
        tail_m: cable left beyond the grip at the end of a scenario [m].
        drop_pinch_N: pinch below which the cable is not held [N].
        drop_time_s: how long the pinch must stay below it for a drop [s].
    """

    cable: CableParams = field(default_factory=CableParams)
    timestep_s: float = 0.001
    contact_solref_s: float = 0.002
    impratio: float = 1.0
    pad_length_m: float = 0.02
    pad_friction: float = 0.6
    jaw_mass_kg: float = 0.1
    jaw_servo_hz: float = 30.0
    grip_force_N: float = 200.0
    pad_stiffness_N_m: float = 0.0
    pad_travel_m: float = 0.0015
    stroke_m: float = 0.07
    servo_hz: float = 30.0
    servo_damping_ratio: float = 1.0
    carriage_masses_kg: tuple[float, float, float] = (0.6, 0.4, 0.3)
    guide_damping_Ns_m: float = 2.0
    palm_friction: float = 0.02
    grip_x_m: float = 0.04
    tail_m: float = 0.03
    drop_pinch_N: float = 0.02
    drop_time_s: float = 0.055

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, float):
                continue
            low_ok = value >= 0.0 if f.name == "pad_stiffness_N_m" else value > 0.0
            if not (math.isfinite(value) and low_ok):
                bound = ">= 0" if f.name == "pad_stiffness_N_m" else "> 0"
                raise TuneError(f"rig: {f.name}: must be a finite number {bound}, got {value!r}")
        if len(self.carriage_masses_kg) != 3 or min(self.carriage_masses_kg) <= 0.0:
            raise TuneError(
                f"rig: carriage_masses_kg: need 3 masses > 0, got {self.carriage_masses_kg}"
            )

    @property
    def jaw_kp(self) -> float:
        """Stiffness of a jaw's position servo [N/m]."""
        w = 2.0 * math.pi * self.jaw_servo_hz
        return self.jaw_mass_kg * w * w

    @property
    def jaws_kg(self) -> float:
        """The mass of both jaws with their pads' skins [kg]."""
        return jaws_mass_kg(self.jaw_mass_kg, self.pad_stiffness_N_m)

    def axis_masses(self) -> np.ndarray:
        """The mass each carriage joint moves [kg], shape (3,): x, y, z."""
        mx, my, mz = self.carriage_masses_kg
        m_z = mz + self.jaws_kg
        return np.array([mx + my + m_z, my + m_z, m_z])

    def servo_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """The carriage servos' kp [N/m] and kv [N s/m], shape (3,) each: m w^2, 2 zeta m w."""
        w = 2.0 * math.pi * self.servo_hz
        m = self.axis_masses()
        return m * w * w, 2.0 * self.servo_damping_ratio * m * w


def rig_params(cell: cells.Cell) -> RigParams:
    """The rig of a cell: its default cable, gripper, servos and contact settings.

    Raises:
        SimError: a bad ``sim:`` section (names the key).
    """
    sim = sim_params(cell)
    gripper = cell.section("gripper")
    return RigParams(
        cable=sim.cable(),
        timestep_s=sim.timestep_s,
        contact_solref_s=sim.contact_solref_s,
        impratio=sim.impratio,
        pad_length_m=sim.gripper.length_m,
        pad_friction=sim.gripper.friction,
        jaw_mass_kg=sim.gripper.jaw_mass_kg,
        jaw_servo_hz=sim.gripper.servo_hz,
        grip_force_N=float(gripper.get("force_N", 200.0)),
        pad_stiffness_N_m=sim.gripper.pad_stiffness_N_m,
        pad_travel_m=sim.gripper.pad_travel_m,
        stroke_m=float(gripper.get("stroke_m", 0.07)),
        servo_hz=sim.servo.bandwidth_hz,
        servo_damping_ratio=sim.servo.damping_ratio,
    )


@dataclass(frozen=True)
class RigScenario:
    """One tension-rig scenario: a slide at a speed, with a set-point schedule.

    Attributes:
        name: the scenario's name (``--scenario``).
        description: one line on what it exercises.
        rig: the rig's physics.
        diameter_m: the cable's diameter [m].
        speed_m_s: the carriage's sliding speed [m/s], > 0.
        duration_s: tension-controlled time [s], from the start of the motion.
        setpoints: ``(t_s, setpoint_N)`` pairs, t from the start of the motion,
            the first at 0, increasing: the set-point from each t on.
        accel_s: the velocity ramp's duration [s].
        settle_s: the pads close on the resting cable for this long first [s].
        noise_std_N: standard deviation of the white noise on each measured joint
            force [N] (the rig's J is the identity, so it is the estimate's noise
            per axis before filtering).
        seed: the noise's seed (the same every evaluation: common random numbers).
    """

    name: str
    description: str
    rig: RigParams
    diameter_m: float
    speed_m_s: float
    duration_s: float
    setpoints: tuple[tuple[float, float], ...]
    accel_s: float = 0.2
    settle_s: float = 0.15
    noise_std_N: float = 0.4
    seed: int = 0

    def __post_init__(self) -> None:
        where = f"scenario {self.name}"
        for name in ("diameter_m", "speed_m_s", "duration_s", "accel_s", "settle_s"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise TuneError(f"{where}: {name}: must be > 0, got {value!r}")
        if not (math.isfinite(self.noise_std_N) and self.noise_std_N >= 0.0):
            raise TuneError(f"{where}: noise_std_N: must be >= 0, got {self.noise_std_N!r}")
        times = [float(t) for t, _ in self.setpoints]
        if not times or times[0] != 0.0 or any(b <= a for a, b in itertools.pairwise(times)):
            raise TuneError(f"{where}: setpoints: need times from 0, increasing; got {times}")
        if any(not (math.isfinite(s) and s > 0.0) for _, s in self.setpoints):
            raise TuneError(f"{where}: setpoints: need set-points > 0 N, got {self.setpoints}")

    @property
    def travel_m(self) -> float:
        """How far the carriage moves in the scenario [m]."""
        a = min(self.accel_s, self.duration_s)
        return self.speed_m_s * (0.5 * a + max(self.duration_s - self.accel_s, 0.0))

    def evaluate(
        self,
        config: LoopConfig,
        *,
        closed_loop: bool = True,
        opening_m: float | None = None,
    ) -> RunTrace:
        """Run the scenario with these controllers; the trace (see :func:`simulate`)."""
        return simulate(self, config, closed_loop=closed_loop, opening_m=opening_m)


@dataclass(frozen=True)
class ScenarioMetrics:
    """How well one run tracked its set-point, on the true tension (controlled time only).

    Attributes:
        iae_rel: mean of |T - T_set| / T_set (the integral of the relative absolute
            error divided by the controlled time).
        ise_rel: mean of ((T - T_set) / T_set)^2.
        within_20pct: fraction of the time |T - T_set| <= 0.2 T_set.
        rms_error_N: root mean square of T - T_set [N].
        drops: 1 when the cable left the grip, else 0.
        overshoot: largest excursion past a set-point after first reaching it,
            relative to it (on the true tension averaged over the PID's period).
        mean_N: mean true tension [N].
    """

    iae_rel: float
    ise_rel: float
    within_20pct: float
    rms_error_N: float
    drops: int
    overshoot: float
    mean_N: float

    def to_json(self) -> dict[str, float | int]:
        """The figures as a JSON object (rounded)."""
        return {
            "within_20pct": round(self.within_20pct, 4),
            "rms_error_N": round(self.rms_error_N, 4),
            "drops": self.drops,
            "overshoot": round(self.overshoot, 4),
            "iae_rel": round(self.iae_rel, 5),
            "mean_N": round(self.mean_N, 4),
        }


@dataclass(frozen=True)
class RunTrace:
    """One run of the rig, every physics step (K steps; after a drop, the steps run).

    Attributes:
        scenario: the scenario's name.
        dt_s: the step [s].
        t_on_s: when tension control turned on (the motion's start) [s].
        t_end_s: the end of the controlled time [s].
        t: time [s], (K,).
        setpoint_N: the set-point [N], (K,).
        active: tension control on, (K,) bool.
        raw_N: the estimated force along the sliding direction [N], (K,).
        filtered_N: the same, filtered: the PID's input [N], (K,).
        true_N: the true tension at the grip [N], (K,).
        opening_m: the commanded opening W [m], (K,).
        pinch_N: the pads' mean normal force on the cable [N], (K,).
        dropped_at_s: when the drop was declared [s], or ``None``.
        limits: the opening range the PID had.
        w_target_m: the feedforward opening [m].
    """

    scenario: str
    dt_s: float
    t_on_s: float
    t_end_s: float
    t: np.ndarray
    setpoint_N: np.ndarray
    active: np.ndarray
    raw_N: np.ndarray
    filtered_N: np.ndarray
    true_N: np.ndarray
    opening_m: np.ndarray
    pinch_N: np.ndarray
    dropped_at_s: float | None
    limits: OpeningLimits
    w_target_m: float
    pid_period_s: float = 0.02

    def metrics(self) -> ScenarioMetrics:
        """The tracking figures over the controlled time; after a drop, T = 0 there."""
        n_total = round((self.t_end_s - self.t_on_s) / self.dt_s)
        k_on = round(self.t_on_s / self.dt_s)
        true = np.zeros(n_total)
        got = self.true_N[k_on : k_on + n_total]
        true[: len(got)] = got
        setpoint = np.empty(n_total)
        sp = self.setpoint_N[k_on : k_on + n_total]
        setpoint[: len(sp)] = sp
        setpoint[len(sp) :] = sp[-1] if len(sp) else self.setpoint_N[-1]
        e = true - setpoint
        rel = e / setpoint
        return ScenarioMetrics(
            iae_rel=float(np.mean(np.abs(rel))),
            ise_rel=float(np.mean(rel * rel)),
            within_20pct=float(np.mean(np.abs(rel) <= 0.2)),
            rms_error_N=float(np.sqrt(np.mean(e * e))),
            drops=int(self.dropped_at_s is not None),
            overshoot=_overshoot(true, setpoint, max(1, round(self.pid_period_s / self.dt_s))),
            mean_N=float(np.mean(true)),
        )


def _overshoot(true: np.ndarray, setpoint: np.ndarray, block: int) -> float:
    """Largest relative excursion past each set-point after the first crossing of it.

    ``true`` and ``setpoint`` (K,) [N] over the controlled time; the tension is
    averaged over blocks of ``block`` samples (the PID's period) first, so that the
    contact forces' step-to-step jitter is not counted.
    """
    n = len(true) // block
    if n < 2:
        return 0.0
    T = true[: n * block].reshape(n, block).mean(axis=1)
    S = setpoint[: n * block].reshape(n, block)[:, 0]
    worst = 0.0
    starts = np.flatnonzero(np.r_[True, np.diff(S) != 0.0])
    ends = np.r_[starts[1:], n]
    for a, b in zip(starts, ends, strict=True):
        s = float(S[a])
        sign = 1.0 if s >= T[a] else -1.0  # approaching from below or above
        past = sign * (T[a:b] - s)  # > 0: beyond the set-point
        crossed = np.flatnonzero(past >= 0.0)
        if crossed.size:
            worst = max(worst, float(past[crossed[0] :].max()) / s)
    return worst


# -- the model ------------------------------------------------------------------------


def _f(values: Any) -> str:
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    return " ".join(f"{v:.9g}" for v in arr)


def rig_xml(scenario: RigScenario) -> str:
    """The rig's MJCF for a scenario (the cable long enough for its travel)."""
    p = scenario.rig
    d = scenario.diameter_m
    r = 0.5 * d
    cable = p.cable
    length = p.grip_x_m + scenario.travel_m + p.tail_m
    nodes = max(3, math.ceil(length / cable.segment_m) + 1)
    z = _CABLE_Z_M
    pts = np.column_stack([np.linspace(0.0, length, nodes), np.zeros(nodes), np.full(nodes, z)])
    elements = " ".join(f"{i} {i + 1}" for i in range(nodes - 1))
    solref = f"{p.contact_solref_s:g} 1"
    solimp = "0.95 0.99 0.001"
    half_len = 0.5 * p.pad_length_m
    mx, my, mz = p.carriage_masses_kg
    jm = p.jaw_mass_kg
    w = 2.0 * math.pi * p.jaw_servo_hz
    kv_jaw = 2.0 * jm * w
    solid = f'contype="{_SOLID_BIT}" conaffinity="{_CABLE_BIT}" condim="3" priority="1"'
    pad_friction = f"{p.pad_friction:g} 0.005 0.0001"
    k_skin = p.pad_stiffness_N_m

    def skin_open(side: str, sign: float) -> str:
        # the pad on its silicone skin, as in runtime.sim.scene
        if k_skin <= 0.0:
            return ""
        return (
            f'<body name="skin_{side}" gravcomp="1">'
            f'<inertial pos="{_f([0, sign * _PAD_THICKNESS_M / 2, 0])}" mass="{SKIN_MASS_KG:g}" '
            'diaginertia="1e-7 1e-7 1e-7"/>'
            f'<joint name="skin_{side}" type="slide" axis="{_f([0, sign, 0])}" '
            f'range="0 {p.pad_travel_m:g}" stiffness="{k_skin:g}" '
            f'damping="{2.0 * math.sqrt(k_skin * SKIN_MASS_KG):.6g}" '
            f'solreflimit="{p.contact_solref_s:g} 1" solimplimit="0.95 0.99 0.001"/>'
        )

    jaws = []
    for side, sign in (("a", 1.0), ("b", -1.0)):
        jaws.append(
            f'<body name="jaw_{side}" gravcomp="1">'
            f'<inertial pos="{_f([0, sign * 0.01, 0])}" mass="{jm:g}" '
            'diaginertia="1e-5 1e-5 1e-5"/>'
            f'<joint name="jaw_{side}" type="slide" axis="{_f([0, sign, 0])}" '
            f'range="0 {0.5 * p.stroke_m:g}" damping="0.5"/>'
            + skin_open(side, sign)
            + f'<geom name="pad_{side}" type="box" pos="{_f([0, sign * _PAD_THICKNESS_M / 2, 0])}" '
            f'size="{_f([half_len, _PAD_THICKNESS_M / 2, _PAD_HALF_HEIGHT_M])}" '
            f'friction="{pad_friction}" {solid}/>' + ("</body>" if k_skin > 0.0 else "") + "</body>"
        )
    palm = (
        f'<geom name="palm" type="box" pos="{_f([0, 0, -(r + 0.0005)])}" '
        f'size="{_f([half_len, 0.0005, 0.0005])}" friction="{p.palm_friction:g} 0.005 0.0001" '
        f"{solid}/>"
    )
    stages = ""
    for axis, mass, body in (("x", mx, "stage_x"), ("y", my, "stage_y"), ("z", mz, "stage_z")):
        vec = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}[axis]
        pos = f' pos="{_f([p.grip_x_m, 0, z])}"' if axis == "x" else ""
        stages += (
            f'<body name="{body}"{pos} gravcomp="1">'
            f'<inertial pos="0 0 0" mass="{mass:g}" diaginertia="1e-4 1e-4 1e-4"/>'
            f'<joint name="{axis}" type="slide" axis="{vec}" damping="{p.guide_damping_Ns_m:g}"/>\n'
        )
    stages += palm + "\n" + "\n".join(jaws) + "\n" + "</body>" * 3
    option = (
        f'<option timestep="{p.timestep_s:g}" integrator="discrete" cone="elliptic" '
        f'impratio="{p.impratio:g}" '
        'gravity="0 0 -9.81" iterations="20" ls_iterations="10"/>'
    )
    flex = (
        f'<flexcomp name="cable" type="direct" dim="1" radius="{r:.6g}" '
        f'mass="{cable.mass_per_m_kg * length:.6g}" point="{_f(pts.ravel())}" '
        f'element="{elements}">\n'
        f'  <edge equality="true" solref="{solref}"/>\n'
        f'  <elasticity young="{cable.young_Pa:g}" poisson="0.3" damping="{cable.damping:g}"/>\n'
        f'  <contact contype="{_CABLE_BIT}" conaffinity="{_SOLID_BIT}" condim="3" '
        f'selfcollide="none" friction="{cable.friction:g} 0.005 0.0001" solref="{solref}" '
        f'solimp="{solimp}"/>\n'
        '  <pin id="0"/>\n'
        "</flexcomp>"
    )
    force = f'forcerange="{-p.grip_force_N:g} {p.grip_force_N:g}"'
    servos = "\n".join(
        f'<position name="{j}" joint="{j}" kp="{p.jaw_kp:.9g}" kv="{kv_jaw:.9g}" '
        f'ctrlrange="0 0.2" {force}/>'
        for j in ("jaw_a", "jaw_b")
    )
    return f"""<mujoco model="wireloom tension rig {scenario.name}">
<compiler angle="radian" autolimits="true"/>
{option}
<default><geom solref="{solref}" solimp="{solimp}"/></default>
<worldbody>
{stages}
{flex}
</worldbody>
<actuator>
<motor name="x" joint="x"/><motor name="y" joint="y"/><motor name="z" joint="z"/>
{servos}
</actuator>
</mujoco>
"""


@functools.lru_cache(maxsize=16)
def _model(xml: str) -> Any:
    import mujoco

    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise TuneError(f"the tension rig does not compile: {exc}") from exc


def carriage_model(params: RigParams) -> tuple[Any, int]:
    """A pinocchio model of the carriage: PX, PY, PZ with the rig's masses; the grip frame.

    The jaws are lumped into the z stage (they move with it along every axis).
    Returns (model, frame id of the grip).
    """
    import pinocchio as pin

    model = pin.Model()
    model.name = "tension-rig carriage"
    masses = list(params.carriage_masses_kg)
    masses[2] += params.jaws_kg
    parent = 0
    for axis, joint, mass in zip(
        ("x", "y", "z"),
        (pin.JointModelPX(), pin.JointModelPY(), pin.JointModelPZ()),
        masses,
        strict=True,
    ):
        parent = model.addJoint(parent, joint, pin.SE3.Identity(), axis)
        model.appendBodyToJoint(
            parent, pin.Inertia(mass, np.zeros(3), np.eye(3) * 1e-4), pin.SE3.Identity()
        )
    frame = model.addFrame(pin.Frame("grip", parent, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    return model, int(frame)


def _reference(t: float, scenario: RigScenario) -> tuple[float, float]:
    """The carriage's x offset [m] and velocity [m/s] at time t: rest, ramp, constant."""
    tm = t - scenario.settle_s
    if tm <= 0.0:
        return 0.0, 0.0
    v, ta = scenario.speed_m_s, scenario.accel_s
    if tm < ta:
        s = tm / ta
        return v * ta * (0.5 * s - math.sin(math.pi * s) / (2.0 * math.pi)), v * 0.5 * (
            1.0 - math.cos(math.pi * s)
        )
    return v * (0.5 * ta + tm - ta), v


def simulate(
    scenario: RigScenario,
    config: LoopConfig,
    *,
    closed_loop: bool = True,
    opening_m: float | None = None,
) -> RunTrace:
    """Run the rig for one scenario with these controllers.

    Args:
        scenario: the scenario (rig, cable, speed, set-points, noise).
        config: the estimate's, the filter's and the PID's parameters.
        closed_loop: ``False``: the PID stays off and the opening is fixed.
        opening_m: the fixed opening of an open-loop run [m]; ``None``: W_target.

    Returns:
        The trace of every step; after a drop the run stops.
    """
    import mujoco

    p = scenario.rig
    m = _model(rig_xml(scenario))
    d = mujoco.MjData(m)
    h = float(m.opt.timestep)
    dia = scenario.diameter_m
    dofs = np.array([m.joint(a).dofadr[0] for a in ("x", "y", "z")])
    qadr = np.array([m.joint(a).qposadr[0] for a in ("x", "y", "z")])
    jaw_q = [m.joint(j).qposadr[0] for j in ("jaw_a", "jaw_b")]
    jaw_act = [m.actuator(j).id for j in ("jaw_a", "jaw_b")]
    motors = [m.actuator(a).id for a in ("x", "y", "z")]
    # lookups by geom id + 1 (a flex's contacts carry geom -1)
    is_pad = np.zeros(m.ngeom + 1, dtype=bool)
    is_pad[[m.geom("pad_a").id + 1, m.geom("pad_b").id + 1]] = True
    is_grip = is_pad.copy()
    is_grip[m.geom("palm").id + 1] = True
    for j in jaw_q:
        d.qpos[j] = 0.5 * dia  # touching the cable; the servos squeeze from there
    mujoco.mj_forward(m, d)
    kp, kv = p.servo_gains()

    # the controllers, as runtime.control.TensionController builds them
    pin_model, frame = carriage_model(p)
    wrench = dataclasses.replace(
        config.wrench,
        rate_hz=1.0 / h,
        damping_Nms_rad=np.full(3, p.guide_damping_Ns_m),
        svd_every=1,
    )
    estimator = WrenchEstimator(pin_model, pin_model.createData(), frame, wrench)
    filt = make_filter(config.filter, 1, "controllers.filter")
    divider = max(1, round(1.0 / (h * config.tension.rate_hz)))
    limits = config.opening.limits(dia, p.stroke_m)
    w_ff = w_target(dia, config.squeeze_m)
    pid = TensionPID(dataclasses.replace(config.tension, rate_hz=1.0 / (h * divider)), limits, w_ff)
    fixed = limits.clip(w_ff) if opening_m is None else float(opening_m)
    direction = np.array([1.0, 0.0, 0.0])  # the sliding direction: +x, away from the pin

    k_on = round(scenario.settle_s / h)
    n_ctrl = round(scenario.duration_s / h)
    n = k_on + n_ctrl
    rng = np.random.default_rng(scenario.seed)
    noise = rng.normal(0.0, scenario.noise_std_N, size=(n, 3)) if scenario.noise_std_N else None
    sp_times = np.array([t for t, _ in scenario.setpoints])
    sp_values = np.array([s for _, s in scenario.setpoints])
    t_arr = np.arange(n) * h
    idx = np.searchsorted(sp_times, np.maximum(t_arr - k_on * h, 0.0) + 1e-12, side="right") - 1
    setpoint = sp_values[idx]
    active = np.arange(n) >= k_on
    raw = np.zeros(n)
    filtered = np.zeros(n)
    true = np.zeros(n)
    opening = np.zeros(n)
    pinch = np.zeros(n)

    W = fixed if not closed_loop else pid.output_m
    z = np.zeros(1)
    low_since: int | None = None
    dropped: float | None = None
    ref = np.zeros(3)
    vref = np.zeros(3)
    steps = 0
    steps_on = 0
    for k in range(n):
        x_ref, v_ref = _reference(k * h, scenario)
        ref[0], vref[0] = x_ref, v_ref
        q = d.qpos[qadr]
        qd = d.qvel[dofs]
        d.ctrl[motors] = kp * (ref - q) + kv * (vref - qd)  # the servo, at the physics rate
        d.ctrl[jaw_act] = 0.5 * W
        mujoco.mj_step(m, d)
        steps = k + 1

        # measured: joint forces (servo + gravity compensation) with noise
        tau = d.qfrc_actuator[dofs] + d.qfrc_gravcomp[dofs]
        if noise is not None:
            tau = tau + noise[k]
        F = estimator.step(d.qpos[qadr].copy(), d.qvel[dofs].copy(), tau)  # eq. 7
        T_raw = -float(F[:3] @ direction)  # the cable pulls the grip back
        z[0] = T_raw
        T_f = float(filt.step(z)[0])
        if closed_loop and active[k]:
            if steps_on % divider == 0:
                pid.set_segment(float(setpoint[k]), True)
                W = pid.step(T_f)
            steps_on += 1
        raw[k], filtered[k], opening[k] = T_raw, T_f, W

        # the truth: the gripper's force on the cable along the sliding direction
        T_true, squeeze = 0.0, 0.0
        nc = d.ncon
        if nc:
            geoms = d.contact.geom[:nc] + 1  # (nc, 2), -1 (a flex) -> 0
            first = is_grip[geoms[:, 0]]
            hit = (first | is_grip[geoms[:, 1]]) & np.any(d.contact.flex[:nc] >= 0, axis=1)
            if hit.any():
                # elliptic cones: the contact-frame force is efc_force[adr : adr + 3]
                adr = d.contact.efc_address[:nc][hit]
                f = d.efc_force[adr[:, None] + _FRAME_ROWS]  # (h, 3): normal, t1, t2
                frames = d.contact.frame[:nc][hit].reshape(-1, 3, 3)  # rows: n, t1, t2
                world = np.einsum("hij,hi->hj", frames, f)  # on geom 2 from geom 1
                sign = np.where(first[hit], 1.0, -1.0)  # the force on the cable
                T_true = float(sign @ (world @ direction))
                on_pad = (is_pad[geoms[:, 0]] | is_pad[geoms[:, 1]])[hit]
                squeeze = float(f[on_pad, 0].sum())
        true[k] = T_true
        pinch[k] = 0.5 * squeeze
        if active[k] and pinch[k] < p.drop_pinch_N:
            low_since = k if low_since is None else low_since
            if (k - low_since + 1) * h >= p.drop_time_s:
                dropped = (k + 1) * h
                break
        else:
            low_since = None

    return RunTrace(
        scenario=scenario.name,
        dt_s=h,
        t_on_s=k_on * h,
        t_end_s=n * h,
        t=t_arr[:steps] + h,
        setpoint_N=setpoint[:steps],
        active=active[:steps],
        raw_N=raw[:steps],
        filtered_N=filtered[:steps],
        true_N=true[:steps],
        opening_m=opening[:steps],
        pinch_N=pinch[:steps],
        dropped_at_s=dropped,
        limits=limits,
        w_target_m=w_ff,
        pid_period_s=divider * h,
    )
