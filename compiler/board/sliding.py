"""The MOTORCYCLE board planner (motorcycle paper, sec. III-D): two grippers slide the cable.

``plan_motorcycle`` turns the slide route of :func:`compiler.board.motorcycle.plan_route`
into :class:`~compiler.board.craft.BoardPlan` steps, as ``plan_craft`` does for CRAFT's
primitives; nothing here solves IK (:mod:`compiler.board.compile` does).

The sequence (the paper's sec. III-D and its system description):

1. **approach**: both grippers come down on the cable, perpendicular to it, the
   follower g_2 near the connector (``waypoint_offset_m`` along the route) and the
   leader g_1 ``follower_offset_m`` further on, where the route puts them.
2. **grasp**: both close to the caging width (the cable's diameter less the cell's
   squeeze), so the cable slides through the fingers.
3. **slide**: both arms lift to the route's height and move *together*, sample by
   sample (``Step.sync``): the leader along the route with its fingers across the
   route's tangent, the follower on its offset path (trailing along the tangent, or
   the constant-y fallback where the arms would cross, leave the board or the
   follower's reach), its fingers across the cable between the two grippers. The
   slide stops at every U-clip and Y-clip for an **insert** (the leader presses the
   cable into the clip and rises again) and, when the route ends at a connector, at
   the connector for a **connector** press.
4. **release** and **retreat**: both open and rise clear of the board.

The leader is the arm on the side of the route's first fixture (as in CRAFT); the
route's tangent and the follower's switch to the fallback are smoothed
(``tangent_window_m``, ``blend_m``) so that both arms' paths are continuous.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

import cells
from compiler.board.craft import ARMS, ArmKeys, BoardPlan, Step, craft_params
from compiler.board.motorcycle import (
    BoardArea,
    MotorcycleParams,
    MotorcycleRoute,
    inputs_from_job,
    plan_route,
)
from compiler.board.primitives import cable_point
from compiler.errors import PlanError
from compiler.jobs.board import Board, BoardJob

__all__ = [
    "SLIDE_DEFAULTS",
    "default_leader",
    "motorcycle_params",
    "plan_motorcycle",
    "slide_route",
]

SLIDE_DEFAULTS: Mapping[str, float] = MappingProxyType({"tangent_window_m": 0.02, "blend_m": 0.06})
"""What the planner sets over :class:`MotorcycleParams`'s defaults (a cell's
``motorcycle:`` section overrides both): a tangent averaged over +-20 mm and a 60 mm
blend into and out of the fallback keep the arms' paths free of jumps."""


def motorcycle_params(cell: cells.Cell) -> MotorcycleParams:
    """The cell's ``motorcycle:`` section over :data:`SLIDE_DEFAULTS` and the defaults."""
    data = {**SLIDE_DEFAULTS, **dict(cell.section("motorcycle"))}
    try:
        return MotorcycleParams.from_mapping(data)
    except ValueError as exc:
        raise cells.CellError(
            f"cell {cell.name}: motorcycle: {exc}", cell=cell.name, field="motorcycle"
        ) from exc


def default_leader(job: BoardJob) -> str:
    """The planner's leader: the arm on the side of the route's first fixture."""
    route = job.route_fixtures()
    centre_y = float(np.mean([f.xyz[1] for f in job.fixtures]))
    return "right" if float(route[1].xyz[1]) <= centre_y else "left"


def slide_route(
    job: BoardJob,
    cell: cells.Cell,
    leader: str | None = None,
    force_fallback: np.ndarray | None = None,
    params: MotorcycleParams | None = None,
) -> MotorcycleRoute:
    """The job's slide route in the work frame, with the planner's parameters."""
    mp = motorcycle_params(cell) if params is None else params
    board = Board.from_cell(cell)
    area = BoardArea.from_board(board, margin_m=board.rim_m)  # the plate, rim included
    fixtures_xy, routing, types = inputs_from_job(job)
    leader = default_leader(job) if leader is None else leader
    return plan_route(
        fixtures_xy,
        routing,
        types,
        mp,
        area,
        leader_is_right=leader == "right",
        force_fallback=force_fallback,
    )


