"""Board plans to two-arm programs: IK per arm, joint timing per step, one stream.

Each step's moving arms are interpolated to the same number of samples, solved by IK
from their current joints, and timed together (one path parameter for both arms of
a bimanual step); the other arm holds. While a gripper holds the cable its branch is
fixed; when it is open (approach, swap, retreat) the arm may take the cable either
way round (the gripper is symmetric in yaw) and may change branch with a joint-space
move above the board: the planner ranks the ways it finds by how near the middle of
its joint ranges they leave the arm and takes the first from which the arm reaches
every step until it lets go again (a lookahead), widening the search when none does.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

import cells
from compiler.board.craft import ARMS, BoardPlan, Step, plan_craft
from compiler.board.craft import default_leader as default_craft_leader
from compiler.board.sliding import default_leader, plan_motorcycle, slide_route
from compiler.errors import PlanError
from compiler.jobs.board import BoardJob
from compiler.kinematics import (
    ArmModel,
    IKOptions,
    JointLimits,
    load_arms,
    solve_pose,
    solve_stream,
    tool_poses,
)
from compiler.kinematics.frames import T_base_work
from compiler.kinematics.ik import UnreachableError
from compiler.kinematics.timing import TimedStream
from compiler.program import Program, Segments, current_versions
from compiler.trajectories import Keys, interpolate, yaw_quat

if TYPE_CHECKING:
    from compiler.pipeline import MotionParams

__all__ = ["BoardMotion", "build_board_plan", "compile_board_job", "corner_stops"]

_TRANSITS = ("approach", "retreat", "hold", "swap")
"""Steps that move an arm above the board without pulling the cable along a path."""


def _stack_limits(limits: list[JointLimits]) -> JointLimits:
    return JointLimits(
        position_lo=np.concatenate([lim.position_lo for lim in limits]),
        position_hi=np.concatenate([lim.position_hi for lim in limits]),
        velocity=np.concatenate([lim.velocity for lim in limits]),
        acceleration=np.concatenate([lim.acceleration for lim in limits]),
        jerk=np.concatenate([lim.jerk for lim in limits]),
        torque=np.concatenate([lim.torque for lim in limits]),
    )


_LIMIT_MARGIN_RAD = 1e-3
"""How far inside its position limits a board plan's IK keeps each joint [rad]: the
timed curve through a stream pressed against a limit may bulge past its samples by
about 1e-4 rad, which the default margin does not leave room for."""

_IK_CRAFT = IKOptions(limit_margin_rad=_LIMIT_MARGIN_RAD)
_IK_SLIDE = IKOptions(stream_pull=1.0, limit_margin_rad=_LIMIT_MARGIN_RAD)
"""IK of MOTORCYCLE plans: the long two-arm slides use the redundancy at every sample
to keep away from the joint limits (a wrist that turns with the cable runs into them
otherwise). CRAFT plans use the default options but for the margin."""

_SEARCHES: tuple[tuple[int, int], ...] = ((3, 6), (3, 40), (8, 104))
"""How an open gripper's transit is searched, ``(ways, random seeds)`` per yaw and round,
widening until some way carries the arm through its steps: first the keys and
joint-space moves to up to 3 ways in all, from the home pose, the start, the IK
branches earlier transits of the compile found and up to 6 fixed random seeds; then up
to 3 more ways from up to 40 more random seeds, then up to 8 more from 104 more (each
round goes on where the last stopped: no way is weighed twice)."""

_WIDE_SEEDS = sum(seeds for _, seeds in _SEARCHES)
"""Random seeds a transit's search may spend in all."""

_FIRST_SEEDS = 30
"""Random seeds the search for a closed gripper's transit (any way will do) may spend."""

_JOINT_STEP_RAD = 0.005
"""Largest joint step between the samples of a joint-space transit [rad]."""

_GIVE_UP = (45, 0.5)
"""A transit's search drops a seed still this far off (position [m] + rotation [rad])
after this many IK iterations: seeds that converge are within it by then."""

_STALL = (11, 5, 0.9)
"""A transit's search drops a seed whose error, from the 12th IK iteration on, fell by
less than a tenth over the last five: on the example boards this halves the search's
iterations and loses about one converging seed in ten (the search takes more seeds)."""

_VERTICAL_STEP_M = 0.005
"""Spacing of the samples of a straight rise or descent of a transit [m]."""

_STREAMS: dict[tuple[object, ...], tuple[ArmModel, np.ndarray]] = {}
_STREAMS_MAX = 512


def _stream(
    arm: ArmModel,
    T: np.ndarray,
    q0: np.ndarray,
    ik: IKOptions,
    where: list[str] | None = None,
) -> np.ndarray:
    """:func:`solve_stream`, remembered: the lookahead solves the steps the compile solves.

    Keyed by the arm (the very object), the poses, the seed and the options (their
    bytes), so a hit is the very stream the solver would return; failures are not
    remembered (their message names the caller's ``where``).
    """
    key = (id(arm), T.tobytes(), np.asarray(q0, dtype=float).tobytes(), ik)
    hit = _STREAMS.get(key)
    if hit is not None and hit[0] is arm:
        return hit[1]
    qs = solve_stream(arm, T, q0, ik, where=where)
    qs.setflags(write=False)
    if len(_STREAMS) >= _STREAMS_MAX:
        _STREAMS.clear()
    _STREAMS[key] = (arm, qs)
    return qs


_BOW_CHECK_RAD = 0.05
"""Joint step (sum over the joints) [rad] from which an interval's midpoint is checked.

Below it the tool strays less than 0.1 mm from the chord between two samples on every
example; above it a wrist swinging through a near-singular stretch can stray by
millimetres."""

_BOW_ROUNDS = 3
"""How many times an interval may be halved to bring its midpoint onto the path."""


