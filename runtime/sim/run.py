"""One simulated trial: build the cell, observe the cable, compile, execute, score.

:func:`simulate` is what ``wireloom run JOB --backend sim`` does, and what the tests
and ``benchmarks/sim.py`` call:

1. build the scene with the cable in its seeded start state and let it settle;
2. compile the job against the cable the backend observes (CRAFT's grasp points come
   from it, not from the assumption that the cable already lies along the plan);
   a program given instead is run as it is;
3. put the arms at the program's start, stream it under supervision, with the
   cell's tension and tactile controllers in the loop where the program turns
   tension control on;
4. open the grippers, let the cable settle, and evaluate the start and the final
   cable states (:mod:`runtime.evaluate`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import cells
from compiler.jobs import BoardJob, PathJob
from compiler.program import Program
from runtime.control import TensionController, build_controllers
from runtime.controller import Controller
from runtime.evaluate import Evaluation, evaluate
from runtime.executor import RunResult, Stopped, execute
from runtime.sim.scene import Scene
from runtime.sim.tension import tension_report

__all__ = ["SimRun", "controllers_for", "routing_of", "simulate"]


def controllers_for(
    program: Program, cell: cells.Cell, cable_diameter_m: float
) -> list[Controller]:
    """The closed loops a program runs with, from the cell's ``controllers:``.

    None without a tension-controlled tick; otherwise per arm the grip-tension PID
    (for a cable of ``cable_diameter_m``) and the tactile centering.
    """
    if not np.any(program.tension_active):
        return []
    return build_controllers(cell, program, cable_diameter_m=cable_diameter_m)


def routing_of(job: BoardJob | PathJob, scene: Scene) -> list[tuple[int, int]]:
    """The entries the evaluator scores: ``(fixture id, sign)``, the anchor first.

    A board job's routing as written. A path job's fixtures in point order, the start
    point first; a corner or peg carries the side the cable turns round it (a left
    turn keeps it on the left: counter-clockwise, -1).
    """
    if isinstance(job, BoardJob):
        return [(e.fixture, e.sign) for e in job.routing]
    out = [(job.points[0].index, 0)]
    xyz = [p.xyz for p in job.points]
    for f in scene.fixtures:
        sign = 0
        if f.type == "peg":
            i = f.id
            a = xyz[max(i - 1, 0)][:2]
            b = xyz[i][:2]
            c = xyz[min(i + 1, len(xyz) - 1)][:2]
            u, v = b - a, c - b
            cross = float(u[0] * v[1] - u[1] * v[0])
            sign = -1 if cross > 0.0 else 1
        out.append((f.id, sign))
    return out


@dataclass(frozen=True)
class SimRun:
    """A simulated trial and its score.

    Attributes:
        job: the job's id.
        program: the program run.
        result: the executor's ``Finished`` or ``Stopped``.
        final: the evaluation of the settled final cable.
        initial: the evaluation of the start state.
        cable_initial: start nodes, work frame [m], (N, 3).
        cable_final: final nodes, work frame [m], (N, 3).
        sim_time_s: simulated time, settling included [s].
        wall_time_s: wall time of the whole trial [s].
        max_tension_N: the largest tension at the cable's fixed end [N].
        video: the video written, or ``None``.
        tension: the report's ``tension`` and ``wrench_estimate`` fields
            (:func:`runtime.sim.tension.tension_report`).
        warnings: a path job's plan warnings (:attr:`compiler.plan.Plan.warnings`):
            the fixtures the plan cannot put the cable into, and why.
    """

    job: str
    program: Program
    result: RunResult
    final: Evaluation
    initial: Evaluation
    cable_initial: np.ndarray
    cable_final: np.ndarray
    sim_time_s: float
    wall_time_s: float
    max_tension_N: float
    video: Path | None
    tension: dict[str, Any]
    warnings: tuple[str, ...] = ()

    def report(self) -> dict[str, Any]:
        """The run report's simulation fields (see the README)."""
        executed = int(np.count_nonzero(self.result.log.phase == 0))
        stopped = isinstance(self.result, Stopped)
        return {
            "job": self.job,
            "backend": "sim",
            "completion_ratio": round(self.final.completion_ratio, 6),
            "fixtures": [f.to_json() for f in self.final.fixtures],
            "execution_time_s": round(max(executed - 1, 0) / self.program.rate_hz, 6),
            "sim_time_s": round(self.sim_time_s, 6),
            "wall_time_s": round(self.wall_time_s, 6),
            "max_tension_N": round(self.max_tension_N, 6),
            "stopped_early": stopped,
            "stop_reason": (
                f"{self.result.reason}: {self.result.detail}"
                if isinstance(self.result, Stopped)
                else None
            ),
            "completion_ratio_initial": round(self.initial.completion_ratio, 6),
            **self.tension,
            "plan_warnings": list(self.warnings),
            "cable_final": np.round(self.cable_final, 6).tolist(),
            "cable_initial": np.round(self.cable_initial, 6).tolist(),
        }


