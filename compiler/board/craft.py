"""The CRAFT board planner (CRAFT paper, sec. IV.B): two grippers, leader and follower.

``plan_craft`` turns a board job into :class:`BoardPlan` steps: the initial two-gripper
grasp, the unimanual primitive (eq. 1-5) around pegs and C-clips, the bimanual
insertion (eq. 6-7) into U-clips and Y-clips, hand swaps, and the connector at the
end. Each step lists the key poses of the arms that move in it (both at once when a
step is bimanual) and the gripper commands at its end. Nothing here solves IK.

Hand swaps follow the paper's two triggers: after a fixture where the route turns by
more than 90 degrees, and half-way round a loop (a wrap against the route's turn,
which sweeps more than 180 degrees about the fixture: the leader's G5 is half of it
with m = 2, the new leader completes it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType

import numpy as np

import cells
from compiler.board.primitives import (
    CraftParams,
    bimanual_goal,
    follower_grasp_point,
    initial_grasps,
    leader_side,
    unimanual,
)
from compiler.jobs.board import BoardJob, Fixture

__all__ = ["ArmKeys", "BoardPlan", "Step", "craft_params", "plan_craft"]

ARMS = ("right", "left")


@dataclass(frozen=True)
class ArmKeys:
    """Key poses of one arm in one step, in the work frame.

    Attributes:
        p: tool positions [m], shape (K, 3); the first is where the arm starts.
        yaw: point-frame yaw about the board normal [rad], shape (K,): x along the
            cable, so the fingers close across it.
    """

    p: np.ndarray
    yaw: np.ndarray


@dataclass(frozen=True)
class Step:
    """One step of a board plan.

    Attributes:
        kind: ``approach``, ``descend`` (an open gripper straight down onto the
            cable), ``grasp``, ``release``, ``unimanual``, ``bimanual``, ``swap``,
            ``lay`` (a closed gripper lowers its side of the cable before it lets go),
            ``connector``, ``retreat``, ``hold``; MOTORCYCLE's ``carry`` (both
            grippers lift the cable where they grasped it and carry it onto the
            route), ``slide`` and ``insert``.
        fixture: the fixture id the step serves, -1 for none.
        moves: the arms that move, with their keys; the others hold.
        grip: gripper commands at the end of the step (``close`` / ``open``).
        leader: the leading arm during the step.
        sync: the moving arms go key by key together (key k of each arm at the same
            moment; every arm has the same number of keys), as in a bimanual slide;
            otherwise each arm's keys are spread over the step on their own.
    """

    kind: str
    fixture: int
    moves: Mapping[str, ArmKeys] = field(default_factory=lambda: MappingProxyType({}))
    grip: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    leader: str = "right"
    sync: bool = False


@dataclass(frozen=True)
class BoardPlan:
    """A board job's two-arm Cartesian plan.

    Attributes:
        job: the job.
        cell: the cell's name.
        planner: ``craft`` or ``motorcycle``.
        steps: the steps in order.
        swaps: routing entry indices after which the grippers swap.
        cable_xy: the cable polyline the plan implies, from the connector [m], (N, 2).
        start: each arm's tool position before the plan [m].
    """

    job: BoardJob
    cell: str
    planner: str
    steps: tuple[Step, ...]
    swaps: tuple[int, ...]
    cable_xy: np.ndarray
    start: Mapping[str, np.ndarray]

    def to_json(self) -> dict[str, object]:
        """The plan as ``wireloom plan --json`` prints it."""
        ops: list[dict[str, object]] = []
        length = 0.0
        keys = 0
        for step in self.steps:
            keys += len(step.moves)
            points = {a: np.round(k.p, 6).tolist() for a, k in step.moves.items()}
            for k in step.moves.values():
                length += float(np.linalg.norm(np.diff(k.p, axis=0), axis=1).sum())
            ops.append(
                {
                    "kind": step.kind,
                    "fixture": step.fixture,
                    "leader": step.leader,
                    "arms": list(step.moves),
                    "grip": dict(step.grip),
                    "points": points,
                }
            )
        return {
            "job": self.job.id,
            "cell": self.cell,
            "planner": self.planner,
            "operations": ops,
            "swaps": list(self.swaps),
            "path": {"moves": keys, "length_m": round(length, 6)},
            "cable": np.round(self.cable_xy, 6).tolist(),
        }


def craft_params(cell: cells.Cell) -> CraftParams:
    """The cell's ``craft:`` section over the defaults; ``r`` from ``board.peg_radius_m``."""
    data = dict(cell.section("craft"))
    board = cell.section("board")
    if "r" not in data and "peg_radius_m" in board:
        data["r"] = float(board["peg_radius_m"])
    try:
        return CraftParams.from_mapping(data)
    except ValueError as exc:
        raise cells.CellError(
            f"cell {cell.name}: craft: {exc}", cell=cell.name, field="craft"
        ) from exc


