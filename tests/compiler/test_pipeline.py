"""The compile pipeline's limits beyond the joints': the tools' top speeds; the gripper's widths."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import cells
from compiler import jobs
from compiler.board.compile import compile_board_job
from compiler.kinematics import load_arms
from compiler.pipeline import SPEED_SHARE, compile_job, motion_params, path_speed_cap

ROOT = Path(__file__).parents[2]


def _tool_speeds(program, cell, arm):
    p = load_arms(cell)[arm].tool_positions(program.q[arm])
    return np.linalg.norm(np.diff(p, axis=0), axis=1) * program.rate_hz


def test_a_path_job_drags_the_cable_no_faster_than_the_cell_allows():
    job = jobs.load(ROOT / "examples" / "01-bench.yaml")
    cell = cells.load(job.cell)
    cap = motion_params(cell).max_cable_speed_m_s
    assert cap < 1.0
    program = compile_job(job, cell)
    speed = _tool_speeds(program, cell, "panda")
    assert speed.max() <= cap  # planned to SPEED_SHARE of it: the filter's ramps fit
    assert speed.max() > 0.9 * cap  # and it does go that fast on the long runs


def test_board_arms_move_the_cable_slowly_and_travel_within_the_robot_s_speed():
    job = jobs.load(ROOT / "examples" / "boards" / "21-board-tier2-loop.yaml")
    cell = cells.load(job.cell)
    params = motion_params(cell)
    program = compile_board_job(job, cell)
    stroke = float(cell.section("gripper")["stroke_m"])
    for arm in program.arms:
        speed = _tool_speeds(program, cell, arm)
        holding = program.gripper[arm][1:] < stroke - 1e-9
        assert speed[holding].max() <= params.max_cable_speed_m_s * 1.01, arm
        assert speed.max() <= params.max_tool_speed_m_s * 1.01, arm


def test_board_arms_holding_the_cable_move_at_the_cell_s_cable_pace():
    # yumi-nist plans the moves of an arm whose gripper holds the cable to
    # cable_margin of the joint limits (finite differences of the stream), the others
    # (an open gripper's transits) to margin
    job = jobs.load(ROOT / "examples" / "boards" / "11-board-tier1-short.yaml")
    cell = cells.load(job.cell)
    params = motion_params(cell)
    assert params.cable_margin < params.margin
    program = compile_board_job(job, cell)
    stroke = float(cell.section("gripper")["stroke_m"])
    arms = load_arms(cell)
    free_peak = 0.0
    for arm in program.arms:
        v = np.abs(np.diff(program.q[arm], axis=0)) * program.rate_hz
        ratio = (v / arms[arm].limits.velocity).max(axis=1)
        holding = program.gripper[arm][1:] < stroke - 1e-9
        assert ratio[holding].max() <= params.cable_margin * 1.001, arm
        free_peak = max(free_peak, ratio[~holding].max())
    assert free_peak > params.cable_margin * 1.2


def test_the_path_speed_cap_is_the_tool_speed_over_its_distance_per_radian():
    cell = cells.load("panda-switchgear")
    arm = load_arms(cell)["panda"]
    q = arm.q_home + np.outer(np.linspace(0.0, 0.2, 11), np.ones(arm.n) / np.sqrt(arm.n))
    cap = path_speed_cap(q, [(arm, 0.1)])
    p = arm.tool_positions(q)
    dp = np.linalg.norm(np.diff(p, axis=0), axis=1)
    dsigma = np.linalg.norm(np.diff(q, axis=0), axis=1)
    np.testing.assert_allclose(cap, SPEED_SHARE * 0.1 * dsigma / dp, rtol=1e-12)
    assert path_speed_cap(q, [(arm, float("inf"))]) is None
    with pytest.raises(cells.CellError, match="cable_margin"):
        broken = cells.Cell(
            **{**cell.__dict__, "data": {**cell.data, "motion": {"cable_margin": 2}}}
        )
        motion_params(broken)
    with pytest.raises(cells.CellError, match="max_cable_speed_m_s"):
        broken = cells.Cell(
            **{**cell.__dict__, "data": {**cell.data, "motion": {"max_cable_speed_m_s": 0}}}
        )
        motion_params(broken)


def test_the_redundant_arm_follows_the_path_without_swinging_round():
    """The stream's prediction keeps only the step's part that moves the tool.

    The bench 2 cm higher: carrying the last step's null-space part on from sample to
    sample, the Panda's joints 1 and 3 turned against each other by up to 0.17 rad per
    5 mm sample in the Fix of clamp 4, the tool strayed 1.3 mm off the path between
    samples, and the program failed verification.
    """
    import yaml

    from compiler.pipeline import build_motion, cell_checks
    from compiler.verify import verify

    data = yaml.safe_load((ROOT / "examples" / "01-bench.yaml").read_text())
    for p in data["points"]:
        p["xyz"][2] = 0.08
    job = jobs.parse(data)
    cell = cells.load(job.cell)
    motion = build_motion(job, cell)
    steps = np.abs(np.diff(motion.q_path, axis=0)).max(axis=1)
    assert steps.max() < 0.06
    limits, fk = cell_checks(cell)
    assert verify(compile_job(job, cell), limits, fk).ok


def test_a_path_job_opens_the_gripper_to_the_cells_open_m(tmp_path):
    root = tmp_path / "cells"
    shutil.copytree(cells.CELLS_DIR / "panda-switchgear", root / "panda-switchgear")
    path = root / "panda-switchgear" / "cell.yaml"
    text = path.read_text()
    old = "  speed_m_s: 0.082\n"
    assert old in text
    path.write_text(text.replace(old, old + "  open_m: 0.020\n"))
    job = jobs.load(ROOT / "examples" / "01-bench.yaml")
    narrow = compile_job(job, cells.load("panda-switchgear", root=root))
    whole = compile_job(job, cells.load(job.cell))
    for program, opened in ((narrow, 0.020), (whole, 0.070)):
        g = program.gripper["panda"]
        assert g.max() == pytest.approx(opened) and g[-1] == pytest.approx(opened)
    # the grasp and the release each take (0.070 - 0.020) / speed less
    saved = 2 * 0.050 / 0.082
    assert whole.duration_s - narrow.duration_s == pytest.approx(saved, abs=0.003)
