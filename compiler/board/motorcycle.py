"""MOTORCYCLE's slide planning as pure geometry (motorcycle paper, sec. III-C and III-D).

The paper routes a cable from a connector around a signed sequence of fixtures with
two arms: a leading gripper g_1 slides along a planned path while a following
gripper g_2 manages the slack. This module computes that path and the follower's,
from fixture positions in the board's work frame [m] (z up, only x and y used); it
knows nothing of arms, IK or time.

**Candidate waypoints** (sec. III-C). Around every fixture four candidates lie at a
constant distance from its centre, at 0, 90, 180 and 270 deg (index 0 +x, 1 +y,
2 -x, 3 -y): :func:`candidate_waypoints`.

**The paper's rule** (sec. III-C): with ``d_prev`` the direction from the previous
fixture of the route to ``f_i`` and ``d_next`` the direction from ``f_i`` to the
next one (unit vectors between fixture *centres*), ``r = d_prev + d_next``; the
waypoint is picked by the dominant component of ``r`` and the cross product
``d_prev x d_next`` gives the sense of the wrap. The paper does not say how the
component picks a candidate; our reading (:func:`choose_waypoint`): the dominant
component of ``r`` is the axis the cable travels along past the fixture, and the
waypoint is the candidate *across* that axis, on the side of the fixture the cable
must pass. In the paper the wrap sense comes from the cross product (the route is
given unsigned and the signs are derived); in wireloom the routing carries the signs
(+1 clockwise seen from above: the fixture on the cable's right walking from the
connector; -1 counter-clockwise), so the sign picks the side and the cross product
says whether the requested wrap goes with the turn (the paper's case: the waypoint
lies on the outside of the turn) or against it (the cable must loop around the
fixture, as ``compiler.jobs.board.turning_angles_rad`` counts it).

**Wrap arcs** (ours). One axis-aligned waypoint cannot keep a fixture on the right
side of a cable that turns at it by about 90 deg or more (one leg then runs through
the fixture or past its far side; a seeded sweep in the tests holds the single
waypoint to turns of up to 80 deg), nor tell the sides of a reversal apart, nor
loop around it. :func:`wrap_arc` therefore walks the
candidates in the wrap direction from the *entry* candidate (the one across
``d_prev``) to the *exit* candidate (across ``d_next``), a full circle when a wrap
against the turn enters and leaves by the same candidate. For a wrap with the turn
the arc holds the paper's waypoint (and is just that waypoint unless the turn
crosses a quadrant). :func:`plan_route` routes through the arcs.

**A*** (sec. III-C, [17]): between consecutive waypoints the leader's path is the
shortest 8-connected path on a grid (the board's holes by default) around the
keep-out disks of the fixtures (:func:`astar`), then optionally string-pulled where
the straight chords stay out of the keep-outs and enclose no fixture
(:func:`shortcut`), so the pull never changes which side of a fixture the cable
passes.

**Sliding** (sec. III-D): g_2 follows g_1 offset along the tangent of g_1's path,
here behind it (the follower trails the leader on the cable; Fig. 5's caption has
g_2 "lead with a tangential offset", the text only "offset in the direction of the
tangent line"). Where that offset would make the arms cross (the y order of the two
grippers flips: a YuMi's right arm must stay at lower y than its left) or leave the
board, g_2 instead matches g_1's x at a constant y offset, the paper's fallback.
"""

from __future__ import annotations

import functools
import heapq
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from compiler.errors import NoPathError

if TYPE_CHECKING:
    from compiler.jobs.board import Board, BoardJob

__all__ = [
    "CANDIDATE_ANGLES_DEG",
    "BoardArea",
    "GridSpec",
    "MotorcycleParams",
    "MotorcycleRoute",
    "NoPathError",
    "astar",
    "candidate_waypoints",
    "choose_waypoint",
    "clear_waypoint",
    "inputs_from_job",
    "path_length",
    "plan_route",
    "shortcut",
    "turn_sign",
    "wrap_arc",
]

CANDIDATE_ANGLES_DEG: tuple[float, ...] = (0.0, 90.0, 180.0, 270.0)
"""Directions of the four candidate waypoints from a fixture's centre [deg], by index."""

_DIRS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])  # (4, 2) by index
_FIXTURE_TYPES = ("connector", "peg", "cclip", "uclip", "yclip")  # compiler.jobs.board
_SIGNED_TYPES = ("peg", "cclip")  # compiler.jobs.board.SIGNED_TYPES
_ANGLE_TOL_RAD = 1e-9  # as compiler.jobs.board.turning_angles_rad
_DIST_TOL_M = 1e-12
_TOL_M = 1e-9
_SQRT2 = math.sqrt(2.0)


# --------------------------------------------------------------------------- parameters