def _yaw(frm: np.ndarray, to: np.ndarray) -> float:
    d = np.asarray(to, dtype=float)[:2] - np.asarray(frm, dtype=float)[:2]
    return math.atan2(float(d[1]), float(d[0]))


def _keys(points: list[np.ndarray], yaws: list[float]) -> ArmKeys:
    p = np.array(points, dtype=float)
    yaw = np.unwrap(np.array(yaws, dtype=float))
    keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9])
    keep |= np.concatenate([[True], np.abs(np.diff(yaw)) > 1e-9])
    return ArmKeys(p[keep], yaw[keep])


class _Arms:
    """The grippers' poses while the plan is built."""

    def __init__(self, start: Mapping[str, np.ndarray]) -> None:
        self.p = {a: np.asarray(start[a], dtype=float).copy() for a in ARMS}
        self.yaw = dict.fromkeys(ARMS, 0.0)

    def path(self, arm: str, points: list[np.ndarray], yaws: list[float]) -> ArmKeys:
        keys = _keys([self.p[arm], *points], [self.yaw[arm], *yaws])
        self.p[arm] = keys.p[-1].copy()
        self.yaw[arm] = float(keys.yaw[-1])
        return keys


_SWAP_APART_M = 0.052
"""A hand swap: the least distance between the two grippers' centres along the cable
[m], so that their cages (50 mm long) do not overlap, unless that brings the
follower nearer the fixture than ``_SWAP_FROM_FIXTURE_M``."""
_SWAP_FROM_FIXTURE_M = 0.04
"""A hand swap: the follower's least distance from the fixture [m] (a peg's 10 mm
radius, half a cage and 5 mm), taken as the fixture's and the cable's radius plus the
way along the cable from where it leaves the fixture."""


def _release_and_retreat(arms: _Arms, arm: str, leader: str, rise_m: float) -> list[Step]:
    """An arm opens its gripper and rises clear of the board."""
    up = arms.p[arm] + np.array([0.0, 0.0, rise_m])
    return [
        Step("release", -1, grip=MappingProxyType({arm: "open"}), leader=leader),
        Step(
            "retreat",
            -1,
            MappingProxyType({arm: arms.path(arm, [up], [arms.yaw[arm]])}),
            leader=leader,
        ),
    ]


def _leaving_point(fix: Fixture, sign: int, to: np.ndarray, rho: float) -> np.ndarray:
    """Where the cable leaves a wrapped peg or C-clip towards ``to``, (x, y) [m].

    The cable-state estimate from the fixture to the leading gripper is straight, but
    it starts on the fixture's side (``rho``: the fixture's radius and the cable's),
    tangent to it, where the wrap leaves it: with ``sign = +1`` (clockwise) the
    fixture is on the cable's right. From its centre instead, the follower's cage
    closed at the wrong angle across the cable (21-board-tier2-loop seed 1: the cable
    crossed the cage's axis at its end, 25 mm from the centre).
    """
    c = np.asarray(fix.xyz, dtype=float)[:2]
    v = np.asarray(to, dtype=float)[:2] - c
    dist = float(np.linalg.norm(v))
    if dist <= rho or sign == 0:
        return c
    phi = math.acos(rho / dist)
    base = math.atan2(float(v[1]), float(v[0]))
    for a in (base + phi, base - phi):
        t_pt = c + rho * np.array([math.cos(a), math.sin(a)])
        t = np.asarray(to, dtype=float)[:2] - t_pt
        right = np.array([t[1], -t[0]])
        if float(np.dot(c - t_pt, right)) * sign > 0.0:
            return t_pt
    return c


def _near_other(job: BoardJob, pt: np.ndarray, allowed: tuple[int, ...], clear_m: float) -> bool:
    """Whether ``pt`` is within ``clear_m`` of a fixture other than ``allowed`` (x, y)."""
    return any(
        float(np.linalg.norm(np.asarray(pt, dtype=float)[:2] - f.xyz[:2])) < clear_m
        for f in job.fixtures
        if f.id not in allowed
    )


def _cable_leaves(
    job: BoardJob, fix: Fixture, sign: int, to: np.ndarray, p: CraftParams
) -> np.ndarray:
    """Where the cable leaves fixture ``fix`` towards ``to``, at the cable's height (x, y, z).

    The fixture's centre, or, for a wrapped peg or C-clip, :func:`_leaving_point`.
    """
    out = np.array([fix.xyz[0], fix.xyz[1], fix.xyz[2] + 0.5 * job.cable.diameter_m])
    if fix.type in ("peg", "cclip"):
        rho = p.r + 0.5 * job.cable.diameter_m
        out[:2] = _leaving_point(fix, sign, to, rho)
    return out


