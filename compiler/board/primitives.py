"""CRAFT's motion primitives as pure geometry (CRAFT paper, sec. IV.B, eq. 1-7).

Every function takes fixture positions in the board's work frame [m] (z = the board
surface z0 unless stated) and :class:`CraftParams`, and returns gripper positions;
nothing here knows about arms, IK or time. The planner strings them together.

Wrap directions follow the routing configuration: ``sign = +1`` wraps the fixture
clockwise seen from above (the fixture on the cable's right, walking from the
connector), ``-1`` counter-clockwise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

__all__ = [
    "CraftParams",
    "Unimanual",
    "bimanual_goal",
    "cable_point",
    "follower_grasp_point",
    "initial_grasps",
    "leader_side",
    "unimanual",
]


@dataclass(frozen=True)
class CraftParams:
    """CRAFT Table I: the primitives' parameters.

    The paper gives their definitions and ranges, not their values; the defaults
    here are ours, inside the ranges, and a cell's ``craft:`` section overrides them.

    Attributes:
        h: height of the fixtures [m].
        r: outer radius of a round peg [m].
        omega: lifting height factor, G1(z) = z0 + omega h, > 1.
        mu: peg overshoot factor, P_r+1 = P_i+1 + mu r n, > 1.
        lam: slack-reduction factor of G1, in (0, 1).
        sigma: pull-length factor of G2, > 1.
        alpha: overshoot factor of G3, > 1.
        beta: contact factor of G4, > 1.
        m: fraction of the turn taken in G5 (theta / m), > 1.
        gamma: offset between the gripper and a U-clip or Y-clip [m].
        tau: where on the line from the last fixture to G_L the follower grasps, in (0, 1).
        low_m: height of the tool centre above the board where the planner puts it
            lowest [m] (not in Table I: it depends on the gripper): where the grippers
            first take the cable off the board and where G4 and G5 lay it against the
            fixture; 0 picks at half the fixture height and lays at the board (z0).
    """

    h: float = 0.03
    r: float = 0.01
    omega: float = 1.5
    mu: float = 1.5
    lam: float = 0.5
    sigma: float = 1.2
    alpha: float = 1.3
    beta: float = 1.15
    m: float = 2.0
    gamma: float = 0.05
    tau: float = 0.6
    low_m: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"{f.name}: must be finite, got {value!r}")
        checks = {
            "h": self.h > 0.0,
            "r": self.r > 0.0,
            "omega": self.omega > 1.0,
            "mu": self.mu > 1.0,
            "lam": 0.0 < self.lam < 1.0,
            "sigma": self.sigma > 1.0,
            "alpha": self.alpha > 1.0,
            "beta": self.beta > 1.0,
            "m": self.m > 1.0,
            "gamma": self.gamma > 0.0,
            "tau": 0.0 < self.tau < 1.0,
            "low_m": 0.0 <= self.low_m < self.h,
        }
        for name, ok in checks.items():
            if not ok:
                value = getattr(self, name)
                raise ValueError(f"{name}: {value!r} is outside CRAFT Table I's range")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> CraftParams:
        """From a cell's ``craft:`` section; unknown keys are an error."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown parameter {unknown[0]!r}; known: {', '.join(sorted(known))}")
        return replace(cls(), **{k: float(v) for k, v in data.items()})


def _xy(p: np.ndarray) -> np.ndarray:
    return np.asarray(p, dtype=float)[:2]


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise ValueError("two points coincide: no direction")
    return v / n


def _left(d: np.ndarray) -> np.ndarray:
    return np.array([-d[1], d[0]])


