"""Board jobs (``kind: board``): fixtures on a hole board and a signed routing.

A board job names the fixtures mounted on a cell's board (the CRAFT paper's fixture
arrangement A) and the order the cable visits them (its routing configuration C): a
list of fixture ids whose sign is the wrap direction, ``+`` (or none) clockwise and
``-`` counter-clockwise, seen from above. Only pegs and C-clips carry a sign.

Fixture id 0 (the paper's connector F_0) cannot carry a sign: ``-0 == 0`` in YAML and
JSON, so a counter-clockwise wrap around it cannot be written. A fixture with id 0
must therefore be a connector, a U-clip or a Y-clip; a peg or C-clip with id 0 is
refused.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import cells
from compiler.jobs.path import Cable, _canonical_digest, _Checker

__all__ = [
    "FIXTURE_TYPES",
    "PLANNERS",
    "SIGNED_TYPES",
    "Board",
    "BoardJob",
    "Fixture",
    "RouteEntry",
    "parse_board_job",
    "turning_angles_rad",
]

FIXTURE_TYPES: tuple[str, ...] = ("connector", "peg", "cclip", "uclip", "yclip")
"""The fixture types of the board job format."""

SIGNED_TYPES: tuple[str, ...] = ("peg", "cclip")
"""Fixture types the cable wraps around, whose routing entries carry a sign."""

PLANNERS: tuple[str, ...] = ("craft", "motorcycle")
"""The board planners."""

DEFAULT_CLEARANCE_M = 0.02
"""Least fixture-to-fixture distance [m] of a board that names no ``clearance_m``."""

DEFAULT_PEG_RADIUS_M = 0.01
"""Peg radius [m] of a board that names no ``peg_radius_m``."""

DEFAULT_RIM_M = 0.02
"""Plate beyond the outermost holes [m] of a board that names no ``rim_m``."""

_TOP_KEYS = (
    "kind",
    "id",
    "cell",
    "cable",
    "planner",
    "fixtures",
    "routing",
    "description",
    "product",
)
_FIXTURE_KEYS = ("id", "type", "grid", "yaw_deg")
_CABLE_KEYS = ("diameter_mm", "length_m", "type")
_ANGLE_TOL_RAD = 1e-9
_DIST_TOL_M = 1e-9


@dataclass(frozen=True)
class Board:
    """The hole board of a cell (``board:`` in ``cell.yaml``).

    Hole ``[column, row]`` (1-based) lies at ``((column - 1) * pitch_m,
    (row - 1) * pitch_m, 0)`` in the cell's work frame.

    Attributes:
        cell: the cell's name.
        columns: number of hole columns, along the work frame's x.
        rows: number of hole rows, along the work frame's y.
        pitch_m: hole spacing [m].
        clearance_m: least distance between two fixtures' centres [m].
        peg_radius_m: outer radius of a peg (and C-clip) [m].
        rim_m: how far the plate reaches beyond the outermost holes [m]; a gripper
            may slide the cable over it (MOTORCYCLE's waypoints round a fixture in
            the outermost holes lie there).
    """

    cell: str
    columns: int
    rows: int
    pitch_m: float
    clearance_m: float = DEFAULT_CLEARANCE_M
    peg_radius_m: float = DEFAULT_PEG_RADIUS_M
    rim_m: float = DEFAULT_RIM_M

    @classmethod
    def from_cell(cls, cell: cells.Cell) -> Board:
        """Read a cell's ``board:`` section.

        Raises:
            cells.CellError: the cell has no board, or its board section is malformed.
        """
        raw = cell.data.get("board")
        if raw is None:
            raise cells.CellError(
                f"cell {cell.name} has no board (its cell.yaml has no board: section)",
                cell=cell.name,
                field="board",
            )
        if not isinstance(raw, Mapping):
            raise cells.CellError(
                f"cell {cell.name}: board: expected a mapping", cell=cell.name, field="board"
            )

        def count(key: str) -> int:
            value = raw.get(key)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise cells.CellError(
                    f"cell {cell.name}: board.{key}: expected an integer >= 1, got {value!r}",
                    cell=cell.name,
                    field=f"board.{key}",
                )
            return value

        def length(key: str, default: float | None, allow_zero: bool) -> float:
            value = raw.get(key, default)
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            if ok:
                out = float(value)
                if math.isfinite(out) and (out > 0.0 or (allow_zero and out == 0.0)):
                    return out
            bound = ">= 0" if allow_zero else "> 0"
            raise cells.CellError(
                f"cell {cell.name}: board.{key}: expected a number {bound} [m], got {value!r}",
                cell=cell.name,
                field=f"board.{key}",
            )

        return cls(
            cell=cell.name,
            columns=count("columns"),
            rows=count("rows"),
            pitch_m=length("pitch_m", None, allow_zero=False),
            clearance_m=length("clearance_m", DEFAULT_CLEARANCE_M, allow_zero=True),
            peg_radius_m=length("peg_radius_m", DEFAULT_PEG_RADIUS_M, allow_zero=True),
            rim_m=length("rim_m", DEFAULT_RIM_M, allow_zero=True),
        )

    def contains(self, column: int, row: int) -> bool:
        """Whether hole ``[column, row]`` (1-based) is on the board."""
        return 1 <= column <= self.columns and 1 <= row <= self.rows

    def hole_xyz(self, column: int, row: int) -> np.ndarray:
        """Position of hole ``[column, row]`` in the work frame [m], shape (3,), read-only."""
        out = np.array([(column - 1) * self.pitch_m, (row - 1) * self.pitch_m, 0.0])
        out.setflags(write=False)
        return out

    def describe(self) -> str:
        """The board's size, for messages."""
        return (
            f"{self.columns} columns x {self.rows} rows "
            f"(column 1..{self.columns}, row 1..{self.rows})"
        )


