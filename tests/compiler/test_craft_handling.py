"""CRAFT plans: how the grippers handle the cable around wraps, swaps and clips.

The simulated YuMi trials lost wraps and grasps where the plan lifted the cable next
to a fixture just routed or closed a gripper where the cable was not; these tests
pin the plan's answers (compiler/board/craft.py).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import cells
from compiler import jobs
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
    assert math.isclose(first.p[1, 2], LIFT)  # eq. 1 for F1: only the connector behind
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
