"""Per-tick compute time of the 1 kHz controller stack (switchgear sec. IV).

One tick of the stack on the bench example's compiled program (``examples/01-bench``,
cell ``panda-switchgear``, the cell's ``controllers:`` parameters):

1. the wrench estimate of eq. 7 from q, qd and tau (pinocchio RNEA, the tool
   Jacobian, the damped SVD pseudo-inverse), qdd from the difference of qd over
   the window, with the window's mean torque;
2. its force along the sliding direction, through the cell's filter;
3. every 20th tick (50 Hz) the grip-tension PID;
4. at the tactile rate (100 Hz), half a period after the PID and the estimate's
   periodic SVD, the fit y = m x + n of a 5x5 taxel map and the vertical
   correction, and every tick the slewed offset as a joint offset by one damped
   least-squares IK step (as runtime.control.TactileController does);
5. a supervisor-style check of the commanded joints and opening: finite, within the
   position limits, the step within the velocity limits.

The inputs are made before timing (not timed): the program's joint stream, torques
of eq. 6 with a 3 N cable pulling the tool back against its motion plus seeded
measurement noise, and taxel maps of the model pad. Garbage collection is off while
timing, as in a real-time loop, and BLAS runs on one thread.

    python benchmarks/loop.py [--json] [--ticks N] [--filter moving_average|kalman]

``--json`` prints ``{"p50_us", "p99_us", "max_us"}``.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# a real-time loop is one thread: no BLAS thread pool for 6x7 matrices
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Inputs:
    program: Any
    arm: Any
    cfg: Any  # runtime.control.ControllerConfig
    rows: np.ndarray  # (T,) program ticks
    q: np.ndarray  # (T, n) measured [rad]
    qd: np.ndarray  # (T, n) measured [rad/s]
    tau: np.ndarray  # (T, n) measured [N m]
    dirs: np.ndarray  # (M, 3) sliding directions
    maps: np.ndarray  # (T, 5, 5) taxel maps


def prepare(ticks: int, seed: int = 0) -> Inputs:
    import pinocchio as pin

    import cells
    from compiler.jobs import load as load_job
    from compiler.kinematics.model import load_arms
    from compiler.pipeline import compile_job
    from controllers import TaxelArray, line_contacts
    from runtime.control import controller_config, sliding_directions

    cell = cells.load("panda-switchgear")
    program = compile_job(load_job(ROOT / "examples" / "01-bench.yaml"), cell)
    arm = load_arms(cell)["panda"]
    cfg = controller_config(cell)
    on = np.flatnonzero(program.tension_active)
    first = int(on[0])
    ticks = min(ticks, int(on[-1]) - first)
    rows = np.arange(first, first + ticks)
    rate = program.rate_hz
    q_all = program.q["panda"]
    qd_all = np.gradient(q_all, 1.0 / rate, axis=0)
    qdd_all = np.gradient(qd_all, 1.0 / rate, axis=0)
    dirs = sliding_directions(program.tool_plan["panda"])
    D = cfg.wrench.damping(arm.n)
    data = arm.new_data()
    rng = np.random.default_rng(seed)
    q = q_all[rows] + rng.normal(0.0, 1e-5, (ticks, arm.n))
    qd = qd_all[rows] + rng.normal(0.0, 1e-3, (ticks, arm.n))
    tau = np.empty((ticks, arm.n))
    for i, k in enumerate(rows):
        J = pin.computeFrameJacobian(
            arm.model, data, q_all[k], arm.tool_frame, pin.LOCAL_WORLD_ALIGNED
        )
        F = np.concatenate([-3.0 * dirs[k], np.zeros(3)])
        tau[i] = pin.rnea(arm.model, data, q_all[k], qd_all[k], qdd_all[k]) + D * qd_all[k]
        tau[i] -= J.T @ F
    tau += rng.normal(0.0, 0.05, tau.shape)
    pad = TaxelArray(cfg.pad)
    n_path = 0.0015 * np.sin(np.arange(ticks) / rate * 2.0 * np.pi)  # a wandering cable
    maps = np.array([pad.values(*line_contacts(0.05, n, 0.03, 61, 2.0)) for n in n_path])
    return Inputs(program, arm, cfg, rows, q, qd, tau, dirs, maps)


def run(inputs: Inputs, filter_kind: str | None) -> np.ndarray:
    import pinocchio as pin

    from controllers import (
        TensionPID,
        VerticalCorrection,
        WrenchEstimator,
        damped_solve_min,
        fit_line,
        make_filter,
    )

    c, arm, program = inputs.cfg, inputs.arm, inputs.program
    rows, q, qd, tau = inputs.rows, inputs.q, inputs.qd, inputs.tau
    dirs, maps = inputs.dirs, inputs.maps
    rate = float(program.rate_hz)
    spec = dict(c.filter)
    if filter_kind is not None and filter_kind != spec.get("kind"):
        spec = {"kind": filter_kind}
    est = WrenchEstimator(
        arm.model,
        arm.new_data(),
        arm.tool_frame,
        dataclasses.replace(c.wrench, rate_hz=rate),
    )
    filt = make_filter(spec, 1)
    divider = round(rate / c.tension.rate_hz)
    tactile_divider = round(rate / c.tactile_rate_hz)
    limits = c.opening.limits(0.004, 0.07)
    pid = TensionPID(c.tension, limits, 0.0035)
    pid.set_segment(3.0, True)
    corr = VerticalCorrection(c.correction)
    slew = c.correction.max_step_m / tactile_divider
    target = offset = 0.0
    fit_params = c.fit
    lim = arm.limits
    lo, hi = lim.position_lo, lim.position_hi
    vmax = lim.velocity / rate
    q_plan = program.q["panda"]
    dz = np.zeros(6)
    dq = np.zeros(arm.n)
    z = np.zeros(1)
    w = 0.0035
    p_w = c.wrench
    data = arm.new_data()
    frame = arm.tool_frame
    ref = pin.LOCAL_WORLD_ALIGNED
    out = np.empty(len(rows))
    q_prev = q_plan[rows[0]]
    near: bool | None = None
    gc.disable()
    try:
        for i, k in enumerate(rows):
            started = time.perf_counter_ns()
            F = est.step(q[i], qd[i], tau[i])  # switchgear eq. 7
            z[0] = -float(F[:3] @ dirs[k - est.delay_ticks])
            t_f = filt.step(z)[0]
            if i % divider == 0:
                w = pid.step(t_f)  # Fig. 10, 50 Hz
            if i % tactile_divider == tactile_divider // 2:  # the tactile rate, staggered
                target = corr.step(fit_line(maps[i], fit_params))  # eq. 8
            offset += min(max(target - offset, -slew), slew)
            if offset != 0.0:
                dz[2] = offset
                J = pin.computeFrameJacobian(arm.model, data, q_plan[k], frame, ref)  # (6, n)
                if near is False and i % p_w.svd_every != 3:  # as the controller does
                    dq = J.T @ np.linalg.solve(J @ J.T, dz)
                else:
                    dq, s_min = damped_solve_min(J, dz, p_w.singular_threshold, p_w.max_damping)
                    near = s_min <= 2.0 * p_w.singular_threshold
            q_cmd = q_plan[k] + dq
            ok = (
                bool(np.isfinite(q_cmd).all())
                and bool(np.all((q_cmd >= lo) & (q_cmd <= hi)))
                and bool(np.all(np.abs(q_cmd - q_prev) <= vmax))
                and limits.min_m <= w <= limits.max_m
            )
            q_prev = q_cmd
            out[i] = (time.perf_counter_ns() - started) / 1000.0
            if not ok:
                raise RuntimeError(f"tick {k}: the supervisor check failed")
    finally:
        gc.enable()
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--ticks", type=int, default=5000, help="ticks to time (default 5000)")
    parser.add_argument(
        "--filter", choices=["moving_average", "kalman"], default=None, help="override the cell's"
    )
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    inputs = prepare(args.ticks)
    run(inputs, args.filter)  # warm-up: imports, caches
    us = run(inputs, args.filter)
    figures = {
        "p50_us": round(float(np.percentile(us, 50)), 1),
        "p99_us": round(float(np.percentile(us, 99)), 1),
        "max_us": round(float(us.max()), 1),
    }
    if args.json:
        print(json.dumps(figures))
    else:
        print(
            f"{len(us)} ticks: p50 {figures['p50_us']} us, p99 {figures['p99_us']} us, "
            f"max {figures['max_us']} us (goal: p99 <= 200 us)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
