"""The cable's start state: a seeded smooth curve across free space, touching nothing.

As in the CRAFT and switchgear papers the cable starts untangled and unrouted: one end
at its anchor (the connector of a board job, the start point of a path job), the rest
a smooth random curve lying on the board. :func:`start_curve` grows it node by node:
the heading follows a random walk of bounded curvature, and a step that would leave
the region, come near a fixture or near the cable's own earlier part is bent away (the
nearest admissible heading to the random one). A dead end starts a new attempt with
the same random stream, so one seed gives one curve.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from compiler.errors import SimError

__all__ = ["Obstacle", "at_equal_arc", "beside_route", "ramp_m", "start_curve"]


@dataclass(frozen=True)
class Obstacle:
    """A round keep-out on the board: a fixture's footprint plus clearance.

    Attributes:
        xy: centre in the work frame [m], shape (2,).
        radius_m: no cable node comes closer than this [m].
        from_node: the obstacle applies from this node on (the anchor's own
            fixture lets the first nodes leave it).
    """

    xy: tuple[float, float]
    radius_m: float
    from_node: int = 0


def start_curve(
    anchor_xy: Sequence[float],
    heading_rad: float,
    length_m: float,
    nodes: int,
    region: tuple[tuple[float, float], tuple[float, float]],
    obstacles: Sequence[Obstacle],
    *,
    seed: int,
    spacing_m: float,
    max_turn_rad: float = math.radians(35.0),
    attempts: int = 200,
) -> np.ndarray:
    """A smooth random curve from ``anchor_xy`` [m]: ``nodes`` points, shape (nodes, 2).

    Args:
        anchor_xy: the first node [m].
        heading_rad: the direction of the first segment [rad] (out of the anchor).
        length_m: the curve's length [m] (segments are equal).
        nodes: number of nodes (>= 2).
        region: ``((x_lo, y_lo), (x_hi, y_hi))`` the nodes stay in [m].
        obstacles: keep-outs no node enters.
        seed: the random seed; the same seed gives the same curve.
        spacing_m: least distance between a node and the curve's earlier,
            non-neighbouring nodes [m].
        max_turn_rad: largest heading change per segment [rad].
        attempts: how many curves to try before giving up.

    Raises:
        SimError: no curve fits (the message says why the last attempt failed).
    """
    if nodes < 2:
        raise ValueError(f"nodes must be >= 2, got {nodes}")
    step = length_m / (nodes - 1)
    (x_lo, y_lo), (x_hi, y_hi) = region
    lo = np.array([x_lo, y_lo])
    hi = np.array([x_hi, y_hi])
    centres = np.array([o.xy for o in obstacles], dtype=float).reshape(-1, 2)
    radii = np.array([o.radius_m for o in obstacles], dtype=float)
    starts = np.array([o.from_node for o in obstacles], dtype=int)
    rng = np.random.default_rng(seed)
    candidates = np.radians(np.arange(-60, 61, 5)) * (max_turn_rad / math.radians(60.0))
    neighbours = max(2, math.ceil(2.0 * spacing_m / step) + 1)
    ahead = 4  # straight steps looked ahead per candidate heading
    reach = np.arange(1, ahead + 2)[None, :, None] * step  # (1, A+1, 1)
    reason = "no attempt made"
    pts = np.empty((nodes, 2))
    for _ in range(attempts):
        pts[0] = anchor_xy
        heading = heading_rad
        curvature = 0.0
        ok = True
        for k in range(1, nodes):
            curvature = 0.85 * curvature + rng.normal(0.0, 0.35 * max_turn_rad)
            wish = float(np.clip(curvature, -max_turn_rad, max_turn_rad))
            turns = candidates if k > 1 else np.zeros(1)  # straight out of the anchor
            h = heading + turns  # (C,)
            u = np.stack([np.cos(h), np.sin(h)], axis=1)[:, None, :]  # (C, 1, 2)
            p = pts[k - 1] + reach * u  # (C, A+1, 2): the next node, then straight on
            bad = np.zeros(p.shape[:2], dtype=bool)
            if k > 1:
                bad |= np.any((p < lo) | (p > hi), axis=2)
            active = starts <= k
            if active.any():
                gap = np.linalg.norm(p[:, :, None, :] - centres[active], axis=3)  # (C, A+1, O)
                bad |= np.any(gap < radii[active], axis=2)
            if k > neighbours:
                older = pts[: k - neighbours]
                near = np.linalg.norm(p[:, :, None, :] - older, axis=3).min(axis=2)
                bad |= near < spacing_m
            first_bad = np.where(bad.any(axis=1), bad.argmax(axis=1), ahead + 1)  # (C,)
            usable = first_bad > 0
            if not usable.any():
                ok = False
                reason = f"dead end at node {k} of {nodes} ({k * step:.2f} m along)"
                break
            # prefer headings with room ahead, then the random wish
            score = -np.minimum(first_bad - 1, ahead) + np.abs(turns - wish) / max_turn_rad
            score[~usable] = np.inf
            c = int(np.argmin(score))
            heading = float(h[c])
            curvature = float(turns[c])
            pts[k] = p[c, 0]
        if ok:
            return pts.copy()
    raise SimError(
        f"no cable start state of {length_m:.2f} m fits the free board space "
        f"after {attempts} attempts ({reason}); try another --seed or a shorter cable"
    )


def ramp_m(offset_m: float) -> float:
    """The length of :func:`beside_route`'s move off the route to ``offset_m`` [m]."""
    return max(2.0 * offset_m, 0.05)


