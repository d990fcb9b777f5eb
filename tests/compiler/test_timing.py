"""Time parameterization: limits by finite differences, rests, path, optimality.

Every stream is checked the way the verifier checks it: v_k = (q_(k+1) - q_k) r,
a_k = (v_(k+1) - v_k) r, j_k = (a_(k+1) - a_k) r against margin * limit, up to a
relative 1e-9 (round-off only). Paths are seeded random smooth curves sampled at equal
joint-space steps of 5e-3 rad (within the compiler's 1e-3 .. 1e-2 rad), or stated
otherwise.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from compiler.kinematics import JointLimits, TimedStream, time_parameterize, toppra_duration
from compiler.kinematics.timing import (
    HOLD_TICKS,
    PATH_TOLERANCE_RAD,
    PathTimingError,
    smooth_path,
    time_parameterize_batch,
)

PANDA = JointLimits.from_mapping(
    {
        "position_lo_rad": [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
        "position_hi_rad": [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
        "velocity_rad_s": [2.175] * 4 + [2.61] * 3,
        "acceleration_rad_s2": [15, 7.5, 10, 12.5, 15, 20, 20],
        "jerk_rad_s3": [7500, 3750, 5000, 6250, 7500, 10000, 10000],
    }
)
# YuMi over EGM: ABB's 180 / 400 deg/s; acceleration and jerk as in cells/yumi-nist
YUMI = JointLimits.from_mapping(
    {
        "position_lo_rad": [
            -2.94088,
            -2.504547,
            -2.94088,
            -2.155482,
            -5.061455,
            -1.53589,
            -3.996804,
        ],
        "position_hi_rad": [2.94088, 0.759218, 2.94088, 1.396263, 5.061455, 2.408554, 3.996804],
        "velocity_rad_s": [math.radians(180)] * 4 + [math.radians(400)] * 3,
        "acceleration_rad_s2": [10.0] * 4 + [20.0] * 3,
        "jerk_rad_s3": [200.0] * 4 + [400.0] * 3,
    }
)
ARMS = {"panda": (PANDA, 1000.0), "yumi": (YUMI, 250.0)}
MARGIN = 0.95
RTOL = 1e-9  # finite differences of an exact stream: round-off only


def smooth_joint_path(
    limits: JointLimits, seed: int, waypoints: int = 4, amp: float = 0.5, step: float = 5e-3
) -> np.ndarray:
    """A cubic spline through seeded random waypoints around mid-range, resampled at
    equal joint-space steps of ``step`` [rad] (chords of a 20 001-point sampling)."""
    rng = np.random.default_rng(seed)
    mid = 0.5 * (limits.position_lo + limits.position_hi)
    way = np.clip(
        mid + rng.uniform(-amp, amp, (waypoints, limits.n)),
        limits.position_lo + 0.1,
        limits.position_hi - 0.1,
    )
    dense = CubicSpline(np.linspace(0, 1, waypoints), way, bc_type="clamped")(
        np.linspace(0, 1, 20001)
    )
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    target = np.linspace(0.0, arc[-1], math.ceil(arc[-1] / step) + 1)
    return np.stack([np.interp(target, arc, dense[:, j]) for j in range(limits.n)], axis=1)


def finite_differences(stream: TimedStream) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = stream.rate_hz
    v = np.diff(stream.q, axis=0) * r
    a = np.diff(v, axis=0) * r
    j = np.diff(a, axis=0) * r
    return v, a, j


def assert_within_limits(stream: TimedStream, limits: JointLimits, margin: float = MARGIN):
    for name, d, lim in zip(
        ("velocity", "acceleration", "jerk"),
        finite_differences(stream),
        (limits.velocity, limits.acceleration, limits.jerk),
        strict=True,
    ):
        ratio = np.abs(d) / (margin * lim)
        k, jj = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        assert ratio[k, jj] <= 1.0 + RTOL, f"{name} at tick {k} joint {jj}: {ratio[k, jj]:.4f}"
    assert np.all(stream.q >= limits.position_lo) and np.all(stream.q <= limits.position_hi)


def assert_rest(stream: TimedStream, q_rest: np.ndarray, where: str) -> None:
    """At least two periods at q_rest exactly: finite-difference v and a are zero."""
    at = np.flatnonzero(np.all(stream.q == q_rest, axis=1))
    assert at.size >= 3, f"{where}: rest sample streamed {at.size} times"
    runs = np.split(at, np.flatnonzero(np.diff(at) > 1) + 1)
    assert max(len(run) for run in runs) >= 3, f"{where}: no rest of two periods"


def path_deviation(stream: TimedStream, q_path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per tick, the 2-norm distance at the stream's s to the piecewise-linear and to
    the (not-a-knot) cubic-spline interpolation of q_path over sample index."""
    idx = np.arange(q_path.shape[0], dtype=float)
    lerp = np.stack([np.interp(stream.s, idx, q_path[:, j]) for j in range(q_path.shape[1])], 1)
    spline = CubicSpline(idx, q_path)(stream.s)
    return np.linalg.norm(stream.q - lerp, axis=1), np.linalg.norm(stream.q - spline, axis=1)


