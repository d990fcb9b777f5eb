"""MOTORCYCLE's slide planning: waypoints, the choice rule, A*, routes.

Methods and tolerances: hand cases at 1e-12; sides checked with the spatial
representation (compiler.board.spatial, nodes resampled at 2 or 5 mm); A* against an
exhaustive Dijkstra written here on the same graph, costs to 1e-9 m, over seeded
random layouts; keep-outs checked with exact point-to-segment distances, 1e-9 m slack.
"""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import pytest

from compiler.board.motorcycle import (
    CANDIDATE_ANGLES_DEG,
    BoardArea,
    GridSpec,
    MotorcycleParams,
    NoPathError,
    astar,
    candidate_waypoints,
    choose_waypoint,
    clear_waypoint,
    inputs_from_job,
    path_length,
    plan_route,
    shortcut,
    turn_sign,
    wrap_arc,
)
from compiler.board.spatial import resample, sign_vector
from compiler.errors import PlanError
from compiler.jobs.board import FIXTURE_TYPES, SIGNED_TYPES

OFFSET = 0.03
N, E, W, S = 1, 0, 2, 3  # candidate indices: 90, 0, 180, 270 deg
PARAMS = MotorcycleParams()
AREA = BoardArea(lo=np.zeros(2), hi=np.array([0.29, 0.39]), pitch_m=0.010)  # yumi-nist


def seg_dist(a, b, c):
    """Distance from segment a-b to point c (plain, independent of the module)."""
    a, b, c = (np.asarray(v, dtype=float) for v in (a, b, c))
    ab = b - a
    t = 0.0 if not ab.any() else min(1.0, max(0.0, float((c - a) @ ab / (ab @ ab))))
    return float(np.linalg.norm(a + t * ab - c))


def path_clearance(path, obstacles):
    """Least distance from a polyline to any obstacle centre [m] (inf without obstacles)."""
    path = np.asarray(path)
    if len(path) == 1:
        return min((float(np.linalg.norm(path[0] - c)) for c in obstacles), default=math.inf)
    return min(
        (seg_dist(a, b, c) for a, b in itertools.pairwise(path) for c in obstacles),
        default=math.inf,
    )


def side_of(poly, p_fix, sign, loops=None):
    """Whether the cable poly (resampled at 2 mm) passes p_fix on side `sign` (with loops)."""
    state = sign_vector(resample(np.asarray(poly), 0.002), np.asarray(p_fix)[None], radius_m=0.05)
    entry = (0, sign) if loops is None else (0, sign, loops)
    return state.realises([entry])


# ------------------------------------------------------------------ candidates, rule


def test_candidate_waypoints_geometry():
    p = np.array([0.12, 0.07, 0.5])  # z ignored
    c = candidate_waypoints(p, OFFSET)
    assert c.shape == (4, 2)
    np.testing.assert_allclose(np.linalg.norm(c - p[:2], axis=1), OFFSET, atol=1e-15)
    angles = np.degrees(np.arctan2(c[:, 1] - p[1], c[:, 0] - p[0])) % 360.0
    np.testing.assert_allclose(angles, CANDIDATE_ANGLES_DEG, atol=1e-12)
    np.testing.assert_allclose(c[N], [0.12, 0.10], atol=1e-15)
    with pytest.raises(ValueError, match="offset_m"):
        candidate_waypoints(p, 0.0)


P_FIX = np.array([0.0, 0.0])
P_PREV = np.array([-0.1, 0.0])  # the cable arrives along +x


@pytest.mark.parametrize(
    ("p_next", "sign", "index", "name"),
    [
        ((0.05, -0.0866), +1, N, "right turn 60 deg, clockwise: outside of the turn"),
        ((0.05, 0.0866), -1, S, "left turn 60 deg, counter-clockwise: outside of the turn"),
        ((0.1, 0.0), +1, N, "straight, clockwise: fixture on the right"),
        ((0.1, 0.0), -1, S, "straight, counter-clockwise: fixture on the left"),
        ((0.05, -0.0866), -1, S, "right turn, counter-clockwise (against it): inside"),
        ((0.05, 0.0866), +1, N, "left turn, clockwise (against it): inside"),
    ],
)
def test_choose_waypoint_hand_cases(p_next, sign, index, name):
    i, w = choose_waypoint(P_PREV, P_FIX, np.array(p_next), sign, OFFSET)
    assert i == index, name
    np.testing.assert_allclose(w, candidate_waypoints(P_FIX, OFFSET)[index], atol=1e-15)
    assert side_of([P_PREV, w, p_next], P_FIX, sign), name