@dataclass(frozen=True)
class Fixture:
    """One fixture mounted on the board.

    Attributes:
        id: the fixture's integer id (>= 0), unique within the job.
        type: one of :data:`FIXTURE_TYPES`.
        grid: the mounting hole ``(column, row)``, 1-based.
        yaw_deg: orientation on the board [deg] (U- and Y-clips), or ``None`` to
            follow the route.
        xyz: the hole's position in the cell's work frame [m], shape (3,), read-only.
    """

    id: int
    type: str
    grid: tuple[int, int]
    yaw_deg: float | None
    xyz: np.ndarray

    @property
    def signed(self) -> bool:
        """Whether the cable wraps around it (a peg or C-clip), so its entries carry a sign."""
        return self.type in SIGNED_TYPES


@dataclass(frozen=True)
class RouteEntry:
    """One entry of the routing.

    Attributes:
        fixture: the fixture id.
        sign: wrap direction seen from above: +1 clockwise, -1 counter-clockwise, 0 for
            a fixture without a sign (connector, U-clip, Y-clip).
    """

    fixture: int
    sign: int


@dataclass(frozen=True)
class BoardJob:
    """A validated ``kind: board`` job.

    Attributes:
        id: job id.
        cell: name of the cell the job runs on (a cell with a board).
        cable: the cable.
        planner: ``craft`` or ``motorcycle``.
        fixtures: the fixtures mounted on the board, in file order.
        routing: the entries the cable visits, at least two, a connector first.
        source: the file the job was read from (for messages).
        digest: SHA-256 of the job's canonical JSON form.
    """

    id: str
    cell: str
    cable: Cable
    planner: str
    fixtures: tuple[Fixture, ...]
    routing: tuple[RouteEntry, ...]
    source: str = ""
    digest: str = ""

    def fixture(self, fixture_id: int) -> Fixture:
        """The fixture with this id.

        Raises:
            KeyError: no fixture has this id.
        """
        for f in self.fixtures:
            if f.id == fixture_id:
                return f
        raise KeyError(fixture_id)

    def route_fixtures(self) -> tuple[Fixture, ...]:
        """The fixture of each routing entry, in route order (repeats included)."""
        by_id = {f.id: f for f in self.fixtures}
        return tuple(by_id[e.fixture] for e in self.routing)

    def route_xyz(self) -> np.ndarray:
        """The routing polyline through the fixture centres [m], shape (n, 3)."""
        return np.stack([f.xyz for f in self.route_fixtures()])

    def route_length_m(self) -> float:
        """Length of the routing polyline through the fixture centres [m]."""
        return float(np.linalg.norm(np.diff(self.route_xyz(), axis=0), axis=1).sum())

    def turning_angles_rad(self) -> np.ndarray:
        """Signed turning of the cable at each routing entry [rad], shape (n,).

        See :func:`turning_angles_rad`; counter-clockwise (seen from above) positive.
        """
        return turning_angles_rad(self.route_xyz(), [e.sign for e in self.routing])

    def wrap_length_m(self, peg_radius_m: float) -> float:
        """Cable wrapped around the pegs and C-clips of the route [m]: sum of r * |turn|."""
        turns = np.abs(self.turning_angles_rad())
        signed = np.array([f.signed for f in self.route_fixtures()])
        return float(peg_radius_m * turns[signed].sum())