# -- limits -------------------------------------------------------------------------------


def test_limits_from_mapping_fills_unset_with_inf_and_is_read_only():
    lim = JointLimits.from_mapping({"velocity_rad_s": [1.0, 2.0], "jerk_rad_s3": [5.0, None]})
    assert lim.n == 2
    np.testing.assert_array_equal(lim.position_lo, [-np.inf, -np.inf])
    np.testing.assert_array_equal(lim.position_hi, [np.inf, np.inf])
    np.testing.assert_array_equal(lim.acceleration, [np.inf, np.inf])
    np.testing.assert_array_equal(lim.jerk, [5.0, np.inf])
    with pytest.raises(ValueError):
        lim.velocity[0] = 3.0  # read-only
    half = lim.scaled(0.5)
    np.testing.assert_array_equal(half.velocity, [0.5, 1.0])
    np.testing.assert_array_equal(half.position_lo, lim.position_lo)
    np.testing.assert_array_equal(half.torque, lim.torque)


@pytest.mark.parametrize(
    "data",
    [
        {"velocity_rad_s": [1.0, 2.0], "jerk_rad_s3": [1.0]},  # lengths differ
        {"velocity_rad_s": [1.0, 0.0]},  # not > 0
        {"velocity_rad_s": [1.0, float("nan")]},
        {"position_lo_rad": [1.0], "position_hi_rad": [1.0]},  # lo == hi
        {"speed": [1.0]},  # unknown key
        {},  # nothing to take n from
        {"velocity_rad_s": ["fast"]},
    ],
)
def test_limits_refuse_bad_data(data):
    with pytest.raises(ValueError):
        JointLimits.from_mapping(data)


def test_limits_refuse_bad_shapes_and_scale():
    ok = dict(
        position_lo=np.zeros(2) - 1,
        position_hi=np.ones(2),
        velocity=np.ones(2),
        acceleration=np.ones(2),
        jerk=np.ones(2),
        torque=np.ones(2),
    )
    JointLimits(**ok)
    with pytest.raises(ValueError, match="shape"):
        JointLimits(**{**ok, "jerk": np.ones(3)})
    with pytest.raises(ValueError, match="shape"):
        JointLimits(**{**ok, "jerk": np.ones((2, 1))})
    with pytest.raises(ValueError):
        JointLimits(**ok).scaled(0.0)


# -- the path -----------------------------------------------------------------------------


def test_smooth_path_interpolates_and_bounds_its_deviation():
    q = smooth_joint_path(PANDA, seed=11)
    path = smooth_path(q)
    # through every sample that turns smoothly (its control point was solved for:
    # all but the ends), up to the banded solve's round-off (1e-12 rad)
    solved = np.any(path.control != path.points, axis=1)
    assert solved.mean() > 0.95
    np.testing.assert_allclose(path(path.sigma)[solved], q[solved], rtol=0, atol=1e-12)
    # the proven per-segment bound holds on a fine sampling (200 001 points)
    s = np.linspace(0.0, path.length, 200_001)
    lerp = np.stack([np.interp(s, path.sigma, q[:, j]) for j in range(q.shape[1])], 1)
    seg = np.clip(np.searchsorted(path.sigma, s, side="right") - 1, 0, path.sigma.size - 2)
    assert np.all(np.linalg.norm(path(s) - lerp, axis=1) <= path.bound[seg] + 1e-15)
    # on a path this dense it is within 1e-4 rad of the polyline and of the spline
    assert np.linalg.norm(path(s) - lerp, axis=1).max() <= 1e-4
    spline = CubicSpline(path.sigma, q)(s)
    assert np.linalg.norm(path(s) - spline, axis=1).max() <= 1e-4