def _g1(g1: np.ndarray, i: int, z_low: float) -> np.ndarray:
    """G1 of the primitive for route entry ``i``: eq. 1, but on the board after a fixture.

    Lifting the cable at G1, 0.85 of the way from the fixture just routed, drew its
    wrap up that peg and over its top (12-board-tier1-pegs seed 2: the wrap of F1
    from 0.2 mm off at z = 9 mm to over the top at z = 48 mm as the leader rose for
    F2). The slide back stays low; the leader rises on its way to G2, beside the next
    fixture, where it has to clear it. F1's G1 lifts as eq. 1 says (only the
    connector is behind it).
    """
    if i < 2:
        return g1
    return np.array([g1[0], g1[1], z_low])


def _lay_clear(
    g3_low: np.ndarray,
    g4: np.ndarray,
    g5: np.ndarray,
    source: np.ndarray,
    fix: np.ndarray,
    p: CraftParams,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """G3 lowered, G4 and G5 moved out from the fixture until the cage clears it.

    Eq. 4 puts G4 (beta alpha - 1) d(P_i, P_i+1) beyond the fixture, 42 mm when the
    fixtures are 85 mm apart; with the cage's 25 mm half-length and the post's radius,
    nearer fixtures left the cage's end over the post as it laid the cable round it.
    G4 and G5 keep their directions from the fixture, at least the cage's half-length,
    the post's radius and twice the clearance out (the arc's chords between keys come
    a little nearer); G3 goes on along its line in 5 mm steps (at most 10) until its
    cage clears the fixture.
    """
    centre = np.asarray(fix, dtype=float)[:2]
    least = _CAGE_HALF_LENGTH_M + p.r + 2.0 * _FIXTURE_CLEAR_M  # (the arc's chords dip in)
    out = []
    for q in (g4, g5):
        v = q[:2] - centre
        n = float(np.linalg.norm(v))
        xy = centre + v * (least / n) if 1e-9 < n < least else q[:2]
        out.append(np.array([xy[0], xy[1], float(q[2])]))
    one = centre.reshape(1, 2)
    src = np.asarray(source, dtype=float)[:2]
    along = g3_low[:2] - src
    yaw = math.atan2(float(along[1]), float(along[0]))
    step = 0.005 * along / max(float(np.linalg.norm(along)), 1e-9)
    xy3 = g3_low[:2].copy()
    for _ in range(10):
        if not _cage_hits(xy3, yaw, one, p.r):
            break
        xy3 = xy3 + step
    return np.array([xy3[0], xy3[1], float(g3_low[2])]), out[0], out[1]


_ARC_STEP_RAD = math.radians(30.0)
"""Largest turn about the fixture between two keys of G4 -> G5 [rad]."""


def _around(
    g4: np.ndarray, g5: np.ndarray, fix: np.ndarray, sign: int
) -> tuple[list[np.ndarray], list[float]]:
    """Keys between G4 and G5 on the arc about the fixture, and their yaws (radial).

    The turn is taken in the wrap's sense (clockwise for +1), as eq. 5 turns; its
    radius goes from G4's to G5's.
    """
    c = np.asarray(fix, dtype=float)[:2]
    v4, v5 = g4[:2] - c, g5[:2] - c
    ang = math.atan2(v4[0] * v5[1] - v4[1] * v5[0], float(v4 @ v5))
    if sign > 0 and ang > 0.0:
        ang -= 2.0 * math.pi
    elif sign < 0 and ang < 0.0:
        ang += 2.0 * math.pi
    n = math.ceil(abs(ang) / _ARC_STEP_RAD)
    r4, r5 = float(np.linalg.norm(v4)), float(np.linalg.norm(v5))
    a4 = math.atan2(float(v4[1]), float(v4[0]))
    pts, yaws = [], []
    for k in range(1, n):
        t = k / n
        a = a4 + t * ang
        rad = r4 + t * (r5 - r4)
        pts.append(np.array([c[0] + rad * math.cos(a), c[1] + rad * math.sin(a), float(g4[2])]))
        yaws.append(a)
    return pts, yaws


def _back_from_posts(
    g1: np.ndarray, source: np.ndarray, posts: np.ndarray, p: CraftParams, i: int, skip: int
) -> np.ndarray:
    """G1 of eq. 1, drawn back towards the last fixture until its cage clears the posts.

    With ``lam`` 0.85, G1 lies 0.15 of the way short of the next fixture when the
    leader comes from beyond it; on the board (route entries after the first, see
    :func:`_g1`) the cage then stood over that fixture, under its top (a real cell's
    gripper would hit it; the simulated one passed through it and dragged the cable
    with it). Drawn back in steps of 5 % down to a third of the way; the original
    when no step clears. Post ``skip`` (the last fixture's, where the cable leaves
    it) is not checked.
    """
    if i < 2:
        return g1
    src = np.asarray(source, dtype=float)[:2]
    d = np.asarray(g1, dtype=float)[:2] - src
    yaw = math.atan2(float(d[1]), float(d[0]))
    for k in np.arange(1.0, 0.33, -0.05):
        xy = src + k * d
        if not _cage_hits(xy, yaw, posts, p.r, skip):
            return np.array([xy[0], xy[1], float(g1[2])])
    return g1


_RISE_SLOPE = 0.2
"""How steeply the leader may climb away from the fixture the cable last went
round [m of height per m of distance on the board]: about 11 degrees. Rising
straight from G1 to G2, the leader passed 3 cm from the peg it had just wrapped at
25-31 mm, and the cable's wrap slid up the 30 mm peg and off its top
(21-board-tier2-loop seed 0, F1 during F2's primitive). With 0.3 the CRAFT examples
routed a little less (the sum of their mean completions over seeds 0-2: 3.81
against 4.02)."""

_RISE_STEP_M = 0.01
"""Spacing of the keys of a climb that follows the glide slope [m]."""


def _climb(
    a: np.ndarray, b: np.ndarray, yaw_a: float, yaw_b: float, source: np.ndarray
) -> tuple[list[np.ndarray], list[float]]:
    """Keys from ``a`` (low) up to ``b`` under the glide slope from ``source``, ``b`` last.

    Along the straight line from a to b in plan, the height is the straight climb's
    or ``a``'s height plus :data:`_RISE_SLOPE` times the distance from ``source`` (the
    fixture's centre on the board), whichever is lower, so near the fixture the cable
    leaves at a shallow angle; ``b`` keeps its height (it clears the next fixture).
    Yaw turns the shorter way along. Only ``b`` when the climb is under the slope already.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = int(np.ceil(float(np.linalg.norm(b[:2] - a[:2])) / _RISE_STEP_M))
    if n < 2 or b[2] <= a[2]:
        return [b], [yaw_b]
    t = np.arange(1, n) / n
    xy = a[:2] + t[:, None] * (b[:2] - a[:2])
    straight = a[2] + t * (b[2] - a[2])
    cone = a[2] + _RISE_SLOPE * np.linalg.norm(xy - np.asarray(source, dtype=float)[:2], axis=1)
    z = np.minimum(straight, cone)
    if np.all(z >= straight - 1e-6):
        return [b], [yaw_b]
    pts = [np.array([x, y, h]) for (x, y), h in zip(xy, z, strict=True)] + [b]
    turn = (yaw_b - yaw_a + math.pi) % (2.0 * math.pi) - math.pi  # the shorter way
    yaws = [float(yaw_a + turn * k) for k in t] + [yaw_b]
    return pts, yaws


_LAY_CLEAR_M = 0.05
"""Where the follower lays the cable down after F1: its centre at least this far from
F1's [m], so its 50 mm cage ends 25 mm from it (a peg's 10 mm, the cable and room for
the open jaws)."""


_CAGE_HALF_LENGTH_M = 0.025
"""Half the length of the gripper's cage along the cable [m] (its 50 mm jaws)."""
_CAGE_HALF_WIDTH_M = 0.008
"""Half its width across the cable, side walls included [m]."""
_CAGE_BELOW_M = 0.006
"""How far the cage reaches below the tool centre [m]."""
_FIXTURE_CLEAR_M = 0.003
"""The least gap the planner leaves between the cage and a peg or C-clip [m]."""


