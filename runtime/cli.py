"""The command line interface ``wireloom``."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

import cells
from compiler.errors import WireloomError, locate
from runtime.cli_errors import fail as _fail
from runtime.cli_errors import guarded as _guarded
from runtime.db.commands import app as db_app
from runtime.export.commands import export as export_command
from runtime.tune.commands import tune as _tune

__all__ = ["app", "main"]

app = typer.Typer(
    name="wireloom",
    help="Compile cable-routing jobs into robot programs and run them on a cell.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
app.add_typer(db_app, name="db")
app.command("export")(export_command)


def _located(build: Callable[[], Any], source: Path, job_id: str) -> Any:
    """Run a compiler step; its errors name the job file and the job."""
    try:
        return build()
    except WireloomError as exc:
        if exc.file:
            raise
        raise type(exc)(
            exc.reason, file=str(source), job=job_id, item=exc.item, field=exc.field
        ) from exc


def _plan_board(job: Any, source: Path, as_json: bool, plot: Path | None) -> None:
    """``wireloom plan`` of a board job: the steps, the hand swaps and the difficulty."""
    from compiler.board import difficulty
    from compiler.board.compile import build_board_plan

    cell = cells.load(job.cell)
    plan = _located(lambda: build_board_plan(job, cell), source, job.id)
    score = difficulty(job)
    if plot is not None:
        from runtime.plots import draw_board_plan, write_figure

        write_figure(draw_board_plan(plan), plot)
    out = plan.to_json()
    out["difficulty"] = score.to_json()
    if as_json:
        typer.echo(json.dumps(out))
        return
    console = Console(width=max(Console().width, 110))
    view = Table(title=f"{job.id} on {cell.name} ({plan.planner}): {len(plan.steps)} steps")
    for column in ("#", "step", "fixture", "leader", "moves", "grippers"):
        view.add_column(column)
    for k, step in enumerate(plan.steps):
        moves = ", ".join(f"{a} ({len(keys.p)} keys)" for a, keys in step.moves.items())
        grips = ", ".join(f"{a} {g}" for a, g in step.grip.items())
        fixture = "" if step.fixture < 0 else str(step.fixture)
        view.add_row(str(k), step.kind, fixture, step.leader, moves, grips)
    console.print(view)
    console.print(
        f"hand swaps after routing entries {list(plan.swaps)}; difficulty {score.score:.3f} "
        f"(tier {score.tier}), total turning {score.turning_deg:.0f} deg"
    )
    if plot is not None:
        console.print(f"plot: {plot}")


def _check_output(path: Path | None, option: str) -> None:
    if path is not None and not path.parent.is_dir():
        raise _fail(f"{path}: {option}: the folder {str(path.parent)!r} does not exist")


@app.command()
@_guarded
def plan(
    job: Annotated[Path, typer.Argument(help="A job file (YAML or JSON).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Draw the plan (top and side view) to this PNG.")
    ] = None,
    rules: Annotated[
        list[Path] | None,
        typer.Option("--rules", help="A YAML rules file merged over the cell's (repeatable)."),
    ] = None,
) -> None:
    """Rewrite a job's labels and print its operations and secondary trajectories."""
    from compiler import jobs
    from compiler.plan import build_plan, cell_rules

    _check_output(plot, "--plot")
    loaded = jobs.load(job)
    if isinstance(loaded, jobs.BoardJob):
        _plan_board(loaded, job, as_json, plot)
        return
    parsed = loaded
    cell = cells.load(parsed.cell)
    table = cell_rules(cell, rules or ())
    result = build_plan(parsed, cell, table)
    if plot is not None:
        from runtime.plots import draw_plan, write_figure

        write_figure(draw_plan(result), plot)
    if as_json:
        typer.echo(json.dumps(result.to_json()))
        return
    console = Console(width=max(Console().width, 110))
    view = Table(title=f"{parsed.id} on {cell.name}: {len(result.operations)} operations")
    for column in ("#", "operation", "rule", "points", "keys", "from [m]", "to [m]"):
        view.add_column(column)
    for k, (op, keys) in enumerate(zip(result.operations, result.trajectories, strict=True)):
        labels = ", ".join(f"{i} {parsed.points[i].label}" for i in op.indices)
        view.add_row(
            str(k),
            op.kind,
            op.rule,
            labels,
            str(len(keys.p)),
            _fmt(keys.p[0]),
            _fmt(keys.p[-1]),
        )
    console.print(view)
    path = result.path
    console.print(
        f"path: {path.samples} samples, {path.length_m:.3f} m, "
        f"max step {result.params.max_step_m * 1000:.1f} mm"
    )
    for warning in result.warnings:
        console.print(f"[yellow]warning:[/yellow] {warning}", markup=True, highlight=False)
    if plot is not None:
        console.print(f"plot: {plot}")


