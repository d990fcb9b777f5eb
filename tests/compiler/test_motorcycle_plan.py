"""MOTORCYCLE board plans and programs: synchronous slides, the follower, re-planning.

Positions are checked at 1e-9 m (the planner's own arithmetic); programs with the
independent verifier and the cell's FK.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import cells
from compiler import jobs
from compiler.board import resample, sign_vector
from compiler.board.compile import _step_samples, build_board_plan, compile_board_job
from compiler.board.motorcycle import BoardArea, MotorcycleParams, plan_route
from compiler.board.sliding import motorcycle_params, slide_route
from compiler.errors import PlanError
from compiler.jobs.board import Board
from compiler.pipeline import cell_checks
from compiler.program import encode
from compiler.verify import verify

EXAMPLES = Path(__file__).parents[2] / "examples" / "boards"
MOTORCYCLE = sorted(EXAMPLES.glob("5*-board-motorcycle-*.yaml"))
CELL = cells.load("yumi-nist")


def test_there_are_motorcycle_examples():
    assert len(MOTORCYCLE) >= 2
    assert all(jobs.load(p).planner == "motorcycle" for p in MOTORCYCLE)


@pytest.mark.parametrize("path", MOTORCYCLE, ids=[p.stem for p in MOTORCYCLE])
def test_slides_move_both_arms_key_by_key(path):
    job = jobs.load(path)
    plan = build_board_plan(job, CELL)
    assert plan.planner == "motorcycle" and plan.swaps == ()
    kinds = [s.kind for s in plan.steps]
    assert kinds[:2] == ["approach", "grasp"] and kinds[-2:] == ["release", "retreat"]
    slides = [s for s in plan.steps if s.kind == "slide"]
    assert slides and all(s.sync and set(s.moves) == {"right", "left"} for s in slides)
    for step in slides:
        lead, fol = (
            step.moves[step.leader],
            step.moves[next(a for a in step.moves if a != step.leader)],
        )
        assert len(lead.p) == len(fol.p) == len(lead.yaw) == len(fol.yaw)
        # the arms never cross: the right gripper stays at lower y than the left
        right, left = step.moves["right"], step.moves["left"]
        assert np.all(right.p[1:, 1] <= left.p[1:, 1] + 1e-9)
        # no jumps: the follower's path is continuous (smoothed tangent, blended fallback)
        # (a key straight up, the first slide's lift of the cable from the pick, aside)
        d = np.diff(fol.p, axis=0)
        lift = np.linalg.norm(d[:, :2], axis=1) < 1e-9
        assert np.linalg.norm(d[~lift], axis=1).max() < 0.03
        assert np.abs(np.diff(lead.yaw)).max() < 0.6 and np.abs(np.diff(fol.yaw)).max() < 0.6
        # sampled together: one count for both arms, every step within the cell's steps
        samples = _step_samples(step, 0.005, 0.05)
        (p_r, q_r), (p_l, q_l) = samples["right"], samples["left"]
        assert len(p_r) == len(p_l) == len(q_r) == len(q_l)
        for p in (p_r, p_l):
            assert np.linalg.norm(np.diff(p, axis=0), axis=1).max() <= 0.005 + 1e-9
        np.testing.assert_allclose(p_r[0], right.p[0], atol=1e-12)
        np.testing.assert_allclose(p_l[-1], left.p[-1], atol=1e-12)


@pytest.mark.parametrize("path", MOTORCYCLE, ids=[p.stem for p in MOTORCYCLE])
def test_implied_cable_realises_the_signs(path):
    job = jobs.load(path)
    plan = build_board_plan(job, CELL)
    fixtures = np.array([f.xyz[:2] for f in job.fixtures])
    index = {f.id: i for i, f in enumerate(job.fixtures)}
    wanted = [(index[e.fixture], e.sign) for e in job.routing]
    offset = motorcycle_params(CELL).waypoint_offset_m
    state = sign_vector(resample(plan.cable_xy, 0.003), fixtures, radius_m=offset + 0.005)
    assert state.realises(wanted), [str(m) for m in state.mismatches(wanted)]
    np.testing.assert_allclose(plan.cable_xy[0], job.fixture(job.routing[0].fixture).xyz[:2])


@pytest.mark.parametrize("path", MOTORCYCLE, ids=[p.stem for p in MOTORCYCLE])
def test_motorcycle_examples_compile_verify_and_are_deterministic(path):
    job = jobs.load(path)
    program = compile_board_job(job, CELL)
    limits, fk = cell_checks(CELL)
    report = verify(program, limits, fk)
    assert report.ok, [v.describe() for v in report.violations[:5]]
    kinds = list(program.segments.kind)
    assert kinds[0] == "approach" and "slide" in kinds and kinds[-1] == "retreat"
    assert encode(compile_board_job(job, CELL)) == encode(program)


def test_clip_stops_the_slide_for_an_insert():
    job = jobs.load(EXAMPLES / "52-board-motorcycle-clips.yaml")
    plan = build_board_plan(job, CELL)
    clip = next(f for f in job.fixtures if f.type == "uclip")
    k = next(i for i, s in enumerate(plan.steps) if s.kind == "insert")
    assert plan.steps[k - 1].kind == "slide" and plan.steps[k - 1].fixture == clip.id
    lead = plan.steps[k].moves[plan.steps[k].leader]
    np.testing.assert_allclose(lead.p[:, :2] - clip.xyz[:2], 0.0, atol=1e-9)  # down, up
    assert lead.p[:, 2].min() < lead.p[0, 2] and plan.steps[k + 1].kind == "slide"


def test_either_arm_can_lead():
    job = jobs.load(MOTORCYCLE[0])
    for leader in ("right", "left"):
        plan = build_board_plan(job, CELL, leader=leader)
        slide = next(s for s in plan.steps if s.kind == "slide")
        assert slide.leader == leader
        follower = "left" if leader == "right" else "right"
        sign = 1.0 if leader == "right" else -1.0
        d = slide.moves[follower].p[1:, 1] - slide.moves[leader].p[1:, 1]
        assert np.all(sign * d >= -1e-9)


def test_forced_fallback_and_blend():
    job = jobs.load(MOTORCYCLE[0])
    route = slide_route(job, CELL)
    forced = np.zeros(len(route.leader_xy), dtype=bool)
    forced[40:60] = True
    again = slide_route(job, CELL, force_fallback=forced)
    assert np.all(again.fallback[forced])
    np.testing.assert_array_equal(again.leader_xy, route.leader_xy)
    p = again.params
    # on the forced stretch the follower is beside the leader at the constant y offset
    d = again.follower_xy[forced] - again.leader_xy[forced]
    np.testing.assert_allclose(d[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(d[:, 1], p.y_offset_m, atol=1e-12)
    steps = np.linalg.norm(np.diff(again.follower_xy, axis=0), axis=1)
    assert steps.max() < 0.02  # blended in and out, no jump
    with pytest.raises(ValueError, match="force_fallback"):
        slide_route(job, CELL, force_fallback=forced[:-1])


def test_smoothed_tangents_and_blend_params():
    area = BoardArea.from_board(Board.from_cell(CELL))
    fixtures = np.array([[0.04, 0.22], [0.20, 0.30], [0.24, 0.12], [0.06, 0.06]])
    types = ["connector", "peg", "uclip", "cclip"]
    routing = [(0, 0), (1, +1), (2, 0), (3, +1)]
    plain = plan_route(fixtures, routing, types, MotorcycleParams(), area)
    smooth = plan_route(
        fixtures, routing, types, MotorcycleParams(tangent_window_m=0.02, blend_m=0.06), area
    )
    np.testing.assert_array_equal(plain.leader_xy, smooth.leader_xy)
    np.testing.assert_allclose(np.linalg.norm(smooth.tangent_xy, axis=1), 1.0, atol=1e-12)
    turn = lambda t: np.abs(np.diff(np.unwrap(np.arctan2(t[:, 1], t[:, 0])))).max()  # noqa: E731
    assert turn(smooth.tangent_xy) < turn(plain.tangent_xy)
    jump = lambda r: np.linalg.norm(np.diff(r.follower_xy, axis=0), axis=1).max()  # noqa: E731
    assert jump(smooth) < 0.5 * jump(plain)
    assert np.all(smooth.follower_xy[:, 1] >= smooth.leader_xy[:, 1] - 1e-9)
    with pytest.raises(ValueError, match="blend_m"):
        MotorcycleParams(blend_m=-1.0)


def test_cell_section_overrides_the_slide_defaults():
    data = dict(CELL.data)
    data["motorcycle"] = {"follower_offset_m": 0.07, "blend_m": 0.0}
    params = motorcycle_params(dataclasses.replace(CELL, data=data))
    assert params.follower_offset_m == 0.07 and params.blend_m == 0.0
    assert params.tangent_window_m > 0.0
    data["motorcycle"] = {"follower_offset": 0.07}
    with pytest.raises(cells.CellError, match="unknown parameter"):
        motorcycle_params(dataclasses.replace(CELL, data=data))


def _rim_job() -> jobs.BoardJob:
    """A peg in the board's first row, wrapped so that its waypoint lies beyond it."""
    return jobs.parse_board_job(
        {
            "kind": "board",
            "id": "MC-RIM",
            "cell": "yumi-nist",
            "planner": "motorcycle",
            "cable": {"length_m": 2.0, "diameter_mm": 5.0},
            "fixtures": [
                {"id": 0, "type": "connector", "grid": [5, 4]},
                {"id": 1, "type": "peg", "grid": [13, 1]},
                {"id": 2, "type": "connector", "grid": [21, 4]},
            ],
            "routing": [0, -1, 2],  # counter-clockwise: the cable passes the peg at -y
        }
    )


