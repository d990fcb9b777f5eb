"""The controllers' signals in simulation, and the report's tension figures
(runtime.backends.sim's torques and taxels, runtime.sim.tension, runtime.sim.run)."""

from pathlib import Path

import numpy as np
import pytest

import cells
from compiler import jobs
from compiler.kinematics.model import load_arms
from compiler.pipeline import compile_job
from controllers import WrenchEstimator
from controllers.tactile import fit_line
from runtime.backends.base import Command
from runtime.backends.sim import SimBackend
from runtime.control import TactileController, TensionController, controller_config
from runtime.sim.params import sim_params
from runtime.sim.run import controllers_for, simulate
from runtime.sim.tension import TRUTH_WINDOW_S, tension_report

ROOT = Path(__file__).resolve().parents[3]
BENCH = ROOT / "examples" / "01-bench.yaml"
TIER1 = ROOT / "examples" / "boards" / "11-board-tier1-short.yaml"


@pytest.fixture(scope="module")
def bench():
    job = jobs.load(BENCH)
    cell = cells.load(job.cell)
    return job, cell, compile_job(job, cell)


def hold(sim, q, gripper, ticks, start=0):
    fb = None
    for k in range(ticks):
        fb = sim.step(Command(tick=start + k, t=(start + k) / sim.rate_hz, q=q, gripper=gripper))
    return fb


def test_the_joint_torques_give_back_a_force_pushed_on_the_gripper(bench):
    """eq. 7 on the simulator's link-side torques recovers a known force at the tool."""
    job, cell, program = bench
    arm = "panda"
    model = load_arms(cell)[arm]
    cfg = controller_config(cell)
    sim = SimBackend(job, cell, seed=0)
    with sim:
        q = {arm: program.q[arm][0]}
        sim.place(q)
        gripper = {arm: 0.06}
        hold(sim, q, gripper, 200)
        body = sim._m.body(f"{arm}/gripper").id
        estimator = WrenchEstimator(model.model, model.new_data(), model.tool_frame, cfg.wrench)
        push = np.array([2.0, -1.0, 1.5])  # [N], base axes, at the tool point
        tcp = sim._d.site(sim.scene.arms[arm].tcp_site)
        sim._d.xfrc_applied[body, :3] = push
        sim._d.xfrc_applied[body, 3:] = np.cross(tcp.xpos - sim._d.xipos[body], push)
        estimates = []
        for k in range(200, 700):
            fb = hold(sim, q, gripper, 1, start=k)
            estimates.append(estimator.step(fb.q[arm], fb.qd[arm], fb.tau[arm])[:3])
    # once the arm has settled under the push, the estimate is the push
    np.testing.assert_allclose(np.mean(estimates[-100:], axis=0), push, atol=0.05)


def test_the_taxels_see_the_cable_between_the_pads_and_nothing_without_it(bench):
    job, cell, program = bench
    arm = "panda"
    pad = controller_config(cell).fit
    sim = SimBackend(job, cell, seed=0)
    with sim:
        q = {arm: program.q[arm][0]}
        sim.place(q)
        open_ = hold(sim, q, {arm: 0.07}, 50)
        assert open_.tactile is not None and open_.tactile[arm].shape == (5, 5)
        assert fit_line(open_.tactile[arm], pad).kind == "none"
        # close as the program does, at the gripper's speed
        for k in range(900):
            w = {arm: float(program.gripper[arm][k])}
            closed = hold(sim, q, w, 1, start=50 + k)
    assert closed.truth is not None and closed.truth["holding"][arm]
    fit = fit_line(closed.tactile[arm], pad)
    # the cable lies along the pad, near its middle: a line with a small offset and tilt
    assert fit.has_offset and abs(fit.n) < 0.004 and abs(fit.m) < 0.5, fit


def test_the_pads_skins_make_the_pinch_grow_with_the_squeeze_and_the_jaws_hold_their_width(
    bench,
):
    """The pads sit on silicone skins: the pinch grows by about k / 2 per unit of squeeze.

    (The contacts' own give and the jaw servo's take a little of the squeeze: the slope
    measured here is about 0.7 k / 2. Rigid pads pinch several times harder.)
    """
    job, cell, program = bench
    arm = "panda"
    grip = sim_params(cell).gripper
    assert grip.pad_stiffness_N_m > 0.0
    d = job.cable.diameter_m
    q = {arm: program.q[arm][0]}
    pinch, width = {}, {}
    for squeeze in (0.001, 0.002):
        sim = SimBackend(job, cell, seed=0)
        with sim:
            sim.place(q)
            hold(sim, q, {arm: 0.07}, 20)
            for k in range(900):  # close at the gripper's speed, as the program does
                w = max(d - squeeze, float(program.gripper[arm][k]))
                fb = hold(sim, q, {arm: w}, 1, start=20 + k)
            fb = hold(sim, q, {arm: d - squeeze}, 200, start=920)
        assert fb.truth is not None and fb.truth["holding"][arm]
        pinch[squeeze] = fb.truth["grip_force_N"][arm] / 2.0  # per pad
        width[squeeze] = fb.gripper_width[arm]
        # a PG70's jaws hold the commanded width; the skins take the squeeze
        assert width[squeeze] == pytest.approx(d - squeeze, abs=2.5e-4)
    slope = (pinch[0.002] - pinch[0.001]) / 0.001  # per pad, per metre of opening
    assert 0.5 < slope / (grip.pad_stiffness_N_m / 2.0) < 1.05, (pinch, slope)
    assert pinch[0.001] > 0.2