def _unbowed(
    cell: cells.Cell,
    arms: dict[str, ArmModel],
    paths: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
    budget_m: float,
    ik: IKOptions,
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Key-following joint paths with samples added where they bow off the tool path.

    The timed stream moves the joints smoothly from sample to sample, so between two
    samples the tool follows the joints' chord, not the planned line. Where a large
    joint step (:data:`_BOW_CHECK_RAD`) takes the tool at the chord's midpoint more
    than ``budget_m`` off the midpoint of the planned samples, the interval is halved:
    a sample at the middle pose (position halfway, orientation the normalised mean),
    solved from the joints' midpoint, for every arm of the step at once so that their
    samples stay paired. Up to :data:`_BOW_ROUNDS` rounds; a middle pose whose IK does
    not converge within ``ik.max_sample_step_rad`` of the joints' midpoint takes that
    midpoint (verification then reports the deviation).

    Args:
        cell: the cell (its tool frame).
        arms: the arm models by name.
        paths: per arm ``(p (n, 3) work [m], quat_xyzw (n, 4), q (n, dof) [rad])``, one
            n for all.
        budget_m: how far [m] a chord's midpoint may stray.
        ik: the IK options.

    Returns:
        The paths, with the added samples (the same arrays when none was needed).
    """
    Tbw = T_base_work(cell)
    for _ in range(_BOW_ROUNDS):
        split: np.ndarray | None = None
        for a, (p, _, qs) in paths.items():
            step = np.abs(np.diff(qs, axis=0)).sum(axis=1)
            check = np.flatnonzero(step > _BOW_CHECK_RAD)
            if not check.size:
                continue
            # the tool point's position does not depend on the orientation
            planned = (p[check] + 0.5 * (p[check + 1] - p[check])) @ Tbw[:3, :3].T + Tbw[:3, 3]
            chord = arms[a].tool_positions(0.5 * (qs[check] + qs[check + 1]))
            bad = check[np.linalg.norm(chord - planned, axis=1) > budget_m]
            if bad.size:
                split = np.zeros(len(qs) - 1, dtype=bool) if split is None else split
                split[bad] = True
        if split is None:
            return paths
        out = {}
        idx = np.flatnonzero(split)
        for a, (p, pts, qs) in paths.items():
            p_mid = 0.5 * (p[idx] + p[idx + 1])
            q0, q1 = pts[idx], pts[idx + 1]
            q1 = np.where((np.einsum("ij,ij->i", q0, q1) < 0.0)[:, None], -q1, q1)
            quat_mid = q0 + q1
            quat_mid /= np.linalg.norm(quat_mid, axis=1, keepdims=True)
            T = tool_poses(cell, p_mid, quat_mid)
            data = arms[a].new_data()
            q_mid = np.empty((len(idx), qs.shape[1]))
            for k, i in enumerate(idx):
                seed = 0.5 * (qs[i] + qs[i + 1])
                q_k, ok, _ = solve_pose(arms[a], T[k], seed, ik, data=data)
                # a solution on another branch would swing the joints: the chord's midpoint
                near = ok and float(np.abs(q_k - seed).max()) <= ik.max_sample_step_rad
                q_mid[k] = q_k if near else seed
            at = idx + 1
            out[a] = (
                np.insert(p, at, p_mid, axis=0),
                np.insert(pts, at, quat_mid, axis=0),
                np.insert(qs, at, q_mid, axis=0),
            )
        paths = out
    return paths


_FLIP = np.array([0.0, 0.0, 1.0, 0.0])  # yaw + 180 deg, [x, y, z, w]


def _flipped(q_pt: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return np.asarray((Rotation.from_quat(q_pt) * Rotation.from_quat(_FLIP)).as_quat())


def _resampled(x: np.ndarray, n: int) -> np.ndarray:
    """Rows of ``x`` linearly interpolated to ``n`` equally spaced samples."""
    if len(x) == n:
        return x
    idx = np.linspace(0.0, len(x) - 1.0, n)
    i0 = np.floor(idx).astype(int)
    i1 = np.minimum(i0 + 1, len(x) - 1)
    w = (idx - i0)[:, None]
    return (1.0 - w) * x[i0] + w * x[i1]


def _score(arm: ArmModel, q: np.ndarray) -> float:
    lo, hi = arm.limits.position_lo, arm.limits.position_hi
    return float(np.sum(((q - 0.5 * (lo + hi)) / (hi - lo)) ** 2))


_DIP_M = 0.005
"""How far a joint-space transit's tool may sink below the lower of its two ends [m]."""


def _tool_work(arm: ArmModel, cell: cells.Cell, qs: np.ndarray) -> np.ndarray:
    """The tool's positions along a joint-space move, work frame [m], (M, 3).

    About 60 samples of ``qs`` and its last, enough for the checks below.
    """
    Tbw = T_base_work(cell)
    p_base = arm.tool_positions(np.vstack([qs[:: max(1, len(qs) // 60)], qs[-1:]]))  # (M, 3)
    return np.asarray((p_base - Tbw[:3, 3]) @ Tbw[:3, :3])


def _dips(p_work: np.ndarray, floor_m: float) -> bool:
    """Whether a joint-space move's tool (:func:`_tool_work`) sinks below ``floor_m`` [m].

    A joint-space move between two poses above the board can swing the tool down
    through the cable lying on it (and scoop it up, open, before the grasp): such a
    move is not taken as it is.
    """
    return bool(p_work[:, 2].min() < floor_m)


_LOW_M = 0.045
"""Height over the board below which a joint-space transit's tool must keep to the
vertical over its lower end [m]: the fixtures' 30 mm, half a cage and some."""

_LOW_STRAY_M = 0.01
"""How far a joint-space transit's tool may stray sideways below :data:`_LOW_M` [m]."""


def _sweeps_low(p_work: np.ndarray, p_low: np.ndarray) -> bool:
    """Whether a joint-space move's tool (:func:`_tool_work`) strays sideways near the board.

    Below :data:`_LOW_M` the tool must stay within :data:`_LOW_STRAY_M` of the
    vertical over ``p_low`` (the lower end, work frame). A retreat from the board that
    swung in joint space passed its open cage 40 mm sideways at 69 mm, next to the peg
    the cable had just been wrapped round, and carried the cable up off it
    (12-board-tier1-pegs seed 1).
    """
    low = p_work[:, 2] < _LOW_M
    if not np.any(low):
        return False
    off = np.linalg.norm(p_work[low, :2] - np.asarray(p_low, dtype=float)[:2], axis=1)
    return bool(off.max() > _LOW_STRAY_M)


def _vertical(
    cell: cells.Cell, p: np.ndarray, q_pt: np.ndarray, z_from: float, z_to: float
) -> np.ndarray:
    """Tool poses straight up or down from ``z_from`` to ``z_to`` over ``p`` (M, 4, 4)."""
    n = max(2, int(np.ceil(abs(z_to - z_from) / _VERTICAL_STEP_M)) + 1)
    pts = np.repeat(np.asarray(p, dtype=float)[None, :], n, axis=0)
    pts[:, 2] = np.linspace(z_from, z_to, n)
    return tool_poses(cell, pts, np.repeat(np.asarray(q_pt, dtype=float)[None, :], n, axis=0))


_SWING_UP_M = (0.0, 0.05, 0.10)
"""How far above a transit's higher end a swing over in joint space may go [m]."""


def _via_high(
    arm: ArmModel,
    cell: cells.Cell,
    p: np.ndarray,
    q_pt: np.ndarray,
    q0: np.ndarray,
    q_end: np.ndarray,
    floor_m: float,
    ik: IKOptions,
    data: object,
) -> np.ndarray | None:
    """Straight up, a joint-space swing over, straight down to a transit's end; or None.

    The tool rises from the transit's start, swings over in joint space (to the branch
    of ``q_end``) at the height of its higher end or up to 10 cm above it, and descends
    vertically onto its end; ``None`` when every swing sinks below ``floor_m`` or a
    leg is out of reach.
    """
    Tbw = T_base_work(cell)
    z_hi = max(float(p[0, 2]), float(p[-1, 2]))
    for up_m in _SWING_UP_M:
        z_s = z_hi + up_m
        # the rise keeps the tool's orientation where the arm is (the transit may end
        # with the other yaw: the swing turns it)
        T0 = arm.fk(q0)
        n_up = max(2, int(np.ceil((z_s - float(p[0, 2])) / _VERTICAL_STEP_M)) + 1)
        T_up = np.repeat(T0[None], n_up, axis=0)
        T_up[:, :3, 3] += np.linspace(0.0, z_s - float(p[0, 2]), n_up)[:, None] * Tbw[:3, 2]
        if z_s - float(p[0, 2]) < 1e-6:
            rise = np.asarray(q0, dtype=float)[None]
        else:
            try:
                rise = _stream(arm, T_up, q0, ik)
            except UnreachableError:
                continue
            if np.abs(rise[0] - q0).max() > ik.max_sample_step_rad:
                continue
            rise = np.vstack([np.asarray(q0, dtype=float)[None], rise])
        T_down = _vertical(cell, p[-1], q_pt[-1], z_s, float(p[-1, 2]))
        q_hi, ok, _ = solve_pose(arm, T_down[0], q_end, ik, data=data, max_iterations=80)
        if not ok:
            continue
        try:
            down = _stream(arm, T_down, q_hi, ik)
        except UnreachableError:
            continue
        q_up = rise[-1]
        n = int(np.ceil(np.abs(down[0] - q_up).max() / _JOINT_STEP_RAD)) + 1
        s_lin = np.linspace(0.0, 1.0, max(n, 2))[:, None]
        swing = (1.0 - s_lin) * q_up + s_lin * down[0]
        if _dips(_tool_work(arm, cell, swing), floor_m):
            continue
        return np.vstack([rise, swing[1:], down[1:]])
    return None


_BRANCHES: dict[int, tuple[ArmModel, list[np.ndarray]]] = {}
_BRANCHES_MAX = 12


def _remember_branch(arm: ArmModel, q: np.ndarray) -> None:
    """Keep an IK branch a transit search found, and its half-turned wrist, as seeds.

    The transits of one compile end at nearby poses of the board, so the branches one
    search found are the best seeds of the next. The gripper is symmetric in yaw: the
    same pose turned half a turn about the tool's axis is the last joint turned by pi,
    which is also a seed for the other yaw. At most _BRANCHES_MAX are kept, newest first.
    """
    entry = _BRANCHES.setdefault(id(arm), (arm, []))
    if entry[0] is not arm:
        entry = _BRANCHES[id(arm)] = (arm, [])
    known = entry[1]
    lo, hi = arm.limits.position_lo[-1], arm.limits.position_hi[-1]
    for turn in (0.0, np.pi, -np.pi):
        qt = np.array(q, dtype=float)
        qt[-1] += turn
        if not lo <= qt[-1] <= hi or any(np.abs(qt - k).max() < 0.3 for k in known):
            continue
        known.insert(0, qt)
    del known[_BRANCHES_MAX:]


class _Way:
    """One way to make a transit: its end joints, whether it follows the keys, its path.

    A joint-space way's path (a straight join, or a swing over above the board) is
    built when it is asked for: a search ranks many ways by their ends and takes the
    first that works. ``end`` is the IK solution of the transit's end pose the way
    heads for; a swing over descends onto that pose on the arm's own stream, so its
    path may end on another solution of the same pose (``path()[-1]``).
    """

    __slots__ = ("_build", "_path", "along", "end")

    def __init__(
        self, end: np.ndarray, along: bool, build: Callable[[], np.ndarray | None]
    ) -> None:
        self.end, self.along = end, along
        self._build: Callable[[], np.ndarray | None] | None = build
        self._path: np.ndarray | None = None

    def path(self) -> np.ndarray | None:
        """The joint path (M, n) [rad]; ``None`` when every swing over is out of reach."""
        if self._build is not None:
            self._path, self._build = self._build(), None
        return self._path


def _joint_transit(
    arm: ArmModel,
    cell: cells.Cell,
    p: np.ndarray,
    q_pt: np.ndarray,
    q0: np.ndarray,
    q_end: np.ndarray,
    ik: IKOptions,
) -> np.ndarray | None:
    """A joint-space move from ``q0`` to ``q_end``, or the swing over (or None).

    The swing over (:func:`_via_high`) where the move would dip below its ends or stray
    sideways near the board (:func:`_sweeps_low`).
    """
    floor = min(float(p[0, 2]), float(p[-1, 2])) - _DIP_M
    # fine enough that the tool path between samples is their straight join
    n = max(len(p), int(np.ceil(np.abs(q_end - q0).max() / _JOINT_STEP_RAD)) + 1)
    s_lin = np.linspace(0.0, 1.0, n)[:, None]
    qs_joint = (1.0 - s_lin) * q0 + s_lin * q_end
    p_low = p[0] if float(p[0, 2]) <= float(p[-1, 2]) else p[-1]
    p_work = _tool_work(arm, cell, qs_joint)
    if not _dips(p_work, floor) and not _sweeps_low(p_work, p_low):
        return qs_joint
    # swing over at the higher end's height, then straight down the keys' end
    return _via_high(arm, cell, p, q_pt, q0, q_end, floor, ik, arm.new_data())


def _transit_ways(
    arm: ArmModel,
    cell: cells.Cell,
    p: np.ndarray,
    q_pt: np.ndarray,
    q0: np.ndarray,
    where: list[str],
    ik: IKOptions = _IK_CRAFT,
    seeds: int = _WIDE_SEEDS,
) -> Iterator[tuple[_Way | None, bool]]:
    """Ways to make a transit, found one at a time: along its keys, or to another IK branch.

    Yields ``(way or None, random)`` per try: first the keys on the current branch,
    then joint-space moves to other IK solutions of the transit's end pose (at least
    0.3 rad from every end before), from the home pose, the start, the branches the
    searches of this compile found (:func:`_remember_branch`) and up to ``seeds`` fixed
    random seeds (``random`` true); ``None`` where a try gives no new way.
    """
    T = tool_poses(cell, p, q_pt)
    ends: list[np.ndarray] = []
    try:
        qs = _stream(arm, T, q0, ik, where=where)
    except UnreachableError:
        qs = None
    # the keys start where the arm is; with the other yaw they start half a turn away,
    # which only a joint-space move makes
    if qs is not None and np.abs(qs[0] - q0).max() <= ik.max_sample_step_rad:
        ends.append(qs[-1])
        yield _Way(qs[-1], True, lambda: qs), False
    else:
        yield None, False
    rng = np.random.default_rng(7)
    lo, hi = arm.limits.position_lo, arm.limits.position_hi
    entry = _BRANCHES.get(id(arm))
    known = list(entry[1]) if entry is not None and entry[0] is arm else []
    fixed = [arm.q_home, q0, *known]
    data = arm.new_data()
    for k in range(len(fixed) + seeds):
        seed = fixed[k] if k < len(fixed) else rng.uniform(lo, hi)
        q_end, ok, _ = solve_pose(
            arm, T[-1], seed, ik, data, max_iterations=80, give_up=_GIVE_UP, stall=_STALL
        )
        if ok and all(np.abs(q_end - e).max() > 0.3 for e in ends):
            ends.append(q_end)
            _remember_branch(arm, q_end)
            build = functools.partial(_joint_transit, arm, cell, p, q_pt, q0, q_end, ik)
            yield _Way(q_end, False, build), k >= len(fixed)
        else:
            yield None, k >= len(fixed)


def _more_ways(search: Iterator[tuple[_Way | None, bool]], ways: int, seeds: int) -> list[_Way]:
    """Up to ``ways`` more ways of a search, spending at most ``seeds`` random seeds."""
    out: list[_Way] = []
    spent = 0
    while len(out) < ways and spent < seeds:
        item = next(search, None)
        if item is None:
            break
        way, random = item
        spent += random
        if way is not None:
            out.append(way)
    return out


def _first_way(
    arm: ArmModel,
    cell: cells.Cell,
    p: np.ndarray,
    q_pt: np.ndarray,
    q0: np.ndarray,
    where: list[str],
    ik: IKOptions,
) -> tuple[np.ndarray, bool]:
    """The first way of :func:`_transit_ways` that has a path: ``(path, along)``.

    Raises:
        UnreachableError: no way at all.
    """
    for way, _ in _transit_ways(arm, cell, p, q_pt, q0, where, ik, _FIRST_SEEDS):
        qs = None if way is None else way.path()
        if way is not None and qs is not None:
            return qs, way.along
    raise UnreachableError(f"{where[0]}: the transit's end pose is unreachable")


_SAMPLES: dict[tuple[int, float, float], tuple[Step, dict[str, tuple[np.ndarray, np.ndarray]]]] = {}


def _step_samples(
    step: Step, step_m: float, step_rad: float
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """:func:`_samples_of`, remembered for the compile (the lookahead asks again)."""
    key = (id(step), step_m, step_rad)
    hit = _SAMPLES.get(key)
    if hit is None or hit[0] is not step:
        samples = _samples_of(step, step_m, step_rad)
        for arrays in samples.values():
            for arr in arrays:
                arr.setflags(write=False)
        hit = _SAMPLES[key] = (step, samples)
    return hit[1]


def _samples_of(
    step: Step, step_m: float, step_rad: float
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each moving arm's samples of a step, ``(p (n, 3), quat_xyzw (n, 4))``, one n for all.

    A ``sync`` step splits key interval i of every arm into the same number of equal
    steps (the fewest that keep every arm within ``step_m`` and ``step_rad``), so
    sample k of one arm goes with sample k of the other. Otherwise each arm's keys are
    interpolated on their own and spread over the longest arm's count of samples.
    """
    if step.sync and len(step.moves) > 1:
        arm_keys = list(step.moves.values())
        n_int = np.ones(len(arm_keys[0].p) - 1)
        for k in arm_keys:
            dp = np.linalg.norm(np.diff(k.p, axis=0), axis=1)
            dy = np.abs(np.diff(k.yaw))
            n_int = np.maximum(n_int, np.ceil(dp / step_m - 1e-9))
            n_int = np.maximum(n_int, np.ceil(dy / step_rad - 1e-9))
        counts = n_int.astype(int)
        seg = np.repeat(np.arange(len(counts)), counts)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        frac = (np.arange(len(seg)) - starts[seg]) / counts[seg]
        out = {}
        for a, ak in step.moves.items():
            p = ak.p[seg] + frac[:, None] * (ak.p[seg + 1] - ak.p[seg])
            yaw = ak.yaw[seg] + frac * (ak.yaw[seg + 1] - ak.yaw[seg])
            out[a] = (np.vstack([p, ak.p[-1:]]), yaw_quat(np.append(yaw, ak.yaw[-1])))
        return out
    samples = {}
    for a, keys in step.moves.items():
        samples[a] = interpolate([Keys(step.kind, keys.p, yaw_quat(keys.yaw))], step_m, step_rad)
    n = max(s.samples for s in samples.values())
    out = {}
    for a, s in samples.items():
        if s.samples == n:
            out[a] = (s.p, s.q)
            continue
        idx = np.linspace(0.0, s.samples - 1.0, n)
        i0 = np.floor(idx).astype(int)
        i1 = np.minimum(i0 + 1, s.samples - 1)
        w = (idx - i0)[:, None]
        out[a] = ((1 - w) * s.p[i0] + w * s.p[i1], np.where(w > 0.5, s.q[i1], s.q[i0]))
    return out


@dataclass(frozen=True)
class _Stuck:
    """Where a lookahead stopped: the step of the plan it could not make, and why."""

    n_step: int
    step: Step
    error: UnreachableError


def _lookahead(
    plan: BoardPlan,
    n_step: int,
    arm_name: str,
    flip: bool,
    q0: np.ndarray,
    arm: ArmModel,
    cell: cells.Cell,
    step_m: float,
    step_rad: float,
    ik: IKOptions = _IK_CRAFT,
) -> float | _Stuck:
    """Whether an arm that grasps with this yaw reaches all its steps until it releases.

    Returns the joint-range score at the release (lower is better), or where it got
    stuck.
    """
    q = q0
    closed = False
    for k, step in enumerate(plan.steps[n_step + 1 :], start=n_step + 1):
        keys = step.moves.get(arm_name)
        if keys is not None and not closed and step.kind in _TRANSITS:
            break  # the gripper is open again: the yaw is free again
        grip = step.grip.get(arm_name)
        if grip == "close":
            closed = True
        elif grip == "open" and closed:
            break
        if keys is None:
            continue
        p, q_pt = _step_samples(step, step_m, step_rad)[arm_name]
        pts = _flipped(q_pt) if flip else q_pt
        try:
            if step.kind in _TRANSITS:
                q = _first_way(arm, cell, p, pts, q, ["lookahead"] * len(p), ik)[0][-1]
            else:
                q = _stream(arm, tool_poses(cell, p, pts), q, ik)[-1]
        except UnreachableError as exc:
            return _Stuck(k, step, exc)
    return _score(arm, q)


def _no_way(
    where: str,
    arm_name: str,
    stuck: _Stuck | None,
    step_m: float,
    step_rad: float,
) -> UnreachableError:
    """The error when no way of a transit carries the arm on until it lets go.

    A MOTORCYCLE follower's slide out of reach is :class:`_FollowerOutOfReach`, so that
    the compile puts that stretch on the fallback and plans again; otherwise the
    message names the step the furthest lookahead could not make.
    """
    if stuck is None:
        return UnreachableError(f"{where}: no yaw of the gripper reaches the step")
    step = stuck.step
    if step.kind == "slide" and arm_name in step.moves:
        p = _step_samples(step, step_m, step_rad)[arm_name][0]
        reason = f"{where}: the follower's slide in step {stuck.n_step} is out of its reach"
        follower = _follower_out_of_reach(step, arm_name, stuck.error, p, reason)
        if follower is not None:
            return follower
    return UnreachableError(
        f"{where}: no yaw of the gripper carries the arm on until it lets go: "
        f"step {stuck.n_step} ({step.kind}, fixture {step.fixture}) is out of its reach"
    )


def _start(cell: cells.Cell) -> dict[str, np.ndarray]:
    """Each arm's tool position at its home pose, in the work frame [m]."""
    arms = load_arms(cell)
    if tuple(arms) != ARMS:
        raise PlanError(
            f"board jobs need a cell with arms right and left; {cell.name} has {list(arms)}",
            field="cell",
        )
    Tbw = T_base_work(cell)
    start = {}
    for name, arm in arms.items():
        p_base = arm.fk(arm.q_home)[:3, 3]
        start[name] = Tbw[:3, :3].T @ (p_base - Tbw[:3, 3])
    return start


def build_board_plan(
    job: BoardJob,
    cell: cells.Cell | None = None,
    leader: str | None = None,
    *,
    cable_xy: np.ndarray | None = None,
) -> BoardPlan:
    """Plan a board job from the arms' home poses (the job's planner).

    Args:
        job: the job.
        cell: its cell; loaded when ``None``.
        leader: the arm that leads (CRAFT: routes the first fixture; MOTORCYCLE:
            slides); ``None`` for the planner's choice.
        cable_xy: the cable as observed at the start, from the connector end [m],
            (N, 2 or 3) in the work frame; both planners grasp it there. ``None``:
            the planner's estimate (CRAFT: a straight cable towards the first
            fixture; MOTORCYCLE: the cable along the route).
    """
    cell = cells.load(job.cell) if cell is None else cell
    start = _start(cell)
    if job.planner == "motorcycle":
        return plan_motorcycle(job, cell, start, leader=leader, cable_xy=cable_xy)
    return plan_craft(job, cell, start, cable_xy=cable_xy, leader=leader)


_REPLANS = 4
"""MOTORCYCLE: re-plans per leader with more of the follower's path on the fallback."""

_FORCE_WINDOW_M = 0.04
"""MOTORCYCLE: half-width of the stretch of the route around a sample the follower
cannot reach that is put on the fallback [m] (arc length of the leader's path)."""


def _leaders(first: str) -> tuple[str, str]:
    """The arms in the order they are tried as the leader: ``first``, then the other."""
    return (first, "left" if first == "right" else "right")


class _FollowerOutOfReach(UnreachableError):
    """A slide's follower pose out of reach; ``where_xy`` is the follower's position."""

    where_xy: np.ndarray


def _follower_out_of_reach(
    step: Step, arm_name: str, error: UnreachableError, p: np.ndarray, reason: str
) -> _FollowerOutOfReach | None:
    """``error`` as a follower out of reach in a slide, or ``None`` when it is not one.

    ``p`` holds the arm's samples of the step (work frame [m]); the error's sample
    gives the follower's position.
    """
    if step.kind != "slide" or arm_name == step.leader or error.sample is None:
        return None
    out = _FollowerOutOfReach(reason)
    out.where_xy = p[error.sample, :2]
    return out


def compile_board_job(
    job: BoardJob,
    cell: cells.Cell | None = None,
    *,
    cable_xy: np.ndarray | None = None,
    motions: list[BoardMotion] | None = None,
) -> Program:
    """Compile a board job into a two-arm program (the caller verifies it).

    MOTORCYCLE jobs are planned with the planner's leader first; where the
    follower's tangential offset is out of its arm's reach, that stretch of the route
    is put on the constant-y fallback and the job planned again; when the leader
    cannot make it, the other arm leads.

    Raises:
        UnreachableError: a step is out of reach of its arm (names step and arm).
        PlanError: the cell or the planner cannot compile board jobs.

    ``cable_xy`` is the cable as observed at the start (see :func:`build_board_plan`).
    When ``motions`` is given, each timed step's joint path (the moving arms side by
    side), their stacked limits (scaled by cable_margin / margin where a gripper holds
    the cable: the pace the step was planned at), its timed duration [s], its corner
    tolerance [rad], its path speed cap (``None``: none) and its stops (sample
    indices, :func:`corner_stops`) are appended to it (the benchmark compares them
    with TOPP-RA).
    """
    cell = cells.load(job.cell) if cell is None else cell
    failure: UnreachableError | None = None  # the planner's own leader's, when both fail
    if job.planner != "motorcycle":
        # the planner's leader first; where its arm cannot make a step, the other leads
        for leader in _leaders(default_craft_leader(job)):
            plan = build_board_plan(job, cell, leader, cable_xy=cable_xy)
            try:
                return _compile_plan(job, cell, plan, motions)
            except UnreachableError as exc:
                failure = failure or exc
        assert failure is not None
        raise failure
    start = _start(cell)
    for leader in _leaders(default_leader(job)):
        route = slide_route(job, cell, leader)
        forced = np.zeros(len(route.leader_xy), dtype=bool)
        arc = np.concatenate(
            [[0.0], np.cumsum(np.linalg.norm(np.diff(route.leader_xy, axis=0), axis=1))]
        )
        for _ in range(_REPLANS):
            plan = plan_motorcycle(job, cell, start, leader=leader, route=route, cable_xy=cable_xy)
            try:
                return _compile_plan(job, cell, plan, motions)
            except _FollowerOutOfReach as exc:
                failure = failure or exc
                k = int(np.argmin(np.linalg.norm(route.follower_xy - exc.where_xy, axis=1)))
                more = np.abs(arc - arc[k]) <= _FORCE_WINDOW_M
                if not (more & ~forced).any():
                    break
                forced |= more
                route = slide_route(job, cell, leader, forced)
            except UnreachableError as exc:
                failure = failure or exc
                break
    assert failure is not None
    raise failure


_STOP_TURN_RAD = float(np.radians(20.0))
"""A board step's joint path stops where it turns by more than this [rad].

A board step's keys are joined by straight tool moves, so its joint path turns
sharply at the keys and little between them. Blended within the tool tolerance, a
sharp corner is so tight that the jerk limit (the term of the path's third
derivative) slows the arm to a crawl there, for longer than a stop takes. With the
keys that turn by more than 20 degrees as stops, each example board's timed motion was
1-4 % shorter (the plans of before the cage's clearance, ``craft._cage_hits``): 252.6 s
over the eleven instead of 258.6 s (with 45 degrees 253.2 s,
with 8 degrees 254.7 s; with 3 degrees board 11 is slower than without stops, 8.19 s
against 8.11 s, as the stops then reach the gentle bends of the climbs)."""

BoardMotion = tuple[np.ndarray, JointLimits, float, float, np.ndarray | None, list[int]]
"""A timed step: joint path, limits, duration [s], corner tolerance [rad], path speed
cap and stops (see :func:`compile_board_job`'s ``motions``)."""


def corner_stops(q_path: np.ndarray, min_turn_rad: float = _STOP_TURN_RAD) -> list[int]:
    """The samples where a joint path (N, n) turns by more than ``min_turn_rad``.

    The turn at a sample is the angle between the steps into and out of it, in joint
    space (radians as they are); a sample next to a repeated one has none.
    """
    if len(q_path) < 3:
        return []
    d = np.diff(q_path, axis=0)
    n = np.linalg.norm(d, axis=1)
    moving = (n[:-1] > 1e-12) & (n[1:] > 1e-12)
    cos = np.einsum("ij,ij->i", d[:-1], d[1:]) / np.maximum(n[:-1] * n[1:], 1e-300)
    turn = np.arccos(np.clip(cos, -1.0, 1.0))
    return [int(i) + 1 for i in np.flatnonzero(moving & (turn > min_turn_rad))]


@dataclass
class _Motion:
    """A timed step of a board program, before its timing: what :func:`_timed` needs."""

    n_step: int
    step: Step
    moving: tuple[str, ...]
    q_path: np.ndarray  # the moving arms' joints side by side (N, sum n) [rad]
    stops: list[int]  # samples where the path stops: its sharp corners
    limits: JointLimits
    tolerance: float
    caps: list[tuple[ArmModel, float]]  # per moving arm: its model and top tool speed
    holding: bool
    planned: dict[str, np.ndarray]  # per moving arm: its planned tool path
    resting: dict[str, tuple[np.ndarray, np.ndarray]]  # per arm: joints, tool position
    fingers: dict[str, float]


@dataclass
class _Grip:
    """A gripper step of a board program: the arms rest while the fingers move."""

    step: Step
    ticks: int
    q: dict[str, np.ndarray]
    p: dict[str, np.ndarray]
    g: dict[str, np.ndarray]


def _timed(
    motions: list[_Motion], params: MotionParams
) -> dict[int, tuple[TimedStream, np.ndarray | None]]:
    """Each motion's stream and path speed cap, keyed by ``id(motion)``.

    Motions of the same arms at the same pace are timed in one batch
    (:func:`~compiler.pipeline.timed_within_speed_batch`), without the per-call work
    repeated for every short step.

    A step whose corner stops the timing cannot keep within the limits is timed
    without them (blended through its corners; its ``stops`` emptied).

    Raises:
        PlanError: a step cannot be timed: the earliest such step, named (a batch
            that fails is timed again step by step to find it).
    """
    from compiler.pipeline import timed_within_speed_batch

    groups: dict[tuple[tuple[str, ...], bool], list[_Motion]] = {}
    for motion in motions:
        groups.setdefault((motion.moving, motion.holding), []).append(motion)
    out: dict[int, tuple[TimedStream, np.ndarray | None]] = {}
    failures: list[tuple[int, str, ValueError]] = []  # (step, kind, error)

    def batch(group: list[_Motion], holding: bool) -> list[tuple[TimedStream, np.ndarray | None]]:
        return timed_within_speed_batch(
            [m.q_path for m in group],
            group[0].limits,
            params,
            [m.caps for m in group],
            stops=[m.stops for m in group],
            tolerances=[m.tolerance for m in group],
            holding=holding,
        )

    def alone(motion: _Motion, holding: bool) -> tuple[TimedStream, np.ndarray | None]:
        try:
            return batch([motion], holding)[0]
        except ValueError:
            if not motion.stops:
                raise
        # the timing could not keep to the limits through one of the stops' short
        # segments: the step without them, blended through its corners as before
        motion.stops = []
        return batch([motion], holding)[0]

    for (_, holding), group in groups.items():
        try:
            timed = batch(group, holding)
        except ValueError:
            # time the batch's steps one at a time, to name the step that fails
            for motion in group:
                try:
                    out[id(motion)] = alone(motion, holding)
                except ValueError as exc:
                    failures.append((motion.n_step, motion.step.kind, exc))
            continue
        for motion, stream_cap in zip(group, timed, strict=True):
            out[id(motion)] = stream_cap
    if failures:
        n_step, kind, error = min(failures, key=lambda f: f[0])
        raise PlanError(f"step {n_step} ({kind}): time parameterization: {error}") from error
    return out


def _compile_plan(
    job: BoardJob,
    cell: cells.Cell,
    plan: BoardPlan,
    motions: list[BoardMotion] | None = None,
) -> Program:
    """The program of a board plan."""
    found: list[BoardMotion] = []
    _STREAMS.clear()  # streams, samples and IK branches of this compile only
    _SAMPLES.clear()
    _BRANCHES.clear()
    ik = _IK_SLIDE if plan.planner == "motorcycle" else _IK_CRAFT
    from compiler.pipeline import (
        CORNER_SHARE,
        arm_limits,
        corner_tolerance,
        gripper_widths,
        motion_params,
        plan_at,
    )

    params = motion_params(cell)
    rate = params.rate_hz
    arms = load_arms(cell)
    step_m = float(cell.section("trajectories").get("max_step_m", 0.005))
    step_rad = float(cell.section("trajectories").get("max_step_rad", 0.05))
    widths = gripper_widths(
        cell, job.cable.diameter_m, params.squeeze_m, file=job.source, job=job.id
    )
    opened, closed = widths.open_m, widths.closed_m
    q_cur = {a: np.asarray(arms[a].q_home, dtype=float).copy() for a in ARMS}
    fingers = dict.fromkeys(ARMS, opened)
    flips = dict.fromkeys(ARMS, False)
    chunks_q: dict[str, list[np.ndarray]] = {a: [] for a in ARMS}
    chunks_g: dict[str, list[np.ndarray]] = {a: [] for a in ARMS}
    chunks_p: dict[str, list[np.ndarray]] = {a: [] for a in ARMS}
    Tbw = T_base_work(cell)
    p_cur = {a: arms[a].fk(q_cur[a])[:3, 3] for a in ARMS}  # planned tool position [m], base
    planned: dict[str, np.ndarray] = {}
    segments: list[tuple[str, str, int, int, int]] = []
    events: list[_Motion | _Grip] = []
    tick = 0
    for n_step, step in enumerate(plan.steps):
        if step.moves:
            samples = _step_samples(step, step_m, step_rad)
            n = len(next(iter(samples.values()))[0])
            q_paths = []
            moving = [a for a in ARMS if a in samples]
            keyed: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
            for a in moving:
                p, q_pt = samples[a]
                where = [f"step {n_step} ({step.kind}, fixture {step.fixture}), arm {a}"] * n
                if step.kind in _TRANSITS and fingers[a] >= opened:
                    # an open gripper may take the cable either way round: pick the
                    # yaw that leaves the arm nearer the middle of its joint ranges
                    # and that carries the arm through its steps until it lets go again
                    # the keys themselves (either yaw) and joint-space moves to other IK
                    # branches; when none carries the arm through, a wider search
                    chosen = None
                    stuck: _Stuck | None = None
                    searches = {
                        flip: _transit_ways(
                            arms[a], cell, p, _flipped(q_pt) if flip else q_pt, q_cur[a], where, ik
                        )
                        for flip in (False, True)
                    }
                    for most, n_seeds in _SEARCHES:
                        options = [
                            (_score(arms[a], way.end), flip, way)
                            for flip, search in searches.items()
                            for way in _more_ways(search, most, n_seeds)
                        ]
                        # nearest the middle of the ranges first: the first that carries
                        # the arm through its steps until it lets go
                        options.sort(key=lambda o: o[0])
                        for _, flip, way in options:
                            qs_way = way.path()
                            if qs_way is None:
                                continue
                            ahead = _lookahead(
                                plan,
                                n_step,
                                a,
                                flip,
                                qs_way[-1],
                                arms[a],
                                cell,
                                step_m,
                                step_rad,
                                ik,
                            )
                            if not isinstance(ahead, _Stuck):
                                chosen = (flip, way)
                                break
                            if stuck is None or ahead.n_step > stuck.n_step:
                                stuck = ahead  # the furthest any way got
                        if chosen is not None:
                            break
                    if chosen is None:
                        raise _no_way(where[0], a, stuck, step_m, step_rad)
                    flips[a], way = chosen
                    qs, along = way.path(), way.along
                    assert qs is not None
                elif step.kind in _TRANSITS:
                    pts = _flipped(q_pt) if flips[a] else q_pt
                    qs, along = _first_way(arms[a], cell, p, pts, q_cur[a], where, ik)
                else:
                    pts = _flipped(q_pt) if flips[a] else q_pt
                    try:
                        qs = _stream(arms[a], tool_poses(cell, p, pts), q_cur[a], ik, where)
                    except UnreachableError as exc:
                        out = _follower_out_of_reach(step, a, exc, p, exc.reason)
                        if out is None:
                            raise
                        raise out from exc
                    along = True
                # the planned tool path: the keys, or (a joint-space transit) its own FK
                if along:
                    keyed[a] = (p, _flipped(q_pt) if flips[a] else q_pt, qs)
                else:
                    planned[a] = arms[a].tool_positions(qs)
                q_paths.append(qs)
            if keyed:  # (every moving arm has the step's n samples: _samples_of)
                budget = (1.0 - CORNER_SHARE) * params.tool_tolerance_m
                keyed = _unbowed(cell, arms, keyed, budget, ik)
            for a, (p, _, qs) in keyed.items():
                planned[a] = p @ Tbw[:3, :3].T + Tbw[:3, 3]
                q_paths[moving.index(a)] = qs
            # arms that move together share one path parameter: bring them to one length
            n_all = max(len(qs) for qs in q_paths)
            q_paths = [_resampled(qs, n_all) for qs in q_paths]
            for a in moving:
                planned[a] = _resampled(planned[a], n_all)
            q_path = np.hstack(q_paths)
            if np.abs(np.diff(q_path, axis=0)).max(initial=0.0) < 1e-12:
                continue
            lim = _stack_limits([arms[a].limits for a in moving])
            tolerance = corner_tolerance(
                [(arms[a], qs) for a, qs in zip(moving, q_paths, strict=True)],
                params.tool_tolerance_m,
            )
            caps = [(arms[a], params.top_speed(fingers[a] < opened)) for a in moving]
            holding = any(fingers[a] < opened for a in moving)
            # timed later, with every step of the plan in a few batches: the stream
            # rests at its path's end, so the next step starts from there
            events.append(
                _Motion(
                    n_step=n_step,
                    step=step,
                    moving=tuple(moving),
                    q_path=q_path,
                    stops=corner_stops(q_path),
                    limits=lim,
                    tolerance=tolerance,
                    caps=caps,
                    holding=holding,
                    planned={a: planned[a] for a in moving},
                    resting={a: (q_cur[a].copy(), p_cur[a].copy()) for a in ARMS},
                    fingers=dict(fingers),
                )
            )
            col = 0
            for a in moving:
                q_cur[a] = q_path[-1, col : col + arms[a].n].copy()
                col += arms[a].n
                p_cur[a] = planned[a][-1]
        if step.grip:
            m = max(2, widths.ticks(rate) + 1)
            grip = _Grip(step=step, ticks=m, q={}, p={}, g={})
            for a in ARMS:
                grip.q[a] = np.tile(q_cur[a], (m, 1))
                grip.p[a] = np.tile(p_cur[a], (m, 1))
                target = {"close": closed, "open": opened}.get(step.grip.get(a, ""), fingers[a])
                grip.g[a] = fingers[a] + (target - fingers[a]) * np.minimum(
                    1.0, np.arange(1, m + 1) / (m - 1)
                )
                fingers[a] = target
            events.append(grip)
    streams = _timed([e for e in events if isinstance(e, _Motion)], params)
    for event in events:
        if isinstance(event, _Grip):
            m = event.ticks
            for a in ARMS:
                chunks_q[a].append(event.q[a])
                chunks_p[a].append(event.p[a])
                chunks_g[a].append(event.g[a])
            arm_name = next(iter(event.step.grip)) if len(event.step.grip) == 1 else ""
            kind = "grasp" if "close" in event.step.grip.values() else "release"
            segments.append((kind, arm_name, event.step.fixture, tick, tick + m - 1))
            tick += m
            continue
        stream, speed_cap = streams[id(event)]
        # (a step planned to cable_margin of the limits is measured against these)
        pace = params.planned_margin(event.holding) / params.margin
        found.append(
            (
                event.q_path,
                event.limits.scaled(pace),
                stream.duration_s,
                event.tolerance,
                speed_cap,
                event.stops,
            )
        )
        m = len(stream.t)
        col = 0
        for a in ARMS:
            if a in event.moving:
                nq = arms[a].n
                chunks_q[a].append(stream.q[:, col : col + nq])
                col += nq
                chunks_p[a].append(plan_at(event.planned[a], stream.s))
            else:
                chunks_q[a].append(np.tile(event.resting[a][0], (m, 1)))
                chunks_p[a].append(np.tile(event.resting[a][1], (m, 1)))
            chunks_g[a].append(np.full(m, event.fingers[a]))
        step = event.step
        segments.append(
            (
                step.kind,
                next(iter(step.moves)) if len(step.moves) == 1 else "",
                step.fixture,
                tick,
                tick + m - 1,
            )
        )
        tick += m
    if motions is not None:
        motions.extend(found)
    q = {a: np.vstack(chunks_q[a]) for a in ARMS}
    g = {a: np.concatenate(chunks_g[a]) for a in ARMS}
    total = len(g[ARMS[0]])
    tool_plan = {a: np.vstack(chunks_p[a]) for a in ARMS}
    t = np.arange(total) / rate
    active = np.zeros(total, dtype=bool)
    return Program(
        job=job.id,
        job_digest=job.digest,
        cell=cell.name,
        rate_hz=rate,
        arms=ARMS,
        joints={a: arms[a].joints for a in ARMS},
        limits={a: arm_limits(arms[a].limits) for a in ARMS},
        tool_tolerance_m=params.tool_tolerance_m,
        versions=current_versions(),
        t=t,
        q=q,
        gripper=g,
        tension_setpoint_N=np.zeros(total),
        tension_active=active,
        tool_plan=tool_plan,
        segments=Segments(
            kind=np.array([s[0] for s in segments]),
            arm=np.array([s[1] for s in segments]),
            fixture=np.array([s[2] for s in segments], dtype=np.int64),
            t0=np.array([s[3] / rate for s in segments]),
            t1=np.array([s[4] / rate for s in segments]),
        ),
    )