@dataclass(frozen=True)
class MotorcycleParams:
    """Parameters of the slide planner.

    The paper names none of these quantities with a symbol and gives none of their
    values (it says "offset by a constant distance", "A* ... avoiding intersections
    with other fixtures", "offset in the direction of the tangent", "a constant offset
    on the y-axis"); every default below is ours, and a cell's ``motorcycle:``
    section (:meth:`from_mapping`) overrides them. The A* grid on the board's holes
    follows the paper's board ("holes at integer intervals").

    Attributes:
        waypoint_offset_m: distance of the candidate waypoints from a fixture's
            centre [m], > ``keep_out_m``. Default 0.03: three hole pitches of the
            yumi-nist board, the cells' ``approach_offset_m``.
        keep_out_m: radius of the disk around a fixture's centre the leader's path
            does not enter [m], >= 0. Default 0.015: the 10 mm peg radius of the
            yumi-nist board plus 5 mm for the cable and the gripper's jaws.
        grid_pitch_m: A* grid resolution [m], > 0, or ``None`` for the board's hole
            pitch (0.010 m on yumi-nist).
        follower_offset_m: how far g_2 trails g_1 along the tangent of g_1's path
            [m], > 0. Default 0.08: room for two YuMi grippers side by side.
        lift_height_m: height of both grippers above the board surface while they
            slide the cable [m], >= 0. Default 0.04: the cells' ``lift_height_m``,
            above a 30 mm fixture.
        y_offset_m: the fallback's constant |y_g2 - y_g1| [m], > 0. Default 0.08,
            equal to ``follower_offset_m`` so the cable between the grippers keeps
            its length when the fallback takes over.
        step_m: largest spacing of the route's samples [m], > 0. Default 0.005: the
            cells' ``max_step_m``.
        shortcut: string-pull the A* paths (:func:`shortcut`); default ``True``.
        tangent_window_m: half-width of the moving average (over the leader's arc
            length) that smooths the tangent the follower is offset along and the
            leader's yaw follows [m], >= 0. Default 0: the polyline's own tangents
            (segment directions, bisectors at vertices), which turn abruptly at the
            vertices; a planner that moves arms along the route sets it (ours).
        blend_m: the follower passes between its tangential and its fallback
            position over this much of the leader's travel [m], >= 0, instead of
            jumping between them. Default 0: the paper's switch (ours).
    """

    waypoint_offset_m: float = 0.03
    keep_out_m: float = 0.015
    grid_pitch_m: float | None = None
    follower_offset_m: float = 0.08
    lift_height_m: float = 0.04
    y_offset_m: float = 0.08
    step_m: float = 0.005
    shortcut: bool = True
    tangent_window_m: float = 0.0
    blend_m: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "shortcut":
                if not isinstance(value, bool):
                    raise ValueError(f"shortcut: expected true or false, got {value!r}")
                continue
            if value is None and f.name == "grid_pitch_m":
                continue
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise ValueError(f"{f.name}: expected a number [m], got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{f.name}: must be finite, got {value!r}")
        positive = ("waypoint_offset_m", "follower_offset_m", "y_offset_m", "step_m")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name}: expected a number > 0 [m], got {getattr(self, name)!r}")
        for name in ("keep_out_m", "lift_height_m", "tangent_window_m", "blend_m"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name}: expected a number >= 0 [m], got {getattr(self, name)!r}")
        if self.grid_pitch_m is not None and self.grid_pitch_m <= 0.0:
            raise ValueError(
                f"grid_pitch_m: expected a number > 0 [m] or null (the board's pitch), got "
                f"{self.grid_pitch_m!r}"
            )
        if self.waypoint_offset_m <= self.keep_out_m:
            raise ValueError(
                f"waypoint_offset_m ({self.waypoint_offset_m!r} m) must exceed keep_out_m "
                f"({self.keep_out_m!r} m): a fixture's waypoints must lie outside its keep-out"
            )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> MotorcycleParams:
        """From a mapping such as a cell's ``motorcycle:`` section; unknown keys are an error.

        Raises:
            ValueError: an unknown key or a value out of range.
        """
        known = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ValueError(f"unknown parameter {unknown[0]!r}; known: {', '.join(known)}")
        return replace(cls(), **dict(data))