def test_a_program_with_tension_control_runs_with_both_loops_and_one_without_runs_none(bench):
    job, cell, program = bench
    loops = controllers_for(program, cell, job.cable.diameter_m)
    assert [type(c) for c in loops] == [TensionController, TactileController]
    assert loops[0].cable_diameter_m == job.cable.diameter_m
    board = jobs.load(TIER1)
    from compiler.board.compile import compile_board_job

    board_program = compile_board_job(board, cells.load(board.cell))
    assert not np.any(board_program.tension_active)
    assert controllers_for(board_program, cells.load(board.cell), 0.005) == []


class _Trace:
    """A stand-in for a tension controller's trace: the estimate is the truth + 0.1 N."""

    def __init__(self, arm, t, estimate):
        self.arm = arm
        self._t, self._e = t, estimate

    def trace(self):
        return {"t": self._t, "tension_filtered_N": self._e}


def test_the_tension_figures_count_time_within_20pct_drops_and_the_estimate_error(bench):
    _, _, program = bench
    arm = "panda"
    on = np.flatnonzero(program.tension_active)
    sp = float(program.tension_setpoint_N[on[0]])
    from runtime.control import sliding_directions

    dirs = sliding_directions(program.tool_plan[arm])
    truth = np.full(program.samples, sp)
    half = on[: len(on) // 2]
    # the first half of the controlled time at half the set-point (and the uncontrolled
    # ticks in between: one step of the true tension)
    truth[half[0] : half[-1] + 1] = 0.5 * sp
    holding = np.ones(program.samples, dtype=bool)

    def first_run(mask, n, after):  # the first n ticks in a row of mask from tick after on
        return next(k for k in range(after, program.samples - n) if mask[k : k + n].all())

    active = np.asarray(program.tension_active, dtype=bool)
    lost = first_run(active, 100, int(on[len(on) // 2]))
    holding[lost : lost + 100] = False  # lost for 100 ms once, then caught again
    closed = program.gripper[arm] <= program.gripper[arm].min() + 1e-6
    # and lost once more where the fingers are closed but the tension not controlled
    # (a Fix's arc): a drop too; not where they are open
    start = first_run(closed & ~active, 60, int(on[0]))
    holding[start : start + 60] = False
    holding[np.flatnonzero(~closed)] = False
    log = [(k, {arm: -truth[k] * dirs[k]}, {arm: bool(holding[k])}) for k in range(program.samples)]
    t = program.t
    # the estimate is the truth as the report sees it (its pull along the sliding
    # direction over the trailing 20 ms) + 0.1 N
    seen = np.einsum("ij,ij->i", truth[:, None] * dirs, dirs)
    window = round(TRUTH_WINDOW_S * program.rate_hz)
    seen = np.array([seen[max(0, k - window + 1) : k + 1].mean() for k in range(len(seen))])
    fake = _Trace(arm, t, seen + 0.1)
    report = tension_report(program, log, [fake])  # type: ignore[list-item]
    tension = report["tension"]
    assert tension["setpoint_N"] == pytest.approx(sp)
    # the trailing 20 ms window smears the step by a few ticks
    assert tension["within_20pct"] == pytest.approx(1.0 - len(half) / len(on), abs=0.01)
    assert tension["drops"] == 2
    assert tension["controlled_s"] == pytest.approx(len(on) / program.rate_hz)
    assert report["wrench_estimate"]["rms_error_N"] == pytest.approx(0.1, abs=0.02)
    # without a controller or a controlled tick there are no figures, but the drops
    # still count (a board program never controls tension)
    uncontrolled = tension_report(program, log, [])["tension"]
    assert uncontrolled["within_20pct"] is None and uncontrolled["drops"] == 2


def test_a_simulated_bench_run_reports_tension_and_the_estimate_error(bench):
    job, cell, program = bench
    report = simulate(job, cell, seed=0, program=program).report()
    tension, estimate = report["tension"], report["wrench_estimate"]
    assert tension["setpoint_N"] == pytest.approx(job.tension_N)
    # tension control runs where the tool slides along the cable: most of the motion,
    # not the lifts and insertions of its Fix moves
    moving = np.count_nonzero(program.gripper["panda"] == program.gripper["panda"].min())
    assert 2.0 < tension["controlled_s"] < moving / program.rate_hz
    assert 0.0 <= tension["within_20pct"] <= 1.0 and tension["drops"] >= 0
    widest, narrowest = tension["at_widest_opening"], tension["at_narrowest_opening"]
    assert 0.0 <= widest <= 1.0 and 0.0 <= narrowest <= 1.0 and widest + narrowest <= 1.0
    assert estimate["rms_error_N"] is not None and np.isfinite(estimate["rms_error_N"])


class _PIDTrace(_Trace):
    """A stand-in that also keeps the PID's openings and range."""

    def __init__(self, arm, t, estimate, opening, active, limits):
        super().__init__(arm, t, estimate)
        self.limits = limits
        self._w, self._on = opening, active

    def trace(self):
        return {**super().trace(), "opening_m": self._w, "active": self._on}


def test_the_tension_figures_count_time_the_pid_sat_at_an_end_of_its_range(bench):
    from controllers.tension import OpeningLimits

    _, _, program = bench
    arm = "panda"
    on = np.asarray(program.tension_active, dtype=bool)
    idx = np.flatnonzero(on)
    limits = OpeningLimits(0.0025, 0.0038)
    opening = np.full(program.samples, 0.0032)
    opening[idx[: len(idx) // 4]] = limits.max_m  # a quarter of the time at the widest
    opening[idx[-len(idx) // 10 :]] = limits.min_m  # a tenth at the narrowest
    opening[~on] = limits.max_m  # off: not counted
    log = [(k, {arm: np.zeros(3)}, {arm: True}) for k in range(program.samples)]
    fake = _PIDTrace(arm, program.t, np.zeros(program.samples), opening, on, limits)
    tension = tension_report(program, log, [fake])["tension"]  # type: ignore[list-item]
    assert tension["at_widest_opening"] == pytest.approx((len(idx) // 4) / len(idx), abs=1e-6)
    assert tension["at_narrowest_opening"] == pytest.approx((len(idx) // 10) / len(idx), abs=1e-3)
    # controllers that keep no openings: no figures
    plain = tension_report(program, log, [_Trace(arm, program.t, np.zeros(program.samples))])
    assert plain["tension"]["at_widest_opening"] is None


def test_the_tension_is_the_pull_along_the_cable_and_the_estimate_is_held_to_the_motion(bench):
    """Round a corner the cable leaves the gripper 60 deg off the tool's motion: pulled
    with the set-point along itself, that is the tension, though only half of it
    acts against the motion, which is what the wrench estimate measures."""
    from runtime.control import sliding_directions

    _, _, program = bench
    arm = "panda"
    on = np.flatnonzero(program.tension_active)
    sp = float(program.tension_setpoint_N[on[0]])
    back = -sliding_directions(program.tool_plan[arm])  # towards the anchor on a straight
    c, s = np.cos(np.radians(60.0)), np.sin(np.radians(60.0))
    cable = np.column_stack([c * back[:, 0] - s * back[:, 1], s * back[:, 0] + c * back[:, 1]])
    cable = np.column_stack([cable, back[:, 2]])
    cable /= np.linalg.norm(cable, axis=1)[:, None]
    force = sp * cable  # the cable's pull on the gripper, along the cable
    rows = [(k, {arm: force[k]}, {arm: True}, {arm: cable[k]}) for k in range(program.samples)]
    half = _Trace(arm, program.t, np.full(program.samples, 0.5 * sp))  # the estimate
    report = tension_report(program, rows, [half])  # type: ignore[list-item]
    assert report["tension"]["within_20pct"] == pytest.approx(1.0)
    assert report["tension"]["rms_error_N"] == pytest.approx(0.0, abs=1e-9)
    # against the pull along the motion (half the tension, a little more or less where
    # the motion climbs), not against the tension, 0.5 sp off
    assert report["wrench_estimate"]["rms_error_N"] < 0.2
    # a log without the cable's direction takes the pull against the motion
    plain = tension_report(program, [r[:3] for r in rows], [half])  # type: ignore[list-item]
    assert plain["tension"]["within_20pct"] < 0.01
    assert plain["tension"]["rms_error_N"] == pytest.approx(0.5 * sp, abs=0.2)


def test_the_sim_backend_reports_the_cables_direction_at_the_gripper(bench):
    job, cell, program = bench
    arm = "panda"
    sim = SimBackend(job, cell, seed=0)
    with sim:
        q = {arm: program.q[arm][0]}
        sim.place(q)
        fb = hold(sim, q, {arm: 0.07}, 5)
        u = fb.truth["cable_dir"][arm]
        assert np.linalg.norm(u) == pytest.approx(1.0)
        # at the start point the cable runs back along the first leg to its terminal
        first = job.points[1].xyz - job.points[0].xyz
        first /= np.linalg.norm(first)
        assert float(u[:2] @ -first[:2]) > 0.9
        assert len(sim.grip_log[-1]) == 4
