"""Vertical insertion into a U-clip."""

from __future__ import annotations

import numpy as np

from compiler.trajectories.base import Z_UP, Keys, horizontal_unit, yaw, yaw_quat
from compiler.trajectories.fix import fitting_overshoot
from compiler.trajectories.params import TrajectoryParams

__all__ = ["uclip"]


def uclip(
    p_start: np.ndarray,
    q_start: np.ndarray,
    p_clip: np.ndarray,
    params: TrajectoryParams,
    q_clip: np.ndarray | None = None,
    p_next: np.ndarray | None = None,
    next_name: str = "the next fixture",
) -> Keys:
    """Carry the cable over a U-clip and press it straight down into the channel.

    The gripper rises on its way to ``uclip_lift_m`` above a point ``overshoot_m``
    past the clip along the wiring, so the taut cable passes over the clip's walls
    (it is at that height before the fingers' front end comes within
    ``fixture_clearance_m`` of the clip point, ours), then descends vertically to
    ``insert_depth_m`` below the clip point, pulling the cable down into the
    channel. The overshoot is shortened where the fingers
    would reach the next fixture, ``p_next`` (:func:`fitting_overshoot`, ours).

    Returns:
        The key poses, starting at ``p_start``.
    """
    d = horizontal_unit(p_clip - p_start, "the approach to the U-clip")
    q = yaw_quat(yaw(d)) if q_clip is None else np.asarray(q_clip, dtype=float)
    ahead = p_clip + fitting_overshoot(p_clip, d, params, p_next, next_name) * d
    above = ahead + params.uclip_lift_m * Z_UP
    bottom = ahead - params.insert_depth_m * Z_UP
    # up at the lift height before the fingers' front end reaches the clip (ours)
    short = params.finger_half_length_m + params.fixture_clearance_m
    before = p_clip - short * d + params.uclip_lift_m * Z_UP
    if float(np.dot(before - p_start, d)) > 0.0:
        p = np.vstack([p_start, before, above, bottom])
        qs = np.vstack([q_start, q, q, q])
    else:
        p = np.vstack([p_start, above, bottom])
        qs = np.vstack([q_start, q, q])
    return Keys("uclip", p, qs)
