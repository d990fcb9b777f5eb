"""Robot models, forward and inverse kinematics (methods and tolerances stated)."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

import cells
from compiler.kinematics.frames import tool_poses
from compiler.kinematics.ik import UnreachableError, solve_first, solve_pose, solve_stream
from compiler.kinematics.model import load_arms
from compiler.trajectories import yaw_quat

CELL = cells.load("panda-switchgear")
ARM = load_arms(CELL)["panda"]


def dh_flange(q: np.ndarray) -> np.ndarray:
    """Panda flange pose from Franka's published modified-DH (Craig) parameters."""
    a = [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088, 0.0]
    d = [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0, 0.107]
    alpha = [
        0.0,
        -math.pi / 2,
        math.pi / 2,
        math.pi / 2,
        -math.pi / 2,
        math.pi / 2,
        math.pi / 2,
        0.0,
    ]
    T = np.eye(4)
    for i, theta in enumerate([*q, 0.0]):
        ca, sa, ct, st = math.cos(alpha[i]), math.sin(alpha[i]), math.cos(theta), math.sin(theta)
        step = np.array(
            [
                [ct, -st, 0.0, a[i]],
                [st * ca, ct * ca, -sa, -d[i] * sa],
                [st * sa, ct * sa, ca, d[i] * ca],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        T = T @ step
    return T


def test_panda_model_from_package():
    assert ARM.n == 7
    assert ARM.joints[0] == "panda_joint1"
    np.testing.assert_allclose(ARM.limits.velocity, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(ARM.limits.jerk, [7500, 3750, 5000, 6250, 7500, 10000, 10000])


def test_fk_matches_published_dh():
    # two independent methods: the URDF through pinocchio vs Franka's DH table; atol 1e-9 m
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(ARM.limits.position_lo, ARM.limits.position_hi)
        T_tool = ARM.fk(q)
        T_flange = T_tool @ _tcp_inv()
        np.testing.assert_allclose(T_flange[:3, 3], dh_flange(q)[:3, 3], atol=1e-9)
        np.testing.assert_allclose(T_flange[:3, :3], dh_flange(q)[:3, :3], atol=1e-9)


def _tcp_inv() -> np.ndarray:
    yaw = -math.pi / 4
    T = np.eye(4)
    T[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    T[2, 3] = 0.155
    return np.linalg.inv(T)


@pytest.mark.parametrize("cell", ["panda-switchgear", "yumi-nist"])
def test_stream_tool_positions_match_pinocchio(cell):
    # the whole-stream chain evaluation against pinocchio's FK pose by pose; and the
    # pinocchio fallback (for models that are not a chain about z) gives the same
    rng = np.random.default_rng(3)
    for arm in load_arms(cells.load(cell)).values():
        assert arm._chain is not None  # both cells' arms are chains about z
        lo, hi = arm.limits.position_lo, arm.limits.position_hi
        q = rng.uniform(lo, hi, size=(50, arm.n))
        expected = np.array([arm.fk(qk)[:3, 3] for qk in q])
        np.testing.assert_allclose(arm.tool_positions(q), expected, atol=1e-12, rtol=0)
        plain = dataclasses.replace(arm)
        object.__setattr__(plain, "_chain", None)
        np.testing.assert_allclose(plain.tool_positions(q), expected, atol=1e-12, rtol=0)


def test_reach_bounds_the_tool_motion_of_a_joint_step():
    # reach_m = sqrt(sum_i |tool - origin_i|^2) (pinocchio's joint placements), in
    # both evaluations; and it bounds |d tool| / |dq| for small random steps
    import pinocchio as pin

    rng = np.random.default_rng(4)
    lo, hi = ARM.limits.position_lo, ARM.limits.position_hi
    q = rng.uniform(lo, hi, size=(20, ARM.n))
    d = ARM.new_data()
    expected = []
    for qk in q:
        pin.framesForwardKinematics(ARM.model, d, qk)
        tool = d.oMf[ARM.tool_frame].translation
        expected.append(
            math.sqrt(sum(np.sum((tool - d.oMi[i].translation) ** 2) for i in range(1, 8)))
        )
    assert ARM.reach_m(q) == pytest.approx(max(expected), rel=1e-12)
    plain = dataclasses.replace(ARM)
    object.__setattr__(plain, "_chain", None)
    assert plain.reach_m(q) == pytest.approx(max(expected), rel=1e-12)
    for qk in q:
        dq = rng.normal(size=ARM.n) * 1e-6
        moved = np.linalg.norm(ARM.fk(qk + dq)[:3, 3] - ARM.fk(qk)[:3, 3])
        assert moved <= ARM.reach_m(qk) * np.linalg.norm(dq) * (1 + 1e-3)


def test_home_pose_fingers_down():
    T = ARM.fk(ARM.q_home)
    # Franka's ready pose: flange 0.107 m below joint 7's frame, straight above 0.307 m ahead
    np.testing.assert_allclose(T[:3, 3], [0.30689, 0.0, 0.590295 - 0.155], atol=2e-5)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-6)  # tool z points down


def test_ik_round_trip_random_poses():
    # random reachable poses = FK of random configurations; seeds 0.3 rad away; tol 1e-6
    rng = np.random.default_rng(2)
    lo, hi = ARM.limits.position_lo, ARM.limits.position_hi
    for k in range(100):
        q = rng.uniform(lo + 0.2, hi - 0.2)
        T = ARM.fk(q)
        seed = np.clip(q + rng.normal(0.0, 0.3, ARM.n), lo, hi)
        q_ik, ok, _ = solve_pose(ARM, T, seed)
        if not ok:
            q_ik, ok = solve_first(ARM, T)
        assert ok, f"pose {k} did not converge"
        np.testing.assert_allclose(ARM.fk(q_ik), T, atol=1e-6, err_msg=f"pose {k}")
        assert np.all(q_ik >= lo) and np.all(q_ik <= hi)


def test_a_search_gives_up_on_a_stuck_seed_only():
    # give_up (iteration, error): a seed still that far off at that iteration is
    # dropped there; a seed that converges before it is not touched
    rng = np.random.default_rng(5)
    lo, hi = ARM.limits.position_lo, ARM.limits.position_hi
    T = ARM.fk(ARM.q_home)
    T[:3, 3] += [0.05, 0.10, -0.10]
    near = solve_pose(ARM, T, ARM.q_home)
    assert near[1]
    np.testing.assert_array_equal(solve_pose(ARM, T, ARM.q_home, give_up=(30, 0.5))[0], near[0])
    stuck = next(
        s
        for s in (rng.uniform(lo, hi) for _ in range(50))
        if not solve_pose(ARM, T, s, max_iterations=3)[1]
    )
    q, ok, err = solve_pose(ARM, T, stuck, give_up=(2, 0.0))
    assert not ok
    np.testing.assert_array_equal(q, solve_pose(ARM, T, stuck, max_iterations=2)[0])
    assert err == solve_pose(ARM, T, stuck, max_iterations=3)[2]


def test_a_search_drops_a_stalled_seed_where_its_error_stops_falling():
    # stall (iteration, window, ratio): from that iteration on, a seed whose error fell
    # by less than 1 - ratio over the window stops there; a converging seed is untouched
    T = ARM.fk(ARM.q_home)
    T[:3, 3] += [0.05, 0.10, -0.10]
    near = solve_pose(ARM, T, ARM.q_home)
    np.testing.assert_array_equal(solve_pose(ARM, T, ARM.q_home, stall=(11, 5, 0.9))[0], near[0])
    far = T.copy()
    far[:3, 3] += [2.0, 0.0, 0.0]  # out of reach: the error stops falling
    errors = [solve_pose(ARM, far, ARM.q_home, max_iterations=m)[2] for m in range(1, 41)]
    stops = [
        it for it in range(11, 40) if errors[it] > 0.9 * errors[it - 5]
    ]  # errors[it]: the error seen at iteration it
    assert stops, "the unreachable pose's error should stall"
    q, ok, err = solve_pose(ARM, far, ARM.q_home, max_iterations=80, stall=(11, 5, 0.9))
    assert not ok
    assert err == errors[stops[0]]
    np.testing.assert_array_equal(q, solve_pose(ARM, far, ARM.q_home, max_iterations=stops[0])[0])
    for bad in ((11, 12, 0.9), (11, 0, 0.9), (11, 5, 0.0), (11, 5, 1.5)):
        with pytest.raises(ValueError, match="stall"):
            solve_pose(ARM, far, ARM.q_home, stall=bad)


def test_unreachable_pose_is_named():
    p = np.array([[0.2, 0.2, 0.06], [1.5, 0.2, 0.06]])
    T = tool_poses(CELL, p, np.stack([yaw_quat(0.0)] * 2))
    q0, ok = solve_first(ARM, T[0])
    assert ok
    with pytest.raises(UnreachableError, match=r"segment 3 \(fix\), point 4: tool pose at \["):
        solve_stream(ARM, T, q0, where=["segment 3 (fix), point 4"] * 2)


def test_stream_stays_on_one_branch():
    # a 0.5 m line across the work box at 2 mm steps, turning 90 deg in yaw
    n = 251
    p = np.column_stack([np.full(n, 0.2), np.linspace(0.0, 0.5, n), np.full(n, 0.06)])
    q_point = np.stack([yaw_quat(a) for a in np.linspace(0.0, math.pi / 2, n)])
    T = tool_poses(CELL, p, q_point)
    q0, ok = solve_first(ARM, T[0])
    assert ok
    q = solve_stream(ARM, T, q0)
    steps = np.abs(np.diff(q, axis=0)).max()
    assert steps < 0.05, f"largest joint step {steps:.3f} rad per 2 mm sample"
    for k in (0, n // 2, n - 1):
        np.testing.assert_allclose(ARM.fk(q[k]), T[k], atol=1e-6)


def test_work_box_reachable_fingers_down_any_yaw():
    # the box's 8 corners and its centre, yaw every 30 deg
    lo, hi = CELL.work_box_min, CELL.work_box_max
    corners = [np.array(c) for c in itertools.product(*zip(lo, hi, strict=True))]
    points = [*corners, 0.5 * (lo + hi)]
    for p in points:
        for yaw_deg in range(-180, 180, 30):
            T = tool_poses(CELL, p[None, :], yaw_quat(math.radians(yaw_deg))[None, :])[0]
            q, ok = solve_first(ARM, T)
            assert ok, f"unreachable: {p.tolist()} yaw {yaw_deg} deg"
            assert ARM.fk(q)[2, 2] == pytest.approx(-1.0, abs=1e-6)