def test_coarse_smooth_samples_blend_like_a_spline_up_to_the_ends():
    # nine samples of an arc, as IK gives for a short Cartesian move: the samples next
    # to the ends turn smoothly too (an end has no turn of its own), so every blend is
    # as wide as the spacing allows and the short motion is timed near the optimum
    # instead of slowing at every sample (measured: ratio 1.33, 2.99 when the samples
    # next to the ends were taken for corners)
    theta = np.linspace(0.0, 0.5, 9)
    q = np.tile(0.5 * (YUMI.position_lo + YUMI.position_hi), (9, 1))
    q[:, 0] += 0.4 * np.sin(theta)
    q[:, 1] += 0.4 * (1.0 - np.cos(theta))
    q[:, 4] += 0.1 * theta
    path = smooth_path(q)
    h = np.diff(path.sigma)
    assert path.width[1] == pytest.approx(0.5 * h[0]) and path.width[-2] == pytest.approx(
        0.5 * h[-1]
    )
    np.testing.assert_allclose(path.width[2:-2], h[0])
    ratio = time_parameterize(q, YUMI, 250.0).duration_s / toppra_duration(q, YUMI)
    assert ratio < 1.5


def test_a_straight_evenly_sampled_run_keeps_few_knots():
    # a joint-space move sampled at 5 mrad for its tool path, between two curved
    # stretches: its inner samples are not knots (the polyline is the same without
    # them), and the path parameter still follows the samples along it
    curve = smooth_joint_path(PANDA, seed=4)[:30]
    line = np.linspace(curve[-1], curve[-1] + 0.4, 200)
    tail = line[-1] + (smooth_joint_path(PANDA, seed=5)[:30] - smooth_joint_path(PANDA, seed=5)[0])
    q = np.vstack([curve, line[1:], tail[1:]])
    path = smooth_path(q)
    # (every 16th sample of the run stays a knot)
    assert len(path.sigma) < 80 and set(path.index) >= {29, 228}
    assert set(path.index) & set(range(30, 228)) <= set(range(29, 228, 16))
    stream = time_parameterize(q, PANDA, 1000.0)
    lerp = np.stack([np.interp(stream.s, np.arange(len(q)), q[:, j]) for j in range(7)], 1)
    assert np.linalg.norm(lerp - stream.q, axis=1).max() < 1e-4


@pytest.mark.parametrize("at", [0, 30])
def test_a_run_of_equal_samples_is_passed_in_no_time(at):
    # a sample given twice (a rise appended to the joints where the arm rests): the
    # path parameter steps over the copy at once, so the samples interpolated at it
    # (how a program records its planned tool path) follow the stream; measured 2.3e-6
    # rad, 2.5e-3 when the parameter crept across the copy for a whole step
    q = smooth_joint_path(PANDA, seed=2)[:60]
    q = np.insert(q, at, q[at], axis=0)
    stream = time_parameterize(q, PANDA, 1000.0)
    lerp = np.stack([np.interp(stream.s, np.arange(len(q)), q[:, j]) for j in range(7)], 1)
    assert np.linalg.norm(lerp - stream.q, axis=1).max() < 1e-4


@pytest.mark.parametrize("tolerance", [PATH_TOLERANCE_RAD, 5e-4])
def test_smooth_path_rounds_corners_within_tolerance(tolerance):
    # an L-shaped polyline: a corner of 90 degrees at sample 20, steps of 1e-2 rad
    leg = np.linspace(0.0, 0.2, 21)
    q = np.zeros((41, 3))
    q[:21, 0] = leg
    q[20:, 0] = 0.2
    q[20:, 1] = leg
    path = smooth_path(q, tolerance)
    s = np.linspace(0.0, path.length, 100_001)
    lerp = np.stack([np.interp(s, path.sigma, path.points[:, j]) for j in range(3)], 1)
    deviation = np.linalg.norm(path(s) - lerp, axis=1).max()
    assert 0.5 * tolerance < deviation <= tolerance * (1 + 1e-9)
    np.testing.assert_array_equal(path(np.array([0.0, path.length])), q[[0, -1]])
    # the timed stream keeps to the same curve; a wider corner is passed faster
    q = np.hstack([q, np.zeros((len(q), 4))]) + 0.5 * (YUMI.position_lo + YUMI.position_hi)
    path = smooth_path(q, tolerance)
    stream = time_parameterize(q, YUMI, 250.0, tolerance=tolerance)
    assert (
        np.linalg.norm(stream.q - path(np.interp(stream.s, path.index, path.sigma)), axis=1).max()
        < 1e-9
    )
    if tolerance > PATH_TOLERANCE_RAD:
        assert stream.duration_s < 0.99 * time_parameterize(q, YUMI, 250.0).duration_s