def _fmt(p: Any) -> str:
    return " ".join(f"{float(v):.3f}" for v in p)


@app.command("compile")
@_guarded
def compile_(
    job: Annotated[
        Path | None, typer.Argument(help="A job file (YAML or JSON); not with --db.")
    ] = None,
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help="The program file to write (.npz).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    rules: Annotated[
        list[Path] | None,
        typer.Option("--rules", help="A YAML rules file merged over the cell's (repeatable)."),
    ] = None,
    db: Annotated[
        str | None,
        typer.Option("--db", help="Batch mode: compile jobs of this database into it (URL)."),
    ] = None,
    every: Annotated[bool, typer.Option("--all", help="Batch mode: every job.")] = False,
    product: Annotated[
        str | None, typer.Option("--product", help="Batch mode: the jobs of this product.")
    ] = None,
    workers: Annotated[
        int | None, typer.Option("--workers", help="Batch mode: local worker processes.")
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="Batch mode: a Dask scheduler, tcp://HOST:PORT."),
    ] = None,
) -> None:
    """Compile a job into a verified joint program; nothing is written if it fails.

    With --db URL and --all or --product P: compile the database's jobs into it.
    """
    import time

    if db is not None or every or product is not None or scheduler is not None:
        from runtime.db.commands import DB_ENVVAR, compile_batch

        if job is not None or output is not None or rules:
            raise _fail("compile --db: takes no JOB, --output or --rules")
        url = db or os.environ.get(DB_ENVVAR) or "sqlite:///wireloom.db"
        compile_batch(url, every, product, workers, scheduler, as_json)
        return
    if job is None:
        raise _fail("compile: name a JOB file, or --db URL with --all or --product P")
    if output is None:
        raise _fail(f"{job}: --output: missing; name the program file with -o PROG.npz")

    from compiler import jobs
    from compiler import program as programs
    from compiler.pipeline import cell_checks, compile_job
    from compiler.plan import cell_rules
    from compiler.verify import verify as check

    _check_output(output, "--output")
    started = time.perf_counter()
    warnings: list[str] = []  # a path job's plan warnings
    parsed = jobs.load(job)
    cell = cells.load(parsed.cell)
    if isinstance(parsed, jobs.BoardJob):
        from compiler.board.compile import compile_board_job

        prog = _located(lambda: compile_board_job(parsed, cell), job, parsed.id)
    else:
        prog = compile_job(parsed, cell, cell_rules(cell, rules or ()), warnings=warnings)
    limits, fk = cell_checks(cell)
    report = check(prog, limits, fk)
    compile_s = time.perf_counter() - started
    if not report.ok:
        for v in report.violations[:10]:
            sys.stderr.write(f"wireloom: verify: {v.describe()}\n")
        sys.stderr.write(
            f"wireloom: error: {job}: job {parsed.id}: the compiled program fails "
            "verification; not written\n"
        )
        raise typer.Exit(1)
    programs.save(prog, output)
    for warning in warnings:  # what the program does but the cable will not follow
        sys.stderr.write(f"wireloom: warning: {job}: job {parsed.id}: {warning}\n")
    summary = {
        "job": prog.job,
        "cell": prog.cell,
        "arms": list(prog.arms),
        "rate_hz": prog.rate_hz,
        "samples": prog.samples,
        "duration_s": round(prog.duration_s, 6),
        "compile_s": round(compile_s, 6),
    }
    if as_json:
        typer.echo(json.dumps(summary))
        return
    peak = report.peak_ratio
    typer.echo(
        f"{prog.job} on {prog.cell}: {prog.samples} samples at {prog.rate_hz:g} Hz, "
        f"{prog.duration_s:.3f} s, {len(prog.segments)} segments; compiled and verified in "
        f"{compile_s * 1000:.0f} ms (peak velocity {peak['velocity']:.2f}, "
        f"acceleration {peak['acceleration']:.2f}, jerk {peak['jerk']:.2f} "
        f"of the limits) -> {output}"
    )


