"""Geometry of each secondary trajectory and of the interpolation (tolerances stated)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from compiler.errors import PlanError
from compiler.trajectories import (
    TrajectoryParams,
    bezier,
    cornerfix,
    cornerfix_geometry,
    fix,
    interpolate,
    linear,
    round_corner,
    slerp,
    uclip,
    yaw_quat,
)

P = TrajectoryParams()
Q0 = yaw_quat(0.0)
ATOL = 1e-12  # exact constructions: float round-off only


def test_bezier_end_points_and_tangents():
    p1, p2, p3 = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([1.0, 2, 0])
    pts = bezier(p1, p2, p3, np.array([0.0, 1.0]))
    np.testing.assert_allclose(pts[0], p1, atol=ATOL)
    np.testing.assert_allclose(pts[1], p3, atol=ATOL)
    # end tangents by central/one-sided finite differences, h = 1e-6, tol 1e-5
    h = 1e-6
    t0 = (bezier(p1, p2, p3, np.array([h]))[0] - p1) / h
    t1 = (p3 - bezier(p1, p2, p3, np.array([1 - h]))[0]) / h
    np.testing.assert_allclose(t0, 2 * (p2 - p1), atol=1e-5)
    np.testing.assert_allclose(t1, 2 * (p3 - p2), atol=1e-5)


def test_round_corner_ends_tangents_and_slerp():
    start, corner, nxt = (
        np.array([0.0, 0, 0.05]),
        np.array([0.2, 0, 0.05]),
        np.array([0.2, 0.2, 0.05]),
    )
    keys = round_corner(start, Q0, corner, nxt, P)
    b1, b3 = keys.p[1], keys.p[-1]
    np.testing.assert_allclose(b1, [0.2 - P.corner_blend_m, 0, 0.05], atol=ATOL)
    np.testing.assert_allclose(b3, [0.2, P.corner_blend_m, 0.05], atol=ATOL)
    # the curve leaves along +x and arrives along +y
    d0 = keys.p[2] - keys.p[1]
    d1 = keys.p[-1] - keys.p[-2]
    assert d0[0] > 0 and abs(math.atan2(d0[1], d0[0])) < math.radians(25)
    assert d1[1] > 0 and abs(math.atan2(d1[0], d1[1])) < math.radians(25)
    # SLERP: unit quaternions, from yaw 0 to yaw 90 deg
    np.testing.assert_allclose(np.linalg.norm(keys.q, axis=1), 1.0, atol=1e-12)
    yaw_in = Rotation.from_quat(keys.q[1]).as_euler("zyx")[0]
    yaw_out = Rotation.from_quat(keys.q[-1]).as_euler("zyx")[0]
    assert yaw_in == pytest.approx(0.0, abs=1e-12)
    assert yaw_out == pytest.approx(math.pi / 2, abs=1e-12)


def test_round_corner_blend_clipped_to_half_leg():
    keys = round_corner(np.zeros(3), Q0, np.array([0.03, 0, 0]), np.array([0.03, 0.5, 0]), P)
    np.testing.assert_allclose(keys.p[1], [0.015, 0, 0], atol=ATOL)


def test_slerp_unit_and_ends():
    q0 = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_quat()
    q1 = Rotation.from_euler("xyz", [-0.5, 0.4, -2.0]).as_quat()
    s = np.linspace(0, 1, 11)
    q = slerp(q0, q1, s)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert (Rotation.from_quat(q[0]).inv() * Rotation.from_quat(q0)).magnitude() < 1e-9
    assert (Rotation.from_quat(q[-1]).inv() * Rotation.from_quat(q1)).magnitude() < 1e-9
    # constant angular speed: equal angles between consecutive samples (tol 1e-9 rad)
    steps = [
        (Rotation.from_quat(a).inv() * Rotation.from_quat(b)).magnitude()
        for a, b in itertools.pairwise(q)
    ]
    np.testing.assert_allclose(steps, steps[0], atol=1e-9)


def test_fix_passes_over_the_clamp_at_lift_height():
    start, clamp = np.array([0.0, 0, 0.06]), np.array([0.3, 0, 0.06])
    keys = fix(start, Q0, clamp, P)
    np.testing.assert_allclose(keys.p[0], start)
    # lateral approach: beside the clamp, on the left of +x (i.e. +y), level with it
    np.testing.assert_allclose(keys.p[1], clamp + np.array([0, P.approach_offset_m, 0]), atol=ATOL)
    over = [p for p in keys.p if np.allclose(p[:2], clamp[:2], atol=1e-12)]
    assert over, "no key straight over the clamp"
    assert max(p[2] for p in over) == pytest.approx(0.06 + P.lift_height_m, abs=ATOL)
    # never higher than the lift height, never lateral beyond the offset
    assert keys.p[:, 2].max() == pytest.approx(0.06 + P.lift_height_m, abs=ATOL)
    assert np.abs(keys.p[1:, 1]).max() == pytest.approx(P.approach_offset_m, abs=ATOL)
    # ends ahead of the clamp, pressed in
    np.testing.assert_allclose(
        keys.p[-1], clamp + np.array([P.overshoot_m, 0, -P.insert_depth_m]), atol=ATOL
    )
    np.testing.assert_allclose(np.linalg.norm(keys.q, axis=1), 1.0, atol=1e-12)


def test_fix_right_side_and_orientation_override():
    params = P.with_overrides({"approach_side": "right"})
    q = yaw_quat(0.1)
    keys = fix(np.zeros(3), Q0, np.array([0.2, 0, 0]), params, q)
    assert keys.p[1][1] == pytest.approx(-P.approach_offset_m)
    np.testing.assert_allclose(keys.q[-1], q)


def test_fix_straight_above_is_a_plan_error():
    with pytest.raises(PlanError, match="no horizontal direction"):
        fix(np.zeros(3), Q0, np.array([0.0, 0.0, 0.1]), P)


def test_cornerfix_elongation_length_and_rotation():
    start = np.array([0.32, 0.10, 0.06])
    peg = np.array([0.32, 0.50, 0.06])
    clamp = np.array([0.24, 0.50, 0.06])
    g = cornerfix_geometry(start, peg, clamp, P)
    p_end = clamp + np.array([-P.overshoot_m, 0, 0])
    np.testing.assert_allclose(g.p_end, p_end, atol=ATOL)
    expected = np.linalg.norm(peg - start) + np.linalg.norm(p_end - peg)
    assert np.linalg.norm(g.p_int - start) == pytest.approx(expected, abs=1e-12)
    # +y to -x: counter-clockwise; the gripper sweeps from beside the peg (on the
    # outside, +x) round to the outgoing leg, a little more than the wiring's 90 deg
    side = g.p_int - peg
    assert side[0] == pytest.approx(P.peg_clearance_m, abs=ATOL)
    assert g.turn_rad == pytest.approx(math.pi / 2 + math.atan2(side[0], side[1]), abs=1e-12)
    keys = cornerfix(start, Q0, peg, clamp, P)
    np.testing.assert_allclose(keys.p[1], g.p_side, atol=ATOL)
    np.testing.assert_allclose(keys.p[2], g.p_int, atol=ATOL)
    # during the rotation the fingers (point-frame x) point away from the corner
    arc = keys.p[2:-1]
    for p, q in zip(arc, keys.q[2:-1], strict=True):
        x_axis = Rotation.from_quat(q).apply([1.0, 0, 0])
        radial = (p - peg)[:2] / np.linalg.norm((p - peg)[:2])
        np.testing.assert_allclose(x_axis[:2], radial, atol=1e-9)
    # it rises to corner_lift_m above the clamp (not the Fix's lift height: under the
    # peg's top), then lowers ahead of the clamp
    high = P.with_overrides({"lift_height_m": 0.06})
    for params in (P, high):
        keys = cornerfix(start, Q0, peg, clamp, params)
        rise = p_end + np.array([0, 0, P.corner_lift_m])
        np.testing.assert_allclose(keys.p[-2], rise, atol=ATOL)
        assert keys.p[:, 2].max() == pytest.approx(max(start[2], p_end[2] + P.corner_lift_m))
    np.testing.assert_allclose(keys.p[-1], p_end + np.array([0, 0, -P.insert_depth_m]), atol=ATOL)
    assert np.all(np.diff(arc[:, 2]) >= -1e-12)


def test_cornerfix_keeps_the_turning_fingers_off_the_peg():
    # the fingers point at the peg while they turn: an insertion point nearer than
    # peg_clearance_m + finger_half_length_m would put their inner end into it
    start, peg = np.array([0.1, 0, 0.05]), np.array([0.3, 0, 0.05])
    near = P.with_overrides({"overshoot_m": 0.0})
    r = P.peg_clearance_m + 0.5 * P.finger_half_length_m
    with pytest.raises(PlanError, match="finger_half_length_m") as err:
        cornerfix_geometry(start, peg, peg + np.array([0, r, 0]), near)
    assert err.value.field == "peg_clearance_m"
    far = P.peg_clearance_m + P.finger_half_length_m + 0.001
    cornerfix_geometry(start, peg, peg + np.array([0, far, 0]), near)


def test_cornerfix_with_a_cut_overshoot_does_not_rise_after_its_rotation():
    # a fixture 40 mm after the clamp cuts the overshoot to 12 mm: the fingers end over
    # the clamp and stop above it, where the rotation ended (not higher)
    start, peg = np.array([0.1, 0, 0.05]), np.array([0.3, 0, 0.05])
    clamp = np.array([0.3, 0.1, 0.05])
    keys = cornerfix(start, Q0, peg, clamp, P, p_next=clamp + np.array([0, 0.04, 0]))
    top = min(P.clamp_top_clearance_m, P.corner_lift_m)
    assert keys.p[-1][2] == pytest.approx(clamp[2] + top, abs=ATOL)
    assert keys.p[-1][2] <= keys.p[-2][2] + ATOL
    low = P.with_overrides({"corner_lift_m": 0.015})
    keys = cornerfix(start, Q0, peg, clamp, low, p_next=clamp + np.array([0, 0.04, 0]))
    assert keys.p[-1][2] == pytest.approx(clamp[2] + 0.015, abs=ATOL)


def test_cornerfix_refuses_a_u_turn():
    with pytest.raises(PlanError, match="180 deg"):
        cornerfix_geometry(np.zeros(3), np.array([0.2, 0, 0]), np.array([0.1, 0, 0]), P)


def test_uclip_is_a_vertical_insertion():
    clip = np.array([0.2, 0, 0.05])
    keys = uclip(np.zeros(3), Q0, clip, P)
    before, above, bottom = keys.p[1], keys.p[2], keys.p[3]
    np.testing.assert_allclose(above[:2], bottom[:2], atol=ATOL)
    assert above[2] == pytest.approx(0.05 + P.uclip_lift_m)
    assert bottom[2] == pytest.approx(0.05 - P.insert_depth_m)
    # up at the lift height before the fingers' front end comes near the clip
    assert before[2] == pytest.approx(0.05 + P.uclip_lift_m)
    # the U-clip's own lift, not the Fix's
    low = uclip(np.zeros(3), Q0, clip, P.with_overrides({"lift_height_m": 0.01}))
    np.testing.assert_allclose(low.p, keys.p)
    reach = before[0] + P.finger_half_length_m
    assert reach == pytest.approx(clip[0] - P.fixture_clearance_m, abs=ATOL)


@pytest.mark.parametrize("step", [0.001, 0.005, 0.0123])
def test_interpolation_spacing_and_no_duplicates(step):
    keys = [
        linear("start", np.zeros(3), Q0, np.zeros(3), Q0),
        fix(np.zeros(3), Q0, np.array([0.3, 0.0, 0.0]), P),
        linear("end", np.array([0.33, 0, -0.005]), Q0, np.array([0.4, 0.1, 0.0]), yaw_quat(1.0)),
    ]
    path = interpolate(keys, step, 0.05)
    d = np.linalg.norm(np.diff(path.p, axis=0), axis=1)
    assert d.max() <= step + 1e-12
    angles = [
        (Rotation.from_quat(a).inv() * Rotation.from_quat(b)).magnitude()
        for a, b in zip(path.q, path.q[1:], strict=False)
    ]
    moved = (d > 1e-12) | (np.array(angles) > 1e-12)
    assert moved.all(), "duplicate consecutive samples"
    assert max(angles) <= 0.05 + 1e-12
    np.testing.assert_allclose(path.p[0], 0.0)
    np.testing.assert_allclose(path.p[-1], [0.4, 0.1, 0.0])
    # equal spacing within each key-to-key line: eq. 4 with s = k/n
    first_leg = path.p[path.segment == 1][:5]
    steps = np.diff(first_leg, axis=0)
    np.testing.assert_allclose(steps, np.broadcast_to(steps[0], steps.shape), atol=1e-12)


def test_rotation_only_step_is_subdivided():
    keys = [linear("move", np.zeros(3), Q0, np.zeros(3), yaw_quat(1.0))]
    path = interpolate(keys, 0.005, 0.1)
    assert path.samples == 11


def test_params_validation():
    with pytest.raises(KeyError, match="unknown parameter 'lift'"):
        P.with_overrides({"lift": 0.1})
    with pytest.raises(ValueError, match="max_step_m: must be > 0"):
        P.with_overrides({"max_step_m": 0.0})
    with pytest.raises(ValueError, match="expected a number"):
        P.with_overrides({"lift_height_m": "high"})


# -- fingers against the fixtures (ours: the planner keeps them clear) -----------------


def _after_clamp(keys, clamp):
    """The keys past the clamp point along +x (the forward move and the lowering)."""
    return keys.p[keys.p[:, 0] > clamp[0] + 1e-12]


def test_fix_overshoot_kept_when_the_next_fixture_is_far():
    clamp = np.array([0.3, 0, 0.06])
    keys = fix(np.zeros(3) + [0, 0, 0.06], Q0, clamp, P, p_next=clamp + [0.2, 0, 0])
    np.testing.assert_allclose(keys.p[-1], clamp + [P.overshoot_m, 0, -P.insert_depth_m])


def test_fix_overshoot_limited_by_the_next_fixture():
    start, clamp = np.array([0.0, 0, 0.06]), np.array([0.3, 0, 0.06])
    nxt = clamp + np.array([0.057, 0, 0])  # a corner peg 57 mm ahead
    keys = fix(start, Q0, clamp, P, p_next=nxt)
    room = 0.057 - P.finger_half_length_m - P.fixture_clearance_m
    assert P.finger_half_length_m + P.fixture_clearance_m <= room < P.overshoot_m
    np.testing.assert_allclose(keys.p[-1], clamp + [room, 0, -P.insert_depth_m], atol=ATOL)
    # at every key past the clamp the fingers' front end keeps the clearance (tol 1e-12 m)
    front = _after_clamp(keys, clamp)[:, 0] + P.finger_half_length_m
    assert front.max() <= nxt[0] - P.fixture_clearance_m + 1e-12


def test_fix_with_the_fingers_over_its_clamp_stops_above_it():
    clamp = np.array([0.3, 0, 0.06])
    nxt = clamp + np.array([0.04, 0, 0])  # BENCH-01: the corner peg 40 mm after clamp 1
    keys = fix(np.array([0.0, 0, 0.06]), Q0, clamp, P, p_next=nxt)
    room = 0.04 - P.finger_half_length_m - P.fixture_clearance_m
    np.testing.assert_allclose(keys.p[-1], clamp + [room, 0, P.clamp_top_clearance_m], atol=ATOL)


def test_fix_next_fixture_behind_or_unknown_does_not_limit():
    clamp = np.array([0.3, 0, 0.06])
    for nxt in (None, clamp - np.array([0.01, 0, 0])):
        keys = fix(np.array([0.0, 0, 0.06]), Q0, clamp, P, p_next=nxt)
        assert keys.p[-1][0] == pytest.approx(clamp[0] + P.overshoot_m, abs=ATOL)


def test_fix_without_room_for_the_least_overshoot_is_a_plan_error():
    clamp = np.array([0.3, 0, 0.06])
    least = P.min_overshoot_m + P.finger_half_length_m + P.fixture_clearance_m
    with pytest.raises(PlanError, match="move the points apart") as err:
        fix(np.zeros(3), Q0, clamp, P, p_next=clamp + [least - 0.001, 0, 0])
    assert err.value.field == "overshoot_m"
    # just enough room: planned, with the least overshoot (tol 1e-12 m)
    keys = fix(np.zeros(3), Q0, clamp, P, p_next=clamp + [least + 1e-9, 0, 0])
    assert keys.p[-1][0] == pytest.approx(clamp[0] + P.min_overshoot_m, abs=1e-8)


def test_uclip_overshoot_limited_by_the_next_fixture():
    clip = np.array([0.3, 0, 0.06])
    keys = uclip(np.zeros(3), Q0, clip, P, p_next=clip + [0.05, 0, 0])
    room = 0.05 - P.finger_half_length_m - P.fixture_clearance_m
    assert keys.p[-1][0] == pytest.approx(clip[0] + room, abs=ATOL)


CORNERS = [
    # (start, peg, clamp): BENCH-01's short leg after clamp 1 (a sideways step),
    # a long leg (an oblique move out), a right turn, a turn of 135 deg, a 45 deg one
    ([0.32, 0.472, 0.06], [0.32, 0.50, 0.06], [0.24, 0.50, 0.06]),
    ([0.02, 0.02, 0.06], [0.30, 0.02, 0.06], [0.30, 0.14, 0.06]),
    ([0.30, 0.29, 0.06], [0.30, 0.34, 0.06], [0.40, 0.34, 0.06]),
    ([0.10, 0.10, 0.06], [0.20, 0.10, 0.06], [0.10, 0.20, 0.06]),
    ([0.10, 0.10, 0.06], [0.20, 0.10, 0.06], [0.30, 0.20, 0.06]),
]


@pytest.mark.parametrize("start, peg, clamp", CORNERS)
def test_cornerfix_keeps_the_peg_clearance_at_every_sample(start, peg, clamp):
    start, peg, clamp = np.array(start), np.array(peg), np.array(clamp)
    keys = cornerfix(start, Q0, peg, clamp, P)
    path = interpolate([keys], P.max_step_m, P.max_step_rad)
    dist = np.linalg.norm(path.p[:, :2] - peg[:2], axis=1)
    # chords of the arc cut inside it by at most r (1 - cos(max_step_rad / 2)): 1e-5 m
    assert dist.min() >= P.peg_clearance_m - 1e-5
    # it passes the peg on the outside of the turn
    d_in = (peg - start)[:2] / np.linalg.norm((peg - start)[:2])
    d_out = (clamp - peg)[:2] / np.linalg.norm((clamp - peg)[:2])
    turn = np.sign(d_in[0] * d_out[1] - d_in[1] * d_out[0])
    along = (path.p[:, :2] - peg[:2]) @ d_in
    k = int(np.argmax(along >= 0.0))  # the elongation's first sample level with the peg
    side = (path.p[k, :2] - peg[:2]) @ np.array([-d_in[1], d_in[0]])  # + = left
    assert -turn * side == pytest.approx(P.peg_clearance_m, abs=1e-9)


def test_cornerfix_elongation_capped_past_the_peg():
    start, peg = np.array([0.02, 0.02, 0.06]), np.array([0.30, 0.02, 0.06])
    clamp = np.array([0.30, 0.30, 0.06])  # a long leg after the corner
    g = cornerfix_geometry(start, peg, clamp, P)
    assert g.p_int[0] - peg[0] == pytest.approx(P.max_elongation_m, abs=ATOL)
    # the turn's radius then only grows (the cable is drawn through, never slack)
    r = np.linalg.norm(cornerfix(start, Q0, peg, clamp, P).p[2:-1, :2] - peg[:2], axis=1)
    assert np.all(np.diff(r) >= -1e-12)


def test_cornerfix_starting_within_the_clearance_is_a_plan_error():
    peg = np.array([0.30, 0.02, 0.06])
    with pytest.raises(PlanError, match="peg_clearance_m") as err:
        cornerfix(peg - [0.01, 0, 0], Q0, peg, np.array([0.30, 0.2, 0.06]), P)
    assert err.value.field == "peg_clearance_m"


@pytest.mark.parametrize("turn_deg", [45.0, 90.0, 120.0, -90.0])
def test_round_corner_with_a_clearance_passes_outside_the_corner(turn_deg):
    """Turns up to 120 deg (sharper ones: see round_corner's docstring)."""
    corner = np.array([0.2, 0.1, 0.06])
    a = math.radians(turn_deg)
    nxt = corner + 0.2 * np.array([math.cos(a), math.sin(a), 0.0])
    c = P.peg_clearance_m
    keys = round_corner(np.array([0.0, 0.1, 0.06]), Q0, corner, nxt, P, clearance_m=c)
    path = interpolate([keys], P.max_step_m, P.max_step_rad)
    dist = np.linalg.norm(path.p[:, :2] - corner[:2], axis=1)
    # the keys at least the clearance from the corner (tol 1e-6 m, the planner's
    # dense search), the nearest at it (1e-4 m); every sample too, but for the chords
    # between the keys, which cut in by at most max_step_m^2 / (8 c) = 0.17 mm
    d_keys = np.linalg.norm(keys.p[1:, :2] - corner[:2], axis=1)
    assert d_keys.min() >= c - 1e-6
    assert d_keys.min() == pytest.approx(c, abs=1e-4)
    assert dist.min() >= c - P.max_step_m**2 / (8 * c)
    mid = keys.p[1 + (len(keys.p) - 1) // 2]
    # on the outside: opposite the turn's side of the incoming leg
    assert -np.sign(turn_deg) * (mid[1] - corner[1]) > 0.0
    # without a clearance, the paper's curve through the corner's inside
    plain = round_corner(np.array([0.0, 0.1, 0.06]), Q0, corner, nxt, P)
    assert np.sign(turn_deg) * (plain.p[1 + (len(plain.p) - 1) // 2][1] - corner[1]) > 0.0


def test_cornerfix_with_the_fingers_over_its_clamp_stops_above_it():
    start, peg = np.array([0.32, 0.40, 0.06]), np.array([0.32, 0.50, 0.06])
    clamp = np.array([0.24, 0.50, 0.06])
    nxt = clamp + np.array([-0.05, 0, 0])  # another clamp 50 mm on
    keys = cornerfix(start, Q0, peg, clamp, P, p_next=nxt)
    room = 0.05 - P.finger_half_length_m - P.fixture_clearance_m
    np.testing.assert_allclose(keys.p[-1], clamp + [-room, 0, P.clamp_top_clearance_m], atol=ATOL)