def test_smooth_path_derivatives_match_finite_differences():
    # central differences, h = 1e-6 rad, against the analytic derivatives of the
    # order below; tolerance 1e-6 relative to the derivative's largest magnitude
    path = smooth_path(smooth_joint_path(YUMI, seed=3, step=1e-2))
    h = 1e-6
    s = np.linspace(h, path.length - h, 5001)
    for order in (1, 2, 3):
        fd = (path(s + h, order - 1) - path(s - h, order - 1)) / (2 * h)
        exact = path(s, order)
        scale = np.abs(exact).max()
        np.testing.assert_allclose(fd, exact, atol=1e-6 * scale, err_msg=f"order {order}")


def test_smooth_path_evaluates_its_blend_formula():
    # the curve is kept as piecewise polynomials: against the definition, q(sigma) =
    # lerp_C(sigma) + sum_i kappa_i w_i Psi(|sigma - sigma_i| / w_i), on a dense path,
    # a coarse one and one with a corner, to round-off (1e-12 rad)
    def psi(y):
        inner = 7 / 30 - y / 2 + y**2 / 3 - y**4 / 12 + y**5 / 40
        outer = np.maximum(2.0 - y, 0.0) ** 5 / 120
        return np.where(y < 1.0, inner, outer)

    leg = np.linspace(0.0, 0.2, 21)
    corner = np.zeros((41, 3))
    corner[:21, 0] = leg
    corner[20:, 0] = 0.2
    corner[20:, 1] = leg
    for q in (
        smooth_joint_path(PANDA, seed=4),
        smooth_joint_path(YUMI, seed=1, step=2e-2),
        corner,
    ):
        path = smooth_path(q)
        s = np.random.default_rng(0).uniform(0.0, path.length, 2000)
        seg = np.clip(np.searchsorted(path.sigma, s, side="right") - 1, 0, path.sigma.size - 2)
        expected = path.control[seg] + (s - path.sigma[seg])[:, None] * path.slope[seg]
        for i in range(1, path.sigma.size - 1):
            if path.width[i] > 0.0:
                y = np.abs(s - path.sigma[i]) / path.width[i]
                expected += (path.width[i] * psi(y))[:, None] * path.kappa[i]
        np.testing.assert_allclose(path(s), expected, rtol=0, atol=1e-12)


# -- the stream ---------------------------------------------------------------------------