def _cage_hits(
    xy: np.ndarray, yaw: float, posts: np.ndarray, radius: float, skip: int = -1
) -> bool:
    """Whether the cage at ``xy``, its axis along ``yaw``, comes near a post.

    Near: within :data:`_FIXTURE_CLEAR_M` of a post (pegs and C-clips: centres (K, 2),
    ``radius``) in plan; post ``skip`` is not checked.
    """
    if len(posts) == 0:
        return False
    ex = np.array([math.cos(yaw), math.sin(yaw)])
    ey = np.array([-ex[1], ex[0]])
    rel = posts - np.asarray(xy, dtype=float)[:2]
    u = np.maximum(np.abs(rel @ ex) - _CAGE_HALF_LENGTH_M, 0.0)
    v = np.maximum(np.abs(rel @ ey) - _CAGE_HALF_WIDTH_M, 0.0)
    near = np.hypot(u, v) < radius + _FIXTURE_CLEAR_M
    if 0 <= skip < len(near):
        near[skip] = False
    return bool(near.any())


def _over_posts(
    pts: list[np.ndarray], yaws: list[float], posts: np.ndarray, p: CraftParams, skip: int
) -> list[np.ndarray]:
    """Keys raised where the cage would pass a post lower than over its top.

    A key whose cage (or the cage one key before or after it: the move between them
    sweeps the cage along) reaches a post other than ``skip`` goes at least
    :data:`_CAGE_BELOW_M` + :data:`_FIXTURE_CLEAR_M` over the post's top.
    """
    safe = p.h + _CAGE_BELOW_M + _FIXTURE_CLEAR_M
    hit = [_cage_hits(q, y, posts, p.r, skip) for q, y in zip(pts, yaws, strict=True)]
    out = []
    for k, q in enumerate(pts):
        near = any(hit[max(k - 1, 0) : k + 2])
        out.append(np.array([q[0], q[1], max(float(q[2]), safe)]) if near else q)
    return out