def test_choose_waypoint_along_y_and_turn_sign():
    # travelling -y straight past the fixture: clockwise keeps it on the right, so the
    # cable passes on its +x side (left of -y is +x)
    prev, nxt = np.array([0.0, 0.1]), np.array([0.0, -0.1])
    assert choose_waypoint(prev, P_FIX, nxt, +1, OFFSET)[0] == E
    assert choose_waypoint(prev, P_FIX, nxt, -1, OFFSET)[0] == W
    assert turn_sign(P_PREV, P_FIX, np.array([0.05, -0.0866])) == +1  # right turn: clockwise
    assert turn_sign(P_PREV, P_FIX, np.array([0.05, 0.0866])) == -1
    assert turn_sign(P_PREV, P_FIX, np.array([0.1, 0.0])) == 0
    assert turn_sign(P_PREV, P_FIX, np.array([-0.2, 0.0])) == 0  # reversal


def test_choose_waypoint_tie_reversal_unsigned_end():
    # exact 90 deg right turn: |r_x| == |r_y|, the tie goes to x: the +y candidate,
    # on the outside of the turn (along d_prev - d_next)
    i, w = choose_waypoint(P_PREV, P_FIX, np.array([0.0, -0.1]), +1, OFFSET)
    assert i == N
    assert float(w @ (np.array([1.0, 0.0]) - np.array([0.0, -1.0]))) > 0.0
    # exact reversal: the tip of the U-turn, along d_prev, for either sign
    for sign in (1, -1):
        assert choose_waypoint(P_PREV, P_FIX, np.array([-0.2, 0.0]), sign, OFFSET)[0] == E
    # near reversal (a left turn of 177 deg): the tip when wrapping with the turn, the
    # near side (inside) against it
    near = np.array([-0.2, 0.01])
    assert choose_waypoint(P_PREV, P_FIX, near, -1, OFFSET)[0] == E
    assert choose_waypoint(P_PREV, P_FIX, near, +1, OFFSET)[0] == W
    # unsigned: through the centre
    i, w = choose_waypoint(P_PREV, P_FIX, np.array([0.1, 0.05]), 0, OFFSET)
    assert i is None
    np.testing.assert_array_equal(w, P_FIX)
    # the route's end: straight on
    assert choose_waypoint(P_PREV, P_FIX, None, -1, OFFSET)[0] == S
    with pytest.raises(ValueError, match="sign"):
        choose_waypoint(P_PREV, P_FIX, P_PREV, 2, OFFSET)
    with pytest.raises(ValueError, match="coincide"):
        choose_waypoint(P_FIX, P_FIX, P_PREV, 1, OFFSET)


def random_turns(seed, n, max_turn_rad):
    rng = np.random.default_rng(seed)
    p_fix = np.array([0.1, 0.2])
    for _ in range(n):
        a = rng.uniform(-math.pi, math.pi)
        phi = rng.uniform(-max_turn_rad, max_turn_rad)
        l1, l2 = rng.uniform(0.08, 0.2, 2)
        p_prev = p_fix - l1 * np.array([math.cos(a), math.sin(a)])
        p_next = p_fix + l2 * np.array([math.cos(a + phi), math.sin(a + phi)])
        yield p_prev, p_fix, p_next


def test_choose_waypoint_side_sweep():
    # seeded sweep over turns up to 80 deg, both signs: the polyline prev -> waypoint ->
    # next has the fixture on the requested side (sharper turns need the wrap arc: one
    # of the legs then passes the fixture's far side)
    for p_prev, p_fix, p_next in random_turns(1, 150, math.radians(80.0)):
        for sign in (1, -1):
            _, w = choose_waypoint(p_prev, p_fix, p_next, sign, OFFSET)
            assert side_of([p_prev, w, p_next], p_fix, sign), (p_prev, p_next, sign)