def at_equal_arc(curve: np.ndarray, step: float, nodes: int) -> np.ndarray:
    """``nodes`` points at equal arc length ``step`` along a polyline (M, 2 or 3) [m].

    The points lie on the polyline, from its first point; past its end they stay at it.
    """
    seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.arange(nodes) * step
    return np.column_stack([np.interp(s, cum, curve[:, k]) for k in range(curve.shape[1])])


def beside_route(
    route_xy: np.ndarray,
    start_xy: Sequence[float] | np.ndarray,
    length_m: float,
    nodes: int,
    *,
    side: float,
    offset_m: float,
    along_m: float,
    seed: int,
    wobble_m: float = 0.01,
) -> np.ndarray:
    """A cable laid out beside a path job's route, ``nodes`` points (nodes, 2) [m].

    From ``start_xy`` (on the route's first leg, behind its start) the cable runs
    ``along_m`` along the route (through the gripper's first grasp), then moves off
    sideways and follows the route offset by ``offset_m`` on ``side`` (+1 left of the
    direction of travel, -1 right) with a seeded smooth wobble of up to ``wobble_m``,
    and runs straight on past the route's end when it is longer than the route. A
    gripper sliding along the route pulls such a cable in from ahead of it, as a cable
    fed along the route is; nodes are ``length_m / (nodes - 1)`` apart along it.

    Args:
        route_xy: the route's points (K >= 2, 2) [m].
        start_xy: the cable's first node [m], on the line of the first leg.
        length_m: the cable's length [m].
        nodes: number of nodes (>= 2).
        side: +1 or -1.
        offset_m: the offset from the route [m].
        along_m: how far the cable runs on the route before it moves off [m].
        seed: the seed of the wobble.
        wobble_m: the largest change of the offset [m].
    """
    route = np.asarray(route_xy, dtype=float)
    legs = np.diff(route, axis=0)
    keep = np.linalg.norm(legs, axis=1) > 1e-9
    route = np.vstack([route[:1], route[1:][keep]])
    legs = np.diff(route, axis=0)
    dirs = legs / np.linalg.norm(legs, axis=1)[:, None]
    normals = np.column_stack([-dirs[:, 1], dirs[:, 0]]) * side
    start = np.asarray(start_xy, dtype=float)
    # the offset line: each leg shifted, joined at its corners (mitred, bounded)
    line = [route[0] + offset_m * normals[0]]
    for k in range(1, len(dirs)):
        n = normals[k - 1] + normals[k]
        n /= max(float(np.linalg.norm(n)), 1e-9)
        line.append(route[k] + n * offset_m / max(float(n @ normals[k]), 0.5))
    line.append(route[-1] + offset_m * normals[-1])
    line.append(line[-1] + dirs[-1] * (length_m + 1.0))  # straight on past the end
    offset_line = np.array(line)
    # densely: along the route from the start, a smooth ramp sideways, the offset line
    ramp = ramp_m(offset_m)
    behind = float((route[0] - start) @ dirs[0])
    first = float(np.linalg.norm(legs[0])) + behind
    s = np.arange(0.0, min(first, along_m + ramp), 0.002)
    w = np.clip((s - along_m) / ramp, 0.0, 1.0)
    w = w * w * (3.0 - 2.0 * w)  # smoothstep
    dense = [start + np.outer(s, dirs[0]) + np.outer(w * offset_m, normals[0])]
    # the offset line from where the ramp left off
    tail_from = start + dirs[0] * (s[-1] + 0.002) + normals[0] * offset_m * w[-1]
    seg = np.diff(offset_line, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    t0 = float((tail_from - offset_line[0]) @ (seg[0] / seg_len[0]))
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    u = np.arange(max(t0, 0.0), cum[-1], 0.002)
    dense.append(
        np.column_stack(
            [np.interp(u, cum, offset_line[:, 0]), np.interp(u, cum, offset_line[:, 1])]
        )
    )
    curve = np.vstack(dense)
    # a seeded smooth wobble of the offset, fading in after the ramp
    rng = np.random.default_rng(seed)
    knots = rng.uniform(-wobble_m, wobble_m, 12)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])
    phase = np.interp(arc / max(arc[-1], 1e-9), np.linspace(0.0, 1.0, knots.size), knots)
    fade = np.clip((arc - along_m - ramp) / ramp, 0.0, 1.0)
    tangent = np.gradient(curve, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1), 1e-12)[:, None]
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]]) * side
    curve = curve + (phase * fade)[:, None] * normal
    return at_equal_arc(curve, length_m / (nodes - 1), nodes)
