"""The switchgear examples' tool paths keep the fingers clear of the scene's fixtures.

The fingers are the simulated gripper's (``runtime.sim.scene``): pads
``finger_half_length_m`` either side of the tool point along the cable, reaching as
far below it; across, half the cable plus a 4 mm pad. A fixture's footprint and top
are the scene's. At every sample of the plan (which the compiled program follows
within the cell's 1 mm tool tolerance) whose fingers reach below a fixture's top, the
two footprints must lie at least ``MARGIN_M`` apart, or ``OWN_MARGIN_M`` where the
sample's operation handles that fixture (a Fix its clamp, a CornerFix its peg and
clamp, a rounding its peg).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from compiler import jobs
from compiler.plan import build_plan
from runtime.sim.scene import SceneFixture, build_scene

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = sorted((ROOT / "examples").glob("0*.yaml"))
PAD_M = 0.004  # the scene's pad thickness
LIP_M = 0.005  # a clamp's throat ramp above its walls (scene: 5 mm at 20 deg, 4.7 mm)
MARGIN_M = 0.003  # 1 mm tool tolerance + 2 mm
OWN_MARGIN_M = 0.001  # the fixture being worked: the tool tolerance


def _outline(c: np.ndarray, yaw: float, hx: float, hy: float, step: float = 5e-4) -> np.ndarray:
    """Points every ``step`` [m] along a rectangle's edges, (K, 2) [m]."""
    xs, ys = np.arange(-hx, hx + 1e-12, step), np.arange(-hy, hy + 1e-12, step)
    local = np.vstack(
        [
            np.column_stack([xs, np.full_like(xs, -hy)]),
            np.column_stack([xs, np.full_like(xs, hy)]),
            np.column_stack([np.full_like(ys, -hx), ys]),
            np.column_stack([np.full_like(ys, hx), ys]),
        ]
    )
    R = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    return c + local @ R.T


def _to_rect(p: np.ndarray, c: np.ndarray, yaw: float, hx: float, hy: float) -> np.ndarray:
    """Distances of points ``p`` (K, 2) to a filled rectangle [m] (0 inside)."""
    R = np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]])
    local = (p - c) @ R.T
    return np.hypot(
        np.maximum(np.abs(local[:, 0]) - hx, 0.0), np.maximum(np.abs(local[:, 1]) - hy, 0.0)
    )


def _gap(f: SceneFixture, p: np.ndarray, yaw: float, hx: float, hy: float) -> float:
    """Horizontal gap between the fingers at ``p`` heading ``yaw`` and a fixture [m]."""
    c = f.xyz[:2]
    if f.type == "peg":  # the peg's centre to the fingers' rectangle, less its radius
        return float(_to_rect(c[None, :], p, yaw, hx, hy)[0]) - f.radius_m
    half_w = f.radius_m + PAD_M + (0.002 if f.type == "clamp" else 0.0)  # walls, lips
    fingers, body = _outline(p, yaw, hx, hy), _outline(c, f.yaw_rad, f.half_length_m, half_w)
    return float(
        min(
            _to_rect(fingers, c, f.yaw_rad, f.half_length_m, half_w).min(),
            _to_rect(body, p, yaw, hx, hy).min(),
        )
    )


def _top(f: SceneFixture, d: float) -> float:
    return f.height_m + 0.5 * d + LIP_M if f.type == "clamp" else f.height_m


KNOWN: dict[str, str] = {}  # example stem: why its fingers come too near (a strict xfail)


@pytest.mark.parametrize(
    "path",
    [
        pytest.param(p, marks=pytest.mark.xfail(reason=KNOWN[p.stem], strict=True))
        if p.stem in KNOWN
        else p
        for p in EXAMPLES
    ],
    ids=[p.stem for p in EXAMPLES],
)
def test_the_fingers_keep_clear_of_the_fixtures_they_do_not_handle(path):
    job = jobs.load(path)
    plan = build_plan(job)
    scene = build_scene(job, seed=0)
    d = job.cable.diameter_m
    hx, hy = plan.params.finger_half_length_m, PAD_M + 0.5 * d
    yaws = Rotation.from_quat(plan.path.q).as_euler("zyx")[:, 0]
    too_near = []
    for f in scene.fixtures:
        top = _top(f, d)
        for k, (p, yaw, seg) in enumerate(zip(plan.path.p, yaws, plan.path.segment, strict=True)):
            op = plan.operations[seg]
            if p[2] - hx >= top:
                continue
            gap = _gap(f, p[:2], float(yaw), hx, hy)
            # the fixture an operation handles: the fingers still never land on it
            if gap < (OWN_MARGIN_M if f.id in op.indices else MARGIN_M):
                too_near.append((f.type, f.id, op.kind, k, round(gap, 4)))
    assert not too_near, too_near


def test_the_check_sees_a_finger_over_a_peg():
    """The footprint test itself: fingers centred 10 mm before a peg overlap it."""
    peg = SceneFixture(2, "peg", np.array([0.3, 0.0, 0.0]), 0.0, 0.008, 0.09)
    assert _gap(peg, np.array([0.29, 0.0]), 0.0, 0.015, 0.006) < 0.0
    assert _gap(peg, np.array([0.30, 0.02]), 0.0, 0.015, 0.006) == pytest.approx(0.006)
