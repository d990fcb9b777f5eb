"""From a job and a cell to a Cartesian plan: rewrite, expand, interpolate.

``build_plan`` exposes every intermediate (operations, the key poses of each
secondary trajectory, the sampled path) so each can be inspected and tested.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

import cells
from compiler.errors import PlanError, WireloomError
from compiler.jobs import PathJob, Point
from compiler.labels import Operation, RuleTable, load_rules, rewrite
from compiler.trajectories import (
    Keys,
    SampledPath,
    TrajectoryParams,
    cornerfix,
    fix,
    interpolate,
    linear,
    round_corner,
    uclip,
    yaw_quat,
)
from compiler.trajectories.base import yaw

__all__ = ["Plan", "build_plan", "cell_params", "cell_rules"]


def cell_params(cell: cells.Cell) -> TrajectoryParams:
    """The cell's trajectory parameters: the documented defaults with its values.

    Raises:
        cells.CellError: the ``trajectories:`` section holds an unknown or bad value.
    """
    try:
        return TrajectoryParams().with_overrides(cell.section("trajectories"))
    except (KeyError, ValueError) as exc:
        message = exc.args[0] if exc.args else str(exc)
        raise cells.CellError(
            f"cell {cell.name}: trajectories: {message}", cell=cell.name, field="trajectories"
        ) from exc


def cell_rules(cell: cells.Cell, extra: Sequence[Path | str] = ()) -> RuleTable:
    """The default rule table, then the cell's rules file, then ``extra`` files, merged."""
    files: list[Path | str] = []
    own = cell.data.get("rules")
    if own:
        files.append(cell.path(str(own)))
    files.extend(extra)
    return load_rules(*files)


@dataclass(frozen=True)
class Plan:
    """A path job's Cartesian plan.

    Attributes:
        job: the validated job.
        cell: the cell's name.
        params: the cell's trajectory parameters (before per-point overrides).
        operations: the rewritten operations, in path order.
        trajectories: the key poses of each operation, same order.
        path: the interpolated path through all of them.
        warnings: what the plan does but the cable will not follow, one message per
            point (:func:`entry_warning`).
    """

    job: PathJob
    cell: str
    params: TrajectoryParams
    operations: tuple[Operation, ...]
    trajectories: tuple[Keys, ...]
    path: SampledPath
    warnings: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """The plan as the JSON object ``wireloom plan --json`` prints."""
        labels = self.job.labels
        ops = []
        for op, keys in zip(self.operations, self.trajectories, strict=True):
            ops.append(
                {
                    "kind": op.kind,
                    "rule": op.rule,
                    "indices": list(op.indices),
                    "labels": [labels[i] for i in op.indices],
                    "points": _rounded(keys.p),
                }
            )
        return {
            "job": self.job.id,
            "cell": self.cell,
            "operations": ops,
            "path": {
                "samples": self.path.samples,
                "length_m": round(self.path.length_m, 6),
                "max_step_m": self.params.max_step_m,
                "start": _rounded(self.path.p[0]),
                "end": _rounded(self.path.p[-1]),
            },
            "warnings": list(self.warnings),
        }


def _rounded(a: np.ndarray) -> Any:
    return np.round(a, 6).tolist()


@dataclass
class _Cursor:
    """The gripper's pose while the plan is built."""

    p: np.ndarray
    q: np.ndarray


_Builder = Callable[[PathJob, Operation, _Cursor, TrajectoryParams], Keys]


def _point(job: PathJob, op: Operation, k: int = -1) -> Point:
    return job.points[op.indices[k]]


_FIXTURE_LABELS = frozenset({"fix", "cornerfix", "corner", "peg", "uclip"})
"""Labels whose point carries a fixture on the track (a clamp, a peg, a U-clip)."""


def _next_fixture(job: PathJob, index: int) -> np.ndarray | None:
    """The labelled point after ``index`` when it carries a fixture, else ``None`` [m].

    A Fix, CornerFix or U-clip shortens its overshoot so that the fingers stay
    clear of it (ours: the paper's secondary trajectories see only their own point).
    """
    if index + 1 >= len(job.points):
        return None
    nxt = job.points[index + 1]
    return nxt.xyz if nxt.label in _FIXTURE_LABELS else None


