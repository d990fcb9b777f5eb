"""CRAFT's primitives, eq. 1-7, against values computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compiler.board.primitives import (
    CraftParams,
    bimanual_goal,
    cable_point,
    follower_grasp_point,
    initial_grasps,
    leader_side,
    unimanual,
)

P = CraftParams(h=0.03, r=0.01, omega=1.5, mu=1.5, lam=0.5, sigma=1.2, alpha=1.3, beta=1.2, m=2.0)
Z0 = 0.0


def test_unimanual_by_hand():
    # P_i = (0, 0), peg P_i+1 = (0.1, 0), next P_i+2 = (0.1, -0.1): a right turn, clockwise (+1)
    # G0 = (0.05, 0.02).
    g = unimanual(
        np.array([0.05, 0.02, 0.0]),
        np.zeros(3),
        np.array([0.1, 0, 0]),
        np.array([0.1, -0.1, 0]),
        1,
        Z0,
        P,
    )
    # eq. 1: G1 = P_i + 0.5 * 0.1 * unit(0.05, 0.02); z = 1.5 * 0.03 = 0.045
    u = np.array([0.05, 0.02]) / math.hypot(0.05, 0.02)
    np.testing.assert_allclose(g.g1, [*(0.05 * u), 0.045], atol=1e-12)
    # eq. 2: n = left of +x = +y (clockwise keeps the peg on the right), P_r = (0.1, 0.015)
    np.testing.assert_allclose(g.p_r, [0.1, 0.015], atol=1e-12)
    ur = np.array([0.1, 0.015]) / math.hypot(0.1, 0.015)
    np.testing.assert_allclose(g.g2[:2], 1.2 * 0.05 * ur, atol=1e-12)  # |G1 - P_i| = 0.05
    # eq. 3: G3 = 1.3 * 0.1 * ur
    np.testing.assert_allclose(g.g3, [*(0.13 * ur), 0.045], atol=1e-12)
    # eq. 4: G4 = 1.2 * |G3| * (1, 0) = (0.156, 0), on the board
    np.testing.assert_allclose(g.g4, [0.156, 0.0, 0.0], atol=1e-12)
    # eq. 5: v = G4 - peg = (0.056, 0); u = (0, -0.1): a clockwise quarter turn, halved (m = 2)
    expected = np.array([0.1, 0.0]) + 0.056 * np.array(
        [math.cos(-math.pi / 4), math.sin(-math.pi / 4)]
    )
    np.testing.assert_allclose(g.g5[:2], expected, atol=1e-12)


def test_unimanual_counter_clockwise_mirrors():
    # mirror the route about the x axis: a left turn, counter-clockwise (-1)
    a = unimanual(
        np.array([0.05, 0.02, 0]),
        np.zeros(3),
        np.array([0.1, 0, 0]),
        np.array([0.1, -0.1, 0]),
        1,
        Z0,
        P,
    )
    b = unimanual(
        np.array([0.05, -0.02, 0]),
        np.zeros(3),
        np.array([0.1, 0, 0]),
        np.array([0.1, 0.1, 0]),
        -1,
        Z0,
        P,
    )
    flip = np.array([1.0, -1.0, 1.0])
    np.testing.assert_allclose(b.as_array(), a.as_array() * flip, atol=1e-12)


def test_wrap_against_the_turn_goes_the_long_way():
    # the next fixture is to the right but the wrap is counter-clockwise: G5 turns ccw
    g = unimanual(
        np.array([0.05, 0.0, 0]),
        np.zeros(3),
        np.array([0.1, 0, 0]),
        np.array([0.1, -0.1, 0]),
        -1,
        Z0,
        P,
    )
    v = g.g5[:2] - np.array([0.1, 0.0])
    assert math.atan2(v[1], v[0]) > 0.0  # turned up (ccw), by (360 - 90) / 2 = 135 deg
    assert math.degrees(math.atan2(v[1], v[0])) == pytest.approx(135.0, abs=1e-9)


def test_bimanual_goal_eq6():
    g = bimanual_goal(np.array([0.2, 0.1, 0]), math.pi / 2, 1.0, Z0, P)
    np.testing.assert_allclose(g, [0.2, 0.1 + P.gamma, 0.045], atol=1e-12)
    f = bimanual_goal(np.array([0.2, 0.1, 0]), math.pi / 2, -1.0, Z0, P)
    np.testing.assert_allclose(f, [0.2, 0.1 - P.gamma, 0.045], atol=1e-12)
    with pytest.raises(ValueError, match="side"):
        bimanual_goal(np.array([0.2, 0.1, 0]), 0.0, 0.5, Z0, P)


def test_the_leader_holds_the_clip_end_away_from_the_cable_source():
    clip = np.array([0.2, 0.1, 0.0])
    # the cable comes from the west (x < 0.2) into a clip along x: the leader east,
    # whichever arm leads, so the follower's grasp needs no fold back past the clip
    for right in (True, False):
        assert leader_side(np.array([0.1, 0.08]), clip, np.array([0.1, 0.3]), 0.0, right) == 1.0
        assert leader_side(np.array([0.3, 0.12]), clip, np.array([0.4, 0.3]), 0.0, right) == -1.0
    # a channel along y: the sign follows its direction
    assert leader_side(np.array([0.2, 0.3]), clip, np.array([0.3, 0.0]), math.pi / 2, True) == -1.0
    # square beside the channel: the route's next fixture decides, then the arm
    assert leader_side(np.array([0.2, 0.0]), clip, np.array([0.1, 0.3]), 0.0, True) == -1.0
    assert leader_side(np.array([0.2, 0.0]), clip, np.array([0.2, 0.3]), 0.0, True) == 1.0
    assert leader_side(np.array([0.2, 0.0]), clip, np.array([0.2, 0.3]), 0.0, False) == -1.0


def test_follower_grasp_eq7():
    p = follower_grasp_point(np.zeros(3), np.array([0.1, 0.2, 0.05]), P)
    np.testing.assert_allclose(p, 0.6 * np.array([0.1, 0.2, 0.05]), atol=1e-12)


def test_the_follower_grasps_short_of_the_clip():
    # the leader holds the far end of a clip at x = 0.2: the cable estimate runs over
    # the clip, and the grasp stops abreast of the follower's goal on the near side
    g2 = np.array([0.25, 0.0, 0.045])
    g4 = np.array([0.15, 0.02, 0.045])
    p = follower_grasp_point(np.zeros(3), g2, P, short_of=g4)
    np.testing.assert_allclose(p, 0.6 * g2, atol=1e-12)  # tau = 0.6 is before it
    p = follower_grasp_point(np.zeros(3), g2, P, short_of=np.array([0.1, 0.0, 0.0]))
    np.testing.assert_allclose(p, 0.4 * g2, atol=1e-12)
    p = follower_grasp_point(np.zeros(3), g2, P, short_of=np.array([-0.1, 0.0, 0.0]))
    np.testing.assert_allclose(p, np.zeros(3), atol=1e-12)  # never behind the fixture


def test_initial_grasps_on_a_straight_cable():
    cable = np.column_stack([np.linspace(0, 1, 101), np.zeros(101)])
    f0, f1, f2 = np.zeros(2), np.array([0.2, 0.0]), np.array([0.2, 0.3])
    pf, yf, pl, yl = initial_grasps(cable, f0, f1, f2)
    np.testing.assert_allclose(pf, [0.1, 0.0], atol=1e-12)  # |F0 F1| / 2
    np.testing.assert_allclose(pl, [0.35, 0.0], atol=1e-12)  # |F0 F1| + |F1 F2| / 2
    assert float(yf) == pytest.approx(math.pi / 2) and float(yl) == pytest.approx(math.pi / 2)
    with pytest.raises(ValueError, match="shorter"):
        initial_grasps(cable[:20], f0, f1, f2)


def test_params_ranges():
    with pytest.raises(ValueError, match="lam"):
        CraftParams(lam=1.0)
    with pytest.raises(ValueError, match="unknown parameter"):
        CraftParams.from_mapping({"lamda": 0.5})
    assert CraftParams.from_mapping({"gamma": 0.04}).gamma == 0.04


def test_a_point_along_the_cable_and_its_direction_across_coincident_nodes():
    nodes = np.array([[0.0, 0.0], [0.0, 0.0], [0.1, 0.0], [0.1, 0.1]])
    p, t = cable_point(nodes, 0.05)
    np.testing.assert_allclose(p, [0.05, 0.0])
    np.testing.assert_allclose(t, [1.0, 0.0])
    p, t = cable_point(nodes, 0.15)
    np.testing.assert_allclose(p, [0.1, 0.05])
    np.testing.assert_allclose(t, [0.0, 1.0])
    # at the start, on a node doubled: the direction of the first segment with a length
    p, t = cable_point(nodes, 0.0)
    np.testing.assert_allclose(p, [0.0, 0.0])
    np.testing.assert_allclose(t, [1.0, 0.0])
    with pytest.raises(ValueError, match="shorter than a grasp"):
        cable_point(nodes, 0.25)
