"""Random board layouts: how many each planner compiles into a verified program.

The examples are a handful of hand-made boards; a cell meets boards nobody drew for
it. This draws seeded random layouts on the ``yumi-nist`` board and compiles each
with both planners (CRAFT and MOTORCYCLE, the same fixtures and routing):

- a connector in columns 3 to 12 and rows 3 to 13 (the near right-hand part of the
  board, where the examples start), then 3 to 6 fixtures, each 5 to 9 holes
  from the one before in a random direction, at least 4 holes from every other, and
  a connector at the end; pegs twice as likely as C-clips, U-clips and Y-clips; a
  random sign on every peg and C-clip; clips turned along the route; a 3.5 m cable;
- a draw the job validator refuses (fixtures too close, a cable too short) is drawn
  again, so every layout is a valid job;
- a layout counts when it compiles and the program passes verification
  (``compiler.verify``); failures are counted by their reason, with the numbers in
  the message left out.

The same seed draws the same layouts.

    python benchmarks/layouts.py [--json] [--jobs N] [--seed S]

``--json`` prints ``{"seed", "jobs", "planners": {name: {"verified", "ratio",
"failures": {reason: count}, "compile_s_median"}}}``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cells  # noqa: E402
from compiler.board.compile import compile_board_job  # noqa: E402
from compiler.errors import WireloomError  # noqa: E402
from compiler.jobs.board import BoardJob, parse_board_job  # noqa: E402
from compiler.pipeline import cell_checks  # noqa: E402
from compiler.verify import verify  # noqa: E402

CELL = "yumi-nist"
PLANNERS = ("craft", "motorcycle")
TYPES = ("peg", "peg", "cclip", "uclip", "yclip")


def _draw(rng: np.random.Generator, columns: int, rows: int) -> dict[str, Any] | None:
    """One layout as a job mapping, or ``None`` when the walk ran into a corner."""
    holes = [np.array([rng.integers(3, columns // 2 - 2), rng.integers(3, rows // 3 + 1)])]
    for _ in range(int(rng.integers(3, 7)) + 1):
        for _ in range(50):
            angle = rng.uniform(0.0, 2.0 * math.pi)
            step = rng.uniform(5.0, 9.0) * np.array([math.cos(angle), math.sin(angle)])
            hole = np.round(holes[-1] + step).astype(int)
            on_board = 2 <= hole[0] <= columns - 1 and 2 <= hole[1] <= rows - 1
            if on_board and min(np.linalg.norm(hole - h) for h in holes) >= 4.0:
                holes.append(hole)
                break
        else:
            return None
    fixtures: list[dict[str, Any]] = [{"id": 0, "type": "connector", "grid": holes[0].tolist()}]
    routing: list[int] = [0]
    for i in range(1, len(holes) - 1):
        kind = str(rng.choice(TYPES))
        fixture: dict[str, Any] = {"id": i, "type": kind, "grid": holes[i].tolist()}
        if kind in ("uclip", "yclip"):
            d = holes[i + 1] - holes[i - 1]
            fixture["yaw_deg"] = float(round(math.degrees(math.atan2(d[1], d[0]))))
            routing.append(i)
        else:
            routing.append(int(rng.choice([1, -1])) * i)
        fixtures.append(fixture)
    last = len(holes) - 1
    fixtures.append({"id": last, "type": "connector", "grid": holes[last].tolist()})
    routing.append(last)
    return {
        "kind": "board",
        "id": "LAYOUT",
        "cell": CELL,
        "cable": {"length_m": 3.5, "diameter_mm": 5.0},
        "fixtures": fixtures,
        "routing": routing,
    }


def layouts(n: int, seed: int) -> list[dict[str, Any]]:
    """``n`` valid random layouts (job mappings, planner not set), the same for a seed."""
    board = cells.load(CELL).section("board")
    columns, rows = int(board["columns"]), int(board["rows"])
    rng = np.random.default_rng(seed)
    out: list[dict[str, Any]] = []
    while len(out) < n:
        data = _draw(rng, columns, rows)
        if data is None:
            continue
        data["id"] = f"LAYOUT-{seed}-{len(out)}"
        try:
            parse_board_job({**data, "planner": "craft"}, data["id"])
        except WireloomError:
            continue
        out.append(data)
    return out


def _reason(exc: WireloomError) -> str:
    """A failure's reason without its numbers and where it happened, for counting."""
    text = exc.reason.split("\n")[0]
    text = re.sub(r"^.*?arm (left|right): ", "", text)  # "step 3 (approach, ...), arm left: "
    text = re.sub(r"^from routing entry .*?\): ", "", text)  # a MOTORCYCLE leg's entries
    text = re.sub(r"\((-?[\d.]+(, )?)+\)|\([\d.]+ m [<>] [\d.]+ m\)", "", text)  # places
    text = re.sub(r"-?\d+(\.\d+)?", "#", text)
    return f"{type(exc).__name__}: {' '.join(text.split())}"


def measure(data: list[dict[str, Any]], planner: str) -> dict[str, Any]:
    cell = cells.load(CELL)
    limits, fk = cell_checks(cell)
    failures: Counter[str] = Counter()
    times: list[float] = []
    verified = 0
    for mapping in data:
        job = parse_board_job({**mapping, "planner": planner}, mapping["id"])
        assert isinstance(job, BoardJob)
        started = time.perf_counter()
        try:
            program = compile_board_job(job, cell)
        except WireloomError as exc:
            failures[_reason(exc)] += 1
            continue
        except Exception as exc:  # a defect, not a refusal: counted, and the run goes on
            failures[f"{type(exc).__name__} (unexpected): {str(exc)[:80]}"] += 1
            continue
        finally:
            times.append(time.perf_counter() - started)
        try:
            report = verify(program, limits, fk)
        except Exception as exc:
            failures[f"{type(exc).__name__} (unexpected, in verification): {str(exc)[:80]}"] += 1
            continue
        if report.ok:
            verified += 1
        else:
            kinds = sorted({v.kind for v in report.violations})
            failures[f"verification: {', '.join(kinds)}"] += 1
    return {
        "verified": verified,
        "ratio": round(verified / len(data), 4) if data else None,
        "failures": dict(failures.most_common()),
        "compile_s_median": round(float(np.median(times)), 4) if times else None,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--jobs", type=int, default=40, help="layouts per planner")
    parser.add_argument("--seed", type=int, default=0, help="seed of the layouts")
    args = parser.parse_args()
    if args.jobs < 1:
        parser.error("--jobs: at least 1")
    data = layouts(args.jobs, args.seed)
    result = {name: measure(data, name) for name in PLANNERS}
    if args.json:
        print(json.dumps({"seed": args.seed, "jobs": args.jobs, "planners": result}))
        return 0
    for name, row in result.items():
        print(
            f"{name:>10}: {row['verified']}/{args.jobs} verified, median compile "
            f"{float(row['compile_s_median'] or 0.0) * 1000:.0f} ms"
        )
        for reason, count in row["failures"].items():
            print(f"{'':>12}{count} x {reason}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