class _Arms:
    """The grippers' poses while the plan is built (yaw kept continuous)."""

    def __init__(self, start: Mapping[str, np.ndarray]) -> None:
        self.p = {a: np.asarray(start[a], dtype=float).copy() for a in ARMS}
        self.yaw = dict.fromkeys(ARMS, 0.0)

    def _unwrapped(self, arm: str, yaws: np.ndarray) -> np.ndarray:
        y = np.unwrap(np.concatenate([[self.yaw[arm]], np.asarray(yaws, dtype=float)]))
        return np.asarray(y[1:])

    def path(self, arm: str, points: list[np.ndarray], yaws: list[float]) -> ArmKeys:
        """One arm's keys from where it is, dropping repeated poses."""
        p = np.array([self.p[arm], *points], dtype=float)
        yaw = np.concatenate([[self.yaw[arm]], self._unwrapped(arm, np.array(yaws))])
        keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9])
        keep |= np.concatenate([[True], np.abs(np.diff(yaw)) > 1e-9])
        self.p[arm], self.yaw[arm] = p[keep][-1].copy(), float(yaw[keep][-1])
        return ArmKeys(p[keep], yaw[keep])

    def together(self, paths: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, ArmKeys]:
        """Keys of arms that move sample by sample together: one count for all.

        A key is dropped only where no arm moves or turns, so key k of one arm goes
        with key k of the other.
        """
        ps, yaws = {}, {}
        for a, (points, yaw) in paths.items():
            ps[a] = np.vstack([self.p[a][None, :], np.asarray(points, dtype=float)])
            yaws[a] = np.concatenate([[self.yaw[a]], self._unwrapped(a, yaw)])
        moved = np.zeros(len(next(iter(ps.values()))) - 1, dtype=bool)
        for a in ps:
            moved |= np.linalg.norm(np.diff(ps[a], axis=0), axis=1) > 1e-9
            moved |= np.abs(np.diff(yaws[a])) > 1e-9
        keep = np.concatenate([[True], moved])
        out = {}
        for a in ps:
            out[a] = ArmKeys(ps[a][keep], yaws[a][keep])
            self.p[a], self.yaw[a] = ps[a][keep][-1].copy(), float(yaws[a][keep][-1])
        return out


