"""``benchmarks/sim.py``: the per-example and per-group figures from trial results."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_sim", ROOT / "benchmarks" / "sim.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_sim"] = module
    spec.loader.exec_module(module)
    return module


def _trial(
    seed: int,
    ratio: float,
    routed: list[bool],
    drops: int = 0,
    tension: tuple[float, float, float] | None = None,
) -> dict[str, object]:
    """A trial's figures; ``tension``: (within_20pct, rms error, estimate error)."""
    reasons = ["not passed clockwise (spatial sign)", "not in the channel (nearest 6.7 mm away)"]
    within, rms, est = (None, None, None) if tension is None else tension
    return {
        "seed": seed,
        "completion_ratio": ratio,
        "execution_s_per_fixture": 4.0 + seed,
        "realtime_factor": 1.5,
        "drops": drops,
        "within_20pct": within,
        "tension_rms_N": rms,
        "estimate_rms_N": est,
        "stopped_early": seed == 2,
        "fixtures": [
            {"id": 1, "type": "peg", "routed": routed[0], "reason": reasons[0]},
            {"id": 2, "type": "uclip", "routed": routed[1], "reason": reasons[1]},
        ],
    }


def test_an_example_row_gives_the_mean_its_spread_and_each_fixture_share(
    bench: ModuleType,
) -> None:
    trials = [
        _trial(0, 1.0, [True, True], drops=0),
        _trial(1, 0.5, [True, False], drops=2),
        _trial(2, 0.0, [False, False], drops=1),
        {"seed": 3, "error": "the transit's end pose is unreachable"},
    ]
    row = bench.summarize("11-board", "BOARD-T1-A", "tier1", trials)
    assert row["trials"] == 3
    assert row["completion_ratio"] == pytest.approx(0.5)
    # the sample standard deviation of (1, 0.5, 0) is 0.5; over sqrt(3) trials
    assert row["completion_stderr"] == pytest.approx(0.5 / math.sqrt(3))
    assert (row["completion_min"], row["completion_max"]) == (0.0, 1.0)
    assert row["execution_s_per_fixture"] == pytest.approx(5.0)
    assert row["drops_per_trial"] == pytest.approx(1.0)
    assert row["stopped_early"] == 1
    assert row["errors"] == ["seed 3: the transit's end pose is unreachable"]
    peg, clip = row["fixtures"]
    assert (peg["id"], peg["routed_share"]) == (1, pytest.approx(2 / 3))
    # a miss's figures and remarks are dropped, so that the same reason counts as one
    assert peg["misses"] == {"not passed clockwise": 1}
    assert clip["misses"] == {"not in the channel": 2}
    assert clip["routed_share"] == pytest.approx(1 / 3)


def test_one_trial_has_no_spread_and_no_trial_no_figures(bench: ModuleType) -> None:
    one = bench.summarize("a", "A", "switchgear", [_trial(0, 0.75, [True, False])])
    assert one["completion_ratio"] == pytest.approx(0.75)
    assert one["completion_stderr"] is None
    none = bench.summarize("b", "B", "switchgear", [{"seed": 0, "error": "bad"}])
    assert none["trials"] == 0
    assert none["completion_ratio"] is None
    assert none["fixtures"] == []


def test_a_group_averages_its_examples_and_adds_their_variances(bench: ModuleType) -> None:
    keys = ("group", "completion_ratio", "completion_stderr", "execution_s_per_fixture")
    rows = [
        dict(zip(keys, values, strict=True))
        for values in (
            ("tier1", 1.0, 0.0, 4.0),
            ("tier1", 0.5, 0.2, 6.0),
            ("tier2", 0.25, None, 8.0),
            ("tier2", None, None, None),
        )
    ]
    groups = bench.groups_of(rows)
    assert groups["tier1"]["completion_ratio"] == pytest.approx(0.75)
    # the standard error of the mean of two independent means: sqrt(0^2 + 0.2^2) / 2
    assert groups["tier1"]["completion_stderr"] == pytest.approx(0.1)
    assert groups["tier1"]["execution_s_per_fixture"] == pytest.approx(5.0)
    # an example of one trial has no spread, so neither has its group
    assert groups["tier2"]["completion_ratio"] == pytest.approx(0.25)
    assert groups["tier2"]["completion_stderr"] is None


def test_the_tension_figures_are_the_mean_and_the_worst_trial(bench: ModuleType) -> None:
    trials = [
        _trial(0, 1.0, [True, True], drops=0, tension=(0.9, 0.5, 0.05)),
        _trial(1, 0.5, [True, False], drops=2, tension=(0.6, 1.5, 0.25)),
        {"seed": 2, "error": "the simulation diverged"},
    ]
    t = bench.summarize("01-bench", "BENCH-01", "switchgear", trials)["tension"]
    assert t["trials"] == 2
    assert (t["within_20pct"], t["within_20pct_min"]) == (pytest.approx(0.75), 0.6)
    assert (t["tension_rms_N"], t["tension_rms_max_N"]) == (pytest.approx(1.0), 1.5)
    assert (t["estimate_rms_N"], t["estimate_rms_max_N"]) == (pytest.approx(0.15), 0.25)
    assert t["drops"] == 2
    # a board program never controls the tension: no figures, though it may drop
    board = bench.summarize("11-board", "B", "tier1", [_trial(0, 1.0, [True, True], drops=3)])
    assert board["tension"] is None
    assert board["drops_per_trial"] == pytest.approx(3.0)


def test_a_group_with_tension_control_gives_its_mean_its_worst_and_its_drops(
    bench: ModuleType,
) -> None:
    rows = [
        bench.summarize("a", "A", "switchgear", [_trial(0, 1.0, [True, True], 1, (0.8, 1.0, 0.1))]),
        bench.summarize(
            "b", "B", "switchgear", [_trial(0, 0.5, [True, False], 2, (0.4, 2.0, 0.3))]
        ),
        bench.summarize("c", "C", "tier1", [_trial(0, 1.0, [True, True], 5)]),
    ]
    groups = bench.groups_of(rows)
    sw = groups["switchgear"]
    assert sw["within_20pct"] == pytest.approx(0.6)
    assert sw["within_20pct_min"] == pytest.approx(0.4)
    assert sw["drops"] == 3
    assert sw["estimate_rms_max_N"] == pytest.approx(0.3)
    assert "within_20pct" not in groups["tier1"]