def test_wrap_arc_hand_cases():
    right90, left90 = np.array([0.0, -0.1]), np.array([0.0, 0.1])
    assert wrap_arc(P_PREV, P_FIX, right90, +1) == (N, E)  # with the turn
    assert wrap_arc(P_PREV, P_FIX, left90, -1) == (S, E)
    assert wrap_arc(P_PREV, P_FIX, left90, +1) == (N, E, S, W)  # against it: a loop
    assert wrap_arc(P_PREV, P_FIX, np.array([0.1, 0.0]), +1) == (N,)  # straight
    assert wrap_arc(P_PREV, P_FIX, np.array([-0.2, 0.0]), +1) == (N, E, S)  # reversal
    assert wrap_arc(P_PREV, P_FIX, np.array([-0.2, 0.0]), -1) == (S, E, N)
    small_left = np.array([0.1, 0.02])  # against an 11 deg turn: full circle
    assert wrap_arc(P_PREV, P_FIX, small_left, +1) == (N, E, S, W, N)
    assert wrap_arc(P_PREV, P_FIX, None, -1) == (S,)
    with pytest.raises(ValueError, match="sign"):
        wrap_arc(P_PREV, P_FIX, right90, 0)


def test_wrap_arc_sweep_realises_sign_and_loops():
    # every turn (up to 172 deg), both signs: prev -> arc -> next passes the fixture on
    # the requested side, looping once exactly when the wrap is against the turn; and a
    # wrap with the turn contains the paper's single waypoint
    for p_prev, p_fix, p_next in random_turns(2, 150, 3.0):
        cands = candidate_waypoints(p_fix, OFFSET)
        for sign in (1, -1):
            arc = wrap_arc(p_prev, p_fix, p_next, sign)
            loops = 1 if turn_sign(p_prev, p_fix, p_next) == -sign else 0
            poly = [p_prev, *cands[list(arc)], p_next]
            assert side_of(poly, p_fix, sign, loops), (p_prev, p_next, sign, arc)
            if turn_sign(p_prev, p_fix, p_next) == sign:
                assert choose_waypoint(p_prev, p_fix, p_next, sign, OFFSET)[0] in arc


# ------------------------------------------------------------------ A*


def dijkstra_cost(start_ij, goal_ij, grid, obstacles, keep_out):
    """Exhaustive Dijkstra on the 8-connected grid, edges clear of the keep-outs."""
    nx, ny = grid.shape

    def xy(i, j):
        return grid.origin + grid.pitch * np.array([i, j])

    def clear(a, b):
        return all(seg_dist(a, b, c) >= keep_out - 1e-12 for c in obstacles)

    dist = {start_ij: 0.0}
    heap = [(0.0, start_ij)]
    done = set()
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if (i, j) in done:
            continue
        done.add((i, j))
        if (i, j) == goal_ij:
            return d
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                v = (i + di, j + dj)
                if (di, dj) == (0, 0) or not (0 <= v[0] < nx and 0 <= v[1] < ny):
                    continue
                if v in done or not clear(xy(i, j), xy(*v)):
                    continue
                nd = d + grid.pitch * math.hypot(di, dj)
                if nd < dist.get(v, math.inf):
                    dist[v] = nd
                    heapq.heappush(heap, (nd, v))
    return math.inf


@pytest.mark.parametrize("seed", range(6))
def test_astar_optimal_against_dijkstra(seed):
    rng = np.random.default_rng(seed)
    grid = GridSpec(origin=np.array([0.0, 0.0]), pitch=0.01, shape=(14, 11))
    keep_out = 0.013
    obstacles = rng.uniform([0.02, 0.02], [0.11, 0.08], size=(7, 2))
    free = [
        (i, j)
        for i in range(14)
        for j in range(11)
        if min(np.linalg.norm(obstacles - 0.01 * np.array([i, j]), axis=1)) >= keep_out
    ]
    pairs = [free[k] for k in rng.choice(len(free), size=(3, 2), replace=False).ravel()]
    for start_ij, goal_ij in zip(pairs[::2], pairs[1::2], strict=True):
        start, goal = 0.01 * np.array(start_ij), 0.01 * np.array(goal_ij)
        best = dijkstra_cost(start_ij, goal_ij, grid, obstacles, keep_out)
        if math.isinf(best):
            with pytest.raises(NoPathError):
                astar(start, goal, obstacles, keep_out, grid)
            continue
        path = astar(start, goal, obstacles, keep_out, grid)
        np.testing.assert_allclose(
            path_length(path), best, atol=1e-9, err_msg=f"seed {seed}, {start_ij} -> {goal_ij}"
        )
        np.testing.assert_array_equal(path[0], start)
        np.testing.assert_array_equal(path[-1], goal)
        steps = np.abs(np.diff(path, axis=0)) / 0.01
        assert np.allclose(steps, np.round(steps), atol=1e-9) and steps.max() <= 1 + 1e-9
        assert path_clearance(path, obstacles) >= keep_out - 1e-9