def turning_angles_rad(p_work: np.ndarray, signs: Sequence[int]) -> np.ndarray:
    """Signed turning of the cable at each vertex of a routing polyline [rad], shape (n,).

    ``p_work`` are the fixture centres in route order [m], shape (n, 3) (only x and y
    are used); ``signs`` the wrap sign of each entry (+1 clockwise, -1
    counter-clockwise, 0 none). The result is counter-clockwise positive, seen from
    above (about the work frame's z, which points up).

    At an interior vertex the polyline turns by ``phi`` in (-pi, pi], the angle from
    the incoming leg to the outgoing one. An unsigned entry turns by ``phi``. A signed
    entry wraps the cable around the fixture in its direction: when ``phi`` already
    turns that way (or is a reversal, |phi| = pi) the turn is ``phi``; when it turns
    the other way the cable loops around the fixture and the turn is ``phi`` plus a
    full turn in the wrap's direction (``phi - 2 pi`` clockwise, ``phi + 2 pi``
    counter-clockwise), so its size is ``2 pi - |phi|``. A straight pass (``phi = 0``)
    turns by 0 whatever the sign: the cable runs past the fixture on the side its sign
    gives. The first and the last entries have one leg only and turn by 0.
    """
    p = np.asarray(p_work, dtype=float)
    n = len(p)
    out = np.zeros(n)
    for k in range(1, n - 1):
        u = p[k, :2] - p[k - 1, :2]  # incoming leg, (2,)
        v = p[k + 1, :2] - p[k, :2]  # outgoing leg, (2,)
        if np.linalg.norm(u) < _DIST_TOL_M or np.linalg.norm(v) < _DIST_TOL_M:
            continue
        phi = math.atan2(float(u[0] * v[1] - u[1] * v[0]), float(u @ v))
        sign = int(signs[k])
        if abs(phi) < _ANGLE_TOL_RAD:
            phi = 0.0
        elif abs(phi) > math.pi - _ANGLE_TOL_RAD:
            phi = -math.pi if sign > 0 else math.pi
        elif sign > 0 and phi > 0.0:
            phi -= 2.0 * math.pi
        elif sign < 0 and phi < 0.0:
            phi += 2.0 * math.pi
        out[k] = phi
    return out


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def parse_board_job(data: Mapping[str, Any], source: str = "<job>") -> BoardJob:
    """Validate the mapping of a ``kind: board`` job.

    Checks the fields and their types; a known cell with a board; unique fixture ids,
    known fixture types, grid holes on the board, fixture centres no closer than the
    board's clearance, finite yaws; a routing of at least two entries that name
    fixtures by id, a connector first, no fixture twice in a row (CRAFT assumption 5),
    signs only on pegs and C-clips; and a cable at least as long as the route (the
    polyline through the fixture centres plus the arcs wrapped around pegs and
    C-clips).

    Raises:
        JobError: naming the file, the job, the item (``fixture 3``, ``routing entry
            2``) and the field.
    """
    chk = _Checker(source)
    job_id = data.get("id")
    if _is_int(job_id):
        job_id = str(job_id)
    if not isinstance(job_id, str) or not job_id.strip():
        raise chk.fail(f"expected a non-empty job id, got {job_id!r}", field="id")
    chk.job = job_id
    for key in data:
        if key not in _TOP_KEYS:
            raise chk.fail(f"unknown key {key!r}; known: {', '.join(_TOP_KEYS)}", field=str(key))

    cell_name = data.get("cell")
    if not isinstance(cell_name, str):
        raise chk.fail(f"expected a cell name, got {cell_name!r}", field="cell")
    try:
        board = Board.from_cell(cells.load(cell_name))
    except cells.CellError as exc:
        raise chk.fail(str(exc), field="cell") from exc

    cable = _parse_cable(chk, data.get("cable"))
    planner = data.get("planner", "craft")
    if planner not in PLANNERS:
        raise chk.fail(
            f"unknown planner {planner!r}; known: {', '.join(PLANNERS)}", field="planner"
        )

    raw_fixtures = data.get("fixtures")
    if not isinstance(raw_fixtures, list) or not raw_fixtures:
        raise chk.fail(
            f"expected a non-empty list of fixtures, got {raw_fixtures!r}", field="fixtures"
        )
    fixtures: list[Fixture] = []
    index_of: dict[int, int] = {}
    for k, raw in enumerate(raw_fixtures):
        fixture = _parse_fixture(chk, board, k, raw)
        if fixture.id in index_of:
            raise chk.fail(
                f"duplicate fixture id {fixture.id} (fixtures at index {index_of[fixture.id]} "
                f"and {k})",
                f"fixture {fixture.id}",
                "id",
            )
        index_of[fixture.id] = k
        fixtures.append(fixture)
    for a, b in itertools.combinations(fixtures, 2):
        distance = float(np.linalg.norm(b.xyz - a.xyz))
        if distance < board.clearance_m - _DIST_TOL_M:
            raise chk.fail(
                f"hole {list(b.grid)} is {distance:.3f} m from fixture {a.id} (hole "
                f"{list(a.grid)}), closer than the clearance of cell {board.cell} "
                f"({board.clearance_m:.3f} m)",
                f"fixture {b.id}",
                "grid",
            )

    routing = _parse_routing(chk, {f.id: f for f in fixtures}, data.get("routing"))
    job = BoardJob(
        id=job_id,
        cell=cell_name,
        cable=cable,
        planner=str(planner),
        fixtures=tuple(fixtures),
        routing=routing,
        source=source,
        digest=_canonical_digest(data),
    )
    polyline = job.route_length_m()
    wrapped = job.wrap_length_m(board.peg_radius_m)
    needed = polyline + wrapped
    if cable.length_m < needed:
        raise chk.fail(
            f"the cable ({cable.length_m:.3f} m) is shorter than the route needs "
            f"({needed:.3f} m: {polyline:.3f} m between the fixture centres and {wrapped:.3f} m "
            f"wrapped around pegs and C-clips of radius {board.peg_radius_m:.3f} m)",
            field="cable.length_m",
        )
    return job


