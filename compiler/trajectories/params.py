"""Parameters of the secondary trajectories: defaults, cell values, per-point overrides."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["PARAM_NAMES", "TrajectoryParams"]


@dataclass(frozen=True)
class TrajectoryParams:
    """Geometry of the secondary trajectories (switchgear paper, sec. III).

    The defaults below are the documented ones; a cell's ``trajectories:`` section
    overrides them for the cell, a point's ``params:`` for that point's operation.

    Attributes:
        epsilon_m: corner threshold of eq. 1 [m]: three points with
            |P1P2| + |P2P3| - |P1P3| below it are aligned.
        max_step_m: largest distance between two samples of the interpolated path,
            eq. 4 [m].
        max_step_rad: largest rotation between two samples, eq. 5 [rad].
        approach_offset_m: Fix: lateral offset of the approach beside the clamp [m].
        approach_side: Fix: +1 approaches on the left of the wiring direction, -1 on
            the right.
        lift_height_m: Fix: height above the clamp at which the cable is carried
            over it [m] (a CornerFix rises ``corner_lift_m``). Low enough that the
            lift does not pull the cable back out of the clamp before it.
        uclip_lift_m: U-clip: height above the clip at which the cable is carried
            over its walls [m].
        overshoot_m: distance past the clamp (clip) along the wiring at which the
            gripper lowers the cable in, so that fingers and clamp never meet [m].
        insert_depth_m: how far below the labelled point the gripper goes at the
            bottom of an insertion [m].
        corner_blend_m: corner rounding: distance from the corner to the ends of
            the Bezier curve of eq. 2 [m]; clipped to half of either leg.
        finger_half_length_m: half the finger pads' length along the cable [m]: how
            far the fingers reach ahead of and behind the tool point (ours; the
            paper's planner does not model the fingers).
        fixture_clearance_m: Fix, CornerFix: how close the fingers' front end may
            come, along the wiring, to the labelled point of the next fixture
            while the cable is lowered in [m]: that fixture's extent from its point
            plus a margin (ours).
        min_overshoot_m: Fix, CornerFix: the least overshoot [m]: the tool point,
            where the fingers hold the cable, must be past the clamp's far end for
            the lowering to pull the cable down into the slot (ours). Where less
            than this (or than ``overshoot_m``, if smaller) fits before the next
            fixture, the plan is refused.
        peg_clearance_m: CornerFix: the horizontal distance from the corner peg's
            centre at which the elongation passes beside it, on the outside of the
            turn [m]: the peg's radius, half the closed fingers' width and a margin
            (ours; the paper's elongation "avoids the obstacle" without a number).
        clamp_top_clearance_m: Fix: the height above the clamp point at which
            the lowering stops where the shortened overshoot leaves the fingers'
            rear end over the clamp [m] (ours).
        max_elongation_m: CornerFix: the farthest the elongation goes past the
            corner peg along the incoming leg [m] (ours: the paper's length,
            |P_start P_peg| + |P_peg P_end|, can put P_int beyond the arm's reach).
        corner_lift_m: CornerFix: the height above the clamp to which the rotation
            about the corner peg raises the gripper [m]: over the clamp's lips, but
            under the peg's top, or the cable wrapped round the peg is drawn up over
            it (ours: the paper raises the wire "on top of the clamp").
        max_entry_angle_deg: Fix, CornerFix, U-clip: the largest angle between the
            clamp's (clip's) channel and the cable's straight run into it from the
            last point that holds the cable (the start, a clamp, a clip, a corner or
            peg) [deg]. A via holds nothing: the taut cable cuts its corner and
            reaches the channel at an angle; beyond this one the plan warns (ours; in
            simulation a clip 17.7 deg off took the cable in five trials of six, a
            clip 28 deg off and a clamp 34 deg off in none of six).
    """

    epsilon_m: float = 0.002
    max_step_m: float = 0.005
    max_step_rad: float = 0.05
    approach_offset_m: float = 0.03
    approach_side: float = 1.0
    lift_height_m: float = 0.025
    uclip_lift_m: float = 0.04
    overshoot_m: float = 0.03
    insert_depth_m: float = 0.010
    corner_blend_m: float = 0.04
    finger_half_length_m: float = 0.015
    fixture_clearance_m: float = 0.013
    min_overshoot_m: float = 0.01
    peg_clearance_m: float = 0.018
    max_elongation_m: float = 0.12
    clamp_top_clearance_m: float = 0.025
    corner_lift_m: float = 0.025
    max_entry_angle_deg: float = 20.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"{f.name}: must be finite, got {value!r}")
        positive = (
            "max_step_m",
            "max_step_rad",
            "approach_offset_m",
            "lift_height_m",
            "uclip_lift_m",
            "max_elongation_m",
            "corner_lift_m",
            "max_entry_angle_deg",
        )
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        nonnegative = (
            "epsilon_m",
            "overshoot_m",
            "insert_depth_m",
            "corner_blend_m",
            "finger_half_length_m",
            "fixture_clearance_m",
            "min_overshoot_m",
            "peg_clearance_m",
            "clamp_top_clearance_m",
        )
        for name in nonnegative:
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")
        if self.approach_side not in (1.0, -1.0):
            raise ValueError(
                f"approach_side: must be 1 (left) or -1 (right), got {self.approach_side!r}"
            )

    def with_overrides(self, overrides: Mapping[str, Any]) -> TrajectoryParams:
        """A copy with some parameters replaced.

        Raises:
            KeyError: an unknown parameter name (the message lists the known ones).
            ValueError: a value that is not a finite number in range.
        """
        values: dict[str, float] = {}
        for key, value in overrides.items():
            if key not in PARAM_NAMES:
                raise KeyError(f"unknown parameter {key!r}; known: {', '.join(PARAM_NAMES)}")
            if key == "approach_side" and value in ("left", "right"):
                value = 1.0 if value == "left" else -1.0
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{key}: expected a number, got {value!r}")
            values[key] = float(value)
        return dataclasses.replace(self, **values)


PARAM_NAMES: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(TrajectoryParams))
"""Names a cell's ``trajectories:`` section or a point's ``params:`` may set."""