def simulate(
    job: BoardJob | PathJob,
    cell: cells.Cell | None = None,
    *,
    seed: int = 0,
    program: Program | None = None,
    video: str | os.PathLike[str] | None = None,
    progress: Callable[[float, float], None] | None = None,
    controllers: bool = True,
) -> SimRun:
    """Run one trial of a job on its simulated cell.

    Args:
        job: the job (its scene, cable and routing).
        cell: its cell (loaded by name when ``None``).
        seed: the seed of the cable's start state.
        program: run this program instead of compiling the job against the
            observed cable.
        video: write an MP4 of the trial here.
        progress: called now and then with (simulated time, program duration) [s].
        controllers: run the cell's tension and tactile controllers where the
            program turns tension control on (:func:`controllers_for`).

    Raises:
        SimError: the scene cannot be built or the simulation diverged.
        PlanError, UnreachableError: the job cannot be compiled for the observed cable.
    """
    from runtime.backends.sim import SimBackend

    started = time.perf_counter()
    cell = cells.load(job.cell) if cell is None else cell
    sim = SimBackend(job, cell, seed=seed, video=video)
    with sim:
        observed = sim.cable_initial_work
        assert observed is not None
        warnings: list[str] = []  # a path job's plan warnings
        if program is None:
            if isinstance(job, BoardJob):
                from compiler.board.compile import compile_board_job

                program = compile_board_job(job, cell, cable_xy=observed)
            else:
                from compiler.pipeline import compile_job

                program = compile_job(job, cell, warnings=warnings)
        elif not isinstance(job, BoardJob):
            from compiler.plan import build_plan  # a program given: plan its job for them

            warnings += build_plan(job, cell).warnings
        sim.place({a: program.q[a][0] for a in program.arms})
        duration = float(program.t[-1])
        if progress is not None:
            sim.on_tick = lambda t: progress(min(t, duration), duration)
        loops = controllers_for(program, cell, job.cable.diameter_m) if controllers else []
        result = execute(program, sim, loops)
        sim.settle()
        final_cable = sim.cable_work()
        routing = routing_of(job, sim.scene)
        d = job.cable.diameter_m
        final = evaluate(final_cable, sim.scene.fixtures, routing, d)
        initial = evaluate(observed, sim.scene.fixtures, routing, d)
        written = sim.finish_video()
        tension = tension_report(
            program, sim.grip_log, [c for c in loops if isinstance(c, TensionController)]
        )
        run = SimRun(
            job=job.id,
            program=program,
            result=result,
            final=final,
            initial=initial,
            cable_initial=observed,
            cable_final=final_cable,
            sim_time_s=sim.sim_time_s,
            wall_time_s=time.perf_counter() - started,
            max_tension_N=sim.max_tension_N,
            video=written,
            tension=tension,
            warnings=tuple(warnings),
        )
    return run