@dataclass(frozen=True, eq=False)
class BoardArea:
    """The rectangle of the board the grippers may use, in the work frame.

    Attributes:
        lo: lowest corner (x, y) [m], shape (2,), read-only.
        hi: highest corner (x, y) [m], shape (2,), read-only, > ``lo``.
        pitch_m: the board's hole pitch [m], > 0 (the default A* resolution).
    """

    lo: np.ndarray
    hi: np.ndarray
    pitch_m: float

    def __post_init__(self) -> None:
        lo, hi = _xy(self.lo, "lo"), _xy(self.hi, "hi")
        if not np.all(hi > lo):
            raise ValueError(f"hi {hi.tolist()} must exceed lo {lo.tolist()} in x and y")
        if not (math.isfinite(self.pitch_m) and self.pitch_m > 0.0):
            raise ValueError(f"pitch_m: expected a finite number > 0 [m], got {self.pitch_m!r}")
        for name, arr in (("lo", lo), ("hi", hi)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def from_board(cls, board: Board, margin_m: float = 0.0) -> BoardArea:
        """The rectangle spanned by a board's holes, grown by ``margin_m`` [m] on each side."""
        hi = np.array([(board.columns - 1) * board.pitch_m, (board.rows - 1) * board.pitch_m])
        return cls(lo=np.full(2, -margin_m), hi=hi + margin_m, pitch_m=board.pitch_m)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Whether each point (..., 2) [m] lies in the rectangle (edges included), (...,) bool."""
        p = np.asarray(points, dtype=float)
        inside = (p >= self.lo - _TOL_M) & (p <= self.hi + _TOL_M)
        return np.asarray(np.all(inside, axis=-1))


@dataclass(frozen=True, eq=False)
class GridSpec:
    """The A* grid: node ``(i, j)`` lies at ``origin + pitch * (i, j)``.

    Attributes:
        origin: node (0, 0) [m], shape (2,), read-only.
        pitch: node spacing along x and y [m], > 0.
        shape: number of nodes along x and y, ``(nx, ny)``, each >= 1.
    """

    origin: np.ndarray
    pitch: float
    shape: tuple[int, int]

    def __post_init__(self) -> None:
        origin = _xy(self.origin, "origin")
        origin.setflags(write=False)
        object.__setattr__(self, "origin", origin)
        if not (math.isfinite(self.pitch) and self.pitch > 0.0):
            raise ValueError(f"pitch: expected a finite number > 0 [m], got {self.pitch!r}")
        shape = tuple(self.shape)
        if len(shape) != 2 or not all(isinstance(n, int | np.integer) and n >= 1 for n in shape):
            raise ValueError(f"shape: expected two integers >= 1 (nx, ny), got {self.shape!r}")
        object.__setattr__(self, "shape", (int(shape[0]), int(shape[1])))

    @classmethod
    def covering(cls, lo: np.ndarray, hi: np.ndarray, pitch: float) -> GridSpec:
        """The grid from ``lo`` with as many nodes as fit up to ``hi`` [m]."""
        lo_xy, hi_xy = _xy(lo, "lo"), _xy(hi, "hi")
        n = np.floor((hi_xy - lo_xy) / pitch + 1e-9).astype(int) + 1
        return cls(origin=lo_xy, pitch=float(pitch), shape=(int(n[0]), int(n[1])))

    @property
    def hi(self) -> np.ndarray:
        """The last node (x, y) [m], shape (2,)."""
        return self.origin + self.pitch * (np.array(self.shape) - 1)

    def nodes_xy(self) -> np.ndarray:
        """Every node's position [m], shape (nx, ny, 2)."""
        i = np.arange(self.shape[0])[:, None]
        j = np.arange(self.shape[1])[None, :]
        x = np.broadcast_to(self.origin[0] + self.pitch * i, self.shape)
        y = np.broadcast_to(self.origin[1] + self.pitch * j, self.shape)
        return np.stack([x, y], axis=-1)

    def contains(self, p: np.ndarray) -> bool:
        """Whether point ``p`` (2,) [m] lies in the rectangle spanned by the nodes."""
        tol = 1e-9 * self.pitch
        return bool(np.all(p >= self.origin - tol) and np.all(p <= self.hi + tol))


# --------------------------------------------------------------------------- waypoints


def candidate_waypoints(p_fix: np.ndarray, offset_m: float) -> np.ndarray:
    """The four candidate waypoints around a fixture (sec. III-C), shape (4, 2) [m].

    Row ``k`` lies ``offset_m`` from the centre ``p_fix`` (2,) or (3,) [m] at
    ``CANDIDATE_ANGLES_DEG[k]``: 0 deg (+x), 90 deg (+y), 180 deg (-x), 270 deg (-y).
    """
    if not (math.isfinite(offset_m) and offset_m > 0.0):
        raise ValueError(f"offset_m: expected a finite number > 0 [m], got {offset_m!r}")
    return _xy(p_fix, "p_fix") + offset_m * _DIRS


def turn_sign(p_prev: np.ndarray, p_fix: np.ndarray, p_next: np.ndarray) -> int:
    """Which way the route turns at ``p_fix``: +1 clockwise (right), -1 counter-clockwise.

    The sign of the paper's ``d_prev x d_next`` (sec. III-C), negated so that it
    reads like a routing sign (seen from above, z up): a wrap with ``sign ==
    turn_sign`` follows the turn. 0 for a straight pass or a reversal (within 1e-9
    rad), where the turn gives no sense.
    """
    d_prev, d_next = _legs(p_prev, p_fix, p_next)
    phi = math.atan2(_cross(d_prev, d_next), float(d_prev @ d_next))
    if abs(phi) < _ANGLE_TOL_RAD or abs(phi) > math.pi - _ANGLE_TOL_RAD:
        return 0
    return -1 if phi > 0.0 else 1


def choose_waypoint(
    p_prev: np.ndarray,
    p_fix: np.ndarray,
    p_next: np.ndarray | None,
    sign: int,
    offset_m: float,
) -> tuple[int | None, np.ndarray]:
    """The paper's waypoint for a fixture (sec. III-C): the candidate's index and point.

    Args:
        p_prev: centre of the previous fixture of the route [m], (2,) or (3,).
        p_fix: centre of this fixture, ``f_i`` [m].
        p_next: centre of the next fixture [m], or ``None`` at the route's end (the
            cable then runs straight on: ``d_next = d_prev``).
        sign: the routing sign: +1 clockwise seen from above (the fixture on the
            cable's right, walking from the connector), -1 counter-clockwise, 0 an
            unsigned fixture (connector, U-clip, Y-clip).
        offset_m: the candidates' distance from the centre [m].

    Returns:
        ``(index, point)``: the candidate's index into :func:`candidate_waypoints`
        and its point (2,) [m]; ``(None, p_fix)`` for an unsigned fixture, which the
        cable passes through its centre line.

    The rule: ``d_prev = unit(p_fix - p_prev)``, ``d_next = unit(p_next - p_fix)``,
    ``r = d_prev + d_next``. The dominant component of ``r`` (x on a tie, as in an
    exact 90 deg turn) gives the travel axis ``t`` (+-x or +-y, the sign of that
    component); the waypoint is the candidate in direction ``sign * left(t)``, so
    walking along ``t`` through it the fixture is on the right for +1 and on the left
    for -1. When the wrap follows the turn (``sign == turn_sign(...)``, the paper's
    case, where the cross product sets the sense) this is the outside of the turn;
    against the turn it is the inside, where a cable pulled taut would only pass the
    fixture: :func:`wrap_arc` adds the loop. For a reversal (``r`` = 0) the
    waypoint is the tip of the U-turn, the candidate along ``d_prev``, whatever the
    sign; one waypoint cannot tell the two sides of a reversal apart (the arc can).

    Raises:
        ValueError: a sign not in {-1, 0, 1}, coincident fixtures, or a bad offset.
    """
    if sign not in (-1, 0, 1):
        raise ValueError(f"sign {sign!r} not allowed; valid: +1 (clockwise), -1, 0 (unsigned)")
    candidates = candidate_waypoints(p_fix, offset_m)
    p = _xy(p_fix, "p_fix")
    if sign == 0:
        return None, p
    d_prev, d_next = _legs(p_prev, p_fix, p_next)
    r = d_prev + d_next  # (2,) the paper's resultant direction
    if float(np.linalg.norm(r)) < 1e-9:
        index = _axis_index(d_prev)
    else:
        t = _DIRS[_axis_index(r)]  # (2,) travel axis past the fixture
        index = _axis_index(sign * _left(t))
    return index, candidates[index]


def wrap_arc(
    p_prev: np.ndarray, p_fix: np.ndarray, p_next: np.ndarray | None, sign: int
) -> tuple[int, ...]:
    """The candidates (indices) the cable passes around a signed fixture, in order (ours).

    The entry candidate lies across ``d_prev`` on the wrap's side (direction ``sign *
    left(d_prev)``, quantised by its dominant component), the exit candidate across
    ``d_next``; the arc walks from entry to exit in the wrap direction (clockwise,
    index decreasing, for +1). A wrap against the turn (:func:`turn_sign`) whose
    entry and exit coincide goes a full circle around: a loop, as
    ``compiler.jobs.board.turning_angles_rad`` counts it. Straight passes give one
    candidate, reversals three (the U-turn round the fixture's far side), wraps with
    the turn one or two, wraps against it two to five.

    Raises:
        ValueError: a sign other than +1 or -1, or coincident fixtures.
    """
    if sign not in (-1, 1):
        raise ValueError(f"a wrap needs sign +1 or -1, got {sign!r}")
    d_prev, d_next = _legs(p_prev, p_fix, p_next)
    entry = _axis_index(sign * _left(d_prev))
    exit_ = _axis_index(sign * _left(d_next))
    step = -1 if sign > 0 else 1
    n_steps = ((entry - exit_) if sign > 0 else (exit_ - entry)) % 4
    if n_steps == 0 and p_next is not None and turn_sign(p_prev, p_fix, p_next) == -sign:
        n_steps = 4
    return tuple((entry + step * k) % 4 for k in range(n_steps + 1))


_NUDGE_DEG = (0.0, 15.0, -15.0, 30.0, -30.0, 45.0, -45.0)
"""Turns of a blocked waypoint about its fixture, tried nearest first [deg]."""


def clear_waypoint(
    p: np.ndarray,
    centre: np.ndarray,
    others: np.ndarray,
    keep_out_m: float,
    grid: GridSpec,
) -> np.ndarray:
    """A waypoint moved, if need be, off another fixture's keep-out and onto the grid (ours).

    The paper's candidate ``p`` lies a fixed offset from its fixture's ``centre``; on a
    crowded board it can fall inside a neighbour's keep-out, and at the board's edge
    off the grid, where A* cannot start or end. Such a waypoint is moved to the
    nearest point that is clear: first nearer to its own fixture along the same ray
    (down to just outside the fixture's own keep-out), then turned about the fixture
    by up to 45 degrees either way (:data:`_NUDGE_DEG`), so that it stays in the
    candidate's quadrant and the cable passes the fixture on the same side.

    Args:
        p: the candidate (2,) [m].
        centre: its fixture's centre (2,) [m].
        others: the centres of the fixtures A* keeps out of on the legs that start or
            end at ``p`` (K, 2) [m], ``centre`` not among them.
        keep_out_m: the keep-out radius [m].
        grid: the A* grid.

    Returns:
        ``p`` itself when it is clear; otherwise the first clear point in the order
        above, or ``p`` when none is (A* then names the conflict).
    """
    p, c = _xy(p, "p"), _xy(centre, "centre")
    others = _obstacles(others)

    def clear(q: np.ndarray) -> bool:
        if not grid.contains(q):
            return False
        return not len(others) or bool(np.min(np.linalg.norm(others - q, axis=1)) >= keep_out_m)

    if clear(p):
        return p
    ray = p - c
    offset = float(np.linalg.norm(ray))
    if offset <= keep_out_m:
        return p
    least = keep_out_m + 0.5 * grid.pitch
    radii = [offset]
    r = offset - 0.5 * grid.pitch
    while r >= least - _TOL_M:
        radii.append(r)
        r -= 0.5 * grid.pitch
    for turn in _NUDGE_DEG:
        a = math.radians(turn)
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        u = rot @ (ray / offset)
        for radius in radii:
            q = c + radius * u
            if clear(q):
                return q
    return p


# --------------------------------------------------------------------------- A*


def path_length(path: np.ndarray) -> float:
    """Length of a polyline (M, 2) [m]."""
    p = np.asarray(path, dtype=float)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


def astar(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: np.ndarray,
    keep_out_m: float,
    grid: GridSpec,
) -> np.ndarray:
    """The shortest 8-connected grid path from ``start`` to ``goal`` around keep-outs [17].

    Args:
        start: (2,) [m], inside the grid's rectangle, not inside a keep-out.
        goal: (2,) [m], likewise.
        obstacles: keep-out centres [m], shape (K, 2) (K may be 0).
        keep_out_m: keep-out radius [m], >= 0: no point of the path comes closer to
            an obstacle centre (the boundary is allowed).
        grid: the grid.

    Returns:
        The path (M, 2) [m]: ``start``, grid nodes, ``goal`` (an end that is a node
        appears once). Nodes join their 8 neighbours, ``start`` and ``goal`` the nodes
        within ``sqrt(2) * pitch`` of them (and each other when that close), by
        straight segments clear of every keep-out, at their Euclidean length; the
        heuristic is the Euclidean distance to ``goal``, which no path undercuts
        (admissible and consistent), so the path is optimal on this graph.

    Raises:
        NoPathError: an end off the grid or inside a keep-out, or no path joins them.
        ValueError: malformed arrays or a negative radius.
    """
    s, g = _xy(start, "start"), _xy(goal, "goal")
    c = _obstacles(obstacles)
    if not (math.isfinite(keep_out_m) and keep_out_m >= 0.0):
        raise ValueError(f"keep_out_m: expected a finite number >= 0 [m], got {keep_out_m!r}")
    r = float(keep_out_m) - _DIST_TOL_M
    for name, p in (("start", s), ("goal", g)):
        if not grid.contains(p):
            raise NoPathError(
                f"{name} {_fmt(p)} lies off the grid {_fmt(grid.origin)} .. {_fmt(grid.hi)}",
                field=name,
            )
        if len(c):
            d = np.linalg.norm(c - p, axis=1)
            k = int(np.argmin(d))
            if d[k] < r:
                raise NoPathError(
                    f"{name} {_fmt(p)} lies inside the keep-out of obstacle {k} at {_fmt(c[k])} "
                    f"({d[k]:.4f} m < {keep_out_m:.4f} m)",
                    field=name,
                )
    if float(np.linalg.norm(g - s)) == 0.0:
        return s[None, :].copy()

    nx, ny = grid.shape
    n_nodes = nx * ny
    nodes = grid.nodes_xy().reshape(-1, 2)  # (N, 2)
    xy = nodes.tolist()  # plain floats for the search loop
    pitch = grid.pitch
    moves = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0)]
    free = _edge_free(grid, c, r, moves)  # one flat bool list (N,) per move
    offsets = [(di * ny + dj, pitch * math.hypot(di, dj)) for di, dj in moves]

    reach = _SQRT2 * pitch * (1.0 + 1e-9)
    goal_id = n_nodes
    gx, gy = float(g[0]), float(g[1])
    goal_links = {
        int(k): float(np.linalg.norm(nodes[k] - g))
        for k in np.flatnonzero(np.linalg.norm(nodes - g, axis=1) <= reach)
        if _segment_clear(nodes[k], g, c, r)
    }

    best = [math.inf] * (n_nodes + 1)
    parent = [-2] * (n_nodes + 1)  # -1: linked from start
    heap: list[tuple[float, float, int, int]] = []
    counter = 0

    def push(node: int, cost: float, came_from: int) -> None:
        nonlocal counter
        if cost < best[node]:
            best[node] = cost
            parent[node] = came_from
            hx, hy = (gx, gy) if node == goal_id else xy[node]
            counter += 1
            heapq.heappush(heap, (cost + math.hypot(hx - gx, hy - gy), cost, counter, node))

    for near in np.flatnonzero(np.linalg.norm(nodes - s, axis=1) <= reach):
        if _segment_clear(s, nodes[near], c, r):
            push(int(near), float(np.linalg.norm(nodes[near] - s)), -1)
    if float(np.linalg.norm(g - s)) <= reach and _segment_clear(s, g, c, r):
        push(goal_id, float(np.linalg.norm(g - s)), -1)

    closed = [False] * (n_nodes + 1)
    while heap:
        _, cost, _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = True
        if u == goal_id:
            break
        for (du, length), ok in zip(offsets, free, strict=True):
            if ok[u]:
                v = u + du
                if not closed[v]:
                    push(v, cost + length, u)
        link = goal_links.get(u)
        if link is not None:
            push(goal_id, cost + link, u)
    else:
        raise NoPathError(
            f"no path from {_fmt(s)} to {_fmt(g)} on the {nx} x {ny} grid of pitch "
            f"{pitch:.4f} m around {len(c)} keep-out(s) of radius {keep_out_m:.4f} m"
        )

    chain = []
    u = parent[goal_id]
    while u >= 0:
        chain.append(u)
        u = parent[u]
    points = [s, *(nodes[k] for k in reversed(chain)), g]
    return _dedupe(np.array(points))


