"""External wrench at the tool from joint torques (switchgear sec. IV.B, eq. 6-7).

The arm's Euler-Lagrange model with the external wrench F at the tool frame,

    M(q) qdd + C(q, qd) qd + D qd + g(q) = tau + J(q)^T F          # switchgear eq. 6

is inverted for F with the pseudo-inverse of J^T,

    F = J^#(q) [M(q) qdd + C(q, qd) qd + D qd + g(q) - tau]        # switchgear eq. 7

J (6, n) is the tool frame's Jacobian in the base frame's axes at the tool's origin
(pinocchio's ``LOCAL_WORLD_ALIGNED``), so F = [force (3,) [N], moment about the tool
origin (3,) [N m]] in base-frame axes is what the environment applies to the robot.
The bracket is one recursive Newton-Euler pass (``pin.rnea`` gives
M qdd + C qd + g), cheaper than forming M with ``pin.crba``. qdd comes from filtered
differences of the measured qd (:class:`AccelerationEstimator`) unless given: the
mean acceleration over a short window of L ticks, (qd_k - qd_{k-L}) / (L dt), with
the mean of the window's torques and the joint state at its middle, so that both
sides of eq. 6 are means over the same window. Pairing that mean acceleration with
the torque of one instant instead is off by whatever the acceleration did within
the window: where a cable sticks and slips between the pads the arm's acceleration
jumps from tick to tick, and the one-instant pairing made the estimate several
newtons off at every tick (the simulator's runs: 3-5 N rms per tick, against
0.11-0.16 N with the window's means).

J^# is the damped least-squares inverse from J's SVD,
F = U diag(s / (s^2 + lambda^2)) V^T r, with lambda = 0 away from singularities and
growing smoothly to ``max_damping`` as the smallest singular value falls below
``singular_threshold`` (:func:`damped_transpose_solve`). Far from singularities the
SVD is checked every ``svd_every`` steps only and the steps between solve the
undamped normal equations, the same F at a third of the cost.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from controllers.base import ControllerError, check_positive, readonly_vector

__all__ = [
    "AccelerationEstimator",
    "WrenchEstimator",
    "WrenchParams",
    "damped_solve",
    "damped_solve_min",
    "damped_transpose_solve",
]


def _damped_inverse(s: np.ndarray, singular_threshold: float, max_damping: float) -> np.ndarray:
    """The damped inverses s / (s^2 + lambda^2) of the singular values s (1 / s away)."""
    s_min = s[-1]
    if s_min < singular_threshold:
        lam2 = (1.0 - (s_min / singular_threshold) ** 2) * max_damping * max_damping
        out: np.ndarray = s / (s * s + lam2)
        return out
    return 1.0 / s


def damped_solve(
    J: np.ndarray, dx: np.ndarray, singular_threshold: float, max_damping: float
) -> np.ndarray:
    """The damped least-squares dq of J dq = dx, by the SVD of J (a one-step IK).

    dq = V diag(s / (s^2 + lambda^2)) U^T dx, with lambda as in
    :func:`damped_transpose_solve`.

    Args:
        J: the Jacobian, shape (m, n), m <= n.
        dx: the task-space change, shape (m,).
        singular_threshold: s_min below which damping sets in, > 0.
        max_damping: lambda at s_min = 0, >= 0.

    Returns:
        dq, shape (n,).
    """
    return damped_solve_min(J, dx, singular_threshold, max_damping)[0]


def damped_solve_min(
    J: np.ndarray, dx: np.ndarray, singular_threshold: float, max_damping: float
) -> tuple[np.ndarray, float]:
    """:func:`damped_solve`, and J's smallest singular value (from the same SVD)."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)  # (m, m), (m,), (m, n)
    inv = _damped_inverse(s, singular_threshold, max_damping)
    out: np.ndarray = Vt.T @ (inv * (U.T @ dx))
    return out, float(s[-1])


def damped_transpose_solve(
    J: np.ndarray, r: np.ndarray, singular_threshold: float, max_damping: float
) -> np.ndarray:
    """The damped least-squares F of J^T F = r, by the SVD of J (switchgear eq. 7).

    With J = U S V^T (J (m, n), m <= n), F = U diag(s / (s^2 + lambda^2)) V^T r.
    lambda^2 = (1 - (s_min / threshold)^2) max_damping^2 when the smallest singular
    value s_min is below ``singular_threshold``, else 0 (the exact pseudo-inverse).

    Args:
        J: the Jacobian, shape (m, n).
        r: the joint-space residual [N m], shape (n,).
        singular_threshold: s_min below which damping sets in, > 0.
        max_damping: lambda at s_min = 0 (same unit as s), >= 0.

    Returns:
        F, shape (m,).
    """
    U, s, Vt = np.linalg.svd(J, full_matrices=False)  # (m, m), (m,), (m, n)
    inv = _damped_inverse(s, singular_threshold, max_damping)
    out: np.ndarray = U @ (inv * (Vt @ r))  # switchgear eq. 7: F = (J^T)^# r
    return out


