"""Simulated trials of every example: completion ratio, execution time, real-time factor.

    python benchmarks/sim.py [--json] [--seeds N] [--first-seed S] [--jobs J] [--only NAME ...]

Each example is compiled against its observed start cable, run on the ``sim`` backend
and scored (runtime.sim.run.simulate), for seeds S..S+N-1. Per example it prints the
mean completion ratio with its spread over the seeds (the standard error of the mean,
and the least and the most of one trial), the execution time per fixture, the
real-time factor of the whole trial (simulated time / wall time, scene building and
compiling included), the drops per trial, and for each fixture of the routing the
share of trials that routed it with the reasons of the misses; then the means per
board tier and for the switchgear (path) examples. The goals (issue "Cell runtime and
MuJoCo simulation"): completion >= 0.95, <= 5 s of execution per fixture, real-time
factor >= 1 for the YuMi board scene with a 2 m cable.

Examples whose programs control the grip's tension (the switchgear jobs) also give the
report's tension figures over their trials: the share of the controlled time within
20 % of the set-point (mean and least), the rms tension error (mean and most) and the
wrench estimate's rms error (mean and most). Their goals (issue "Controllers in the
loop"): ``within_20pct`` >= 0.9, no drop, estimate error <= 0.3 N.

A trial is chaotic: a change that moves one example's mean by less than about two
standard errors is not told apart from a change of seeds. ``--jobs`` runs trials in
that many processes (each trial is deterministic, so the figures do not change, but
the real-time factors of trials that share the machine are lower).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from compiler import jobs  # noqa: E402
from compiler.board.difficulty import difficulty  # noqa: E402
from compiler.errors import WireloomError  # noqa: E402
from runtime.sim.run import simulate  # noqa: E402


def examples() -> list[Path]:
    return sorted((ROOT / "examples").glob("*.yaml")) + sorted(
        (ROOT / "examples" / "boards").glob("*.yaml")
    )


def group_of(job: jobs.BoardJob | jobs.PathJob) -> str:
    """``tierN`` for a board job (CRAFT eq. 8), ``switchgear`` for a path job."""
    if isinstance(job, jobs.BoardJob):
        return f"tier{difficulty(job).tier}"
    return "switchgear"


def trial(path: Path, seed: int) -> dict[str, Any]:
    """One trial's figures, or its error (a plan or simulation error, as text)."""
    started = time.perf_counter()
    try:
        rep = simulate(jobs.load(path), seed=seed).report()
    except WireloomError as exc:
        return {"seed": seed, "error": str(exc)}
    wall = time.perf_counter() - started
    return {
        "seed": seed,
        "completion_ratio": rep["completion_ratio"],
        "execution_s_per_fixture": rep["execution_time_s"] / max(len(rep["fixtures"]), 1),
        "realtime_factor": rep["sim_time_s"] / wall,
        "drops": rep["tension"]["drops"],
        # None where the program never controls the tension (board jobs)
        "within_20pct": rep["tension"]["within_20pct"],
        "tension_rms_N": rep["tension"]["rms_error_N"],
        "estimate_rms_N": rep["wrench_estimate"]["rms_error_N"],
        "stopped_early": rep["stopped_early"],
        "fixtures": [
            {"id": f["id"], "type": f["type"], "routed": f["routed"], "reason": f["reason"]}
            for f in rep["fixtures"]
        ],
    }


def _reason(text: str) -> str:
    """A miss's reason without its figures (``"not in the channel"``)."""
    return re.sub(r"\s*\(.*?\)", "", text).strip()


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _stderr(values: Sequence[float]) -> float | None:
    """The standard error of the mean; ``None`` below two values."""
    if len(values) < 2:
        return None
    return float(np.std(values, ddof=1) / math.sqrt(len(values)))


def _figures(done: Sequence[dict[str, Any]], key: str) -> list[float]:
    """A tension figure of the trials that have it (a trial without control has None)."""
    return [float(t[key]) for t in done if t.get(key) is not None]