def _heading_quat(point: Point, d: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    if point.quat_xyzw is not None:
        return np.asarray(point.quat_xyzw, dtype=float)
    if float(np.hypot(d[0], d[1])) < 1e-9:
        return fallback
    return yaw_quat(yaw(d))


def _check_ahead(job: PathJob, op: Operation, cur: _Cursor, target: np.ndarray, what: str) -> None:
    """The gripper must still be short of ``target`` along the labelled leg."""
    index = op.indices[0]
    leg = target - job.points[index - 1].xyz
    if float(np.dot(target - cur.p, leg)) <= 0.0:
        raise PlanError(
            f"the gripper is already past the {what} (too close to the previous operation; "
            "lower overshoot_m or move the point)",
            item=f"point {index}",
        )


def _start(job: PathJob, op: Operation, cur: _Cursor, params: TrajectoryParams) -> Keys:
    return Keys("start", cur.p[None, :].copy(), cur.q[None, :].copy())


_TURN_CLEAR_RAD = np.radians(30.0)
"""A move that turns the gripper more than this right after a fixture first clears it."""


def _move(job: PathJob, op: Operation, cur: _Cursor, params: TrajectoryParams) -> Keys:
    """A straight move to the point, turning the gripper to its heading on the way.

    Turning about the tool point swings the fingers' rear end round it, half a finger
    length behind; right after a fixture (a U-clip's overshoot, a clamp's) that end is
    still beside the fixture. A turn of more than :data:`_TURN_CLEAR_RAD` there is
    made after the fingers have gone ``finger_half_length_m`` further on their
    heading, so the rear end sweeps round a point a whole finger length clear (ours).
    """
    point = _point(job, op)
    q = _heading_quat(point, point.xyz - cur.p, cur.q)
    index = op.indices[0]
    behind = job.points[index - 1].label if index > 0 else ""
    now = Rotation.from_quat(cur.q)
    heading = now.apply([1.0, 0.0, 0.0])
    heading[2] = 0.0
    level = float(np.linalg.norm(heading))  # 0 for fingers along the vertical: no rear end
    turn = Rotation.from_quat(q) * now.inv()
    if behind in _FIXTURE_LABELS and turn.magnitude() > _TURN_CLEAR_RAD and level > 1e-6:
        ahead = cur.p + params.finger_half_length_m * heading / level
        return Keys(op.kind, np.stack([cur.p, ahead, point.xyz]), np.stack([cur.q, cur.q, q]))
    return linear(op.kind, cur.p, cur.q, point.xyz, q)


def _round(job: PathJob, op: Operation, cur: _Cursor, params: TrajectoryParams) -> Keys:
    point = _point(job, op)
    nxt = job.points[op.indices[-1] + 1]
    # a corner or peg point carries a peg: the rounding passes outside it (ours)
    clearance = params.peg_clearance_m if point.label in ("corner", "peg") else 0.0
    return round_corner(cur.p, cur.q, point.xyz, nxt.xyz, params, point.quat_xyzw, clearance)


def _fix(job: PathJob, op: Operation, cur: _Cursor, params: TrajectoryParams) -> Keys:
    point = _point(job, op)
    _check_ahead(job, op, cur, point.xyz, "clamp")
    nxt = _next_fixture(job, point.index)
    return fix(cur.p, cur.q, point.xyz, params, point.quat_xyzw, nxt, f"point {point.index + 1}")


def _uclip(job: PathJob, op: Operation, cur: _Cursor, params: TrajectoryParams) -> Keys:
    point = _point(job, op)
    _check_ahead(job, op, cur, point.xyz, "U-clip")
    nxt = _next_fixture(job, point.index)
    return uclip(cur.p, cur.q, point.xyz, params, point.quat_xyzw, nxt, f"point {point.index + 1}")


def _cornerfix(job: PathJob, op: Operation, cur: _Cursor, params: TrajectoryParams) -> Keys:
    clamp = _point(job, op)
    pivot = job.points[op.indices[0]] if len(op.indices) == 2 else job.points[clamp.index - 1]
    leg = pivot.xyz - job.points[pivot.index - 1].xyz if pivot.index > 0 else pivot.xyz - cur.p
    if float(np.dot(pivot.xyz - cur.p, leg)) <= 0.0:
        raise PlanError(
            f"the gripper is already past the corner point {pivot.index}; "
            "a CornerFix needs the corner ahead of it",
            item=f"point {clamp.index}",
        )
    return cornerfix(
        cur.p,
        cur.q,
        pivot.xyz,
        clamp.xyz,
        params,
        clamp.quat_xyzw,
        _next_fixture(job, clamp.index),
        f"point {clamp.index + 1}",
    )


_HOLDS = frozenset({"start", "fix", "cornerfix", "uclip", "corner", "peg"})
"""Labels of the points that hold the cable where it passes: a via holds nothing."""


def wiring_yaw(job: PathJob, index: int) -> float:
    """A point's wiring direction, along which the cable is inserted there [rad].

    The point's own frame when the job gives one, else the leg into it (out of it at
    the start). The simulated cell lays its clamps and U-clips along it.
    """
    point = job.points[index]
    if point.quat_xyzw is not None:
        x_axis = Rotation.from_quat(point.quat_xyzw).apply([1.0, 0.0, 0.0])
        return math.atan2(float(x_axis[1]), float(x_axis[0]))
    a = job.points[index - 1].xyz if index > 0 else point.xyz
    b = point.xyz if index > 0 else job.points[min(1, len(job.points) - 1)].xyz
    d = b[:2] - a[:2]
    return math.atan2(float(d[1]), float(d[0])) if float(np.hypot(d[0], d[1])) > 1e-9 else 0.0


def entry_warning(job: PathJob, op: Operation, params: TrajectoryParams) -> str | None:
    """Where the cable cannot follow a Fix, CornerFix or U-clip into its channel.

    Taut, the cable runs straight into the channel from the last point that holds it
    (:data:`_HOLDS`; a CornerFix's corner holds it only when it is a corner or peg):
    a via on the way bends the gripper's path, not the cable's. More than
    ``max_entry_angle_deg`` off the channel, the cable does not go in; the plan is
    still made (the gripper can do it) and the message says which via holds nothing.
    """
    if op.kind not in ("fix", "uclip", "cornerfix"):
        return None
    index = op.indices[-1]
    before = op.indices[0] if op.kind == "cornerfix" and len(op.indices) == 2 else index - 1
    held = next(i for i in range(before, -1, -1) if i == 0 or job.points[i].label in _HOLDS)
    run = job.points[index].xyz[:2] - job.points[held].xyz[:2]
    if float(np.hypot(run[0], run[1])) < 1e-9:
        return None
    off = math.atan2(float(run[1]), float(run[0])) - wiring_yaw(job, index)
    angle = math.degrees(abs((off + math.pi) % (2.0 * math.pi) - math.pi))
    if angle <= params.max_entry_angle_deg:
        return None
    what = "U-clip" if op.kind == "uclip" else "clamp"
    vias = [str(i) for i in range(held + 1, index) if job.points[i].label == "via"]
    if len(vias) > 1:
        fix = f"points {', '.join(vias)} (vias) hold nothing; make one a corner or peg, or turn"
    elif vias:
        fix = f"point {vias[0]} (via) holds nothing; make it a corner or peg, or turn"
    else:
        fix = "turn"
    return (
        f"point {index} ({job.points[index].label}): the cable runs straight from point "
        f"{held} ({job.points[held].label}) and reaches the {what} {angle:.0f} deg off "
        f"its channel (max_entry_angle_deg {params.max_entry_angle_deg:g}): it will not go "
        f"in; {fix} the channel along the cable (quat_xyzw)"
    )


_BUILDERS: Mapping[str, _Builder] = {
    "start": _start,
    "move": _move,
    "end": _move,
    "round": _round,
    "fix": _fix,
    "uclip": _uclip,
    "cornerfix": _cornerfix,
}
"""Operation kind -> the secondary trajectory that expands it."""


def build_plan(
    job: PathJob,
    cell: cells.Cell | None = None,
    rules: RuleTable | None = None,
) -> Plan:
    """Rewrite a path job's labels and expand each operation into key poses.

    Args:
        job: a validated path job.
        cell: its cell; loaded by name when ``None``.
        rules: the rule table; the cell's (defaults plus its rules file) when ``None``.

    Raises:
        PlanError: an operation's geometry cannot be built (names the point).
        RewriteError: no rule matches a label.
    """
    cell = cells.load(job.cell) if cell is None else cell
    params = cell_params(cell)
    table = cell_rules(cell) if rules is None else rules
    try:
        operations = rewrite(job.labels, table, xyz=job.xyz, epsilon_m=params.epsilon_m)
        first = job.points[0]
        cur = _Cursor(
            first.xyz.copy(), _heading_quat(first, job.points[1].xyz - first.xyz, yaw_quat(0.0))
        )
        trajectories = []
        warnings: list[str] = []
        steps: list[tuple[float, float]] = []
        for op in operations:
            builder = _BUILDERS[op.kind]
            op_params = params
            for i in op.indices:
                op_params = op_params.with_overrides(job.points[i].params)
            try:
                keys = builder(job, op, cur, op_params)
            except PlanError as exc:
                if exc.item is None:
                    raise PlanError(
                        exc.reason, item=f"point {op.indices[-1]}", field=exc.field
                    ) from exc
                raise
            trajectories.append(keys)
            warning = entry_warning(job, op, op_params)
            if warning is not None:
                warnings.append(warning)
            steps.append((op_params.max_step_m, op_params.max_step_rad))
            cur = _Cursor(keys.p[-1].copy(), keys.q[-1].copy())
        path = interpolate(trajectories, [s[0] for s in steps], [s[1] for s in steps])
    except WireloomError as exc:
        raise type(exc)(
            exc.reason, file=job.source, job=job.id, item=exc.item, field=exc.field
        ) from exc
    return Plan(
        job=job,
        cell=cell.name,
        params=params,
        operations=tuple(operations),
        trajectories=tuple(trajectories),
        path=path,
        warnings=tuple(warnings),
    )