def shortcut(path: np.ndarray, obstacles: np.ndarray, keep_out_m: float) -> np.ndarray:
    """String-pull a path: drop vertices while the chord stays clear (ours).

    From each kept vertex the path jumps to the farthest later vertex whose chord
    stays out of every keep-out and whose loop (the path between the two, back along
    the chord) encloses no obstacle centre, so the pulled path passes every obstacle
    on the same side as ``path``. Both ends are kept; the result is no longer than
    ``path``.

    Args:
        path: (M, 2) [m], clear of the keep-outs.
        obstacles: keep-out centres (K, 2) [m].
        keep_out_m: keep-out radius [m].

    Returns:
        The pulled path (M', 2), M' <= M, a subsequence of ``path``.
    """
    p = np.asarray(path, dtype=float)
    c = _obstacles(obstacles)
    r = float(keep_out_m) - _DIST_TOL_M
    if len(p) <= 2:
        return p.copy()
    out = [p[0]]
    i = 0
    while i < len(p) - 1:
        j = len(p) - 1
        while j > i + 1 and not (
            _segment_clear(p[i], p[j], c, r) and not _encloses(p[i : j + 1], c)
        ):
            j -= 1
        out.append(p[j])
        i = j
    return np.array(out)


# --------------------------------------------------------------------------- routes