def _parse_cable(chk: _Checker, raw: Any) -> Cable:
    if not isinstance(raw, Mapping):
        raise chk.fail("expected a mapping {diameter_mm, length_m}", field="cable")
    for key in raw:
        if key not in _CABLE_KEYS:
            raise chk.fail(f"unknown key {key!r}; known: {', '.join(_CABLE_KEYS)}", field="cable")
    return Cable(
        diameter_m=chk.number(raw.get("diameter_mm"), "cable.diameter_mm") / 1000.0,
        length_m=chk.number(raw.get("length_m"), "cable.length_m"),
    )


def _parse_fixture(chk: _Checker, board: Board, index: int, raw: Any) -> Fixture:
    item = f"fixture at index {index}"
    if not isinstance(raw, Mapping):
        raise chk.fail(f"expected a mapping with id, type and grid, got {raw!r}", item)
    raw_id = raw.get("id")
    if not isinstance(raw_id, int) or isinstance(raw_id, bool) or raw_id < 0:
        raise chk.fail(f"expected an integer id >= 0, got {raw_id!r}", item, "id")
    fixture_id = int(raw_id)
    item = f"fixture {fixture_id}"
    for key in raw:
        if key not in _FIXTURE_KEYS:
            raise chk.fail(
                f"unknown key {key!r}; known: {', '.join(_FIXTURE_KEYS)}", item, str(key)
            )
    kind = raw.get("type")
    if kind not in FIXTURE_TYPES:
        raise chk.fail(
            f"unknown fixture type {kind!r}; known: {', '.join(FIXTURE_TYPES)}", item, "type"
        )
    if fixture_id == 0 and kind in SIGNED_TYPES:
        raise chk.fail(
            f"fixture 0 cannot be a {kind}: its routing entries cannot carry a sign "
            "(-0 == 0); make it a connector, uclip or yclip, or give it another id",
            item,
            "type",
        )
    grid = raw.get("grid")
    if not (isinstance(grid, list | tuple) and len(grid) == 2 and all(map(_is_int, grid))):
        raise chk.fail(f"expected two integers [column, row], got {grid!r}", item, "grid")
    column, row = int(grid[0]), int(grid[1])
    if not board.contains(column, row):
        raise chk.fail(
            f"hole [{column}, {row}] is off the board of cell {board.cell}: {board.describe()}",
            item,
            "grid",
        )
    yaw = raw.get("yaw_deg")
    yaw_deg = None if yaw is None else chk.number(yaw, "yaw_deg", item, positive=False)
    return Fixture(
        id=fixture_id,
        type=str(kind),
        grid=(column, row),
        yaw_deg=yaw_deg,
        xyz=board.hole_xyz(column, row),
    )