@pytest.mark.parametrize("arm", ["panda", "yumi"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_smooth_paths_keep_every_limit(arm, seed):
    limits, rate = ARMS[arm]
    q = smooth_joint_path(limits, seed)
    stream = time_parameterize(q, limits, rate)
    # uniform time base from 0, exactly k / rate
    np.testing.assert_array_equal(stream.t, np.arange(stream.t.size) / rate)
    assert stream.duration_s == stream.t[-1]
    assert_within_limits(stream, limits)
    assert_rest(stream, q[0], "start")
    assert_rest(stream, q[-1], "end")
    np.testing.assert_array_equal(stream.q[:3], np.repeat(q[:1], 3, axis=0))
    np.testing.assert_array_equal(stream.q[-3:], np.repeat(q[-1:], 3, axis=0))
    assert stream.s[0] == 0.0 and stream.s[-1] == q.shape[0] - 1
    assert np.all(np.diff(stream.s) >= 0.0)
    # on the path: within 1e-4 rad (2-norm) of its piecewise-linear or its spline
    # interpolation at the stream's own s, tick by tick
    to_lerp, to_spline = path_deviation(stream, q)
    assert np.all(np.minimum(to_lerp, to_spline) <= 1e-4), np.minimum(to_lerp, to_spline).max()


def test_margin_one_uses_the_full_limits_and_no_more():
    q = smooth_joint_path(PANDA, seed=5)
    stream = time_parameterize(q, PANDA, 1000.0, margin=1.0)
    assert_within_limits(stream, PANDA, margin=1.0)
    slower = time_parameterize(q, PANDA, 1000.0, margin=0.5)
    assert_within_limits(slower, PANDA, margin=0.5)
    assert slower.duration_s > stream.duration_s


def insertion_path() -> tuple[np.ndarray, list[int]]:
    """A move, straight down 60 mm-like (0.06 rad) and back up, a move: stops at the
    start of the insertion and at its bottom, where the path reverses."""
    a = smooth_joint_path(PANDA, seed=5, waypoints=3, amp=0.3)
    direction = np.array([0.3, -0.5, 0.2, 0.6, -0.1, 0.4, 0.3])
    direction /= np.linalg.norm(direction)
    down = a[-1] + np.outer(np.linspace(0.0, 0.06, 21), direction)  # steps of 3e-3 rad
    b = smooth_joint_path(PANDA, seed=6, waypoints=3, amp=0.3)
    b = b - b[0] + down[0]
    q = np.concatenate([a, down[1:], down[-2::-1], b[1:]])
    return q, [a.shape[0] - 1, a.shape[0] - 1 + 20]


@pytest.mark.parametrize("arm", ["panda", "yumi"])
def test_stops_are_passed_at_rest(arm):
    limits, rate = ARMS[arm]
    q, stops = insertion_path()
    stream = time_parameterize(q, limits, rate, stops=stops)
    assert_within_limits(stream, limits)
    v, a, _ = finite_differences(stream)
    for stop in stops:
        assert_rest(stream, q[stop], f"stop {stop}")
        at = np.flatnonzero(stream.s == stop)
        assert at.size >= 3
        np.testing.assert_array_equal(stream.q[at], np.repeat(q[stop : stop + 1], at.size, 0))
        assert np.all(v[at[:-1]] == 0.0) and np.all(a[at[:-2]] == 0.0)
    # the bottom is a reversal: the insertion reaches it and comes back, never beyond
    top, bottom = q[stops[0]], q[stops[1]]
    inserting = (stream.s >= stops[0]) & (stream.s <= 2 * stops[1] - stops[0])
    depth = (stream.q[inserting] - top) @ (bottom - top) / np.sum((bottom - top) ** 2)
    assert depth.max() == pytest.approx(1.0, abs=1e-12)
    assert depth.min() >= -1e-12
    to_lerp, to_spline = path_deviation(stream, q)
    assert np.all(np.minimum(to_lerp, to_spline) <= 1e-4)


@pytest.mark.parametrize("arm", ["panda", "yumi"])
def test_segments_come_out_as_they_would_alone(arm):
    # the segments between stops are planned together: each must come out as the
    # stream of its samples alone (tick for tick, to round-off)
    limits, rate = ARMS[arm]
    q, stops = insertion_path()
    stream = time_parameterize(q, limits, rate, stops=stops)
    bounds = [0, *stops, q.shape[0] - 1]
    alone = [
        time_parameterize(q[b0 : b1 + 1], limits, rate).q[HOLD_TICKS + 1 :]
        for b0, b1 in itertools.pairwise(bounds)
    ]
    expected = np.concatenate([q[:1].repeat(HOLD_TICKS + 1, axis=0), *alone])
    assert stream.q.shape == expected.shape
    np.testing.assert_allclose(stream.q, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("arm", ["panda", "yumi"])
def test_a_batch_of_paths_comes_out_as_each_would_alone(arm):
    # paths timed in one batch (with their own stops, tolerances and speed caps) are
    # planned as each is alone: on these, tick for tick to round-off
    limits, rate = ARMS[arm]
    q_stop, stops = insertion_path()
    if arm == "yumi":
        q_stop = np.clip(q_stop, limits.position_lo + 0.01, limits.position_hi - 0.01)
    paths = [
        smooth_joint_path(limits, seed=1),
        q_stop,
        smooth_joint_path(limits, seed=2, step=2e-2),
    ]
    cap = np.full(len(paths[2]) - 1, np.inf)
    cap[: len(cap) // 2] = 0.2
    requests = [
        dict(stops=(), tolerance=PATH_TOLERANCE_RAD, speed_cap=None),
        dict(stops=stops, tolerance=2e-4, speed_cap=None),
        dict(stops=(), tolerance=1e-4, speed_cap=cap),
    ]
    batch = time_parameterize_batch(
        paths,
        limits,
        rate,
        stops=[r["stops"] for r in requests],
        tolerances=[r["tolerance"] for r in requests],
        speed_caps=[r["speed_cap"] for r in requests],
    )
    for q, request, stream in zip(paths, requests, batch, strict=True):
        alone = time_parameterize(q, limits, rate, **request)
        assert stream.q.shape == alone.q.shape
        np.testing.assert_allclose(stream.q, alone.q, rtol=0, atol=1e-9)
        np.testing.assert_allclose(stream.s, alone.s, rtol=1e-9, atol=1e-9)


def test_a_batch_names_the_path_it_cannot_time():
    good = smooth_joint_path(PANDA, seed=1)
    bad = good.copy()
    bad[3, 0] = PANDA.position_hi[0] + 0.1
    with pytest.raises(PathTimingError, match="position limits") as caught:
        time_parameterize_batch([good, good, bad], PANDA, 1000.0)
    assert caught.value.index == 2
    with pytest.raises(PathTimingError, match="speed_cap") as caught:
        time_parameterize_batch([good, good], PANDA, 1000.0, speed_caps=[None, np.zeros(3)])
    assert caught.value.index == 1
    with pytest.raises(ValueError, match="tolerances: 1 entries for 2 paths"):
        time_parameterize_batch([good, good], PANDA, 1000.0, tolerances=[1e-4])


def test_straight_line_is_within_half_a_percent_of_the_jerk_limited_optimum():
    # cross-check with ruckig's time-optimal 1-DOF jerk-limited motion along the line
    # (its offline edition plans single-DOF state-to-state motions) at the same margin:
    # the moving-average filter of length a/j turns the trapezoid into that S-curve.
    ruckig = pytest.importorskip("ruckig")
    u = np.array([1.0, -0.5, 0.3, 0.8, -0.2, 0.4, 0.1])
    u /= np.linalg.norm(u)
    start, length = np.array([0.0, 0.0, 0.0, -2.0, 0.0, 1.5, 0.0]), 1.2
    q = start + np.outer(np.linspace(0.0, length, 241), u)
    for limits, rate in ARMS.values():
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [length]
        inp.max_velocity = [float(np.min(MARGIN * limits.velocity / np.abs(u)))]
        inp.max_acceleration = [float(np.min(MARGIN * limits.acceleration / np.abs(u)))]
        inp.max_jerk = [float(np.min(MARGIN * limits.jerk / np.abs(u)))]
        trajectory = ruckig.Trajectory(1)
        ruckig.Ruckig(1).calculate(inp, trajectory)
        stream = time_parameterize(q, limits, rate)
        moving = stream.duration_s - 4 / rate  # two periods of rest at either end
        assert trajectory.duration <= moving <= 1.005 * trajectory.duration + 1 / rate
        # and TOPP-RA matches the bang-bang trapezoid of the full limits, rtol 1e-3
        v = float(np.min(limits.velocity / np.abs(u)))
        a = float(np.min(limits.acceleration / np.abs(u)))
        exact = length / v + v / a if length >= v * v / a else 2 * math.sqrt(length / a)
        assert toppra_duration(q, limits) == pytest.approx(exact, rel=1e-3)


def test_a_speed_cap_bounds_the_path_speed_and_topp_ra_honours_it_too():
    # a straight 1.2 rad line capped at 0.3 rad/s on its second half: the stream keeps
    # the cap there (finite differences) and runs free on the first half; TOPP-RA's
    # reference under the same cap is slower than without it and faster than the stream
    u = np.array([1.0, -0.5, 0.3, 0.8, -0.2, 0.4, 0.1])
    u /= np.linalg.norm(u)
    start = np.array([0.0, 0.0, 0.0, -2.0, 0.0, 1.5, 0.0])
    q = start + np.outer(np.linspace(0.0, 1.2, 241), u)
    cap = np.full(240, np.inf)
    cap[120:] = 0.3
    free = time_parameterize(q, PANDA, 1000.0)
    capped = time_parameterize(q, PANDA, 1000.0, speed_cap=cap)
    speed = np.linalg.norm(np.diff(capped.q, axis=0), axis=1) * 1000.0
    late = capped.s[:-1] >= 121.0
    assert speed[late].max() <= 0.3 * (1 + 1e-3)
    assert speed[~late].max() > 0.6
    assert capped.duration_s > free.duration_s + 0.6 / 0.3 - 0.6 / speed.max()
    reference = toppra_duration(q, PANDA, speed_cap=cap)
    assert toppra_duration(q, PANDA) < reference < capped.duration_s
    with pytest.raises(ValueError, match="speed_cap"):
        time_parameterize(q, PANDA, 1000.0, speed_cap=np.zeros(240))


def test_optimality_ratio_on_a_representative_path():
    # measured: Panda 1.06 .. 1.09, YuMi 1.14 .. 1.26 over seeds 0 .. 3 of this family
    # (YuMi's a/j = 50 ms of S-curve ramps per rest-to-rest motion is most of the gap)
    q = smooth_joint_path(PANDA, seed=0, waypoints=5, amp=0.6, step=1e-2)
    ratio = time_parameterize(q, PANDA, 1000.0).duration_s / toppra_duration(q, PANDA)
    assert 1.0 < ratio <= 1.15
    q = smooth_joint_path(YUMI, seed=3, waypoints=5, amp=0.6, step=1e-2)
    ratio = time_parameterize(q, YUMI, 250.0).duration_s / toppra_duration(q, YUMI)
    assert 1.0 < ratio <= 1.20


def test_compile_speed_is_far_above_real_time():
    # lenient (loaded CI machines): measured about 4 ms per second of motion
    import time

    q = smooth_joint_path(PANDA, seed=1)
    time_parameterize(q, PANDA, 1000.0)  # warm up
    start = time.perf_counter()
    stream = time_parameterize(q, PANDA, 1000.0)
    elapsed = time.perf_counter() - start
    assert elapsed <= 0.05 * stream.duration_s


# -- bad input ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda q: q[0], "shape"),
        (lambda q: q[:1], "shape"),
        (lambda q: q[:, :6], "joints"),
        (lambda q: np.where(np.arange(q.size).reshape(q.shape) == 9, np.nan, q), "finite"),
        (lambda q: np.where(np.arange(q.size).reshape(q.shape) == 9, np.inf, q), "finite"),
        (lambda q: q + np.array([0, 0, 0, 5.0, 0, 0, 0]), "position limits"),
    ],
)
def test_bad_paths_raise(change, match):
    q = smooth_joint_path(PANDA, seed=0, step=2e-2)
    with pytest.raises(ValueError, match=match):
        time_parameterize(change(q), PANDA, 1000.0)
    with pytest.raises(ValueError, match=match):
        toppra_duration(change(q), PANDA)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"rate_hz": 0.0},
        {"rate_hz": float("nan")},
        {"margin": 0.0},
        {"margin": 1.5},
        {"stops": [10_000]},
        {"stops": [-1]},
        {"stops": [2.5]},
    ],
)
def test_bad_settings_raise(kwargs):
    q = smooth_joint_path(PANDA, seed=0, step=2e-2)
    args = {"rate_hz": 1000.0, **kwargs}
    with pytest.raises(ValueError):
        time_parameterize(q, PANDA, **args)


