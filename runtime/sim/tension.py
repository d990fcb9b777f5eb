"""How well a simulated run held the cable's tension.

The report's ``tension`` and ``wrench_estimate`` fields. The true tension at a
gripper is the cable's pull on it along the cable, from the simulator's contact
forces between the cable and the pads: ``T = F . u``, with ``u`` the direction the
cable leaves the gripper in towards its anchor (the sim backend's ``cable_dir``).
Where the tool turns a corner the cable does not run along the motion, and the pull
against the sliding direction, ``-F . d`` with ``d`` the planned tool motion's
direction (:func:`runtime.control.sliding_directions`), is less than the tension; it
is what the wrench estimate measures (the paper's controller input), so the
estimate's error is taken against that. Both are taken over a short trailing window
(:data:`TRUTH_WINDOW_S`, a load cell's bandwidth), because a cable sliding between
pads sticks and slips vertex by vertex at the simulator's step. A log without the
cable's direction (three entries a row) takes the pull against the sliding
direction for the tension too.

The tension figures count only the ticks where the program turns tension control
on. Drops count in every run, controlled or not (a board program never controls
tension): the cable has left a gripper when it has held it and then, while the
program has that gripper closed, touches neither finger for :data:`DROP_S` in a row.
``at_widest_opening`` and ``at_narrowest_opening`` are the fractions of the
controlled ticks at which the PID's opening sat at an end of its range: at the
widest it cannot loosen the grip further, so a tension still above the set-point
there is not the controller's to remove.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from compiler.program import Program
from runtime.control import TensionController, sliding_directions

__all__ = ["DROP_S", "TRUTH_WINDOW_S", "tension_report"]

TRUTH_WINDOW_S = 0.02
"""The trailing window over which the true tension is averaged [s]."""

DROP_S = 0.03
"""A gripper closed on the cable that has not touched it for this long dropped it [s]."""

GripLog = Sequence[tuple[Any, ...]]
"""Per tick: ``(tick, force on each gripper [N], whether it holds the cable[, the
cable's direction towards its anchor at each gripper])``, world (base) axes."""


def _trailing_mean(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or x.size == 0:
        return x
    c = np.concatenate([[0.0], np.cumsum(x)])
    k = np.arange(1, x.size + 1)
    lo = np.maximum(k - n, 0)
    return np.asarray((c[k] - c[lo]) / (k - lo))


def _drops(holding: np.ndarray, closed: np.ndarray, n: int) -> int:
    """Times a held cable is lost for ``n`` ticks in a row while the gripper is ``closed``."""
    drops = 0
    held = False
    missing = 0
    for h, c in zip(holding, closed, strict=True):
        if h:
            held, missing = True, 0
            continue
        missing += 1
        if held and c and missing == n:
            drops += 1
            held = False
    return drops


def _arm_drops(program: Program, rows: GripLog, ticks: np.ndarray, arm: str) -> int:
    """One arm's drops over the logged ticks.

    They count wherever the program has the fingers closed on the cable (its
    narrowest commanded opening), not only in the tension-controlled time: a cable
    lost in a Fix's arc, or by a board's leader, is lost too.
    """
    holding = np.array([bool(r[2].get(arm, False)) for r in rows], dtype=bool)
    opening = np.asarray(program.gripper[arm], dtype=float)
    closed = opening[ticks] <= float(opening.min()) + 1e-6
    return _drops(holding, closed, round(DROP_S * program.rate_hz))


def _share(ends: list[np.ndarray], end: int) -> float | None:
    """The fraction of the PID's controlled ticks at one end of its range, or ``None``."""
    every = np.concatenate(ends) if ends else np.zeros(0, dtype=int)
    return round(float(np.mean(every == end)), 6) if every.size else None


def tension_report(
    program: Program,
    grip_log: GripLog,
    controllers: Sequence[TensionController],
) -> dict[str, Any]:
    """The ``tension`` and ``wrench_estimate`` fields of a simulated run's report.

    Args:
        program: the program run.
        grip_log: per command tick, each gripper's force from the cable (world =
            base axes) [N], whether it holds the cable and, optionally, the cable's
            direction at it towards its anchor (the sim backend's ``grip_log``).
        controllers: the tension controllers that ran (their traces give the
            filtered estimate); none: the tension was not controlled.

    Returns:
        ``{"tension": {"setpoint_N", "rms_error_N", "within_20pct", "drops",
        "controlled_s", "at_widest_opening", "at_narrowest_opening"},
        "wrench_estimate": {"rms_error_N"}}``; the figures are ``None`` when the
        program has no tension-controlled tick (the opening's, when the controllers
        keep no opening trace), the drops counted all the same.
    """
    samples = program.samples
    rows = [r for r in grip_log if 0 <= r[0] < samples]  # the program's ticks, not the stop's
    ticks = np.array([r[0] for r in rows], dtype=int)
    on = np.asarray(program.tension_active, dtype=bool)[ticks]
    drops = sum(_arm_drops(program, rows, ticks, arm) for arm in program.arms)
    if not on.any() or not controllers:
        return {
            "tension": {
                "setpoint_N": None,
                "rms_error_N": None,
                "within_20pct": None,
                "drops": drops,
                "controlled_s": 0.0,
                "at_widest_opening": None,
                "at_narrowest_opening": None,
            },
            "wrench_estimate": {"rms_error_N": None},
        }
    window = max(1, round(TRUTH_WINDOW_S * program.rate_hz))
    errors: list[np.ndarray] = []
    estimate_errors: list[np.ndarray] = []
    setpoints: list[np.ndarray] = []
    ends: list[np.ndarray] = []  # per controlled PID tick: -1 narrowest, 1 widest, 0 between
    for ctrl in controllers:
        arm = ctrl.arm
        dirs = sliding_directions(program.tool_plan[arm])[ticks]
        force = np.array([np.asarray(r[1][arm], dtype=float) for r in rows])
        truth = _trailing_mean(-np.einsum("ij,ij->i", force, dirs), window)
        tension = truth
        if all(len(r) > 3 and arm in r[3] for r in rows):
            along = np.array([np.asarray(r[3][arm], dtype=float) for r in rows])
            tension = _trailing_mean(np.einsum("ij,ij->i", force, along), window)
        sp = np.asarray(program.tension_setpoint_N, dtype=float)[ticks]
        errors.append((tension - sp)[on])
        setpoints.append(sp[on])
        trace = ctrl.trace()
        limits = getattr(ctrl, "limits", None)
        if limits is not None and "opening_m" in trace and trace["t"].size:
            w = trace["opening_m"][trace["active"]]
            ends.append(
                np.where(w >= limits.max_m - 1e-9, 1, np.where(w <= limits.min_m + 1e-9, -1, 0))
            )
        if trace["t"].size:
            k = np.clip(np.round(trace["t"] * program.rate_hz).astype(int), 0, samples - 1)
            estimate = np.full(samples, np.nan)
            estimate[k] = trace["tension_filtered_N"]
            e = estimate[ticks] - truth
            estimate_errors.append(e[on & np.isfinite(e)])
    err = np.concatenate(errors)
    sp_all = np.concatenate(setpoints)
    within = np.abs(err) <= 0.2 * np.abs(sp_all)
    est = np.concatenate(estimate_errors) if estimate_errors else np.zeros(0)
    return {
        "tension": {
            "setpoint_N": round(float(np.mean(sp_all)), 6),
            "rms_error_N": round(float(np.sqrt(np.mean(err**2))), 6),
            "within_20pct": round(float(np.mean(within)), 6),
            "drops": int(drops),
            "controlled_s": round(float(np.count_nonzero(on)) / program.rate_hz, 6),
            "at_widest_opening": _share(ends, 1),
            "at_narrowest_opening": _share(ends, -1),
        },
        "wrench_estimate": {
            "rms_error_N": round(float(np.sqrt(np.mean(est**2))), 6) if est.size else None
        },
    }