def _lay_point(f0: np.ndarray, f1: np.ndarray) -> tuple[np.ndarray, float]:
    """The follower's lay point on the line F0 -> F1, (x, y) [m], and the yaw along it.

    Half-way, as CRAFT's initial grasp has it, or nearer F0 where that leaves the cage
    within :data:`_LAY_CLEAR_M` of F1 (F0, the connector holding the cable's end, can
    take the cage's other end).
    """
    a, b = np.asarray(f0, dtype=float)[:2], np.asarray(f1, dtype=float)[:2]
    length = float(np.linalg.norm(b - a))
    if length <= 1e-9:
        return a.copy(), 0.0
    u = (b - a) / length
    along = max(0.0, min(0.5 * length, length - _LAY_CLEAR_M))
    return a + along * u, math.atan2(float(u[1]), float(u[0]))


def _turn_deg(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    u, v = b[:2] - a[:2], c[:2] - b[:2]
    return math.degrees(math.atan2(u[0] * v[1] - u[1] * v[0], u[0] * v[0] + u[1] * v[1]))


def default_leader(job: BoardJob) -> str:
    """CRAFT's leader: the arm on the side of the first fixture (YuMi: right arm at -y)."""
    route = job.route_fixtures()
    centre_y = float(np.mean([f.xyz[1] for f in job.fixtures]))
    return "right" if float(route[1].xyz[1]) <= centre_y else "left"


def plan_craft(
    job: BoardJob,
    cell: cells.Cell,
    start: Mapping[str, np.ndarray],
    cable_xy: np.ndarray | None = None,
    params: CraftParams | None = None,
    leader: str | None = None,
) -> BoardPlan:
    """Plan a board job with CRAFT's primitives.

    Args:
        job: a validated board job.
        cell: its cell (a two-arm cell with arms ``right`` and ``left``).
        start: each arm's tool position before the plan, in the work frame [m].
        cable_xy: the observed cable from the connector end [m], (N, 2); when
            ``None``, the estimate is a straight cable leaving the connector towards
            the first fixture.
        params: CRAFT Table I; the cell's when ``None``.
        leader: the arm that routes the first fixture, ``right`` or ``left``;
            ``None`` for :func:`default_leader`'s.
    """
    p = craft_params(cell) if params is None else params
    route = job.route_fixtures()
    # the posts the cage must keep clear of: every peg and C-clip on the board
    post_ids = [f.id for f in job.fixtures if f.type in ("peg", "cclip")]
    posts = np.array([f.xyz[:2] for f in job.fixtures if f.type in ("peg", "cclip")])
    posts = posts.reshape(-1, 2)
    signs = [e.sign for e in job.routing]
    xyz = [f.xyz for f in route]
    z0 = float(xyz[0][2])
    lift = z0 + p.omega * p.h
    grasp_z = z0 + 0.5 * p.h
    if cable_xy is None:
        d = xyz[1][:2] - xyz[0][:2]
        d = d / np.linalg.norm(d)
        s = np.linspace(0.0, job.cable.length_m, 200)
        cable_xy = xyz[0][:2] + s[:, None] * d
    leader = default_leader(job) if leader is None else leader
    if leader not in ARMS:
        raise ValueError(f"leader: expected one of {ARMS}, got {leader!r}")
    follower = "left" if leader == "right" else "right"
    arms = _Arms(start)
    steps: list[Step] = []
    cable_pts: list[np.ndarray] = [xyz[0][:2].copy()]

    # initial two-gripper grasp (sec. IV.B.1)
    pf, yf, pl, yl = initial_grasps(cable_xy, xyz[0], xyz[1], xyz[2] if len(xyz) > 2 else xyz[1])
    # over the grasp points (a transit), then straight down onto the cable: a gripper
    # that swept in low would push the cable away from where it was seen
    moves, downs = {}, {}
    pick_z = z0 + p.low_m if p.low_m > 0.0 else grasp_z
    for arm, pt, yaw_perp in ((follower, pf, float(yf)), (leader, pl, float(yl))):
        yaw = yaw_perp - math.pi / 2  # point-frame x along the cable, fingers across it
        moves[arm] = arms.path(arm, [np.array([*pt, lift])], [yaw])
        downs[arm] = arms.path(arm, [np.array([*pt, pick_z])], [yaw])
    steps.append(Step("approach", job.routing[0].fixture, MappingProxyType(moves), leader=leader))
    steps.append(Step("descend", job.routing[0].fixture, MappingProxyType(downs), leader=leader))
    steps.append(
        Step(
            "grasp",
            job.routing[0].fixture,
            grip=MappingProxyType({leader: "close", follower: "close"}),
            leader=leader,
        )
    )
    # the follower holds the cable at the middle of F0-F1 while the leader routes F1
    # (at the transit height: held low, it pushed the cable against F1 on its way
    # there and the leader's lift then drew it over the peg's top, 12-board-tier1-pegs
    # seed 1)
    mid = 0.5 * (xyz[0] + xyz[1])
    steps.append(
        Step(
            "hold",
            job.routing[0].fixture,
            MappingProxyType(
                {
                    follower: arms.path(
                        follower, [np.array([mid[0], mid[1], lift])], [_yaw(xyz[0], xyz[1])]
                    )
                }
            ),
            leader=leader,
        )
    )
    follower_holds = True
    swaps: list[int] = []

    for i in range(1, len(route)):
        fx: Fixture = route[i]
        # the post the cable leaves (none after a connector): the leader starts beside it
        from_post = post_ids.index(route[i - 1].id) if route[i - 1].id in post_ids else -1
        prev = xyz[i - 1]
        nxt = xyz[i + 1] if i + 1 < len(xyz) else xyz[i] + (xyz[i] - prev)
        if fx.type in ("peg", "cclip"):
            g = unimanual(arms.p[leader], prev, fx.xyz, nxt, signs[i], z0, p)
            z_lay = z0 + p.low_m if p.low_m > 0.0 else z0  # as low as the gripper goes
            # G3 -> G4 lowers the cable beside the fixture first, then sweeps it against
            # it: going down and across at once, the span over the fixture is still
            # above its top when it reaches it (0.5 mm under it with the defaults) and
            # is laid over it, on the wrong side
            g3_low = np.array([*g.g3[:2], z_lay])
            g4, g5 = np.array([*g.g4[:2], z_lay]), np.array([*g.g5[:2], z_lay])
            g3_low, g4, g5 = _lay_clear(g3_low, g4, g5, prev, fx.xyz, p)
            g3 = np.array([*g3_low[:2], g.g3[2]])  # lowered in place
            g1 = _g1(_back_from_posts(g.g1, prev, posts, p, i, from_post), i, z_lay)
            key_pts = [g1, g.g2, g3, g3_low, g4, g5]
            key_yaws = [_yaw(prev, q) for q in key_pts[:5]] + [_yaw(fx.xyz, g.g5)]
            # up from G1 to G2 no steeper than the glide slope from the last fixture
            up, up_yaws = _climb(g1, g.g2, key_yaws[0], key_yaws[1], prev)
            pts = [g1, *up, *key_pts[2:]]
            yaws = [key_yaws[0], *up_yaws, *key_yaws[2:]]
            # the slide back and the climb keep the cage off the posts it passes (the
            # last fixture's excepted: the cable leaves it there); a slide back that
            # would pass a post (the first, from beyond F1 back over it) goes over it
            g0 = arms.p[leader]
            if any(
                _cage_hits(g0[:2] + t * (g1[:2] - g0[:2]), yaw, posts, p.r, from_post)
                for t in np.linspace(0.0, 1.0, 9)
                for yaw in (arms.yaw[leader], key_yaws[0])
            ):
                # up at G0, over to G1 and down: clear of the posts on the way
                safe = p.h + _CAGE_BELOW_M + _FIXTURE_CLEAR_M
                hop = [
                    np.array([g0[0], g0[1], max(safe, float(g0[2]))]),
                    np.array([g1[0], g1[1], max(safe, float(g1[2]))]),
                ]
                pts, yaws = [*hop, *pts], [key_yaws[0], key_yaws[0], *yaws]
            # G4 -> G5 round the fixture on an arc, not along the chord (which cuts
            # through the post when the turn is large)
            arc, arc_yaws = _around(g4, g5, fx.xyz, signs[i])
            pts, yaws = [*pts[:-1], *arc, pts[-1]], [*yaws[:-1], *arc_yaws, yaws[-1]]
            n_lay = 3 + len(arc)  # G3 low, G4, the arc and G5 lay the cable: they stay low
            pts = _over_posts(pts[:-n_lay], yaws[:-n_lay], posts, p, from_post) + pts[-n_lay:]
            steps.append(
                Step(
                    "unimanual",
                    fx.id,
                    MappingProxyType({leader: arms.path(leader, pts, yaws)}),
                    leader=leader,
                )
            )
            cable_pts += [g.g2[:2], g.g3[:2], g.g4[:2], g.g5[:2]]
        elif fx.type in ("uclip", "yclip"):
            yaw_clip = math.radians(fx.yaw_deg) if fx.yaw_deg is not None else _yaw(prev, nxt)
            g1 = _g1(
                unimanual(arms.p[leader], prev, fx.xyz, nxt, 1, z0, p).g1,
                i,
                z0 + p.low_m if p.low_m > 0.0 else z0,
            )
            # the clip's end away from where the cable leaves the last fixture (heading
            # for the clip)
            source = _cable_leaves(job, route[i - 1], signs[i - 1], fx.xyz, p)
            side = leader_side(source, fx.xyz, nxt, yaw_clip, leader == "right")
            g2 = bimanual_goal(fx.xyz, yaw_clip, side, z0, p)
            up, up_yaws = _climb(g1, g2, _yaw(prev, g1), yaw_clip, prev)
            lead_pts = _over_posts([g1, *up], [_yaw(prev, g1), *up_yaws], posts, p, from_post)
            lead_keys = arms.path(leader, lead_pts, [_yaw(prev, g1), *up_yaws])
            steps.append(
                Step("bimanual", fx.id, MappingProxyType({leader: lead_keys}), leader=leader)
            )
            if follower_holds:
                steps.append(
                    Step("release", -1, grip=MappingProxyType({follower: "open"}), leader=leader)
                )
            # eq. 7 on the cable-state estimate: the straight cable from the last
            # fixture (where the cable leaves it, when it was wrapped) to the leader.
            # The follower descends to half the fixture height: descending to that
            # estimate's height instead (28 mm) inserted the clip in no trial of
            # 23-board-tier2-uclip seeds 0-2, at 15 mm in two of three
            p_from = _cable_leaves(job, route[i - 1], signs[i - 1], g2, p)
            g4 = bimanual_goal(fx.xyz, yaw_clip, -side, z0, p)
            grasp_pt = follower_grasp_point(p_from, g2, p, short_of=g4)
            # over the cable the leader holds at the transit height: arriving at that
            # height, the follower's open cage swept the cable out of the leader's
            # (23-board-tier2-uclip seed 0)
            above = np.array([grasp_pt[0], grasp_pt[1], lift + p.h])
            low = np.array([grasp_pt[0], grasp_pt[1], grasp_z])
            steps.append(
                Step(
                    "approach",
                    fx.id,
                    MappingProxyType({follower: arms.path(follower, [above], [yaw_clip])}),
                    leader=leader,
                )
            )
            steps.append(
                Step(
                    "descend",
                    fx.id,
                    MappingProxyType({follower: arms.path(follower, [low], [yaw_clip])}),
                    leader=leader,
                )
            )
            steps.append(
                Step("grasp", fx.id, grip=MappingProxyType({follower: "close"}), leader=leader)
            )
            # both grippers straddle the clip, then press the cable down into it together
            f_keys = arms.path(
                follower, [g4, g4 - np.array([0, 0, p.omega * p.h])], [yaw_clip, yaw_clip]
            )
            l_keys = arms.path(
                leader, [g2, g2 - np.array([0, 0, p.omega * p.h])], [yaw_clip, yaw_clip]
            )
            steps.append(
                Step(
                    "bimanual",
                    fx.id,
                    MappingProxyType({follower: f_keys, leader: l_keys}),
                    leader=leader,
                )
            )
            follower_holds = True
            cable_pts += [g4[:2], fx.xyz[:2].copy(), g2[:2]]
        else:  # a connector at the end: carry the cable over it and press it in
            above = np.array([fx.xyz[0], fx.xyz[1], lift])
            down = np.array([fx.xyz[0], fx.xyz[1], z0 + 0.5 * p.h])
            yaw = _yaw(prev, fx.xyz)
            # away from the last fixture under the glide slope too: climbing straight
            # from beside F1 to the connector, the leader drew the cable over F1's top
            # (11-board-tier1-short seeds 0 and 2)
            up, up_yaws = _climb(arms.p[leader], above, arms.yaw[leader], yaw, prev)
            steps.append(
                Step(
                    "connector",
                    fx.id,
                    MappingProxyType({leader: arms.path(leader, [*up, down], [*up_yaws, yaw])}),
                    leader=leader,
                )
            )
            cable_pts.append(fx.xyz[:2].copy())
        # the follower lets go and clears the board: after F1 (sec. IV.B.2), and after
        # each bimanual insertion
        lets_go = (i == 1 and fx.type in ("peg", "cclip")) or fx.type in ("uclip", "yclip")
        if follower_holds and lets_go:
            if float(arms.p[follower][2]) > pick_z + 1e-6:
                # it lays its side of the cable down first: let go at the transit height
                # next to F1, the cable fell onto the peg's top (21-board-tier2-loop
                # seed 1: 5.5 mm inside the peg's radius at z = 34 mm, on its 30 mm top)
                down = np.array([*arms.p[follower][:2], pick_z])
                lay_yaw = arms.yaw[follower]
                if i == 1:
                    # onto the straight cable from F0 to F1, its cage along it and clear
                    # of F1: laid where it grasped the cable as it lay at the start, the
                    # open cage reached over F1 and carried the wrap up off it as it
                    # rose (22-board-tier2-clips seed 0)
                    down[:2], lay_yaw = _lay_point(xyz[0], fx.xyz)
                steps.append(
                    Step(
                        "lay",
                        fx.id,
                        MappingProxyType({follower: arms.path(follower, [down], [lay_yaw])}),
                        leader=leader,
                    )
                )
            # well clear of the board: at omega h over it, the open cage hung where the
            # leader lifts the cable next (12-board-tier1-pegs seed 2: the cable touched it)
            steps += _release_and_retreat(arms, follower, leader, 3.0 * p.omega * p.h)
            follower_holds = False
        # hand swap: a turn over 90 deg, or half-way round a loop (a wrap against the turn)
        if i + 1 < len(route) and fx.type in ("peg", "cclip"):
            turn = _turn_deg(prev, fx.xyz, nxt)
            against = signs[i] != 0 and turn != 0.0 and (turn > 0) == (signs[i] > 0)
            if abs(turn) > 90.0 or against:
                swaps.append(i)
                # the leader pulls the cable out by a fixed distance along the board (it
                # stays low: lifted, the cable near the fixture rose with it and the
                # follower, closing at the transit height, missed it: 21-board-tier2-loop
                # seed 1, 44 mm along and 9 mm under the closed cage); pulled out 13 cm
                # instead, the cable climbed the peg and came off the loop
                out = arms.p[leader] + 0.03 * np.array(
                    [math.cos(arms.yaw[leader]), math.sin(arms.yaw[leader]), 0.0]
                )
                near = _near_other(job, out, (fx.id, route[i + 1].id), p.r + p.gamma / 2)
                if near:
                    out[2] = lift  # over another fixture: the transit height, as before
                steps.append(
                    Step(
                        "swap",
                        fx.id,
                        MappingProxyType({leader: arms.path(leader, [out], [arms.yaw[leader]])}),
                        leader=leader,
                    )
                )
                # eq. 7 on the cable on the board from the fixture to the leader, the
                # grasp moved towards the fixture where tau of the way would put the two
                # cages (50 mm long along the cable) into each other
                rho = p.r + 0.5 * job.cable.diameter_m
                leaves = _leaving_point(fx, signs[i], arms.p[leader], rho)
                start_pt = np.array([leaves[0], leaves[1], z0])
                span = float(np.linalg.norm(arms.p[leader][:2] - leaves))
                at = min(p.tau * span, max(span - _SWAP_APART_M, _SWAP_FROM_FIXTURE_M - rho))
                grasp_pt = follower_grasp_point(
                    start_pt, arms.p[leader], replace(p, tau=min(max(at / span, 0.05), 0.95))
                )
                yaw = _yaw(start_pt, arms.p[leader])
                above = np.array([grasp_pt[0], grasp_pt[1], lift])
                low = np.array([grasp_pt[0], grasp_pt[1], pick_z])
                if near or _near_other(job, low, (fx.id, route[i + 1].id), p.r + p.gamma / 2):
                    low = above  # the cable is not on the board there
                steps.append(
                    Step(
                        "swap",
                        fx.id,
                        MappingProxyType({follower: arms.path(follower, [above], [yaw])}),
                        leader=leader,
                    )
                )
                steps.append(
                    Step(
                        "descend",
                        fx.id,
                        MappingProxyType({follower: arms.path(follower, [low], [yaw])}),
                        leader=leader,
                    )
                )
                steps.append(
                    Step("grasp", fx.id, grip=MappingProxyType({follower: "close"}), leader=leader)
                )
                steps.append(
                    Step("release", fx.id, grip=MappingProxyType({leader: "open"}), leader=leader)
                )
                up = arms.p[leader] + np.array([0, 0, p.omega * p.h])
                steps.append(
                    Step(
                        "retreat",
                        -1,
                        MappingProxyType({leader: arms.path(leader, [up], [arms.yaw[leader]])}),
                        leader=leader,
                    )
                )
                leader, follower = follower, leader
    steps.append(Step("release", -1, grip=MappingProxyType({leader: "open"}), leader=leader))
    return BoardPlan(
        job=job,
        cell=cell.name,
        planner="craft",
        steps=tuple(steps),
        swaps=tuple(swaps),
        cable_xy=np.array(cable_pts),
        start=MappingProxyType({a: np.asarray(start[a], dtype=float) for a in ARMS}),
    )
