"""The CornerFix secondary trajectory (switchgear paper, sec. III.B.2, Fig. 7)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from compiler.errors import PlanError
from compiler.trajectories.base import (
    Z_UP,
    Keys,
    horizontal_unit,
    left_normal,
    yaw,
    yaw_quat,
)
from compiler.trajectories.fix import fitting_overshoot
from compiler.trajectories.params import TrajectoryParams

__all__ = ["CornerFixGeometry", "cornerfix", "cornerfix_geometry"]


@dataclass(frozen=True)
class CornerFixGeometry:
    """The characteristic points of a CornerFix.

    Attributes:
        p_side: where the elongation has moved ``peg_clearance_m`` to the outside
            of the turn, beside the line into the corner [m] (ours); at the lower
            of the gripper's height and the clamp's.
        p_int: end of the elongation [m]: |P_start P_peg| + |P_peg P_end| from
            ``p_start`` (the paper's length; at most ``max_elongation_m`` past the
            peg, ours), as high as ``p_side``, ``peg_clearance_m`` to the outside
            of the line into the corner (ours).
        p_end: the insertion point ahead of the clamp [m] (the overshoot past it).
        turn_rad: signed rotation of the gripper about the peg from ``p_int`` to
            ``p_end``, counter-clockwise positive [rad].
        overshoot_m: the overshoot used: ``overshoot_m``, shortened to what fits
            before the next fixture [m].
    """

    p_side: np.ndarray
    p_int: np.ndarray
    p_end: np.ndarray
    turn_rad: float
    overshoot_m: float


def cornerfix_geometry(
    p_start: np.ndarray,
    p_peg: np.ndarray,
    p_fix: np.ndarray,
    params: TrajectoryParams,
    p_next: np.ndarray | None = None,
    next_name: str = "the next fixture",
) -> CornerFixGeometry:
    """The elongation, the insertion point and the turn of a CornerFix.

    The paper's elongation runs straight on along the line into the corner; its
    gripper would run through the peg. Ours passes beside the peg on the outside of
    the turn: it moves out to ``peg_clearance_m`` (c) from the line, as late as a
    straight oblique move allows without the fingers' front end, ``h`` =
    ``finger_half_length_m`` ahead of the tool point, coming nearer the peg than c
    (a move of that end from ``l`` before the peg to ``a`` before it and c to the
    side keeps the distance c iff a (l - a) >= c^2; with l = l_in - h the smallest
    such ``a`` is taken, or a sideways step where l < 2 c), then straight on to
    P_int, at the paper's distance from P_start, but at most ``max_elongation_m``
    past the peg (ours: the paper's P_int lies at the edge of the arm's reach on a
    long leg after the corner). Where it is cut short, the rotation's radius grows
    from |P_peg P_int| to |P_peg P_end|, which draws cable through the tension
    controlled fingers and keeps it taut (a shrinking radius would slacken it).

    Args:
        p_start: the gripper's position [m].
        p_peg: the corner point, the peg's centre [m].
        p_fix: the clamp after the corner [m].
        params: offsets, clearances and heights.
        p_next: the labelled point of the fixture after the clamp, if any [m]; the
            overshoot is shortened so the fingers stay clear of it (see :func:`fix`).
        next_name: how an error names it.

    Raises:
        PlanError: the corner or the clamp lies straight above the previous point,
            the clamp lies back along the incoming leg, the gripper starts nearer the
            peg than ``peg_clearance_m``, or no overshoot fits before ``p_next``.
    """
    d_in = horizontal_unit(p_peg - p_start, "the leg into the corner")
    d_out = horizontal_unit(p_fix - p_peg, "the leg from the corner to the clamp")
    overshoot = fitting_overshoot(p_fix, d_out, params, p_next, next_name)
    p_end = p_fix + overshoot * d_out
    cross = float(d_in[0] * d_out[1] - d_in[1] * d_out[0])
    dot = float(np.dot(d_in, d_out))
    turn = math.atan2(cross, dot)
    if abs(turn) > math.radians(179.0):
        raise PlanError(
            "the clamp lies back along the incoming leg; a CornerFix cannot turn 180 deg"
        )
    c = params.peg_clearance_m
    n_out = -(1.0 if turn >= 0.0 else -1.0) * left_normal(d_in)  # outside of the turn
    l_in = float(np.linalg.norm((p_peg - p_start)[:2]))  # horizontal, start to peg
    if l_in < c:
        raise PlanError(
            f"the gripper starts {l_in:.3f} m from the corner peg, nearer than "
            f"peg_clearance_m = {c:.3f} m; move the point before the corner back",
            field="peg_clearance_m",
        )
    h = params.finger_half_length_m  # the fingers reach this far ahead of the tool point
    lead = l_in - h  # from their front end to the peg, along the leg
    a = h + 0.5 * (lead - math.sqrt(lead * lead - 4.0 * c * c)) if lead >= 2.0 * c else l_in
    # level with the gripper (the paper's), or down at the clamp's height where a
    # Fix before left it higher (its fingers stopped over its clamp; ours)
    z = min(float(p_start[2]), float(p_fix[2]))
    p_side = p_start + (l_in - a) * d_in + c * n_out
    p_side[2] = z
    length = float(np.linalg.norm(p_peg - p_start)) + float(np.linalg.norm(p_end - p_peg))
    ahead = math.sqrt(max(length * length - c * c, 0.0))  # |P_start P_int| = length
    ahead = min(ahead, l_in + params.max_elongation_m)  # at most this far past the peg
    p_int = p_start + ahead * d_in + c * n_out
    p_int[2] = z
    r_end = float(np.linalg.norm((p_end - p_peg)[:2]))
    # the fingers point at the corner as they turn: their inner end is h nearer to it
    # (ours: under the peg's top, corner_lift_m, they would meet it)
    if r_end < c + h:
        raise PlanError(
            f"the insertion point is {r_end:.3f} m from the corner peg, nearer than "
            f"peg_clearance_m + finger_half_length_m = {c + h:.3f} m (the fingers point "
            "at the peg as they turn); move the clamp further from the corner",
            field="peg_clearance_m",
        )
    theta0 = yaw(p_int - p_peg)
    sweep = (yaw(d_out) - theta0 + math.pi) % (2.0 * math.pi) - math.pi
    if sweep * turn < 0.0:  # the same way round as the wiring turns
        sweep += math.copysign(2.0 * math.pi, turn)
    return CornerFixGeometry(
        p_side=p_side, p_int=p_int, p_end=p_end, turn_rad=sweep, overshoot_m=overshoot
    )


def cornerfix(
    p_start: np.ndarray,
    q_start: np.ndarray,
    p_peg: np.ndarray,
    p_fix: np.ndarray,
    params: TrajectoryParams,
    q_fix: np.ndarray | None = None,
    p_next: np.ndarray | None = None,
    next_name: str = "the next fixture",
) -> Keys:
    """Turn the cable about a corner peg onto the clamp right after it.

    From ``p_start``: the elongation (1-2), past the corner to ``p_int``, so that the
    cable already has the length it needs after the turn (the paper's); beside the
    peg on the outside of the turn, ``peg_clearance_m`` from its centre (ours, see
    :func:`cornerfix_geometry`); the rotation about the corner point (3), rising to
    ``corner_lift_m`` above the clamp, with the fingers always pointing at the corner,
    its radius going from |P_peg P_int| to |P_peg P_end| (so never nearer the peg
    than ``peg_clearance_m``); and the lowering ahead of the clamp at ``p_end``, down
    to ``insert_depth_m`` below it (or, where the overshoot had to be shortened so
    much that the fingers are still over the clamp, to ``clamp_top_clearance_m``
    above it, as in :func:`~compiler.trajectories.fix.fix`, or not at all where the
    rotation already ended that low).

    Args:
        p_start: the gripper's position [m], shape (3,).
        q_start: the gripper's orientation [x, y, z, w].
        p_peg: the corner point the cable turns about [m].
        p_fix: the clamp point after the corner [m].
        params: offsets, clearances, heights and steps.
        q_fix: the orientation to hold at the clamp; along the wiring when ``None``.
        p_next: the labelled point of the fixture after the clamp, if any [m].
        next_name: how an error names it.

    Returns:
        The key poses, starting at ``p_start``.
    """
    g = cornerfix_geometry(p_start, p_peg, p_fix, params, p_next, next_name)
    r0 = float(np.linalg.norm((g.p_int - p_peg)[:2]))
    r1 = float(np.linalg.norm((g.p_end - p_peg)[:2]))
    z0 = float(g.p_int[2])
    z1 = float(g.p_end[2] + params.corner_lift_m)
    arc_len = abs(g.turn_rad) * max(r0, r1) + abs(z1 - z0)
    n_arc = max(
        4, math.ceil(arc_len / params.max_step_m), math.ceil(abs(g.turn_rad) / params.max_step_rad)
    )
    s = np.linspace(0.0, 1.0, n_arc + 1)
    theta = yaw(g.p_int - p_peg) + s * g.turn_rad  # heading of the radius from the corner
    radius = r0 + s * (r1 - r0)
    height = z0 + (z1 - z0) * np.sin(0.5 * math.pi * s)  # rises, level at the top
    arc = np.column_stack(
        [p_peg[0] + radius * np.cos(theta), p_peg[1] + radius * np.sin(theta), height]
    )
    q_arc = yaw_quat(theta)  # fingers point at the corner
    above = g.p_end + params.corner_lift_m * Z_UP
    depth = params.insert_depth_m
    if g.overshoot_m < params.finger_half_length_m + params.fixture_clearance_m:
        # fingers over the clamp: stop above it (ours), where the rotation ended when
        # that is lower still (with the defaults both are 25 mm: no lowering at all)
        depth = -min(params.clamp_top_clearance_m, params.corner_lift_m)
    bottom = g.p_end - depth * Z_UP
    arc[0] = g.p_int
    arc[-1] = above
    q_end = q_arc[-1] if q_fix is None else np.asarray(q_fix, dtype=float)
    side = [g.p_side]
    if g.p_side[2] < p_start[2]:  # out beside the line first, then down (ours)
        side = [np.array([g.p_side[0], g.p_side[1], p_start[2]]), g.p_side]
    p = np.vstack([p_start[None, :], np.array(side), arc, bottom[None, :]])
    q = np.vstack([np.tile(q_start, (1 + len(side), 1)), q_arc, q_end[None, :]])
    if q_fix is not None:
        q[-2] = q_end
    return Keys("cornerfix", p, q)