def plan_motorcycle(
    job: BoardJob,
    cell: cells.Cell,
    start: Mapping[str, np.ndarray],
    leader: str | None = None,
    force_fallback: np.ndarray | None = None,
    params: MotorcycleParams | None = None,
    route: MotorcycleRoute | None = None,
    cable_xy: np.ndarray | None = None,
) -> BoardPlan:
    """Plan a board job with MOTORCYCLE's bimanual slide.

    Args:
        job: a validated board job.
        cell: its cell (a two-arm cell with arms ``right`` and ``left``).
        start: each arm's tool position before the plan, in the work frame [m].
        leader: the sliding arm g_1, ``right`` or ``left``; ``None`` for the arm on
            the side of the route's first fixture.
        force_fallback: (M,) bool over the route's samples where the follower takes
            the constant-y fallback (where it is out of reach otherwise).
        params: the slide parameters; the cell's (:func:`motorcycle_params`) when
            ``None``.
        route: the slide route :func:`slide_route` gives for these arguments, when
            the caller has it already (an A* search per leg: not planned twice).
        cable_xy: the cable as observed at the start, from the connector end [m],
            (N, 2 or 3): both grippers grasp it where it lies, at the arc lengths
            from the connector the route grasps at, and carry it onto the route
            before the slide. ``None``: the cable is taken to lie along the route.

    Raises:
        NoPathError: no slide route (a waypoint in a keep-out, no A* path).
    """
    cp = craft_params(cell)
    leader = default_leader(job) if leader is None else leader
    follower = "left" if leader == "right" else "right"
    if route is None:
        route = slide_route(job, cell, leader, force_fallback, params)
    mp = route.params
    z0 = float(job.fixtures[0].xyz[2])
    z_slide = z0 + mp.lift_height_m
    z_grasp = z0 + 0.5 * cp.h
    # the pick: down to the cable lying on the board, as CRAFT's (craft.low_m)
    z_pick = z0 + cp.low_m if cp.low_m > 0.0 else z_grasp
    z_above = z0 + cp.omega * cp.h
    lead_xy, fol_xy = route.leader_xy, route.follower_xy
    lead_yaw = np.unwrap(np.arctan2(route.tangent_xy[:, 1], route.tangent_xy[:, 0]))
    cable = lead_xy - fol_xy
    fol_yaw = np.unwrap(np.arctan2(cable[:, 1], cable[:, 0]))
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(lead_xy, axis=0), axis=1))])

    # where the slide stops: each U-clip or Y-clip centre, and a connector at the end
    entries = list(job.routing)
    kinds = {f.id: f.type for f in job.fixtures}
    stops: list[tuple[int, int, str]] = []  # (sample, fixture id, kind of stop)
    for w, k in enumerate(route.waypoint_entry.tolist()):
        if k == 0 or route.waypoint_candidate[w] >= 0:
            continue
        fid = entries[k].fixture
        if kinds[fid] in ("uclip", "yclip", "connector") and all(s[1] != fid for s in stops):
            if np.linalg.norm(route.waypoints_xy[w] - job.fixture(fid).xyz[:2]) < 1e-9:
                stops.append((int(route.waypoint_sample[w]), fid, kinds[fid]))
    end = stops[-1][0] if stops and stops[-1][2] == "connector" else len(lead_xy) - 1
    first_stop = stops[0][0] if stops else end
    # the follower grasps near the connector, the leader follower_offset_m further on
    k0 = int(np.searchsorted(arc, mp.waypoint_offset_m + mp.follower_offset_m))
    k0 = max(1, min(k0, first_stop - 1, end - 1))

    arms = _Arms(start)
    steps: list[Step] = []
    fid0 = entries[0].fixture
    grasps = {follower: (fol_xy[k0], fol_yaw[k0]), leader: (lead_xy[k0], lead_yaw[k0])}
    if cable_xy is not None:
        # on the cable as it lies: as far along it from the connector as the route's
        # grasps are, each gripper along the cable there
        grasps = _observed_grasps(cable_xy, grasps, job.fixture(fid0).xyz[:2])
    moves = {}
    for a, (xy, yaw) in grasps.items():
        above, low = np.array([*xy, z_above]), np.array([*xy, z_pick])
        moves[a] = arms.path(a, [above, low], [float(yaw), float(yaw)])
    steps.append(Step("approach", fid0, MappingProxyType(moves), leader=leader))
    steps.append(
        Step(
            "grasp",
            fid0,
            grip=MappingProxyType({leader: "close", follower: "close"}),
            leader=leader,
        )
    )
    if cable_xy is not None:
        # lift the cable and carry it onto the route, both grippers together
        paths = {}
        onto = ((leader, lead_xy[k0], lead_yaw[k0]), (follower, fol_xy[k0], fol_yaw[k0]))
        for a, xy, yaw in onto:
            up = np.array([*grasps[a][0], z_slide])
            paths[a] = (np.array([up, [*xy, z_slide]]), np.array([grasps[a][1], yaw]))
        keys = arms.together(paths)
        steps.append(Step("carry", fid0, MappingProxyType(keys), leader=leader, sync=True))

    def with_z(xy: np.ndarray) -> np.ndarray:
        return np.column_stack([xy, np.full(len(xy), z_slide)])

    cur = k0
    for sample, fid, kind in [*stops, (end, -1, "end")]:
        if sample > cur or cur == k0:
            idx = np.arange(cur, max(sample, cur) + 1)
            keys = arms.together(
                {
                    leader: (with_z(lead_xy[idx]), lead_yaw[idx]),
                    follower: (with_z(fol_xy[idx]), fol_yaw[idx]),
                }
            )
            steps.append(Step("slide", fid, MappingProxyType(keys), leader=leader, sync=True))
            cur = max(sample, cur)
        if kind in ("uclip", "yclip"):
            top = arms.p[leader].copy()
            down = np.array([top[0], top[1], z_grasp])
            yaw = arms.yaw[leader]
            keys_l = arms.path(leader, [down, top], [yaw, yaw])
            steps.append(Step("insert", fid, MappingProxyType({leader: keys_l}), leader=leader))
        elif kind == "connector":
            down = np.array([*arms.p[leader][:2], z_grasp])
            keys_l = arms.path(leader, [down], [arms.yaw[leader]])
            steps.append(Step("connector", fid, MappingProxyType({leader: keys_l}), leader=leader))
        if kind in ("connector", "end"):
            break
    steps.append(
        Step(
            "release",
            entries[-1].fixture,
            grip=MappingProxyType({leader: "open", follower: "open"}),
            leader=leader,
        )
    )
    rise = {
        a: arms.path(a, [arms.p[a] + np.array([0.0, 0.0, cp.omega * cp.h])], [arms.yaw[a]])
        for a in ARMS
    }
    steps.append(Step("retreat", entries[-1].fixture, MappingProxyType(rise), leader=leader))
    cable_xy = np.array(route.cable_xy)
    if end < len(lead_xy) - 1:  # the cable ends at the connector: no run-out
        cable_xy = cable_xy[: _vertex_at(route, end) + 1]
    return BoardPlan(
        job=job,
        cell=cell.name,
        planner="motorcycle",
        steps=tuple(steps),
        swaps=(),
        cable_xy=cable_xy,
        start=MappingProxyType({a: np.asarray(start[a], dtype=float) for a in ARMS}),
    )