@dataclass(frozen=True)
class WrenchParams:
    """Parameters of the wrench estimate.

    Attributes:
        rate_hz: the rate torques and joint states come at [Hz] (1 kHz on a Panda).
        damping_Nms_rad: viscous joint damping D of eq. 6 [N m s/rad], one value
            per joint or one for all (broadcast), >= 0.
        qdd_window: L, the ticks the difference of qd that gives qdd spans, even,
            >= 2: qdd = (qd_k - qd_{k-L}) / (L dt), the mean acceleration over the
            window, with noise / L, paired with the mean torque over it; the
            estimate is that of the window, centred on tick k - L/2 (L/2 ticks late).
        singular_threshold: smallest singular value of J below which J^# is damped
            [m] (the linear rows dominate), > 0.
        max_damping: the damping lambda at a singularity [m], >= 0.
        svd_every: while the smallest singular value is above twice
            ``singular_threshold``, J's SVD is taken every this many steps and the
            steps between use the plain pseudo-inverse (J J^T)^-1 J, the same
            result for a fraction of the cost; nearer a singularity, every step
            takes the damped SVD. >= 1 (1: always the SVD).
    """

    rate_hz: float = 1000.0
    damping_Nms_rad: np.ndarray = field(default_factory=lambda: np.zeros(1))
    qdd_window: int = 2
    singular_threshold: float = 0.05
    max_damping: float = 0.05
    svd_every: int = 10

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate_hz", check_positive("rate_hz", self.rate_hz))
        raw = np.atleast_1d(np.asarray(self.damping_Nms_rad, dtype=float))
        damping = readonly_vector("damping_Nms_rad", raw)
        if np.any(damping < 0.0):
            raise ControllerError(
                f"damping_Nms_rad: must be >= 0, got {damping.tolist()}", field="damping_Nms_rad"
            )
        object.__setattr__(self, "damping_Nms_rad", damping)
        L = self.qdd_window
        if isinstance(L, bool) or int(L) != L or L < 2 or int(L) % 2:
            raise ControllerError(
                f"qdd_window: must be an even integer >= 2, got {L!r}", field="qdd_window"
            )
        object.__setattr__(self, "qdd_window", int(L))
        every = self.svd_every
        if isinstance(every, bool) or int(every) != every or every < 1:
            raise ControllerError(
                f"svd_every: must be an integer >= 1, got {every!r}", field="svd_every"
            )
        object.__setattr__(self, "svd_every", int(every))
        for name in ("singular_threshold",):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        object.__setattr__(
            self, "max_damping", check_positive("max_damping", self.max_damping, allow_zero=True)
        )

    def damping(self, n: int) -> np.ndarray:
        """D's diagonal for ``n`` joints [N m s/rad], shape (n,)."""
        d = self.damping_Nms_rad
        if d.shape == (1,):
            return np.full(n, float(d[0]))
        if d.shape != (n,):
            raise ControllerError(
                f"damping_Nms_rad: {d.shape[0]} values for {n} joints", field="damping_Nms_rad"
            )
        return d.copy()