def test_astar_off_node_ends_and_keep_out_sweep():
    rng = np.random.default_rng(7)
    grid = GridSpec.covering(np.zeros(2), np.array([0.2, 0.15]), 0.01)
    assert grid.shape == (21, 16)
    for _ in range(10):
        obstacles = rng.uniform([0.03, 0.03], [0.17, 0.12], size=(6, 2))
        start = np.array([0.003, rng.uniform(0.0, 0.15)])
        goal = np.array([0.197, rng.uniform(0.0, 0.15)])
        try:
            path = astar(start, goal, obstacles, 0.012, grid)
        except NoPathError:
            continue
        np.testing.assert_array_equal(path[0], start)
        np.testing.assert_array_equal(path[-1], goal)
        assert path_clearance(path, obstacles) >= 0.012 - 1e-9
        pulled = shortcut(path, obstacles, 0.012)
        assert path_length(pulled) <= path_length(path) + 1e-12
        assert path_clearance(pulled, obstacles) >= 0.012 - 1e-9
        # same side of every obstacle: the loop path + reversed pull winds around none
        loop = np.concatenate([path, pulled[::-1]])
        for c in obstacles:
            a = loop - c
            b = np.roll(a, -1, axis=0)
            turns = np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], np.sum(a * b, axis=1))
            assert abs(turns.sum()) < 1e-6


def test_astar_no_path():
    grid = GridSpec(origin=np.zeros(2), pitch=0.01, shape=(11, 11))
    ring = [(0.05 + 0.03 * math.cos(a), 0.05 + 0.03 * math.sin(a)) for a in np.arange(12) * 0.5236]
    start, goal = np.array([0.05, 0.05]), np.array([0.0, 0.0])
    with pytest.raises(NoPathError, match="no path") as info:
        astar(start, goal, np.array(ring), 0.012, grid)
    assert isinstance(info.value, PlanError) and isinstance(info.value, ValueError)
    with pytest.raises(NoPathError, match="inside the keep-out of obstacle 0"):
        astar(start, goal, np.array([[0.055, 0.05]]), 0.012, grid)
    with pytest.raises(NoPathError, match="off the grid"):
        astar(start, np.array([0.2, 0.0]), np.zeros((0, 2)), 0.012, grid)
    np.testing.assert_array_equal(astar(start, start, np.zeros((0, 2)), 0.01, grid), [start])


# ------------------------------------------------------------------ params


def test_params_defaults_and_validation():
    p = MotorcycleParams()
    assert (p.waypoint_offset_m, p.keep_out_m, p.grid_pitch_m) == (0.03, 0.015, None)
    assert (p.follower_offset_m, p.lift_height_m, p.y_offset_m) == (0.08, 0.04, 0.08)
    q = MotorcycleParams.from_mapping({"keep_out_m": 0.012, "grid_pitch_m": 0.005})
    assert (q.keep_out_m, q.grid_pitch_m, q.waypoint_offset_m) == (0.012, 0.005, 0.03)
    with pytest.raises(ValueError, match="unknown parameter 'offset'; known: waypoint_offset_m"):
        MotorcycleParams.from_mapping({"offset": 0.03})
    with pytest.raises(ValueError, match="must exceed keep_out_m"):
        MotorcycleParams(waypoint_offset_m=0.01, keep_out_m=0.015)
    with pytest.raises(ValueError, match="follower_offset_m"):
        MotorcycleParams(follower_offset_m=-0.1)
    with pytest.raises(ValueError, match="finite"):
        MotorcycleParams(y_offset_m=math.inf)
    with pytest.raises(ValueError, match="shortcut"):
        MotorcycleParams(shortcut=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="grid_pitch_m"):
        MotorcycleParams(grid_pitch_m=0.0)


def test_fixture_types_match_the_job_format():
    from compiler.board import motorcycle

    assert motorcycle._FIXTURE_TYPES == FIXTURE_TYPES
    assert motorcycle._SIGNED_TYPES == SIGNED_TYPES


# ------------------------------------------------------------------ routes