def _observed_grasps(
    cable_xy: np.ndarray,
    planned: Mapping[str, tuple[np.ndarray, float]],
    connector_xy: np.ndarray,
) -> dict[str, tuple[np.ndarray, float]]:
    """The planned grasps moved onto the observed cable, ``{arm: (xy, yaw)}``.

    Each arm grasps the observed cable as far along it from the connector end as its
    planned grasp lies from the connector (its straight distance: the route leaves the
    connector straight), with its x axis along the cable there, turned the way nearer
    its planned yaw (a cage takes the cable either way round).

    Raises:
        PlanError: the observed cable is shorter than a grasp's distance.
    """
    out = {}
    for a, (xy, yaw) in planned.items():
        target = float(np.linalg.norm(np.asarray(xy, dtype=float) - connector_xy))
        try:
            p, d = cable_point(cable_xy, target)
        except ValueError as exc:
            raise PlanError(
                f"the observed cable is shorter than the grasp of arm {a} ({exc})", field="cable"
            ) from exc
        along = math.atan2(float(d[1]), float(d[0]))
        # the same way round as planned, within half a turn
        turn = (along - float(yaw) + math.pi) % (2.0 * math.pi) - math.pi
        if abs(turn) > math.pi / 2:
            along += math.pi
            turn = (along - float(yaw) + math.pi) % (2.0 * math.pi) - math.pi
        out[a] = (p, float(yaw) + turn)
    return out


def _vertex_at(route: MotorcycleRoute, sample: int) -> int:
    """The index in ``route.cable_xy`` of the vertex at a leader sample."""
    d = np.linalg.norm(route.cable_xy - route.leader_xy[sample], axis=1)
    return int(np.flatnonzero(d < 1e-12)[-1])
