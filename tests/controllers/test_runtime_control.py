"""The controllers in the executor (runtime.control): the cell's section, the adapters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import cells
from compiler.jobs import load as load_job
from compiler.pipeline import compile_job
from compiler.program import Program
from controllers import TactileParams, TaxelArray, line_contacts
from runtime.backends import open_backends
from runtime.backends.base import Feedback
from runtime.backends.kinematic import KinematicBackend
from runtime.control import (
    TactileController,
    TensionController,
    build_controllers,
    controller_config,
    sliding_directions,
)
from runtime.controller import Controller
from runtime.executor import Finished, execute

ROOT = Path(__file__).parents[2]
CELL = cells.load("panda-switchgear")
CELL_YAML = (cells.CELLS_DIR / "panda-switchgear" / "cell.yaml").read_text()


@pytest.fixture(autouse=True)
def no_backend_left_open():
    yield
    left = open_backends()
    for backend in left:
        backend.close()
    assert not left, f"test left backends open: {left}"


@pytest.fixture(scope="module")
def bench() -> Program:
    return compile_job(load_job(ROOT / "examples" / "01-bench.yaml"))


def test_the_cells_controllers_section_loads():
    cfg = controller_config(CELL)
    section = CELL.section("controllers")
    assert cfg.tension.rate_hz == 50.0
    assert cfg.tension.kp_m_N == section["tension"]["kp_m_N"]
    assert cfg.tension.anti_windup == "conditional"
    assert cfg.filter["kind"] == "moving_average" and cfg.filter["window"] == 20
    assert cfg.wrench.damping_Nms_rad.tolist() == [0.003] * 7
    assert cfg.pad.rows == cfg.pad.cols == 5
    assert cfg.fit.pitch_m == cfg.pad.pitch_m and cfg.fit.kernel_std_m == cfg.pad.kernel_std_m
    assert cfg.tactile_rate_hz == 100.0
    assert cfg.correction.max_offset_m == 0.005


def test_a_cell_without_the_section_gets_the_defaults():
    cfg = controller_config(cells.load("yumi-nist"))
    assert cfg.tension.rate_hz == 50.0 and cfg.filter == {"kind": "moving_average"}


def cell_with(tmp_path: Path, old: str, new: str) -> cells.Cell:
    assert old in CELL_YAML
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "cell.yaml").write_text(CELL_YAML.replace(old, new))
    return cells.load("c", root=tmp_path)


@pytest.mark.parametrize(
    ("old", "new", "field", "message"),
    [
        ("    kp_m_N: 3.0e-4", "    kp: 3.0e-4", "controllers.tension.kp", "unknown parameter"),
        ("    window: 20", "    window: 0", "controllers.filter.window", "must be an integer"),
        ("    kind: moving_average", "    kind: median", "controllers.filter.kind", "known:"),
        ("  tactile:", "  tactle:", "controllers.tactle", "known: wrench, filter"),
        ("    rate_hz: 100.0", "    rate_hz: -1", "controllers.tactile.rate_hz", "> 0"),
        ("sign: 1}", "sign: 2}", "controllers.tactile.correction.sign", "must be 1 or -1"),
    ],
)
def test_bad_controller_sections_name_the_field(tmp_path, old, new, field, message):
    cell = cell_with(tmp_path, old, new)
    with pytest.raises(cells.CellError, match=message) as info:
        controller_config(cell)
    assert info.value.field == field
    assert str(info.value).startswith("cell c: controllers.")


def test_motion_parameters_still_load_with_the_section():
    from compiler.pipeline import motion_params

    assert motion_params(CELL).tension_setpoint_N == 3.0


def test_sliding_directions_hold_through_stops():
    p = np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 0, 0], [2, 0, 0], [2, 1, 0]])
    d = sliding_directions(p.astype(float))
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert d[0].tolist() == [1.0, 0.0, 0.0]  # before any motion: the first direction
    assert d[4].tolist() == [1.0, 0.0, 0.0]  # standing still: the last direction
    assert sliding_directions(np.zeros((4, 3))).tolist() == [[0.0] * 3] * 4


def synthetic_feedback(program: Program, k: int, tau: np.ndarray, qd: np.ndarray) -> Feedback:
    arm = program.arms[0]
    return Feedback(
        tick=k - 1,
        timestamp=k / program.rate_hz,
        q={arm: program.q[arm][k]},
        qd={arm: qd},
        tau={arm: tau},
        gripper_width={arm: float(program.gripper[arm][k])},
        gripper_force={arm: 0.0},
    )


def torques_with_tension(program: Program, tension_N: float, ticks: range):
    """Joint torques of eq. 6 along the program with the cable pulling the tool back
    against its planned motion with ``tension_N``: tau = M qdd + C qd + D qd + g - J^T F."""
    from compiler.kinematics.model import load_arms

    arm = load_arms(CELL)[program.arms[0]]
    model, data = arm.model, arm.new_data()
    D = controller_config(CELL).wrench.damping(arm.n)
    q_all = program.q[arm.name]
    qd_all = np.gradient(q_all, 1.0 / program.rate_hz, axis=0)
    qdd_all = np.gradient(qd_all, 1.0 / program.rate_hz, axis=0)
    dirs = sliding_directions(program.tool_plan[arm.name])
    for k in ticks:
        q, qd, qdd = q_all[k], qd_all[k], qdd_all[k]
        J = pin.computeFrameJacobian(model, data, q, arm.tool_frame, pin.LOCAL_WORLD_ALIGNED)
        F = np.concatenate([-tension_N * dirs[k], np.zeros(3)])
        tau = pin.rnea(model, data, q, qd, qdd) + D * qd - J.T @ F
        yield k, qd, tau


def test_tension_controller_estimates_the_tension_and_opens_when_it_is_too_high(bench):
    ctrl = TensionController(CELL, "panda", bench)
    assert isinstance(ctrl, Controller)
    assert ctrl.rate_hz == 1000.0 and ctrl.pid_divider == 20
    assert ctrl.cable_diameter_m == pytest.approx(0.004)
    on = np.flatnonzero(bench.tension_active)
    start = int(on[0])
    # the first stretch of sliding (tension control is on while the tool slides)
    end = start + int(np.argmin(bench.tension_active[start:]))
    assert end - start > 500
    ticks = range(start - 50, min(end, start + 1500))
    offsets = []
    for k, qd, tau in torques_with_tension(bench, 5.0, ticks):
        out = ctrl.step(synthetic_feedback(bench, k, tau, qd), float(bench.t[k]))
        offsets.append(out.gripper_offset_m["panda"])
    trace = ctrl.trace()
    assert len(trace["t"]) == len(ticks)
    assert np.all(np.array(offsets[:50]) == 0.0), "no offset before tension control is on"
    # the filtered estimate along the sliding direction, after the filter's window
    settled = trace["tension_filtered_N"][50 + 100 :]
    assert np.max(np.abs(settled - 5.0)) < 0.3, np.max(np.abs(settled - 5.0))
    # 5 N > the 3 N set-point: the fingers open, never beyond the opening limit
    w = trace["opening_m"][50:]
    assert w[-1] > bench.gripper["panda"][start]
    assert np.all(w <= ctrl.limits.max_m + 1e-12) and np.all(w >= ctrl.limits.min_m - 1e-12)
    ctrl.reset()
    assert len(ctrl.trace()["t"]) == 0


def test_tension_controller_holds_on_stale_feedback(bench):
    ctrl = TensionController(CELL, "panda", bench, record=False)
    arm = bench.arms[0]
    n = len(bench.joints[arm])
    fb = synthetic_feedback(bench, 1, np.ones(n), np.zeros(n))
    ctrl.step(fb, 0.001)
    first = ctrl.wrench_N.copy()
    ctrl.step(fb, 0.002)  # the same answer again: not a new sample
    np.testing.assert_array_equal(ctrl.wrench_N, first)


def test_tactile_controller_centres_the_cable(bench):
    """The cable sits 2 mm above the pad's centre when the offset is 0; each offset dz
    moves it dz down on the pad. The offset converges to 2 mm, and the joint offset
    moves the tool straight up by it (forward kinematics, within 20 um)."""
    cfg = controller_config(CELL)
    pad = TaxelArray(TactileParams(**{**vars(cfg.pad), "noise_std": 0.0}))
    ctrl: TactileController

    def read(feedback: Feedback, arm: str) -> np.ndarray:
        n = 0.002 - ctrl.offset_m
        return pad.values(*line_contacts(0.05, n, 0.03, 121, 2.0))

    ctrl = TactileController(CELL, "panda", bench, read_taxels=read)
    on = np.flatnonzero(bench.tension_active)
    k = int(on[0]) + 100
    arm = bench.arms[0]
    n = len(bench.joints[arm])
    fb = synthetic_feedback(bench, k, np.zeros(n), np.zeros(n))
    assert ctrl.rate_hz == 1000.0 and ctrl.fit_divider == 10
    offsets = []
    for _ in range(600):
        out = ctrl.step(fb, float(bench.t[k]))
        offsets.append(ctrl.offset_m)
    # slewed: at most max_step_m per fit, spread over the ticks between fits
    step = cfg.correction.max_step_m / ctrl.fit_divider
    assert np.all(np.abs(np.diff([0.0, *offsets])) <= step + 1e-15)
    assert ctrl.fit.kind == "line"
    assert ctrl.offset_m == pytest.approx(0.002, abs=cfg.correction.deadband_m + 1e-6)
    from compiler.kinematics.model import load_arms

    model = load_arms(CELL)[arm]
    q = bench.q[arm][k]
    dp = model.fk(q + out.joint_offset_rad[arm])[:3, 3] - model.fk(q)[:3, 3]
    np.testing.assert_allclose(dp, [0.0, 0.0, ctrl.offset_m], atol=2e-5)
    # outside tension control the offset returns to 0 at the rate limit
    idle = synthetic_feedback(bench, 5, np.zeros(n), np.zeros(n))
    for _ in range(200):
        out = ctrl.step(idle, float(bench.t[5]))
    assert ctrl.offset_m == 0.0 and np.all(out.joint_offset_rad[arm] == 0.0)


def test_no_taxels_means_no_correction(bench):
    ctrl = TactileController(CELL, "panda", bench)  # this feedback has no taxel maps
    k = int(np.flatnonzero(bench.tension_active)[0])
    n = len(bench.joints["panda"])
    out = ctrl.step(synthetic_feedback(bench, k, np.zeros(n), np.zeros(n)), float(bench.t[k]))
    assert ctrl.fit.kind == "none" and np.all(out.joint_offset_rad["panda"] == 0.0)


def test_the_bench_runs_to_the_end_with_the_controllers(bench):
    """On the kinematic backend (no torques, no taxels) the loop stays within its limits."""
    controllers = build_controllers(CELL, bench)
    assert [type(c).__name__ for c in controllers] == ["TensionController", "TactileController"]
    result = execute(bench, KinematicBackend(), controllers)
    assert isinstance(result, Finished), result
    tension = controllers[0]
    assert isinstance(tension, TensionController)
    offset = result.log.gripper_offset["panda"]
    w = bench.gripper["panda"][: len(offset)] + offset
    active = bench.tension_active[: len(offset)]
    assert np.all(w[active] <= tension.limits.max_m + 1e-12)
    assert np.all(w[active] >= tension.limits.min_m - 1e-12)
    assert np.all(offset[~active] == 0.0)