@dataclass(frozen=True, eq=False)
class MotorcycleRoute:
    """A planned slide: the leader's and the follower's paths over the board.

    All arrays are read-only; positions are in the work frame [m]. M samples along
    the leader's path, at most ``params.step_m`` apart, every vertex of the path
    among them; W waypoints.

    Attributes:
        leader_xy: g_1's path (M, 2): the waypoints joined by the A* legs.
        tangent_xy: unit tangent of the leader's path at each sample (M, 2): the
            direction of travel (the bisector of the two segments at a vertex).
        follower_xy: g_2's path (M, 2): ``leader - follower_offset_m * tangent``
            (trailing the leader) or, where ``fallback``, ``(x_leader, y_leader +-
            y_offset_m)``, the follower on its arm's side; with ``params.blend_m``
            the two are blended next to the fallback's stretches.
        fallback: (M,) bool, where the constant-y fallback was used: the tangential
            follower would have crossed the leader in y or left the board.
        off_board: (M,) bool, where the follower (after the fallback) is still off
            the board area; a planner must deal with these (none on a good route).
        cable_xy: the cable the route implies (N, 2): the leader's path from the
            connector's centre, vertices only (use ``compiler.board.spatial.resample``
            before ``sign_vector``).
        waypoints_xy: the waypoints in route order (W, 2): the connector's centre,
            then each entry's wrap arc (or centre, when unsigned), and a run-out
            point past the last fixture.
        waypoint_entry: (W,) int, the routing entry of each waypoint (the run-out:
            the last entry).
        waypoint_candidate: (W,) int, the candidate index (0..3) of each waypoint,
            -1 for a fixture centre or the run-out.
        waypoint_sample: (W,) int, the index of each waypoint in the samples.
        legs: the paths joining consecutive waypoints, W - 1 arrays (K_i, 2), as
            used (string-pulled when ``params.shortcut``).
        raw_legs: the same legs as A* returned them (the optimal grid paths).
        leg_obstacles: for each leg, the fixture indices it was kept out of (every
            fixture but an unsigned one whose centre the leg starts or ends at).
        leader_is_right: whether g_1 is the right arm (lower y).
        params: the parameters used.
    """

    leader_xy: np.ndarray
    tangent_xy: np.ndarray
    follower_xy: np.ndarray
    fallback: np.ndarray
    off_board: np.ndarray
    cable_xy: np.ndarray
    waypoints_xy: np.ndarray
    waypoint_entry: np.ndarray
    waypoint_candidate: np.ndarray
    waypoint_sample: np.ndarray
    legs: tuple[np.ndarray, ...]
    raw_legs: tuple[np.ndarray, ...]
    leg_obstacles: tuple[tuple[int, ...], ...]
    leader_is_right: bool
    params: MotorcycleParams

    def __post_init__(self) -> None:
        m = len(self.leader_xy)
        w = len(self.waypoints_xy)
        spec: dict[str, tuple[tuple[int, ...], type]] = {
            "leader_xy": ((m, 2), np.float64),
            "tangent_xy": ((m, 2), np.float64),
            "follower_xy": ((m, 2), np.float64),
            "fallback": ((m,), np.bool_),
            "off_board": ((m,), np.bool_),
            "waypoints_xy": ((w, 2), np.float64),
            "waypoint_entry": ((w,), np.int64),
            "waypoint_candidate": ((w,), np.int64),
            "waypoint_sample": ((w,), np.int64),
        }
        for name, (shape, dtype) in spec.items():
            arr: np.ndarray = np.array(getattr(self, name), dtype=dtype)
            if arr.shape != shape:
                raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        cable = np.array(self.cable_xy, dtype=np.float64)
        cable.setflags(write=False)
        object.__setattr__(self, "cable_xy", cable)
        for name in ("legs", "raw_legs"):
            legs = tuple(np.array(leg, dtype=np.float64) for leg in getattr(self, name))
            if len(legs) != max(w - 1, 0):
                raise ValueError(f"{name}: expected {max(w - 1, 0)} legs, got {len(legs)}")
            for leg in legs:
                leg.setflags(write=False)
            object.__setattr__(self, name, legs)

    @property
    def z_m(self) -> float:
        """Height of both grippers while sliding [m] (the board surface is z = 0)."""
        return self.params.lift_height_m

    @property
    def leader_xyz(self) -> np.ndarray:
        """g_1's path at the lift height [m], shape (M, 3)."""
        return _with_z(self.leader_xy, self.z_m)

    @property
    def follower_xyz(self) -> np.ndarray:
        """g_2's path at the lift height [m], shape (M, 3)."""
        return _with_z(self.follower_xy, self.z_m)

    @property
    def length_m(self) -> float:
        """Length of the leader's path [m]."""
        return path_length(self.leader_xy)


