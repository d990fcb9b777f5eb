"""CRAFT plans: how the grippers handle the cable around wraps, swaps and clips.

The simulated YuMi trials lost wraps and grasps where the plan lifted the cable next
to a fixture just routed or closed a gripper where the cable was not; these tests
pin the plan's answers (compiler/board/craft.py).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import cells
from compiler import jobs
from compiler.board import craft
from compiler.board.compile import build_board_plan
from compiler.board.craft import _leaving_point, craft_params

BOARDS = Path(__file__).parents[2] / "examples" / "boards"
CELL = cells.load("yumi-nist")
P = craft_params(CELL)
PICK_Z = P.low_m  # the board is at z = 0 in the work frame
LIFT = P.omega * P.h


def _plan(stem: str):
    job = jobs.load(BOARDS / f"{stem}.yaml")
    return job, build_board_plan(job, CELL)


def test_the_follower_lays_the_cable_down_before_it_lets_go_after_f1():
    _, plan = _plan("12-board-tier1-pegs")
    kinds = [s.kind for s in plan.steps]
    k = kinds.index("lay")
    lay = plan.steps[k]
    (arm, keys), *_ = lay.moves.items()
    assert keys.p[0, 2] > P.h  # it held the cable over the fixtures
    assert math.isclose(keys.p[-1, 2], PICK_Z)
    assert plan.steps[k + 1].kind == "release" and plan.steps[k + 1].grip == {arm: "open"}


def test_the_follower_lays_its_cage_on_the_cable_from_f0_to_f1_clear_of_f1():
    from compiler.board.craft import _LAY_CLEAR_M

    for stem, short in (("22-board-tier2-clips", True), ("11-board-tier1-short", False)):
        job, plan = _plan(stem)
        f0, f1 = (f.xyz[:2] for f in job.route_fixtures()[:2])
        lay = next(s for s in plan.steps if s.kind == "lay")
        (_, keys), *_ = lay.moves.items()
        end = keys.p[-1, :2]
        u = (f1 - f0) / np.linalg.norm(f1 - f0)
        v = end - f0
        assert abs(float(u[0] * v[1] - u[1] * v[0])) < 1e-9  # on the line F0 -> F1
        assert math.isclose(keys.yaw[-1] % (2 * math.pi), math.atan2(u[1], u[0]) % (2 * math.pi))
        if short:  # 81 mm apart: nearer F0, 50 mm from F1
            assert math.isclose(float(np.linalg.norm(f1 - end)), _LAY_CLEAR_M)
        else:  # 117 mm apart: half-way
            np.testing.assert_allclose(end, 0.5 * (f0 + f1), atol=1e-12)


def test_g1_stays_on_the_board_after_the_first_fixture():
    _, plan = _plan("12-board-tier1-pegs")
    uni = [s for s in plan.steps if s.kind == "unimanual"]
    assert len(uni) == 2
    first, second = (next(iter(s.moves.values())) for s in uni)
    # eq. 1 for F1 (only the connector behind): the leader, grasping beyond F1, goes up
    # over F1's top first, then back to G1 at the lift height
    safe = P.h + craft._CAGE_BELOW_M + craft._FIXTURE_CLEAR_M
    np.testing.assert_allclose(first.p[1, :2], first.p[0, :2], atol=1e-12)
    assert math.isclose(first.p[1, 2], safe)
    assert math.isclose(first.p[2, 2], LIFT)
    assert math.isclose(second.p[1, 2], PICK_Z)  # G1 after F1: low
    # and up at G2, beside the next fixture, under the glide slope from F1 on the way
    k2 = next(k for k in range(2, len(second.p)) if math.isclose(second.p[k, 2], LIFT))
    assert np.all(second.p[2:k2, 2] < LIFT)


def test_a_swap_takes_the_cable_off_the_board():
    _, plan = _plan("21-board-tier2-loop")
    assert plan.swaps
    steps = list(plan.steps)
    k = next(i for i, s in enumerate(steps) if s.kind == "swap")
    out, over, down, grasp = steps[k : k + 4]
    (leader, out_keys), *_ = out.moves.items()
    assert out_keys.p[-1, 2] < P.h  # the leader pulls out along the board
    assert over.kind == "swap" and down.kind == "descend" and grasp.kind == "grasp"
    (follower, down_keys), *_ = down.moves.items()
    assert follower != leader and math.isclose(down_keys.p[-1, 2], PICK_Z)
    # the two grippers' centres are far enough apart for their cages
    gap = np.linalg.norm(down_keys.p[-1, :2] - out_keys.p[-1, :2])
    assert gap > 0.045


def test_the_bimanual_follower_comes_down_over_the_held_cable():
    _, plan = _plan("23-board-tier2-uclip")
    steps = list(plan.steps)
    k = next(i for i, s in enumerate(steps) if s.kind == "bimanual")
    approach = next(s for s in steps[k:] if s.kind == "approach")
    down = next(s for s in steps[k:] if s.kind == "descend")
    (arm, keys), *_ = approach.moves.items()
    # above the cable the leader holds at the transit height, then straight down
    assert keys.p[-1, 2] > LIFT + 0.5 * P.h
    end = down.moves[arm].p[-1]
    assert np.allclose(end[:2], keys.p[-1, :2])
    assert math.isclose(end[2], 0.5 * P.h)


class _Peg:
    def __init__(self, xy):
        self.xyz = np.array([*xy, 0.0])


def test_leaving_point_is_tangent_on_the_wrap_side():
    rho = 0.0125
    to = np.array([0.1, 0.0])
    for sign in (1, -1):
        t = _leaving_point(_Peg((0.0, 0.0)), sign, to, rho)
        assert math.isclose(float(np.linalg.norm(t)), rho)
        d = to - t
        assert abs(float(np.dot(d, t))) < 1e-12  # tangent: the radius is square to it
        right = np.array([d[1], -d[0]])
        assert float(np.dot(-t, right)) * sign > 0.0  # +1: the fixture on the right


def test_the_cage_footprint_meets_a_post_ahead_or_beside_it_and_not_beyond():
    hits = craft._cage_hits
    r = P.r
    reach = craft._CAGE_HALF_LENGTH_M + r + craft._FIXTURE_CLEAR_M
    post = np.array([[0.0, 0.0]])
    # along the cage's axis (yaw 0): within its half-length, the post's radius and the
    # clearance, and not beyond
    assert hits(np.array([reach - 1e-4, 0.0]), 0.0, post, r)
    assert not hits(np.array([reach + 1e-4, 0.0]), 0.0, post, r)
    # across it, the half-width counts instead; turned by 90 degrees the two swap
    side = craft._CAGE_HALF_WIDTH_M + r + craft._FIXTURE_CLEAR_M
    assert hits(np.array([0.0, side - 1e-4]), 0.0, post, r)
    assert not hits(np.array([0.0, side + 1e-4]), 0.0, post, r)
    assert hits(np.array([0.0, reach - 1e-4]), math.pi / 2, post, r)
    # a skipped post, and no posts, never hit
    assert not hits(np.array([0.0, 0.0]), 0.0, post, r, skip=0)
    assert not hits(np.array([0.0, 0.0]), 0.0, np.zeros((0, 2)), r)


def _lay_start(keys: craft.ArmKeys) -> int:
    """The index of G3 lowered: the first key under half the post after the highest."""
    p = keys.p
    low = np.flatnonzero(p[:, 2] < 0.5 * P.h)
    return int(low[low > np.argmax(p[:, 2])][0])


CRAFT_BOARDS = [p for p in sorted(BOARDS.glob("*.yaml")) if jobs.load(p).planner == "craft"]


@pytest.mark.parametrize("path", CRAFT_BOARDS, ids=lambda p: p.stem[:2])
def test_the_leader_keeps_its_cage_off_the_posts_below_their_tops(path):
    # a gripper whose cage passes through a peg or C-clip would hit it on a real cell;
    # the simulated one passed through and dragged the cable with it (22, seed 0: the
    # cage's side squeezed the cable out against the C-clip it slid through)
    job = jobs.load(path)
    plan = build_board_plan(job, CELL)
    ids = [f.id for f in job.fixtures if f.type in ("peg", "cclip")]
    posts = np.array([f.xyz[:2] for f in job.fixtures if f.type in ("peg", "cclip")])
    route = [e.fixture for e in job.routing]
    top = P.h + craft._CAGE_BELOW_M
    checked = 0
    for step in plan.steps:
        if step.kind != "unimanual":
            continue
        (keys,) = step.moves.values()
        came_from = route[route.index(step.fixture) - 1]
        lay = _lay_start(keys)
        for k in range(len(keys.p) - 1):
            for t in np.linspace(0.0, 1.0, 6):
                q = keys.p[k] + t * (keys.p[k + 1] - keys.p[k])
                yaw = keys.yaw[k] + t * (keys.yaw[k + 1] - keys.yaw[k])
                if q[2] >= top:
                    continue
                checked += 1
                if 1 <= k < lay:
                    # the slide back and the climb: clear of every post but the one
                    # the cable leaves (the move's start is where the last step ended)
                    others = [j for j, i in enumerate(ids) if i != came_from]
                    near = posts[others].reshape(-1, 2)
                elif k >= lay:
                    # laying the cable round the fixture: clear of that fixture
                    near = posts[[ids.index(step.fixture)]]
                else:
                    continue
                # (the planner keeps the clearance; the check allows it as a margin)
                assert not craft._cage_hits(q[:2], yaw, near, P.r - craft._FIXTURE_CLEAR_M), (
                    step.fixture,
                    k,
                    t,
                )
    assert checked > 0


def test_the_leader_lays_the_cable_round_a_fixture_on_an_arc_in_the_wraps_sense():
    fix = np.array([0.0, 0.0, 0.0])
    g4 = np.array([0.04, 0.0, 0.006])
    g5 = np.array([0.0, -0.04, 0.006])  # a quarter turn clockwise the short way
    for sign, turn in ((1, -math.pi / 2), (-1, 1.5 * math.pi)):
        pts, yaws = craft._around(g4, g5, fix, sign)
        n = math.ceil(abs(turn) / craft._ARC_STEP_RAD)
        assert len(pts) == n - 1
        for k, (q, yaw) in enumerate(zip(pts, yaws, strict=True), start=1):
            assert np.linalg.norm(q[:2]) == pytest.approx(0.04)
            assert q[2] == pytest.approx(0.006)
            assert yaw == pytest.approx(turn * k / n)  # radial, from the fixture