def test_the_slide_may_pass_over_the_boards_rim():
    board = Board.from_cell(CELL)
    assert board.rim_m == pytest.approx(0.02)
    job = _rim_job()
    route = slide_route(job, CELL)
    # the waypoint 30 mm beside the peg would lie 10 mm past the plate: it moves in
    assert -board.rim_m - 1e-9 <= route.leader_xy[:, 1].min() < 0.0
    np.testing.assert_allclose(route.waypoints_xy[1], [0.12, -0.02], atol=1e-9)
    program = compile_board_job(job, CELL)
    limits, fk = cell_checks(CELL)
    assert verify(program, limits, fk).ok
    # a board without a rim leaves the waypoint nowhere to go
    data = dict(CELL.data)
    data["board"] = {**CELL.data["board"], "rim_m": 0.0}
    with pytest.raises(PlanError, match="off the grid"):
        slide_route(job, dataclasses.replace(CELL, data=data))
    data["board"] = {**CELL.data["board"], "rim_m": -0.01}
    with pytest.raises(cells.CellError, match=r"board\.rim_m"):
        Board.from_cell(dataclasses.replace(CELL, data=data))


def _polyline_distance(xy: np.ndarray, nodes: np.ndarray) -> float:
    a, b = nodes[:-1], nodes[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - xy, axis=1)))