def plan_route(
    fixtures_xy: np.ndarray,
    routing: Sequence[tuple[int, int]],
    types: Sequence[str],
    params: MotorcycleParams,
    area: BoardArea,
    *,
    leader_is_right: bool = True,
    force_fallback: np.ndarray | None = None,
) -> MotorcycleRoute:
    """Plan the bimanual slide of a routing (sec. III-C, III-D).

    Args:
        fixtures_xy: fixture centres [m], shape (F, 2) or (F, 3) (z ignored).
        routing: ``(fixture index, sign)`` per entry, indices into ``fixtures_xy``;
            sign +1 clockwise, -1 counter-clockwise (pegs and C-clips), 0 unsigned
            (connectors, U-clips, Y-clips). The first entry is a connector; no
            fixture twice in a row.
        types: each fixture's type, ``connector``, ``peg``, ``cclip``, ``uclip`` or
            ``yclip``, length F.
        params: the planner's parameters.
        area: the board area; the A* grid covers it at ``params.grid_pitch_m`` (the
            area's pitch when ``None``) from ``area.lo``.
        leader_is_right: whether g_1 is the right arm; the follower is then the left
            arm and must stay at higher y.
        force_fallback: (M,) bool over the leader's samples, where the follower
            takes the fallback whatever the offset gives (where a planner found the
            tangential follower out of its arm's reach); ``None`` for none. A mask
            of another length is an error.

    The leader starts at the connector's centre; each signed entry adds its
    :func:`wrap_arc` (which holds :func:`choose_waypoint`'s pick for a wrap with the
    turn; a candidate in another fixture's keep-out or off the grid is moved by
    :func:`clear_waypoint`), each unsigned one its centre, and a run-out point
    ``waypoint_offset_m`` on past the last waypoint keeps the last fixture beside the
    cable rather than at its end. Consecutive waypoints are joined by :func:`astar`
    on the grid around the keep-out of every fixture except an unsigned one whose
    centre the leg starts or ends at (a signed fixture's own waypoints lie outside its
    keep-out, so it stays an obstacle and no leg cuts through the fixture it wraps), then
    :func:`shortcut` when ``params.shortcut``.

    Raises:
        ValueError: a malformed routing (index, sign, type, repeat, no connector
            first) or arrays.
        NoPathError: a waypoint off the grid or in another fixture's keep-out, or
            two waypoints no path joins; the message names the leg and its entries.
    """
    p_fix = _fixtures(fixtures_xy)  # (F, 2)
    n_fix = len(p_fix)
    entries = _routing(routing, types, n_fix)
    pitch = params.grid_pitch_m if params.grid_pitch_m is not None else area.pitch_m
    grid = GridSpec.covering(area.lo, area.hi, pitch)
    offset = params.waypoint_offset_m

    # waypoints: (xy, routing entry, candidate index or -1, unsigned fixture centre or -1)
    wps: list[tuple[np.ndarray, int, int, int]] = []
    for k, (i, sign) in enumerate(entries):
        if sign == 0:
            wps.append((p_fix[i], k, -1, i))
            continue
        p_prev = p_fix[entries[k - 1][0]]
        p_next = p_fix[entries[k + 1][0]] if k + 1 < len(entries) else None
        cands = candidate_waypoints(p_fix[i], offset)
        others = p_fix[[f for f in range(n_fix) if f != i]]
        for idx in wrap_arc(p_prev, p_fix[i], p_next, sign):
            wp = clear_waypoint(cands[idx], p_fix[i], others, params.keep_out_m, grid)
            wps.append((wp, k, idx, -1))
    last_k = len(entries) - 1
    i_last, s_last = entries[last_k]
    if s_last == 0:
        d_out = _unit(p_fix[i_last] - p_fix[entries[last_k - 1][0]])
    else:
        d_out = s_last * _right(_DIRS[wps[-1][2]])  # travel direction at the exit candidate
    tail = np.clip(wps[-1][0] + offset * d_out, area.lo, area.hi)
    if float(np.linalg.norm(tail - wps[-1][0])) > 1e-9:
        wps.append((tail, last_k, -1, -1))

    legs: list[np.ndarray] = []
    raw_legs: list[np.ndarray] = []
    leg_obstacles: list[tuple[int, ...]] = []
    for n in range(len(wps) - 1):
        (a, ka, _, ca), (b, kb, _, cb) = wps[n], wps[n + 1]
        keep = tuple(f for f in range(n_fix) if f not in (ca, cb))
        obstacles = p_fix[list(keep)] if keep else np.zeros((0, 2))
        try:
            raw = astar(a, b, obstacles, params.keep_out_m, grid)
        except NoPathError as exc:
            raise NoPathError(
                f"from routing entry {ka} (fixture {entries[ka][0]}) to entry {kb} (fixture "
                f"{entries[kb][0]}): {exc.reason}",
                item=f"leg {n}",
                field=exc.field,
            ) from exc
        raw_legs.append(raw)
        legs.append(shortcut(raw, obstacles, params.keep_out_m) if params.shortcut else raw)
        leg_obstacles.append(keep)

    vertices = [wps[0][0]]
    vertex_of_wp = [0]
    for leg in legs:  # leg[0] is the waypoint before it; a zero-length leg adds nothing
        vertices.extend(leg[1:])
        vertex_of_wp.append(len(vertices) - 1)
    cable = np.array(vertices)  # (N, 2)
    leader, vertex_sample = _densify(cable, params.step_m)
    tangent = _tangents(leader)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(leader, axis=0), axis=1))])
    if params.tangent_window_m > 0.0:
        tangent = _smoothed_tangents(tangent, arc, params.tangent_window_m)

    sigma = 1.0 if leader_is_right else -1.0  # the follower's side in y
    tangential = leader - params.follower_offset_m * tangent  # (M, 2)
    crossing = sigma * (tangential[:, 1] - leader[:, 1]) < -_TOL_M
    fallback = crossing | ~area.contains(tangential)
    if force_fallback is not None:
        forced = np.asarray(force_fallback, dtype=bool)
        if forced.shape != fallback.shape:
            raise ValueError(
                f"force_fallback: expected shape {fallback.shape} (the leader's samples), "
                f"got {forced.shape}"
            )
        fallback = fallback | forced
    beside = leader + np.array([0.0, sigma * params.y_offset_m])
    if params.blend_m > 0.0 and fallback.any():
        # weight of the fallback position: 1 where it is used, falling linearly to 0
        # over blend_m of the leader's travel; both ends of the blend keep the arms'
        # y order and lie on the (convex) board, so every blend does too
        gap = np.min(np.abs(arc[:, None] - arc[fallback][None, :]), axis=1)
        w = np.clip(1.0 - gap / params.blend_m, 0.0, 1.0)[:, None]
        follower = w * beside + (1.0 - w) * tangential
    else:
        follower = np.where(fallback[:, None], beside, tangential)

    return MotorcycleRoute(
        leader_xy=leader,
        tangent_xy=tangent,
        follower_xy=follower,
        fallback=fallback,
        off_board=~area.contains(follower),
        cable_xy=cable,
        waypoints_xy=np.array([w[0] for w in wps]),
        waypoint_entry=np.array([w[1] for w in wps]),
        waypoint_candidate=np.array([w[2] for w in wps]),
        waypoint_sample=vertex_sample[np.array(vertex_of_wp)],
        legs=tuple(legs),
        raw_legs=tuple(raw_legs),
        leg_obstacles=tuple(leg_obstacles),
        leader_is_right=leader_is_right,
        params=params,
    )