# a 4-fixture board (on yumi-nist holes): connector, peg, U-clip, C-clip
FIXTURES = np.array([[0.04, 0.22], [0.20, 0.30], [0.24, 0.12], [0.06, 0.06]])
TYPES = ["connector", "peg", "uclip", "cclip"]
ROUTINGS = [
    [(0, 0), (1, +1), (2, 0), (3, +1)],  # the peg with its right turn
    [(0, 0), (1, -1), (2, 0), (3, -1)],  # the peg against its turn: a loop
    [(0, 0), (3, +1), (1, -1), (2, 0)],  # both wraps against their turns
]


def expected_loops(routing):
    out = []
    for k, (i, s) in enumerate(routing):
        if s == 0 or k == len(routing) - 1:
            out.append(0)
            continue
        prev, nxt = FIXTURES[routing[k - 1][0]], FIXTURES[routing[k + 1][0]]
        out.append(1 if turn_sign(prev, FIXTURES[i], nxt) == -s else 0)
    return out


@pytest.fixture(scope="module", params=range(len(ROUTINGS)))
def planned(request):
    routing = ROUTINGS[request.param]
    return routing, plan_route(FIXTURES, routing, TYPES, MotorcycleParams(), AREA)


def test_route_cable_realises_the_signs(planned):
    routing, route = planned
    np.testing.assert_array_equal(route.cable_xy[0], FIXTURES[0])  # from the connector
    # capture radius just over the waypoint offset: the cable passes each wrapped
    # fixture at most OFFSET away, and no other fixture that close on this board
    state = sign_vector(resample(route.cable_xy, 0.005), FIXTURES, radius_m=OFFSET + 0.005)
    assert state.realises(routing), [str(m) for m in state.mismatches(routing)]
    with_loops = [(i, s, n) for (i, s), n in zip(routing, expected_loops(routing), strict=True)]
    assert state.realises(with_loops), [str(m) for m in state.mismatches(with_loops)]


def test_route_keeps_out_of_other_fixtures(planned):
    routing, route = planned
    keep_out = route.params.keep_out_m
    unsigned_centres = {i for i, s in routing if s == 0}
    bounds = route.waypoint_sample
    for n in range(len(route.legs)):
        samples = route.leader_xy[bounds[n] : bounds[n + 1] + 1]
        ends = {tuple(route.waypoints_xy[n]), tuple(route.waypoints_xy[n + 1])}
        for f, c in enumerate(FIXTURES):
            if f in unsigned_centres and tuple(c) in ends:
                continue  # the leg starts or ends at this fixture's centre
            d = np.linalg.norm(samples - c, axis=1).min()
            assert d >= keep_out - 1e-9, f"leg {n}: fixture {f} at {d:.4f} m"
            assert path_clearance(route.legs[n], [c]) >= keep_out - 1e-9
            assert path_clearance(route.raw_legs[n], [c]) >= keep_out - 1e-9
    for f in range(len(FIXTURES)):  # every signed fixture stays out of every leg
        if TYPES[f] in SIGNED_TYPES:
            assert np.linalg.norm(route.leader_xy - FIXTURES[f], axis=1).min() >= keep_out - 1e-9


def test_route_samples_waypoints_and_tangents(planned):
    _, route = planned
    m = len(route.leader_xy)
    steps = np.linalg.norm(np.diff(route.leader_xy, axis=0), axis=1)
    assert steps.max() <= route.params.step_m + 1e-12 and steps.min() > 0.0
    np.testing.assert_array_equal(route.leader_xy[route.waypoint_sample], route.waypoints_xy)
    assert np.all(np.diff(route.waypoint_sample) >= 0)
    np.testing.assert_allclose(np.linalg.norm(route.tangent_xy, axis=1), 1.0, atol=1e-12)
    lead = route.leader_xy
    chord = np.concatenate([lead[1:2] - lead[:1], lead[2:] - lead[:-2], lead[-1:] - lead[-2:-1]])
    assert np.all(np.sum(route.tangent_xy * chord, axis=1) > 0.0)  # the direction of travel
    for leg, raw in zip(route.legs, route.raw_legs, strict=True):
        assert path_length(leg) <= path_length(raw) + 1e-12
    assert route.leader_xyz.shape == (m, 3)
    np.testing.assert_array_equal(route.follower_xyz[:, 2], route.params.lift_height_m)
    with pytest.raises(ValueError, match="read-only"):
        route.leader_xy[0, 0] = 1.0