class AccelerationEstimator:
    """qdd [rad/s^2] from a difference of qd, with the torques and state it belongs to.

    Keeps the last L + 1 samples of (q, qd, tau). Over the window of the last L
    periods, qdd = (qd_k - qd_{k-L}) / (L dt) is the exact mean acceleration, and
    tau the mean of the torques sampled at the ends of those periods, ticks
    k - L + 1 .. k (a torque sample is the torque over the period before it, as the
    simulator's is and as a sensor averaging over its period gives; for an
    instantaneous sample the window is half a tick off). q and qd are those of the
    window's middle tick k - L/2, where M(q), C and g are evaluated: eq. 7 then sees
    the window's means on both sides (to first order in the window's length), a
    linear-phase low-pass of the estimate centred on that tick. Until the window is
    full, :meth:`step` returns ``False``.

    Args:
        n: number of joints.
        rate_hz: the sample rate [Hz].
        window: L, even, >= 2.

    Attributes:
        q, qd: the joint state of the window's middle tick, (n,).
        tau: the window's mean torque [N m], shape (n,).
        qdd: the window's mean acceleration [rad/s^2], shape (n,).
    """

    def __init__(self, n: int, rate_hz: float, window: int) -> None:
        self.n = int(n)
        self.window = int(window)
        self.scale = float(rate_hz) / self.window  # 1 / (L dt)
        self._buf = np.zeros((3, self.window + 1, self.n))  # q, qd, tau; ring of L + 1
        self.q = np.zeros(self.n)
        self.qd = np.zeros(self.n)
        self.tau = np.zeros(self.n)
        self.qdd = np.zeros(self.n)
        self.reset()

    def reset(self) -> None:
        """Forget every sample."""
        self._buf[:] = 0.0
        self._count = 0
        self._next = 0

    def step(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> bool:
        """Add one sample; whether the window is full (and the attributes are set)."""
        size = self.window + 1
        i = self._next
        buf = self._buf
        buf[0, i] = q
        buf[1, i] = qd
        buf[2, i] = tau
        self._next = (i + 1) % size
        if self._count < size:
            self._count += 1
            if self._count < size:
                return False
        oldest = self._next  # the slot written L ticks ago, overwritten next
        mid = (i - self.window // 2) % size
        self.q, self.qd = buf[0, mid], buf[1, mid]
        self.tau = (buf[2].sum(axis=0) - buf[2, oldest]) / self.window
        self.qdd = (buf[1, i] - buf[1, oldest]) * self.scale
        return True


class WrenchEstimator:
    """The external wrench at a frame from joint torques, eq. 7, on a pinocchio model.

    Args:
        model: a pinocchio ``Model`` of the arm (``nq == nv == n``), e.g.
            ``compiler.kinematics.model.load_arms(cell)[arm].model``.
        data: its ``Data`` (owned by this estimator from now on).
        frame_id: the frame the wrench acts at (the arm's tool frame).
        params: rate, damping D, qdd filter and the SVD damping.

    Attributes:
        wrench: the last estimate [N, N m], shape (6,): force then moment, in the
            base frame's axes, at the frame's origin.
        residual: the last bracket of eq. 7 [N m], shape (n,).
        qdd: the joint accelerations the last estimate used [rad/s^2], shape (n,).
        delay_ticks: how many ticks before the last sample the last estimate is of
            (``qdd_window // 2`` with qdd from differences, else 0).
    """

    def __init__(self, model: Any, data: Any, frame_id: int, params: WrenchParams) -> None:
        if model.nq != model.nv:
            raise ControllerError(
                f"model: nq = {model.nq} != nv = {model.nv}; expected an arm of revolute "
                "or prismatic joints",
                field="model",
            )
        if not 0 <= int(frame_id) < model.nframes:
            raise ControllerError(
                f"frame_id: {frame_id} is not a frame of the model ({model.nframes} frames)",
                field="frame_id",
            )
        self.model = model
        self.data = data
        self.frame_id = int(frame_id)
        self.params = params
        self.n = int(model.nv)
        self.D = params.damping(self.n)  # (n,) [N m s/rad]
        self.acc = AccelerationEstimator(self.n, params.rate_hz, params.qdd_window)
        self.wrench = np.zeros(6)
        self.residual = np.zeros(self.n)
        self.qdd = np.zeros(self.n)
        self.delay_ticks = 0
        self._countdown = 0
        self._ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def reset(self) -> None:
        """Forget the qdd filter's state and the last estimate."""
        self.acc.reset()
        self.wrench = np.zeros(6)
        self.residual = np.zeros(self.n)
        self.qdd = np.zeros(self.n)
        self.delay_ticks = 0
        self._countdown = 0

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J(q) of the frame, base-frame axes at the frame's origin, shape (6, n)."""
        J: np.ndarray = pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, self._ref)
        return J

    def step(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, qdd: np.ndarray | None = None
    ) -> np.ndarray:
        """One estimate from the measured joint state and torques.

        Args:
            q: joint positions [rad], shape (n,).
            qd: joint velocities [rad/s], shape (n,).
            tau: measured joint torques [N m], shape (n,) (what the motors apply;
                the external wrench is not in them).
            qdd: joint accelerations [rad/s^2], shape (n,), for an estimate at this
                tick; ``None``: the mean acceleration over the last ``qdd_window``
                ticks with their mean torque, for an estimate L/2 ticks late (until
                the window is full: at this tick with qdd = 0).

        Returns:
            F = [force [N], moment [N m]], shape (6,), acting on the robot at the
            frame, in base-frame axes (the estimator's :attr:`wrench`, a new array).
        """
        ready = self.acc.step(q, qd, tau)
        self.delay_ticks = 0
        if qdd is not None:
            qdd_used = qdd
        elif ready:
            acc = self.acc
            q, qd, tau, qdd_used = acc.q, acc.qd, acc.tau, acc.qdd
            self.delay_ticks = acc.window // 2
        else:
            qdd_used = np.zeros(self.n)
        model, data = self.model, self.data
        # M(q) qdd + C(q, qd) qd + g(q): one RNEA pass
        r = pin.rnea(model, data, q, qd, qdd_used) + self.D * qd - tau  # (n,)  switchgear eq. 7
        J = pin.computeFrameJacobian(model, data, q, self.frame_id, self._ref)  # (6, n)
        p = self.params
        if self._countdown > 0:
            # well away from singularities (by the last SVD): the plain pseudo-inverse
            # (J J^T)^-1 J r, the same F without the decomposition
            self._countdown -= 1
            F = np.linalg.solve(J @ J.T, J @ r)  # eq. 7: J^# r
        else:
            U, s, Vt = np.linalg.svd(J, full_matrices=False)  # one decomposition for both
            far = float(s[-1]) > 2.0 * p.singular_threshold
            self._countdown = p.svd_every - 1 if far else 0
            inv = _damped_inverse(s, p.singular_threshold, p.max_damping)
            F = U @ (inv * (Vt @ r))  # eq. 7, damped near a singularity
        self.residual = r
        self.qdd = np.array(qdd_used, dtype=float)
        self.wrench = F
        return F.copy()