def test_the_grasps_are_on_the_observed_cable_and_carry_it_onto_the_route():
    # the cable as a sim observes it: leaving the connector and bending away from the
    # route; both grippers pick it where it lies, as far from the connector as the
    # route's grasps, along it, down at the cable, then carry it onto the route
    job = jobs.load(MOTORCYCLE[1])
    c = job.fixture(job.routing[0].fixture).xyz[:2]
    s = np.linspace(0.0, job.cable.length_m, 126)
    bend = 0.6 * np.minimum(s, 0.3)  # a steady turn over the first 0.3 m
    heading = np.cumsum(np.gradient(bend)) + 0.3
    step = np.gradient(s)
    cable = c + np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]) * step[:, None], 0)
    cable = np.vstack([c, cable[1:]])
    planned = build_board_plan(job, CELL)
    plan = build_board_plan(job, CELL, cable_xy=cable)
    approach, grasp, carry = plan.steps[:3]
    assert (approach.kind, grasp.kind, carry.kind) == ("approach", "grasp", "carry")
    z_pick = float(job.fixtures[0].xyz[2]) + float(CELL.section("craft")["low_m"])
    for arm, keys in approach.moves.items():
        end = keys.p[-1]
        assert _polyline_distance(end[None, :2], cable) < 1e-9
        assert end[2] == pytest.approx(z_pick)
        # the planned grasp's distance from the connector, along the observed cable
        target = float(np.linalg.norm(planned.steps[0].moves[arm].p[-1][:2] - c))
        k = int(np.argmin(np.linalg.norm(cable - end[:2], axis=1)))
        along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(cable, axis=0), axis=1))])
        assert abs(along[k] - target) < 0.025  # within one node spacing
        t = cable[min(k + 1, len(cable) - 1)] - cable[max(k - 1, 0)]
        yaw = keys.yaw[-1]
        assert abs(np.sin(yaw - np.arctan2(t[1], t[0]))) < 0.1  # x along the cable
    # the carry ends where the plan without an observed cable grasps, at slide height
    assert carry.sync and set(carry.moves) == {"right", "left"}
    for arm, keys in carry.moves.items():
        np.testing.assert_allclose(keys.p[-1][:2], planned.steps[0].moves[arm].p[-1][:2], atol=1e-9)
    program = compile_board_job(job, CELL, cable_xy=cable)
    limits, fk = cell_checks(CELL)
    assert verify(program, limits, fk).ok


def test_an_observed_cable_too_short_for_the_grasps_is_refused():
    job = jobs.load(MOTORCYCLE[1])
    c = job.fixture(job.routing[0].fixture).xyz[:2]
    short = c + np.outer(np.linspace(0.0, 0.05, 4), [1.0, 0.0])
    with pytest.raises(PlanError, match=r"observed cable .* shorter than the grasp"):
        build_board_plan(job, CELL, cable_xy=short)