def inputs_from_job(job: BoardJob) -> tuple[np.ndarray, list[tuple[int, int]], list[str]]:
    """A board job's ``(fixtures_xy (F, 2) [m], routing, types)`` for :func:`plan_route`.

    Fixtures keep the job's order; the routing's fixture ids become indices into it.
    """
    index = {f.id: k for k, f in enumerate(job.fixtures)}
    fixtures_xy = np.array([f.xyz[:2] for f in job.fixtures], dtype=float)
    routing = [(index[e.fixture], e.sign) for e in job.routing]
    return fixtures_xy, routing, [f.type for f in job.fixtures]


# --------------------------------------------------------------------------- helpers


def _xy(p: object, name: str) -> np.ndarray:
    arr = np.array(p, dtype=float).reshape(-1)
    if arr.shape not in ((2,), (3,)):
        raise ValueError(f"{name}: expected a point (2,) or (3,), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: not finite: {arr.tolist()}")
    return arr[:2].copy()


def _obstacles(obstacles: object) -> np.ndarray:
    c = np.array(obstacles, dtype=float)
    if c.size == 0:
        return np.zeros((0, 2))
    if c.ndim != 2 or c.shape[1] not in (2, 3):
        raise ValueError(f"obstacles: expected shape (K, 2), got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError("obstacles: not finite")
    return c[:, :2]


def _fixtures(fixtures_xy: object) -> np.ndarray:
    p = np.array(fixtures_xy, dtype=float)
    if p.ndim != 2 or p.shape[1] not in (2, 3) or len(p) < 2:
        raise ValueError(f"fixtures_xy: expected shape (F, 2) with F >= 2, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("fixtures_xy: not finite")
    return p[:, :2]


def _routing(
    routing: Sequence[tuple[int, int]], types: Sequence[str], n_fix: int
) -> list[tuple[int, int]]:
    if len(types) != n_fix:
        raise ValueError(f"types: expected {n_fix} types (one per fixture), got {len(types)}")
    for k, kind in enumerate(types):
        if kind not in _FIXTURE_TYPES:
            raise ValueError(
                f"fixture {k}: unknown fixture type {kind!r}; known: {', '.join(_FIXTURE_TYPES)}"
            )
    if len(routing) < 2:
        raise ValueError(f"routing: a route needs at least two entries, got {len(routing)}")
    out: list[tuple[int, int]] = []
    for k, entry in enumerate(routing):
        if len(entry) != 2:
            raise ValueError(f"routing entry {k}: expected (fixture index, sign), got {entry!r}")
        i, sign = int(entry[0]), int(entry[1])
        if not 0 <= i < n_fix:
            raise ValueError(f"routing entry {k}: fixture index {i} out of range 0..{n_fix - 1}")
        signed = types[i] in _SIGNED_TYPES
        if signed and sign not in (-1, 1):
            raise ValueError(
                f"routing entry {k}: {types[i]} {i} needs sign +1 (clockwise) or -1, got {sign}"
            )
        if not signed and sign != 0:
            raise ValueError(
                f"routing entry {k}: {types[i]} {i} carries no wrap sign (only pegs and "
                f"C-clips do); give 0, not {sign}"
            )
        if k == 0 and types[i] != "connector":
            raise ValueError(
                f"routing entry 0: the route must start at a connector, got {types[i]}"
            )
        if out and out[-1][0] == i:
            raise ValueError(
                f"routing entry {k}: fixture {i} again, as in entry {k - 1} (CRAFT assumption 5)"
            )
        out.append((i, sign))
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise ValueError("two fixtures coincide: no direction")
    return v / n


def _legs(
    p_prev: np.ndarray, p_fix: np.ndarray, p_next: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """``(d_prev, d_next)``: unit directions previous -> fixture -> next, (2,) each."""
    p = _xy(p_fix, "p_fix")
    d_prev = _unit(p - _xy(p_prev, "p_prev"))
    d_next = d_prev if p_next is None else _unit(_xy(p_next, "p_next") - p)
    return d_prev, d_next


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _left(d: np.ndarray) -> np.ndarray:
    return np.array([-d[1], d[0]])


def _right(d: np.ndarray) -> np.ndarray:
    return np.array([d[1], -d[0]])


def _axis_index(v: np.ndarray) -> int:
    """The candidate index of ``v``'s dominant component (x on a tie)."""
    if abs(v[0]) >= abs(v[1]):
        return 0 if v[0] > 0 else 2
    return 1 if v[1] > 0 else 3


def _segment_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from segments ``a -> b`` (..., 2) to points ``c`` (K, 2), shape (..., K)."""
    ab = b - a  # (..., 2)
    ac = c - a[..., None, :]  # (..., K, 2)
    denom = np.sum(ab * ab, axis=-1)[..., None]  # (..., 1)
    t = np.sum(ac * ab[..., None, :], axis=-1) / np.where(denom > 0.0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)  # (..., K)
    foot = a[..., None, :] + t[..., None] * ab[..., None, :]  # (..., K, 2)
    return np.asarray(np.linalg.norm(c - foot, axis=-1))


def _segment_clear(a: np.ndarray, b: np.ndarray, c: np.ndarray, r: float) -> bool:
    return len(c) == 0 or bool(np.all(_segment_distance(a, b, c) >= r))


def _edge_free(
    grid: GridSpec, c: np.ndarray, r: float, moves: Sequence[tuple[int, int]]
) -> list[list[bool]]:
    """For each move, a flat (N,) list: the edge from each node along it is clear.

    An edge is clear when no keep-out blocks it and it stays on the grid; each
    obstacle's blocked edges on a grid are computed once (:func:`_blocked_by`, keyed
    by the grid's numbers), since the searches of a route, and the routes of one job's
    replans, share most obstacles.
    """
    key = (tuple(float(v) for v in grid.origin), float(grid.pitch), tuple(grid.shape))
    free = _on_grid(key[2], tuple(moves)).copy()
    for centre in c:
        free &= ~_blocked_by(*key, float(centre[0]), float(centre[1]), r, tuple(moves))
    return [row.tolist() for row in free]


@functools.lru_cache(maxsize=64)
def _on_grid(shape: tuple[int, int], moves: tuple[tuple[int, int], ...]) -> np.ndarray:
    """(moves, N): the edge from each node along each move ends on the grid."""
    nx, ny = shape
    out = np.zeros((len(moves), nx, ny), dtype=bool)
    for m, (di, dj) in enumerate(moves):
        out[m, max(0, -di) : nx - max(0, di), max(0, -dj) : ny - max(0, dj)] = True
    flat = out.reshape(len(moves), -1)
    flat.setflags(write=False)
    return flat


@functools.lru_cache(maxsize=512)
def _blocked_by(
    origin: tuple[float, ...],
    pitch: float,
    shape: tuple[int, ...],
    cx: float,
    cy: float,
    r: float,
    moves: tuple[tuple[int, int], ...],
) -> np.ndarray:
    """(moves, N): the edge from each node along each move comes nearer ``(cx, cy)`` than r."""
    grid = GridSpec(origin=np.array(origin), pitch=pitch, shape=(int(shape[0]), int(shape[1])))
    nx, ny = grid.shape
    nodes = grid.nodes_xy()  # (nx, ny, 2)
    centre = np.array([[cx, cy]])
    out = np.zeros((len(moves), nx, ny), dtype=bool)
    for m, (di, dj) in enumerate(moves):
        i0, i1 = max(0, -di), nx - max(0, di)
        j0, j1 = max(0, -dj), ny - max(0, dj)
        if i0 < i1 and j0 < j1:
            a = nodes[i0:i1, j0:j1]
            b = nodes[i0 + di : i1 + di, j0 + dj : j1 + dj]
            out[m, i0:i1, j0:j1] = _segment_distance(a, b, centre)[..., 0] < r
    flat = out.reshape(len(moves), -1)
    flat.setflags(write=False)
    return flat


def _encloses(loop: np.ndarray, c: np.ndarray) -> bool:
    """Whether the closed polygon ``loop`` (M, 2) winds around any point of ``c`` (K, 2)."""
    if len(c) == 0 or len(loop) < 3:
        return False
    a = loop[None, :, :] - c[:, None, :]  # (K, M, 2)
    b = np.roll(a, -1, axis=1)
    angle = np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], np.sum(a * b, axis=-1))
    return bool(np.any(np.abs(angle.sum(axis=1)) > math.pi))


def _dedupe(points: np.ndarray) -> np.ndarray:
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-12])
    return points[keep]


def _densify(poly: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Samples at most ``step`` apart keeping every vertex, and each vertex's sample index."""
    out = [poly[:1]]
    vertex_sample = [0]
    count = 1
    for a, b in itertools.pairwise(poly):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / step - 1e-9))
        s = np.arange(1, n + 1)[:, None] / n
        out.append(a + s * (b - a))
        count += n
        vertex_sample.append(count - 1)
    samples = np.concatenate(out)
    samples[np.array(vertex_sample)] = poly  # vertices exactly
    return samples, np.array(vertex_sample, dtype=np.int64)


def _tangents(p: np.ndarray) -> np.ndarray:
    """Unit tangents of a polyline (M, 2): segment directions, bisectors at vertices."""
    if len(p) < 2:
        raise NoPathError("the route has no length")
    seg = np.diff(p, axis=0)
    u = seg / np.linalg.norm(seg, axis=1, keepdims=True)  # (M-1, 2)
    t = np.empty_like(p)
    t[0], t[-1] = u[0], u[-1]
    mid = u[:-1] + u[1:]  # (M-2, 2)
    norm = np.linalg.norm(mid, axis=1, keepdims=True)
    t[1:-1] = np.where(norm > 1e-9, mid / np.where(norm > 1e-9, norm, 1.0), u[1:])
    return t


def _smoothed_tangents(t: np.ndarray, arc: np.ndarray, half_m: float) -> np.ndarray:
    """Tangents (M, 2) averaged over +-``half_m`` of arc length, renormalised.

    Where the average nearly cancels (a reversal sharper than the window) the
    polyline's own tangent is kept.
    """
    c = np.concatenate([np.zeros((1, 2)), np.cumsum(t, axis=0)])  # prefix sums
    lo = np.searchsorted(arc, arc - half_m, side="left")
    hi = np.searchsorted(arc, arc + half_m, side="right")
    mean = (c[hi] - c[lo]) / (hi - lo)[:, None]
    norm = np.linalg.norm(mean, axis=1, keepdims=True)
    ok = norm[:, 0] > 0.2
    out = t.copy()
    out[ok] = mean[ok] / norm[ok]
    return out


def _with_z(xy: np.ndarray, z: float) -> np.ndarray:
    return np.column_stack([xy, np.full(len(xy), z)])


def _fmt(p: np.ndarray) -> str:
    return f"({p[0]:.4f}, {p[1]:.4f})"
