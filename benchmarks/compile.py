"""Compile speed and time optimality of every example job.

For each example: compile wall time (load, plan, IK, time parameterization and
verification; the least of five compiles, as the machine is shared) against the
program's duration (``speedup`` = duration_s / compile_s), and the duration of the
timed motion against the time-optimal velocity/acceleration-limited duration of the
same joint path with the same exact stops, computed with TOPP-RA on a converged grid
(``optimality_ratio``; the gripper's grasp and release holds are not part of the
path and are left out of it; board jobs: the sum over the program's timed steps,
each step's joint path with both moving arms side by side). The reference has the
program's own constraints beyond the joint limits: the cap on the path speed from
the tools' top speeds, and, where a gripper holds the cable, the joint limits at the
cell's ``cable_margin`` pace.

The reference has no jerk limit; the program's timing meets it by filtering each
rest-to-rest segment's profile with a moving average of length T = max_j(a_j / j_j),
which adds exactly T to the segment (compiler/kinematics/timing.py). ``rests`` counts
those segments and ``optimality_less_ramps`` is the ratio with ``rests`` x T taken off
the motion: what is left is the profile's own excess over TOPP-RA (the holds at the
rests, the ticks, the planning margin, the blends).

    python benchmarks/compile.py [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(path: Path, repeats: int = 5) -> dict[str, object]:
    import cells
    from compiler import jobs
    from compiler.kinematics.timing import filter_length, toppra_duration
    from compiler.pipeline import (
        build_motion,
        cell_checks,
        compile_job,
        motion_params,
        timed_within_speed,
    )
    from compiler.verify import verify

    best = float("inf")
    program = None
    for _ in range(repeats):
        started = time.perf_counter()
        job = jobs.load(path)
        cell = cells.load(job.cell)
        program = compile_job(job, cell)
        limits, fk = cell_checks(cell)
        report = verify(program, limits, fk)
        best = min(best, time.perf_counter() - started)
        assert report.ok, report.to_json()
    assert program is not None
    job = jobs.load(path)
    cell = cells.load(job.cell)
    motion = build_motion(job, cell)
    params = motion_params(cell)
    stream, cap = timed_within_speed(
        motion.q_path,
        motion.arm.limits,
        params,
        [(motion.arm, params.top_speed(holding=True))],
        stops=motion.stops,
        tolerance=motion.tolerance_rad,
        holding=True,
    )
    # the gripper holds the cable all along: the pace planned at is cable_margin's
    reference = toppra_duration(
        motion.q_path,
        motion.arm.limits.scaled(params.planned_margin(holding=True) / params.margin),
        stops=motion.stops,
        tolerance=motion.tolerance_rad,
        speed_cap=cap,
    )
    rests = len(motion.stops) + 1
    ramps = rests * filter_length(motion.arm.limits)
    return {
        "job": program.job,
        "duration_s": round(program.duration_s, 4),
        "motion_s": round(stream.duration_s, 4),
        "compile_s": round(best, 4),
        "speedup": round(program.duration_s / best, 1),
        "optimality_ratio": round(stream.duration_s / reference, 4),
        "rests": rests,
        "optimality_less_ramps": round((stream.duration_s - ramps) / reference, 4),
    }


def measure_board(path: Path, repeats: int = 5) -> dict[str, object]:
    import cells
    from compiler import jobs
    from compiler.board.compile import compile_board_job
    from compiler.pipeline import cell_checks
    from compiler.verify import verify

    best = float("inf")
    program = None
    for _ in range(repeats):
        started = time.perf_counter()
        job = jobs.load(path)
        cell = cells.load(job.cell)
        program = compile_board_job(job, cell)
        limits, fk = cell_checks(cell)
        report = verify(program, limits, fk)
        best = min(best, time.perf_counter() - started)
        assert report.ok, report.to_json()
    assert program is not None
    from compiler.kinematics.timing import filter_length, toppra_duration

    # each timed step's joint path (both arms side by side in a bimanual step) against
    # TOPP-RA on the same path with the same stops (its sharp corners) at the full
    # limits; the grippers' holds are left out
    motions: list = []
    compile_board_job(jobs.load(path), cells.load(program.cell), motions=motions)
    motion_s = sum(m[2] for m in motions)
    reference = sum(
        toppra_duration(q, lim, stops=stops, tolerance=tol, speed_cap=cap)
        for q, lim, _, tol, cap, stops in motions
    )
    rests = sum(len(m[5]) + 1 for m in motions)
    ramps = sum((len(m[5]) + 1) * filter_length(m[1]) for m in motions)
    return {
        "job": program.job,
        "duration_s": round(program.duration_s, 4),
        "motion_s": round(motion_s, 4),
        "compile_s": round(best, 4),
        "speedup": round(program.duration_s / best, 1),
        "optimality_ratio": round(motion_s / reference, 4),
        "rests": rests,
        "optimality_less_ramps": round((motion_s - ramps) / reference, 4),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    rows = [measure(p) for p in sorted((ROOT / "examples").glob("*.yaml"))]
    rows += [measure_board(p) for p in sorted((ROOT / "examples" / "boards").glob("*.yaml"))]
    if args.json:
        print(json.dumps({"jobs": rows}))
    else:
        for row in rows:
            ratio = row["optimality_ratio"]
            shown = "n/a" if ratio is None else f"{float(ratio):.3f}"  # type: ignore[arg-type]
            print(
                f"{row['job']:>14}: {row['duration_s']:7.3f} s program, compiled in "
                f"{float(row['compile_s']) * 1000:6.1f} ms, speedup {row['speedup']:7.1f}, "  # type: ignore[arg-type]
                f"optimality {shown} ({row['optimality_less_ramps']:.3f} less the jerk "
                f"filter's ramps at {row['rests']} rests)"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
