"""Simulated trials end to end (runtime.sim.run, the sim backend, wireloom run)."""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from compiler import jobs
from compiler.errors import BackendStateError, SimError
from runtime.backends import get_backend
from runtime.backends.base import Command
from runtime.backends.sim import SimBackend
from runtime.cli import app
from runtime.sim.run import simulate

ROOT = Path(__file__).resolve().parents[3]
TIER1 = ROOT / "examples" / "boards" / "11-board-tier1-short.yaml"


def test_the_registry_finds_sim_and_its_lifecycle_is_safe():
    assert get_backend("sim") is SimBackend
    sim = SimBackend(jobs.load(TIER1), seed=0)
    with sim:
        first = sim.state()
        assert first is not None and first.tick == -1
        assert first.truth is not None and first.truth["cable_work"].shape[1] == 3
        assert set(first.arms) == {"right", "left"}
    sim.close()  # a second close is a no-op
    with pytest.raises(BackendStateError):
        sim.state()


def test_the_backend_reports_what_a_robot_reports_and_the_truth_apart():
    sim = SimBackend(jobs.load(TIER1), seed=0)
    with sim:
        q = {a: sim.scene.q_home[a] for a in sim.scene.arms}
        fb = sim.step(Command(tick=0, t=0.0, q=q, gripper={a: 0.05 for a in q}))
        for a in q:
            np.testing.assert_allclose(fb.q[a], q[a], atol=1e-3, err_msg=a)
            assert fb.tau[a].shape == (7,) and np.all(np.isfinite(fb.tau[a]))
            assert fb.gripper_width[a] == pytest.approx(0.05, abs=2e-3)
        # one tick of the program's rate was simulated (the settling before it is not counted)
        assert fb.timestamp == pytest.approx(1.0 / sim.rate_hz, abs=1e-9)
        assert fb.timestamp == sim.sim_time_s
        assert {"cable_work", "tension_N", "grip_force_N", "tactile"} <= set(fb.truth)


def test_a_diverged_simulation_is_an_error_not_a_number():
    sim = SimBackend(jobs.load(TIER1), seed=0)
    with sim:
        sim._d.qvel[:] = np.nan
        q = {a: sim.scene.q_home[a] for a in sim.scene.arms}
        with pytest.raises(SimError, match="diverged"):
            sim.step(Command(tick=0, t=0.0, q=q, gripper={a: 0.05 for a in q}))


def test_a_short_tier1_board_job_routes_completely():
    trial = simulate(jobs.load(TIER1), seed=1)
    assert trial.result.ok
    report = trial.report()
    assert report["completion_ratio"] == 1.0, report["fixtures"]
    assert report["completion_ratio_initial"] == 0.0
    assert report["execution_time_s"] <= 5.0 * len(report["fixtures"]) + 10.0
    assert len(report["cable_final"]) == len(report["cable_initial"])


def test_wireloom_run_sim_writes_the_report(tmp_path):
    out = tmp_path / "r.json"
    result = CliRunner().invoke(
        app, ["run", str(TIER1), "--backend", "sim", "--seed", "1", "--report", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert "routed 2 of 2" in result.output
    # a board program controls no tension; the drops are counted all the same
    assert "no tension control; 0 drop(s)" in result.output
    report = json.loads(out.read_text())
    keys = {
        "job",
        "backend",
        "completion_ratio",
        "fixtures",
        "execution_time_s",
        "sim_time_s",
        "wall_time_s",
        "max_tension_N",
        "stopped_early",
        "stop_reason",
        "completion_ratio_initial",
        "cable_final",
        "cable_initial",
    }
    assert keys <= set(report)
    assert all({"id", "type", "routed", "reason", "xyz"} <= set(f) for f in report["fixtures"])


def test_sim_with_a_program_needs_its_job(tmp_path):
    prog = tmp_path / "p.npz"
    r = CliRunner().invoke(app, ["compile", str(TIER1), "-o", str(prog)])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(app, ["run", str(prog), "--backend", "sim"])
    assert r.exit_code == 2
    assert "give the job file" in r.output


def test_wireloom_view_writes_the_scene_and_needs_a_display(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "scene.xml"
    r = CliRunner().invoke(app, ["view", str(TIER1), "--seed", "2", "--xml", str(out)])
    assert r.exit_code == 2, r.output
    assert "needs a display" in r.output and "Traceback" not in r.output
    import mujoco

    model = mujoco.MjModel.from_xml_string(out.read_text())
    assert model.nflex == 1 and model.nu > 0
    r = CliRunner().invoke(app, ["view", str(tmp_path / "none.yaml")])
    assert r.exit_code == 2 and "none.yaml" in r.output


def test_motorcycle_grasps_the_cable_where_it_lies_and_holds_it_onto_the_route():
    # MOTORCYCLE's grippers close on the cable the backend observes, not on the
    # route's points, and carry it onto the route: both hold it when the slide begins
    from compiler.board.compile import compile_board_job

    job = jobs.load(ROOT / "examples" / "boards" / "52-board-motorcycle-clips.yaml")
    sim = SimBackend(job, seed=0)
    with sim:
        assert sim.cable_initial_work is not None
        program = compile_board_job(job, sim.cell, cable_xy=sim.cable_initial_work)
        kinds = [str(k) for k in program.segments.kind]
        assert kinds[:4] == ["approach", "grasp", "carry", "slide"]
        end = round(float(program.segments.t1[2]) * program.rate_hz)
        sim.place({a: program.q[a][0] for a in program.arms})
        for k in range(end + 1):
            fb = sim.step(
                Command(
                    tick=k,
                    t=float(program.t[k]),
                    q={a: program.q[a][k] for a in program.arms},
                    gripper={a: float(program.gripper[a][k]) for a in program.arms},
                )
            )
        assert fb.truth is not None
        assert fb.truth["holding"] == {"right": True, "left": True}


def test_the_switchgear_bench_routes_completely():
    bench = ROOT / "examples" / "01-bench.yaml"
    trial = simulate(jobs.load(bench), seed=2)
    assert trial.result.ok
    report = trial.report()
    assert report["completion_ratio"] == 1.0, report["fixtures"]
    assert report["completion_ratio_initial"] == 0.0
    assert report["execution_time_s"] <= 5.0 * len(report["fixtures"])
    assert report["tension"]["drops"] == 0
    assert report["plan_warnings"] == []  # every clamp in line with the cable's run
