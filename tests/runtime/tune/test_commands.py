"""``wireloom tune``: output, --write, errors, and a run on a Dask cluster."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from runtime.cli import _guarded
from runtime.tune import optimise
from runtime.tune.cellfile import edit_controllers
from runtime.tune.commands import tune
from runtime.tune.optimise import plan_budget

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
app.command("tune")(_guarded(tune))


@app.command("version")
def _version() -> None:  # a second command, so that typer keeps "tune" as a subcommand
    pass


FAST = ["--scenario", "slide-slow", "--budget", "5", "--workers", "1", "--json"]


def _run(*args: str) -> object:
    return CliRunner().invoke(app, ["tune", *args])


def _detune(folder: Path) -> None:
    """The copy's PID far too aggressive (it rings), so that the search finds better.

    (Switched off instead, the feedforward alone holds the slow slide near its
    set-point, and a five-candidate search need not beat it.)
    """
    path = folder / "cell.yaml"
    changes = {"tension": {"kp_m_N": 0.01, "ki_m_Ns": 0.2, "kd_m_s_N": 0.0}}
    path.write_text(edit_controllers(path.read_text(), changes))


def test_budget_plans_use_the_budget_honestly() -> None:
    plan = plan_budget(40, 3)
    assert plan.evaluations <= 40 and plan.population >= 5
    assert plan.population * (plan.generations + 1) * 3 == plan.evaluations == 36
    assert plan_budget(5, 1).generations == 0
    assert plan_budget(100, 1).evaluations == 100


def test_without_write_the_cell_file_is_byte_identical(cell_copy: Path, tmp_path: Path) -> None:
    _detune(cell_copy)
    before = (cell_copy / "cell.yaml").read_bytes()
    plot = tmp_path / "fig11.png"
    result = _run(str(cell_copy), *FAST, "--plot", str(plot))
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["cell"] == "panda-switchgear" and out["written"] is None
    assert out["plan"] == {
        "budget": 5,
        "evaluations": 5,
        "candidates": 5,
        "population": 5,
        "generations": 0,
    }
    assert out["objective"]["after"] <= out["objective"]["before"]
    row = out["per_scenario"][0]
    assert set(row["after"]) >= {"within_20pct", "rms_error_N", "drops", "overshoot"}
    assert (cell_copy / "cell.yaml").read_bytes() == before
    assert plot.stat().st_size > 10_000


def test_write_puts_the_reported_gains_into_the_cell(cell_copy: Path) -> None:
    import cells
    from runtime.control import controller_config

    _detune(cell_copy)
    old = (cell_copy / "cell.yaml").read_text().splitlines()
    result = _run(str(cell_copy), *FAST, "--write", "--seed", "3")
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["written"].endswith("cell.yaml")
    new = (cell_copy / "cell.yaml").read_text().splitlines()
    changed = {a.split(":")[0].strip() for a, b in zip(old, new, strict=True) if a != b}
    assert changed and changed <= {"kp_m_N", "ki_m_Ns", "kd_m_s_N", "window"}
    cfg = controller_config(cells.load(cell_copy.name, root=cell_copy.parent))
    after = out["gains"]["after"]
    assert cfg.tension.kp_m_N == after["kp_m_N"] and cfg.filter["window"] == after["window"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["no-such-cell"], "unknown cell 'no-such-cell'"),
        (["panda-switchgear", "--scenario", "spin"], "--scenario 'spin': unknown scenario"),
        (["panda-switchgear", "--budget", "0"], "--budget 0"),
        (["panda-switchgear", "--budget", "14"], "--budget 14: too small for 3 scenario"),
        (["panda-switchgear", "--plot", "/no/such/folder/f.png"], "--plot"),
        (["panda-switchgear", "--scheduler", "localhost"], "--scheduler"),
    ],
)
def test_bad_input_is_one_line_and_status_2(args: list[str], message: str) -> None:
    result = _run(*args)
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("wireloom: error: "), result.stderr
    assert message in lines[0]
    assert "Traceback" not in result.output


def test_an_unreachable_scheduler_is_one_line(
    cell_copy: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(optimise, "CONNECT_TIMEOUT_S", 1.0)
    before = (cell_copy / "cell.yaml").read_bytes()
    result = _run(str(cell_copy), *FAST, "--write", "--scheduler", f"tcp://127.0.0.1:{port}")
    assert result.exit_code == 2, result.output
    assert f"--scheduler tcp://127.0.0.1:{port}: cannot reach" in result.stderr
    assert (cell_copy / "cell.yaml").read_bytes() == before


def test_tune_on_a_dask_cluster(cell_copy: Path) -> None:
    distributed = pytest.importorskip("distributed")
    _detune(cell_copy)
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        protocol="tcp",
        dashboard_address=None,
    ) as cluster:
        result = _run(
            str(cell_copy),
            "--scenario",
            "slide-slow",
            "--budget",
            "5",
            "--json",
            "--scheduler",
            cluster.scheduler_address,
        )
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["plan"]["evaluations"] == 5
    assert out["objective"]["after"] < out["objective"]["before"]
