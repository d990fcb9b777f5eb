"""The summary of a run, as one JSON object (``wireloom run --report``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from compiler.program import Program
from runtime.executor import RunResult, Stopped

__all__ = ["run_report"]

_MOTIONS = (
    "grasp",
    "release",
    "move",
    "end",
    "approach",
    "retreat",
    "hold",
    "swap",
    "stop",
    "carry",
)
"""Segment kinds that only move or grasp; every other segment with a fixture routes the
cable at it (``fix``, ``cornerfix``, ``uclip``, ``unimanual``, ``connector``, ...)."""


def _number(value: float | None) -> float | None:
    """A JSON-safe number: ``None`` for a missing or non-finite value."""
    if value is None or not math.isfinite(value):
        return None
    return float(value)


def run_report(program: Program, result: RunResult, backend: str) -> dict[str, Any]:
    """What happened in a run, for people and for scripts.

    Returns:
        ``{"job", "cell", "backend", "status": "finished" | "stopped", "samples",
        "ticks", "completion", "segments": {"done", "total"}, "fixtures": {"done",
        "total"}, "sim_s", "wall_s", "realtime_factor", "late_ticks", "tolerance_rad",
        "tracking_error_rad": {arm: max}, "stop": null | {"reason", "tick", "t",
        "detail", "arm", "joint", "value", "limit", "method", "stop_s", "completed"}}``.
        ``completion`` is the fraction of the program's samples sent; a segment (a
        fixture's operation) is done when its last sample was sent.
    """
    log = result.log
    program_ticks = int(np.count_nonzero(log.phase == 0))
    t_done = (program_ticks - 1) / program.rate_hz if program_ticks else -math.inf
    seg = program.segments
    done = seg.t1 <= t_done + 0.5 / program.rate_hz
    routing = ~np.isin(seg.kind, _MOTIONS) & (seg.fixture >= 0)
    out: dict[str, Any] = {
        "job": program.job,
        "cell": program.cell,
        "backend": backend,
        "status": "finished" if result.ok else "stopped",
        "samples": program.samples,
        "ticks": result.ticks,
        "completion": program_ticks / program.samples,
        "segments": {"done": int(done.sum()), "total": len(seg)},
        "fixtures": {"done": int((done & routing).sum()), "total": int(routing.sum())},
        "sim_s": result.sim_s,
        "wall_s": result.wall_s,
        "realtime_factor": result.sim_s / result.wall_s if result.wall_s > 0 else None,
        "late_ticks": result.late_ticks,
        "tolerance_rad": result.tolerance_rad,
        "tracking_error_rad": {a: _number(e) for a, e in result.tracking_error_rad.items()},
        "stop": None,
    }
    if isinstance(result, Stopped):
        out["stop"] = {
            "reason": str(result.reason),
            "tick": result.tick,
            "t": result.t,
            "detail": result.detail,
            "arm": result.arm,
            "joint": result.joint,
            "value": _number(result.value),
            "limit": _number(result.limit),
            "method": result.stop_method,
            "stop_s": result.stop_s,
            "completed": result.completed,
        }
    return out