def _parse_routing(
    chk: _Checker, fixtures: Mapping[int, Fixture], raw: Any
) -> tuple[RouteEntry, ...]:
    if not isinstance(raw, list):
        raise chk.fail(f"expected a list of signed fixture ids, got {raw!r}", field="routing")
    if len(raw) < 2:
        raise chk.fail(f"a route needs at least two entries, got {len(raw)}", field="routing")
    known = ", ".join(str(i) for i in sorted(fixtures))
    entries: list[RouteEntry] = []
    for k, value in enumerate(raw):
        item = f"routing entry {k}"
        if not _is_int(value):
            raise chk.fail(
                f"expected a fixture id (an integer, negative for counter-clockwise), got "
                f"{value!r}",
                item,
                "fixture",
            )
        fixture_id = abs(int(value))
        fixture = fixtures.get(fixture_id)
        if fixture is None:
            raise chk.fail(f"no fixture has id {fixture_id}; known: {known}", item, "fixture")
        if fixture.signed:
            sign = -1 if value < 0 else 1
        elif value < 0:
            raise chk.fail(
                f"{fixture.type} {fixture_id} carries no wrap sign (only pegs and C-clips "
                f"do); write {fixture_id}, not {value}",
                item,
                "sign",
            )
        else:
            sign = 0
        if k == 0 and fixture.type != "connector":
            raise chk.fail(
                f"the route must start at a connector, got {fixture.type} {fixture_id}",
                item,
                "fixture",
            )
        if entries and entries[-1].fixture == fixture_id:
            raise chk.fail(
                f"fixture {fixture_id} again, as in entry {k - 1}: no two consecutive entries "
                "may name the same fixture (CRAFT assumption 5)",
                item,
                "fixture",
            )
        entries.append(RouteEntry(fixture=fixture_id, sign=sign))
    return tuple(entries)