def test_unset_rate_limits_raise():
    q = smooth_joint_path(PANDA, seed=0, step=2e-2)
    unset_jerk = JointLimits.from_mapping(
        {"velocity_rad_s": [1.0] * 7, "acceleration_rad_s2": [1.0] * 7}
    )
    with pytest.raises(ValueError, match="jerk"):
        time_parameterize(q, unset_jerk, 1000.0)
    with pytest.raises(ValueError, match="acceleration"):
        toppra_duration(q, JointLimits.from_mapping({"velocity_rad_s": [1.0] * 7}))


def test_capped_sag_keeps_the_stream_within_1e4_of_the_polyline(monkeypatch):
    # a coarse, curved path (steps of 2e-2 rad): uncapped, the curve sags like a
    # spline between samples; with MAX_SAG_RAD = 9e-5 the proven bound keeps every
    # tick within 1e-4 rad (2-norm) of the piecewise-linear path at its own s
    from compiler.kinematics import timing

    q = smooth_joint_path(PANDA, seed=2, waypoints=5, amp=0.6, step=2e-2)
    loose = time_parameterize(q, PANDA, 1000.0)
    assert path_deviation(loose, q)[0].max() > 1e-4
    monkeypatch.setattr(timing, "MAX_SAG_RAD", 9e-5)
    tight = time_parameterize(q, PANDA, 1000.0)
    assert_within_limits(tight, PANDA)
    assert path_deviation(tight, q)[0].max() <= 1e-4