def _rot(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class Unimanual:
    """The five waypoints of CRAFT's unimanual primitive, eq. 1-5, each (x, y, z) [m]."""

    g1: np.ndarray
    g2: np.ndarray
    g3: np.ndarray
    g4: np.ndarray
    g5: np.ndarray
    p_r: np.ndarray  # the overshoot point beside the peg, P_r+1, (2,)

    def as_array(self) -> np.ndarray:
        """G1..G5 stacked, shape (5, 3)."""
        return np.stack([self.g1, self.g2, self.g3, self.g4, self.g5])


def unimanual(
    g0: np.ndarray,
    p_prev: np.ndarray,
    p_fix: np.ndarray,
    p_next: np.ndarray,
    sign: int,
    z0: float,
    params: CraftParams,
) -> Unimanual:
    """Route the cable around the peg or C-clip at ``p_fix`` with the leading gripper.

    Args:
        g0: the leading gripper's position [m] (G0).
        p_prev: the previous fixture P_i [m].
        p_fix: the fixture to wrap, P_i+1 [m].
        p_next: the next fixture P_i+2 [m] (where the cable goes afterwards).
        sign: +1 clockwise, -1 counter-clockwise.
        z0: the board surface height [m].
        params: CRAFT Table I.

    The side of the overshoot point follows the wrap: a clockwise wrap keeps the peg
    on the cable's right, so P_r+1 lies to the left of the direction P_i -> P_i+1.
    In eq. 5 the turn is taken in the wrap direction: G4 is rotated about the peg by
    1/m of the angle that brings it onto the direction of the next fixture, turning
    clockwise for +1 and counter-clockwise for -1 (the paper writes the atan2 of
    u x v; the sense of R is what makes the cable wrap the requested way).
    """
    if sign not in (1, -1):
        raise ValueError(f"sign must be +1 or -1, got {sign!r}")
    P_i, P_f, P_n, G0 = _xy(p_prev), _xy(p_fix), _xy(p_next), _xy(g0)
    d_if = float(np.linalg.norm(P_f - P_i))
    z_lift = z0 + params.omega * params.h
    # eq. 1: slide back to reduce slack and lift above the fixtures
    g1 = P_i + params.lam * d_if * _unit(G0 - P_i)
    # eq. 2: P_r+1 beside the peg, on the side the wrap needs
    n = sign * _left(_unit(P_f - P_i))
    p_r = P_f + params.mu * params.r * n
    toward_r = _unit(p_r - P_i)
    g2 = P_i + params.sigma * float(np.linalg.norm(g1 - P_i)) * toward_r
    # eq. 3: slide on past the peg
    g3 = P_i + params.alpha * d_if * toward_r
    # eq. 4: lower onto the line through the peg so the cable touches it
    g4 = P_i + params.beta * float(np.linalg.norm(g3 - P_i)) * _unit(P_f - P_i)
    # eq. 5: turn about the peg towards the next fixture, in the wrap direction
    u = P_n - P_f
    v = g4 - P_f
    theta = math.atan2(u[1] * v[0] - u[0] * v[1], u[0] * v[0] + u[1] * v[1])  # angle v -> u
    if sign > 0 and theta > 0.0:
        theta -= 2.0 * math.pi  # clockwise: negative angle
    elif sign < 0 and theta < 0.0:
        theta += 2.0 * math.pi
    g5 = P_f + _rot(theta / params.m) @ v
    return Unimanual(
        g1=np.array([*g1, z_lift]),
        g2=np.array([*g2, z_lift]),
        g3=np.array([*g3, z_lift]),
        g4=np.array([*g4, z0]),
        g5=np.array([*g5, z0]),
        p_r=p_r,
    )


def bimanual_goal(
    p_clip: np.ndarray, yaw_rad: float, side: float, z0: float, params: CraftParams
) -> np.ndarray:
    """Eq. 6: where a gripper holds the cable beside a U-clip or Y-clip, (x, y, z) [m].

    ``side`` is eq. 6's sign: +1 puts the gripper ``gamma`` along the channel's
    direction (cos yaw, sin yaw) from the clip, -1 against it. The leader takes the
    side of :func:`leader_side`; the follower the opposite one (step d).
    """
    if side not in (1.0, -1.0):
        raise ValueError(f"side: expected +1 or -1, got {side!r}")
    xy = _xy(p_clip) + side * params.gamma * np.array([math.cos(yaw_rad), math.sin(yaw_rad)])
    return np.array([*xy, z0 + params.omega * params.h])


def leader_side(
    p_prev: np.ndarray,
    p_clip: np.ndarray,
    p_next: np.ndarray,
    yaw_rad: float,
    leader_is_right: bool,
) -> float:
    """Eq. 6's sign for the leading gripper: the side of the clip away from the cable's source.

    The paper ties the sign to the arm (+1 for the right gripper, -1 for the left),
    which holds on its board, where the clips face the way each arm routes. Tied to
    the arm alone, a leader can end on the side the cable comes from: the follower,
    which grasps between the last fixture and the leader (eq. 7), then carries its
    grasp past the clip and folds the cable back on itself through its cage, and a
    caging gripper lets the fold slip out. So the leader goes to the end of the
    channel away from ``p_prev`` (where the cable leaves the last fixture), the
    follower to the end towards it, and the cable runs from the last fixture through
    the follower, the clip and the leader without a fold. Where ``p_prev`` lies
    square beside the channel, the side the route heads for (``p_next``) decides,
    and only where that is square-on too, the paper's arm rule.
    """
    axis = np.array([math.cos(yaw_rad), math.sin(yaw_rad)])
    for along in (
        float(np.dot(axis, _xy(p_clip) - _xy(p_prev))),
        float(np.dot(axis, _xy(p_next) - _xy(p_clip))),
    ):
        if abs(along) > 1e-9:
            return 1.0 if along > 0.0 else -1.0
    return 1.0 if leader_is_right else -1.0


def follower_grasp_point(
    p_prev: np.ndarray,
    g2: np.ndarray,
    params: CraftParams,
    short_of: np.ndarray | None = None,
) -> np.ndarray:
    """Eq. 7: the follower's grasp point on the straight cable from P_i to G2, (x, y, z).

    CRAFT finds the cable pixel nearest this point in an image; the planner uses
    its cable-state estimate, the straight segment from the last fixture to the
    leading gripper, on which this point already lies.

    ``short_of`` (the follower's goal beside the clip, eq. 6 with the opposite
    sign): the grasp stays at or before the point of the segment abreast of it. The
    leader holds the clip's far end, so the segment runs over the clip, and at
    ``tau`` of it the follower would come down onto the clip itself.
    """
    P_i = np.asarray(p_prev, dtype=float)
    d = np.asarray(g2, dtype=float) - P_i
    tau = params.tau
    if short_of is not None:
        dd = float(np.dot(d[:2], d[:2]))
        if dd > 0.0:
            abreast = float(np.dot(np.asarray(short_of, dtype=float)[:2] - P_i[:2], d[:2])) / dd
            tau = min(tau, max(abreast, 0.0))
    return P_i + tau * d


def initial_grasps(
    cable_xy: np.ndarray, f0: np.ndarray, f1: np.ndarray, f2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The initial two-gripper grasp (CRAFT sec. IV.B.1) on an observed cable.

    G_F grasps the cable at arc length |F0 F1| / 2 from the connector end, G_L at
    |F0 F1| + |F1 F2| / 2; both perpendicular to the cable there.

    Args:
        cable_xy: cable nodes from the connector end [m], shape (N, 2 or 3).
        f0: the connector [m].
        f1: the first fixture after it [m].
        f2: the second fixture [m].

    Returns:
        (p_follower, yaw_follower, p_leader, yaw_leader): points (2,) on the cable
        [m] and gripper yaws [rad] perpendicular to it (as arrays of shape ()).

    Raises:
        ValueError: the cable is shorter than the leader's grasp distance.
    """
    d01 = float(np.linalg.norm(_xy(f1) - _xy(f0)))
    d12 = float(np.linalg.norm(_xy(f2) - _xy(f1)))
    out = []
    for target in (0.5 * d01, d01 + 0.5 * d12):
        p, tangent = cable_point(cable_xy, target)
        out += [p, np.array(math.atan2(tangent[1], tangent[0]) + math.pi / 2)]
    return out[0], out[1], out[2], out[3]


def cable_point(cable_xy: np.ndarray, along_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The point ``along_m`` along a cable polyline from its first node, and its direction.

    Args:
        cable_xy: nodes from the connector end [m], shape (N, 2 or 3).
        along_m: arc length from the first node [m].

    Returns:
        (point (2,) [m], unit tangent (2,) towards the far end); across nodes lying on
        one another, the direction of the nearest segments that have a length.

    Raises:
        ValueError: the cable is shorter than ``along_m``.
    """
    nodes = np.asarray(cable_xy, dtype=float)[:, :2]
    seg = np.linalg.norm(np.diff(nodes, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if along_m > s[-1]:
        raise ValueError(f"the cable ({s[-1]:.3f} m) is shorter than a grasp at {along_m:.3f} m")
    k = int(np.clip(np.searchsorted(s, along_m) - 1, 0, len(seg) - 1))
    w = (along_m - s[k]) / seg[k] if seg[k] > 0 else 0.0
    p = nodes[k] + w * (nodes[k + 1] - nodes[k])
    lo, hi = k, k + 1
    while float(np.linalg.norm(nodes[hi] - nodes[lo])) < 1e-12 and (lo > 0 or hi < len(nodes) - 1):
        lo, hi = max(lo - 1, 0), min(hi + 1, len(nodes) - 1)
    return p, _unit(nodes[hi] - nodes[lo])