def test_route_follower_and_fallback(planned):
    _, route = planned
    p = route.params
    lead, tan, fol = route.leader_xy, route.tangent_xy, route.follower_xy
    tangential = lead - p.follower_offset_m * tan
    crossing = tangential[:, 1] < lead[:, 1] - 1e-9  # left arm (follower) below the right
    outside = ~np.all((tangential >= AREA.lo) & (tangential <= AREA.hi), axis=1)
    np.testing.assert_array_equal(route.fallback, crossing | outside)
    assert crossing.any() and (~route.fallback).any()  # both modes occur on this board
    keep = ~route.fallback
    # tangential samples: the follower trails the leader by exactly the offset
    np.testing.assert_allclose(fol[keep], tangential[keep], atol=1e-15)
    back = lead[keep] - fol[keep]
    np.testing.assert_allclose(np.linalg.norm(back, axis=1), p.follower_offset_m, atol=1e-12)
    cross = back[:, 0] * tan[keep, 1] - back[:, 1] * tan[keep, 0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-12)
    # fallback samples: the leader's x, the constant y offset on the follower's side
    np.testing.assert_allclose(fol[~keep, 0], lead[~keep, 0], atol=1e-15)
    np.testing.assert_allclose(fol[~keep, 1] - lead[~keep, 1], p.y_offset_m, atol=1e-12)
    assert np.all(fol[:, 1] >= lead[:, 1] - 1e-9)  # the arms never cross
    inside = np.all((fol >= AREA.lo - 1e-9) & (fol <= AREA.hi + 1e-9), axis=1)
    np.testing.assert_array_equal(route.off_board, ~inside)


def test_route_left_leader_mirrors_the_fallback():
    route = plan_route(
        FIXTURES, ROUTINGS[0], TYPES, MotorcycleParams(), AREA, leader_is_right=False
    )
    lead, fol = route.leader_xy, route.follower_xy
    assert route.fallback.any() and (~route.fallback).any()
    np.testing.assert_allclose(
        fol[route.fallback, 1] - lead[route.fallback, 1], -route.params.y_offset_m, atol=1e-12
    )
    assert np.all(fol[:, 1] <= lead[:, 1] + 1e-9)


def test_route_detours_around_a_fixture_in_the_way():
    # connector -> peg, with a second peg right on the straight line between them
    fixtures = np.array([[0.03, 0.10], [0.25, 0.10], [0.14, 0.11]])
    routing = [(0, 0), (1, +1)]
    route = plan_route(fixtures, routing, ["connector", "peg", "peg"], MotorcycleParams(), AREA)
    assert route.leg_obstacles[0] == (1, 2)  # the connector's own keep-out is left out
    d = np.linalg.norm(route.leader_xy - fixtures[2], axis=1).min()
    assert 0.015 - 1e-9 <= d < 0.02  # hugs the keep-out
    assert path_length(route.legs[0]) > np.linalg.norm(route.waypoints_xy[1] - fixtures[0])
    state = sign_vector(resample(route.cable_xy, 0.005), fixtures[:2], radius_m=0.035)
    assert state.realises(routing)
    raw = plan_route(
        fixtures, routing, ["connector", "peg", "peg"], MotorcycleParams(shortcut=False), AREA
    )
    np.testing.assert_array_equal(raw.legs[0], raw.raw_legs[0])
    assert path_length(raw.legs[0]) >= path_length(route.legs[0])


@pytest.mark.parametrize(
    ("routing", "types", "match"),
    [
        ([(0, 0), (1, 0)], TYPES, "needs sign"),
        ([(0, 0), (2, 1)], TYPES, "carries no wrap sign"),
        ([(1, 1), (0, 0)], TYPES, "must start at a connector"),
        ([(0, 0), (1, 1), (1, 1)], TYPES, "again"),
        ([(0, 0), (7, 1)], TYPES, "out of range"),
        ([(0, 0)], TYPES, "at least two"),
        ([(0, 0), (1, 1)], ["connector", "hook", "uclip", "cclip"], "unknown fixture type"),
        ([(0, 0), (1, 1)], TYPES[:3], "one per fixture"),
    ],
)
def test_plan_route_rejects_bad_routings(routing, types, match):
    with pytest.raises(ValueError, match=match):
        plan_route(FIXTURES, routing, types, MotorcycleParams(), AREA)


GRID = GridSpec.covering(AREA.lo, AREA.hi, AREA.pitch_m)