@app.command("verify")
def verify_(
    program: Annotated[Path, typer.Argument(help="A program file (.npz).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Check a program independently: limits, continuity, time base, tool path.

    Exit status 0 when it passes, 1 on any violation, 2 when the file is unreadable.
    """
    from compiler import program as programs
    from compiler.pipeline import cell_checks
    from compiler.verify import verify as check

    try:
        prog = programs.load(program)
        limits, fk = cell_checks(cells.load(prog.cell))
        report = check(prog, limits, fk)
    except (WireloomError, cells.CellError) as exc:
        raise _fail(str(exc)) from None
    if as_json:
        typer.echo(json.dumps(report.to_json()))
    else:
        for v in report.violations:
            typer.echo(v.describe())
        peaks = ", ".join(f"{k} {v:.3f}" for k, v in report.peak_ratio.items())
        typer.echo(f"{program}: {'ok' if report.ok else 'FAILED'} (peak ratio: {peaks})")
    raise typer.Exit(0 if report.ok else 1)


@app.command("run")
@_guarded
def run(
    target: Annotated[
        Path, typer.Argument(help="A program (.npz) or a job file to compile first.")
    ],
    backend: Annotated[
        str, typer.Option("--backend", help="Backend name (see the README).")
    ] = "kinematic",
    report: Annotated[
        Path | None, typer.Option("--report", help="Write the run report (JSON).")
    ] = None,
    seed: Annotated[
        int, typer.Option("--seed", help="Seed of the backend's noise or the cable's start.")
    ] = 0,
    realtime: Annotated[
        bool, typer.Option("--realtime", help="Pace the run in real time.")
    ] = False,
    video: Annotated[
        Path | None, typer.Option("--video", help="sim: render the run to this MP4.")
    ] = None,
    job_file: Annotated[
        Path | None,
        typer.Option("--job", help="sim with a program: the job it was compiled from."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
    db: Annotated[
        str | None,
        typer.Option(
            "--db",
            help="Store the run's report in this product database (URL); the job must be in it.",
        ),
    ] = None,
) -> None:
    """Execute a program on a backend, supervised; exit 0 finished, 1 stopped, 2 bad input.

    With ``--backend sim`` the job's cell is simulated with its cable: a job is
    compiled against the cable the simulator observes at the start, run, and scored
    (fixtures routed, times, tension).

    With ``--db URL`` the report is stored with the job (and the stored program that
    ran); a database without the job is refused before the run, and a failure to
    store it after the run exits 2 (the ``--report`` file is written first).
    """
    from compiler import jobs
    from compiler import program as programs
    from runtime.backends import get_backend
    from runtime.executor import execute
    from runtime.report import run_report

    _check_output(report, "--report")
    _check_output(video, "--video")
    if backend == "sim":
        _run_sim(target, job_file, seed, report, video, as_json, db)
        return
    if video is not None:
        raise _fail("--video: only the sim backend renders a video")
    parsed = None
    if target.suffix == ".npz":
        prog = programs.load(target)
        job_id = prog.job
    else:
        parsed = jobs.load(target)
        job_id = parsed.id
    database = _open_run_db(db, job_id) if db is not None else None
    try:
        if parsed is not None:
            prog = _compile_for_run(parsed, target)
        backend_cls = get_backend(backend)
        try:
            instance = backend_cls(seed=seed)  # type: ignore[call-arg]
        except TypeError:
            instance = backend_cls()
        with instance:
            result = execute(prog, instance, realtime=realtime)
        summary = run_report(prog, result, backend)
        if report is not None:
            _write_json(report, summary)
        stored, store_error = _record_run(database, prog, summary, report)
    finally:
        if database is not None:
            database.dispose()
    if as_json:
        typer.echo(json.dumps(summary))
    else:
        stop: dict[str, Any] = summary.get("stop") or {}
        status = (
            "finished"
            if result.ok
            else f"stopped at t = {stop.get('t', 0.0):.3f} s: {stop.get('reason')}: "
            f"{stop.get('detail')}"
        )
        typer.echo(
            f"{prog.job} on {backend}: {status}; {summary['ticks']} ticks, "
            f"{summary['sim_s']:.2f} s simulated in {summary['wall_s']:.2f} s wall"
            + (f" -> {report}" if report is not None else "")
        )
        if stored is not None:
            typer.echo(stored)
    if store_error is not None:
        raise _fail(store_error)
    raise typer.Exit(0 if result.ok else 1)


def _compile_for_run(parsed: Any, target: Path) -> Any:
    """The program ``wireloom run JOB`` runs: the job compiled for its cell."""
    from compiler import jobs

    cell = cells.load(parsed.cell)
    if isinstance(parsed, jobs.BoardJob):
        from compiler.board.compile import compile_board_job

        return _located(lambda: compile_board_job(parsed, cell), target, parsed.id)
    from compiler.pipeline import compile_job

    return compile_job(parsed, cell)


def _run_db_error(exc: WireloomError, url: str, job_id: str) -> str:
    """A database error of ``run --db`` as one line naming the database and the job."""
    from runtime.db.engine import describe

    where = locate(exc.file or describe(url), exc.job or job_id, exc.item, exc.field)
    return f"{where}: {exc.reason}"


def _open_run_db(url: str, job_id: str) -> Any:
    """``run --db``, before the run: the database's engine, once it is known to hold the job.

    Raises:
        typer.Exit: (status 2) the database cannot be opened, has no current schema or
            does not hold the job; nothing is run.
    """
    from runtime.db.engine import open_engine
    from runtime.db.store import check_run_job

    engine = None
    try:
        engine = open_engine(url, create=False)
        check_run_job(engine, job_id)
    except WireloomError as exc:
        if engine is not None:
            engine.dispose()
        raise _fail(f"{_run_db_error(exc, url, job_id)}; nothing was run") from None
    return engine


def _record_run(
    engine: Any, prog: Any, summary: dict[str, Any], report: Path | None
) -> tuple[str | None, str | None]:
    """``run --db``, after the run: store its report in one transaction.

    Returns:
        The line to print about the stored run and the error message of a failure
        to store it (one of them is ``None``; both without ``--db``).
    """
    if engine is None:
        return None, None
    from runtime.db.engine import describe
    from runtime.db.store import record_run

    url = describe(engine.url)
    try:
        stored = record_run(engine, prog, summary)
    except WireloomError as exc:
        kept = f"; the report is in {report}" if report is not None else ""
        message = f"{_run_db_error(exc, url, prog.job)}; the run's report was not stored{kept}"
        return None, message
    program = f"program {stored.program[:12]}" if stored.program else "program not in the database"
    return f"stored in {url}: run {stored.id} of job {stored.job} ({program})", None


def _run_sim(
    target: Path,
    job_file: Path | None,
    seed: int,
    report: Path | None,
    video: Path | None,
    as_json: bool,
    db: str | None = None,
) -> None:
    """``wireloom run ... --backend sim``: one simulated trial, scored (and stored)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from compiler import jobs
    from compiler import program as programs
    from runtime.report import run_report
    from runtime.sim.run import simulate

    prog = None
    if target.suffix == ".npz":
        if job_file is None:
            raise _fail(
                f"{target}: the sim backend builds its scene from the job; "
                "give the job file, or --job JOB with a program"
            )
        prog = programs.load(target)
        job = jobs.load(job_file)
        if job.id != prog.job:
            raise _fail(f"{job_file}: job {job.id} is not the program's job {prog.job}")
    else:
        job = jobs.load(target)
    database = _open_run_db(db, job.id) if db is not None else None
    try:
        cell = cells.load(job.cell)
        columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[t]}"))
        with Progress(*columns, TimeElapsedColumn(), transient=True, disable=as_json) as bar:
            task = bar.add_task(f"{job.id} (sim)", total=1.0, t="")

            def tick(t: float, total: float) -> None:
                done = t / total if total > 0 else 1.0
                bar.update(task, completed=done, t=f"{t:.1f}/{total:.1f} s")

            trial = _located(
                lambda: simulate(job, cell, seed=seed, program=prog, video=video, progress=tick),
                target,
                job.id,
            )
        summary = {**run_report(trial.program, trial.result, "sim"), **trial.report()}
        if report is not None:
            _write_json(report, summary)
        stored, store_error = _record_run(database, trial.program, summary, report)
    finally:
        if database is not None:
            database.dispose()
    if as_json:
        typer.echo(json.dumps(summary))
    else:
        routed = sum(f["routed"] for f in summary["fixtures"])
        status = "finished" if trial.result.ok else f"stopped early: {summary['stop_reason']}"
        typer.echo(
            f"{job.id} on sim (seed {seed}): {status}; routed {routed} of "
            f"{len(summary['fixtures'])} (completion {summary['completion_ratio']:.2f}, "
            f"at the start {summary['completion_ratio_initial']:.2f}); "
            f"{summary['execution_time_s']:.1f} s of motion, "
            f"{summary['sim_time_s']:.1f} s simulated in {summary['wall_time_s']:.1f} s wall; "
            f"max tension {summary['max_tension_N']:.1f} N"
        )
        for f in summary["fixtures"]:
            mark = "ok  " if f["routed"] else "MISS"
            typer.echo(f"  {mark} {f['type']:<9} {f['id']:>3}: {f['reason']}")
        for warning in summary["plan_warnings"]:
            typer.echo(f"  plan warning: {warning}")
        tension = summary["tension"]
        if tension["within_20pct"] is not None:
            typer.echo(
                f"  tension control {tension['controlled_s']:.1f} s at "
                f"{tension['setpoint_N']:.1f} N: {100 * tension['within_20pct']:.0f} % of it "
                f"within 20 %, rms error {tension['rms_error_N']:.2f} N, "
                f"{tension['drops']} drop(s); wrench estimate rms error "
                f"{summary['wrench_estimate']['rms_error_N']:.2f} N"
            )
            if tension.get("at_widest_opening") is not None:
                typer.echo(
                    f"  the PID's opening at its widest {100 * tension['at_widest_opening']:.0f} %"
                    f", at its narrowest {100 * tension['at_narrowest_opening']:.0f} % of that time"
                )
        else:
            typer.echo(f"  no tension control; {tension['drops']} drop(s)")
        if report is not None:
            typer.echo(f"report -> {report}")
        if trial.video is not None:
            typer.echo(f"video -> {trial.video}")
        if stored is not None:
            typer.echo(stored)
    if store_error is not None:
        raise _fail(store_error)
    raise typer.Exit(0 if trial.result.ok else 1)


def _write_json(path: Path, data: Any) -> None:
    """Write JSON atomically: a temporary file in the same folder, then a rename."""
    import os
    import tempfile

    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@app.command("rules")
@_guarded
def show_rules(
    cell: Annotated[str, typer.Option("--cell", help="Include this cell's rules file.")] = "",
    rules: Annotated[
        list[Path] | None, typer.Option("--rules", help="A YAML rules file merged over them.")
    ] = None,
) -> None:
    """Print the label rewriting table in the order rules are tried."""
    from compiler.labels import load_rules
    from compiler.plan import cell_rules

    table = cell_rules(cells.load(cell), rules or ()) if cell else load_rules(*(rules or ()))
    view = Table(title="label rules (first match wins)")
    for column in ("priority", "name", "pattern", "when", "op"):
        view.add_column(column)
    for rule in table.rules:
        view.add_row(str(rule.priority), rule.name, rule.describe(), rule.when or "", rule.op)
    Console().print(view)


@app.command("view")
@_guarded
def view(
    job_file: Annotated[Path, typer.Argument(help="A job file whose scene to show.")],
    seed: Annotated[int, typer.Option("--seed", help="Seed of the cable's start state.")] = 0,
    xml: Annotated[
        Path | None, typer.Option("--xml", help="Also write the scene's MJCF here.")
    ] = None,
) -> None:
    """Open the job's simulated scene in MuJoCo's viewer (needs a display)."""
    from compiler import jobs
    from runtime.sim.scene import build_scene

    _check_output(xml, "--xml")
    job = jobs.load(job_file)
    scene = build_scene(job, seed=seed)
    if xml is not None:
        tmp = xml.with_name(f".{xml.name}.part")
        tmp.write_text(scene.xml)
        os.replace(tmp, xml)
        typer.echo(f"scene -> {xml}")
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise _fail(
            f"{job_file}: wireloom view needs a display (DISPLAY or WAYLAND_DISPLAY is not "
            "set); use `wireloom run JOB --backend sim --video out.mp4` for an offscreen "
            "rendering, or --xml to write the scene"
        )
    import mujoco
    import mujoco.viewer

    model = mujoco.MjModel.from_xml_string(scene.xml)
    data = mujoco.MjData(model)
    for arm, q in scene.q_home.items():
        for name, value in zip(scene.arms[arm].joints, q, strict=True):
            data.joint(name).qpos[0] = value
    mujoco.viewer.launch(model, data)


app.command("tune")(_guarded(_tune))


@app.command("cells")
def list_cells() -> None:
    """List the bundled cells."""
    for name in cells.names():
        typer.echo(name)


def main() -> None:
    """Entry point of the ``wireloom`` console script."""
    app()
