"""Board plans (CRAFT): implied cable signs, hand swaps, keep-out, two-arm programs."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

import cells
from compiler import jobs
from compiler.board import resample, sign_vector
from compiler.board.compile import build_board_plan, compile_board_job
from compiler.pipeline import cell_checks
from compiler.verify import verify

BOARDS = sorted((Path(__file__).parents[2] / "examples" / "boards").glob("*.yaml"))
CELL = cells.load("yumi-nist")


def realises(job, plan) -> tuple[bool, list]:
    fixtures = np.array([f.xyz[:2] for f in job.fixtures])
    index = {f.id: i for i, f in enumerate(job.fixtures)}
    wanted = [(index[e.fixture], e.sign) for e in job.routing]
    state = sign_vector(resample(plan.cable_xy, 0.003), fixtures, radius_m=0.03)
    return state.realises(wanted), state.mismatches(wanted)


@pytest.mark.parametrize("path", BOARDS, ids=[p.stem for p in BOARDS])
def test_implied_cable_realises_the_routing(path):
    job = jobs.load(path)
    plan = build_board_plan(job, CELL)
    ok, why = realises(job, plan)
    assert ok, why


@pytest.mark.parametrize("path", BOARDS, ids=[p.stem for p in BOARDS])
def test_board_examples_compile_and_verify(path):
    job = jobs.load(path)
    program = compile_board_job(job, CELL)
    assert program.arms == ("right", "left")
    limits, fk = cell_checks(CELL)
    report = verify(program, limits, fk)
    assert report.ok, [v.describe() for v in report.violations[:5]]
    kinds = set(program.segments.kind)
    assert {"grasp", "release"} <= kinds
    assert program.segments.t1[-1] <= program.duration_s + 1e-9


def _job(routing, fixtures):
    data = {
        "kind": "board",
        "id": "SWAPS",
        "cell": "yumi-nist",
        "cable": {"length_m": 3.0, "diameter_mm": 5.0},
        "planner": "craft",
        "fixtures": fixtures,
        "routing": routing,
    }
    return jobs.parse(copy.deepcopy(data), "swaps.yaml")


FIXTURES = [
    {"id": 0, "type": "connector", "grid": [4, 10]},
    {"id": 1, "type": "peg", "grid": [14, 10]},
    {"id": 2, "type": "peg", "grid": [14, 26]},
    {"id": 3, "type": "peg", "grid": [22, 30]},
    {"id": 4, "type": "connector", "grid": [27, 34]},
]


# Turns of the route (counter-clockwise positive): at 1 +90 deg (left), at 2 -63 deg
# (right), at 3 +12 deg (left).
@pytest.mark.parametrize(
    ("routing", "swaps"),
    [
        # every wrap goes with its turn and no turn exceeds 90 deg: no swap
        ([0, -1, 2, -3, 4], ()),
        # 1 wrapped clockwise against its left turn: a loop, swap half-way round it
        ([0, 1, 2, -3, 4], (1,)),
        # 2 wrapped counter-clockwise against its right turn: a loop at entry 2
        ([0, -1, -2, -3, 4], (2,)),
        # both
        ([0, 1, -2, -3, 4], (1, 2)),
    ],
)
def test_hand_swaps_where_the_rules_put_them(routing, swaps):
    plan = build_board_plan(_job(routing, FIXTURES), CELL)
    assert plan.swaps == swaps
    swap_steps = [s for s in plan.steps if s.kind == "swap"]
    assert len(swap_steps) == 2 * len(swaps)


def test_sharp_turn_triggers_a_swap():
    fixtures = copy.deepcopy(FIXTURES)
    fixtures[2]["grid"] = [6, 16]  # turns: +143 deg at 1, -102 deg at 2 (both > 90)
    plan = build_board_plan(_job([0, -1, 2, 3, 4], fixtures), CELL)
    assert plan.swaps[:2] == (1, 2)


def test_grippers_keep_out_of_other_fixtures_near_the_board():
    # below the fixtures' height a gripper never comes within a peg radius of a fixture
    # other than the one its step serves (or the one it just left)
    for path in BOARDS:
        job = jobs.load(path)
        plan = build_board_plan(job, CELL)
        h = 0.03
        route_ids = [e.fixture for e in job.routing]
        for k, step in enumerate(plan.steps):
            allowed = {step.fixture}
            if step.fixture in route_ids:
                at = route_ids.index(step.fixture)
                allowed |= set(route_ids[max(0, at - 1) : at + 2])
            for keys in step.moves.values():
                low = keys.p[keys.p[:, 2] < h]
                for f in job.fixtures:
                    if f.id in allowed:
                        continue
                    d = (
                        np.linalg.norm(low[:, :2] - f.xyz[:2], axis=1)
                        if len(low)
                        else np.array([1.0])
                    )
                    assert d.min() > 0.01, (
                        f"{path.stem}: step {k} ({step.kind}) near fixture {f.id}"
                    )


def test_plan_is_deterministic():
    job = jobs.load(BOARDS[0])
    a, b = build_board_plan(job, CELL), build_board_plan(job, CELL)
    assert a.to_json() == b.to_json()


def test_yaml_examples_are_valid():
    for path in BOARDS:
        data = yaml.safe_load(path.read_text())
        assert data["kind"] == "board"


@pytest.mark.parametrize("deg", [-45, -15, 0, 30])
def test_no_transit_swings_the_tool_down_through_the_board(deg):
    # a joint-space approach from the home pose to above the grasp point dipped as far
    # as 58 mm under the board for these cables (the open cage scooped the cable up
    # before the grasp); every transit's tool now stays above the lower of its ends
    # less 5 mm (the FK of the program's joint stream, sampled at the cell's rate)
    job = jobs.load(BOARDS[0])
    f0 = job.route_fixtures()[0].xyz[:2]
    d = np.array([np.cos(np.radians(deg)), np.sin(np.radians(deg))])
    cable = f0 + np.linspace(0.0, 0.4, 41)[:, None] * d
    program = compile_board_job(job, CELL, cable_xy=cable)
    seg = program.segments
    for i, kind in enumerate(seg.kind):
        if kind not in ("approach", "retreat", "hold", "swap"):
            continue
        i0, i1 = round(seg.t0[i] * program.rate_hz), round(seg.t1[i] * program.rate_hz)
        for arm in program.arms:
            z = program.tool_plan[arm][i0 : i1 + 1, 2]
            assert z.min() >= min(z[0], z[-1]) - 0.0051, (i, kind, arm, z.min())
    limits, fk = cell_checks(CELL)
    assert verify(program, limits, fk).ok


def test_the_leader_lowers_the_cable_beside_a_peg_before_sweeping_it_against_it():
    # G3 -> G4 in two moves: down at G3, then across at the lay height (CRAFT eq. 3-4)
    job = jobs.load(BOARDS[0])
    plan = build_board_plan(job, CELL)
    (step,) = [s for s in plan.steps if s.kind == "unimanual"]
    (keys,) = step.moves.values()
    # G3 the last key over the lay height, then G3 low, G4 (then the arc to G5)
    low = np.flatnonzero(keys.p[:, 2] < 0.5 * 0.03)
    first = int(low[low > np.argmax(keys.p[:, 2])][0])
    g3, g3_low, g4 = keys.p[first - 1], keys.p[first], keys.p[first + 1]
    np.testing.assert_allclose(g3_low[:2], g3[:2], atol=1e-12, err_msg="G3 lowered in place")
    assert g3_low[2] == pytest.approx(g4[2]) and g3_low[2] < 0.5 * 0.03 < g3[2]