def test_clear_waypoint_keeps_a_clear_one_and_moves_a_blocked_one_least():
    centre = np.array([0.20, 0.10])
    nominal = centre + [0.0, OFFSET]  # +y of the fixture
    far = np.array([[0.0, 0.3]])
    np.testing.assert_array_equal(clear_waypoint(nominal, centre, far, 0.015, GRID), nominal)
    # a neighbour 5 mm past the candidate: moved in along the ray, just clear of it
    moved = clear_waypoint(nominal, centre, [[0.20, 0.135]], 0.015, GRID)
    np.testing.assert_allclose(moved, [0.20, 0.12], atol=1e-12)
    # a neighbour 25 mm ahead blocks the whole ray: turned off it, within its quadrant
    others = np.array([[0.20, 0.125]])
    moved = clear_waypoint(nominal, centre, others, 0.015, GRID)
    assert np.linalg.norm(others - moved, axis=1).min() >= 0.015
    assert 0.015 < np.linalg.norm(moved - centre) <= OFFSET + 1e-12
    v = moved - centre
    assert abs(math.degrees(math.atan2(v[0], v[1]))) <= 45.0 + 1e-9  # off +y by at most 45 deg
    # off the grid with no clear point in reach: left for A* to report
    edge = np.array([0.05, 0.0])
    off = edge + [0.0, -OFFSET]
    np.testing.assert_array_equal(clear_waypoint(off, edge, np.zeros((0, 2)), 0.015, GRID), off)


def test_plan_route_moves_a_waypoint_out_of_another_keep_out():
    # the peg's clockwise waypoint (+y of it) lies 5 mm from a second peg: it moves in
    fixtures = np.array([[0.03, 0.10], [0.20, 0.10], [0.20, 0.135]])
    types = ["connector", "peg", "peg"]
    route = plan_route(fixtures, [(0, 0), (1, 1)], types, MotorcycleParams(), AREA)
    np.testing.assert_allclose(route.waypoints_xy[1], [0.20, 0.12], atol=1e-12)
    assert np.linalg.norm(route.leader_xy - fixtures[2], axis=1).min() >= 0.015 - 1e-9
    state = sign_vector(resample(route.cable_xy, 0.005), fixtures[:2], radius_m=OFFSET + 0.005)
    assert state.realises([(0, 0), (1, 1)]), [str(m) for m in state.mismatches([(0, 0), (1, 1)])]


def test_plan_route_waypoint_boxed_in_by_other_keep_outs():
    # three pegs round the clockwise candidate leave no point in its quadrant clear
    fixtures = np.array([[0.03, 0.10], [0.20, 0.10], [0.20, 0.125], [0.225, 0.115], [0.175, 0.115]])
    types = ["connector", "peg", "peg", "peg", "peg"]
    with pytest.raises(NoPathError, match=r"leg 0.*goal .* inside the keep-out"):
        plan_route(fixtures, [(0, 0), (1, 1)], types, MotorcycleParams(), AREA)


def test_plan_route_from_a_board_job():
    import cells
    from compiler.jobs.board import Board, parse_board_job

    job = parse_board_job(
        {
            "kind": "board",
            "id": "MC-1",
            "cell": "yumi-nist",
            "planner": "motorcycle",
            "cable": {"length_m": 3.0, "diameter_mm": 5.0},
            "fixtures": [  # FIXTURES on holes [column, row] = xy / pitch + 1
                {"id": 0, "type": "connector", "grid": [5, 23]},
                {"id": 4, "type": "peg", "grid": [21, 31]},
                {"id": 6, "type": "uclip", "grid": [25, 13]},
                {"id": 9, "type": "cclip", "grid": [7, 7]},
            ],
            "routing": [0, -4, 6, -9],
        }
    )
    fixtures_xy, routing, types = inputs_from_job(job)
    np.testing.assert_allclose(fixtures_xy, FIXTURES, atol=1e-12)
    assert routing == ROUTINGS[1] and types == TYPES
    area = BoardArea.from_board(Board.from_cell(cells.load("yumi-nist")))
    np.testing.assert_allclose(area.hi, AREA.hi, atol=1e-12)
    route = plan_route(fixtures_xy, routing, types, MotorcycleParams(), area)
    state = sign_vector(resample(route.cable_xy, 0.005), fixtures_xy, radius_m=0.035)
    assert state.realises(routing)
