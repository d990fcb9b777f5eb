"""The ``wireloom`` command line: plan output, plots, rules, and the console script."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

from runtime.cli import app

ROOT = Path(__file__).parents[2]
BENCH = ROOT / "examples" / "01-bench.yaml"


def test_plan_json_fields():
    result = CliRunner().invoke(app, ["plan", str(BENCH), "--json"])
    assert result.exit_code == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["job"] == "BENCH-01"
    assert out["path"]["samples"] > 100
    assert 1.0 < out["path"]["length_m"] < 2.0
    kinds = [op["kind"] for op in out["operations"]]
    assert kinds == ["start", "fix", "cornerfix", "fix", "fix", "end"]
    for op in out["operations"]:
        assert op["points"] and all(len(p) == 3 for p in op["points"])


def test_plan_text_and_plot(tmp_path):
    png = tmp_path / "bench.png"
    result = CliRunner().invoke(app, ["plan", str(BENCH), "--plot", str(png)])
    assert result.exit_code == 0, result.stderr
    assert "cornerfix" in result.stdout and "samples" in result.stdout
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    assert [p.name for p in tmp_path.iterdir()] == ["bench.png"]  # no temporary left


def test_plot_into_missing_folder(tmp_path):
    result = CliRunner().invoke(app, ["plan", str(BENCH), "--plot", str(tmp_path / "no" / "x.png")])
    assert result.exit_code == 2
    assert "--plot" in result.stderr and "does not exist" in result.stderr


def test_rules_option_changes_the_plan(tmp_path):
    rules = tmp_path / "rules.yaml"
    rules.write_text("rules:\n  - {name: corner-then-fix, enabled: false}\n")
    result = CliRunner().invoke(app, ["plan", str(BENCH), "--json", "--rules", str(rules)])
    assert result.exit_code == 0, result.stderr
    kinds = [op["kind"] for op in json.loads(result.stdout)["operations"]]
    assert "cornerfix" not in kinds


def test_bad_rules_option(tmp_path):
    rules = tmp_path / "rules.yaml"
    rules.write_text("rules:\n  - {name: r, pattern: [fix], op: weld}\n")
    result = CliRunner().invoke(app, ["plan", str(BENCH), "--rules", str(rules)])
    assert result.exit_code == 2
    assert "rules.yaml: rule r: op: unknown op 'weld'" in result.stderr


def test_rules_and_cells_commands():
    result = CliRunner().invoke(app, ["rules"])
    assert result.exit_code == 0 and "corner-then-fix" in result.stdout
    result = CliRunner().invoke(app, ["cells"])
    assert result.exit_code == 0 and "panda-switchgear" in result.stdout


def test_console_script_error_has_no_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: path\nid: X\n")
    script = Path(sys.executable).with_name("wireloom")
    proc = subprocess.run(
        [str(script), "plan", str(bad)], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith("wireloom: error: ") and "job X" in proc.stderr


def test_compile_refuses_a_clamp_too_close_to_the_next_fixture(tmp_path):
    job = tmp_path / "tight.yaml"
    job.write_text(
        "kind: path\nid: TIGHT-1\ncell: panda-switchgear\n"
        "cable: {diameter_mm: 4.0, length_m: 2.0}\npoints:\n"
        "  - {label: start, xyz: [0.02, 0.02, 0.06]}\n"
        "  - {label: fix,   xyz: [0.20, 0.02, 0.06]}\n"
        "  - {label: peg,   xyz: [0.23, 0.02, 0.06]}\n"
        "  - {label: end,   xyz: [0.23, 0.20, 0.06]}\n"
    )
    out = tmp_path / "tight.npz"
    result = CliRunner().invoke(app, ["compile", str(job), "-o", str(out)])
    assert result.exit_code == 2
    assert "job TIGHT-1: point 1: overshoot_m: point 2 is 0.030 m ahead" in result.stderr
    assert not out.exists()


def test_plan_prints_the_warnings_and_puts_them_in_its_json():
    job = ROOT / "examples" / "02-harness-uclips.yaml"
    result = CliRunner().invoke(app, ["plan", str(job)])
    assert result.exit_code == 0, result.stderr
    text = " ".join(result.stdout.split())
    assert "warning: point 4 (uclip): the cable runs straight from point 2 (uclip)" in text
    result = CliRunner().invoke(app, ["plan", str(job), "--json"])
    (warning,) = json.loads(result.stdout)["warnings"]
    assert warning.startswith("point 4 (uclip)")


def test_compile_writes_the_program_and_warns_on_stderr(tmp_path):
    job = ROOT / "examples" / "02-harness-uclips.yaml"
    out = tmp_path / "b02.npz"
    result = CliRunner().invoke(app, ["compile", str(job), "-o", str(out)])
    assert result.exit_code == 0, result.stderr
    assert out.is_file()
    assert "wireloom: warning: " in result.stderr
    assert "job HARNESS-B02: point 4 (uclip): the cable runs straight" in result.stderr