def tension_of(done: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """The tension figures over the trials, or ``None`` where no trial controlled it.

    ``within_20pct`` and ``tension_rms_N`` as the mean and the worst trial's
    (``within_20pct_min``, ``tension_rms_max_N``), ``estimate_rms_N`` likewise, and the
    drops of all the trials together.
    """
    within = _figures(done, "within_20pct")
    if not within:
        return None
    rms = _figures(done, "tension_rms_N")
    est = _figures(done, "estimate_rms_N")
    return {
        "trials": len(within),
        "within_20pct": _mean(within),
        "within_20pct_min": min(within),
        "tension_rms_N": _mean(rms),
        "tension_rms_max_N": max(rms) if rms else None,
        "estimate_rms_N": _mean(est),
        "estimate_rms_max_N": max(est) if est else None,
        "drops": sum(int(t["drops"]) for t in done if t.get("within_20pct") is not None),
    }


def summarize(
    example: str, job: str, group: str, trials: Sequence[dict[str, Any]]
) -> dict[str, Any]:
    """One example's row: means over its trials, the spread, per-fixture shares, tension."""
    done = [t for t in trials if "error" not in t]
    errors = [f"seed {t['seed']}: {t['error']}" for t in trials if "error" in t]
    ratios = [float(t["completion_ratio"]) for t in done]
    fixtures: dict[int, dict[str, Any]] = {}
    for t in done:
        for f in t["fixtures"]:
            row = fixtures.setdefault(
                f["id"], {"id": f["id"], "type": f["type"], "routed": 0, "misses": Counter()}
            )
            if f["routed"]:
                row["routed"] += 1
            else:
                row["misses"][_reason(f["reason"])] += 1
    return {
        "example": example,
        "job": job,
        "group": group,
        "trials": len(done),
        "completion_ratio": _mean(ratios),
        "completion_stderr": _stderr(ratios),
        "completion_min": min(ratios) if ratios else None,
        "completion_max": max(ratios) if ratios else None,
        "execution_s_per_fixture": _mean([t["execution_s_per_fixture"] for t in done]),
        "realtime_factor": _mean([t["realtime_factor"] for t in done]),
        "drops_per_trial": _mean([float(t["drops"]) for t in done]),
        "stopped_early": sum(bool(t["stopped_early"]) for t in done),
        "tension": tension_of(done),
        "fixtures": [
            {
                "id": r["id"],
                "type": r["type"],
                "routed_share": r["routed"] / len(done),
                "misses": dict(r["misses"].most_common()),
            }
            for r in fixtures.values()
        ],
        "errors": errors,
    }


def groups_of(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, float | None]]:
    """Per group: the mean of its examples' means, and that mean's standard error."""
    out: dict[str, dict[str, float | None]] = {}
    for g in sorted({r["group"] for r in rows}):
        sel = [r for r in rows if r["group"] == g and r["completion_ratio"] is not None]
        errs = [r["completion_stderr"] for r in sel]
        out[g] = {
            "completion_ratio": _mean([r["completion_ratio"] for r in sel]),
            # the examples' trials are independent: the variances of their means add
            "completion_stderr": (
                math.sqrt(sum(e * e for e in errs)) / len(sel)
                if sel and all(e is not None for e in errs)
                else None
            ),
            "execution_s_per_fixture": _mean([r["execution_s_per_fixture"] for r in sel]),
        }
        held = [r["tension"] for r in sel if r.get("tension") is not None]
        if held:
            out[g].update(
                {
                    "within_20pct": _mean([t["within_20pct"] for t in held]),
                    "within_20pct_min": min(t["within_20pct_min"] for t in held),
                    "drops": sum(t["drops"] for t in held),
                    "estimate_rms_max_N": max(
                        (
                            t["estimate_rms_max_N"]
                            for t in held
                            if t["estimate_rms_max_N"] is not None
                        ),
                        default=None,
                    ),
                }
            )
    return out


def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _print_row(r: dict[str, Any]) -> None:
    print(
        f"{r['example']:<32} {r['group']:<10} completion {_fmt(r['completion_ratio'])} "
        f"+- {_fmt(r['completion_stderr'])} ({_fmt(r['completion_min'])}-"
        f"{_fmt(r['completion_max'])}), {_fmt(r['execution_s_per_fixture'], 1)} s/fixture, "
        f"rtf {_fmt(r['realtime_factor'])}, {_fmt(r['drops_per_trial'], 1)} drops/trial"
        + (f", {r['stopped_early']} stopped early" if r["stopped_early"] else "")
        + (f"  errors: {r['errors']}" if r["errors"] else ""),
        flush=True,
    )
    t = r.get("tension")
    if t is not None:
        print(
            f"    tension within 20 % {_fmt(t['within_20pct'])} (least "
            f"{_fmt(t['within_20pct_min'])}), rms error {_fmt(t['tension_rms_N'])} N (most "
            f"{_fmt(t['tension_rms_max_N'])}), {t['drops']} drops in {t['trials']} trials; "
            f"estimate error {_fmt(t['estimate_rms_N'], 3)} N (most "
            f"{_fmt(t['estimate_rms_max_N'], 3)})"
        )
    for f in r["fixtures"]:
        misses = ", ".join(f"{k} x{v}" for k, v in f["misses"].items())
        print(
            f"    {f['type']:<9} {f['id']:>3}: routed {_fmt(f['routed_share'])}"
            + (f"  ({misses})" if misses else "")
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--seeds", type=int, default=1, help="trials per example")
    parser.add_argument("--first-seed", type=int, default=0, help="seed of the first trial")
    parser.add_argument("--jobs", type=int, default=1, help="trials run at once")
    parser.add_argument("--only", nargs="*", default=None, help="example file stems")
    args = parser.parse_args()
    if args.seeds < 1 or args.jobs < 1 or args.first_seed < 0:
        parser.error("--seeds and --jobs must be at least 1, --first-seed at least 0")
    paths = [p for p in examples() if not args.only or p.stem in args.only]
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    rows = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        # every trial is submitted at once, so the workers never wait for an example
        futures = {p: [pool.submit(trial, p, s) for s in seeds] for p in paths}
        for path, trials in futures.items():
            job = jobs.load(path)
            rows.append(summarize(path.stem, job.id, group_of(job), [f.result() for f in trials]))
            if not args.json:
                _print_row(rows[-1])
    groups = groups_of(rows)
    out = {"seeds": list(seeds), "examples": rows, "groups": groups}
    if args.json:
        print(json.dumps(out))
    else:
        for g, v in groups.items():
            print(
                f"{g:<10} completion {_fmt(v['completion_ratio'])} +- "
                f"{_fmt(v['completion_stderr'])}, {_fmt(v['execution_s_per_fixture'], 1)} s/fixture"
                + (
                    f", tension within 20 % {_fmt(v['within_20pct'])} (least "
                    f"{_fmt(v['within_20pct_min'])}), {v['drops']} drops, estimate error "
                    f"at most {_fmt(v['estimate_rms_max_N'], 3)} N"
                    if "within_20pct" in v
                    else ""
                )
            )


if __name__ == "__main__":
    main()
