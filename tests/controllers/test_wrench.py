"""The wrench estimate (switchgear eq. 6-7) against pinocchio's forward dynamics.

Method: an external wrench F is applied at the Panda's tool frame and pinocchio's
ABA gives qdd of eq. 6 (with the damping D moved to the torque side); the estimator
must return F. With the exact qdd the tolerance is 1e-6 (round-off is ~1e-12); with
qdd from filtered differences of a simulated 1 kHz stream it is stated per test.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controllers import (
    AccelerationEstimator,
    ControllerError,
    WrenchEstimator,
    WrenchParams,
    damped_solve,
    damped_transpose_solve,
    params_from_mapping,
)

D = np.array([0.5, 0.5, 0.4, 0.4, 0.2, 0.2, 0.1])  # [N m s/rad]


def external_forces(model, data, frame_id: int, q: np.ndarray, F: np.ndarray) -> pin.StdVec_Force:
    """F = [f, m] in base-frame axes at the frame's origin, as ABA's per-joint local forces."""
    pin.framesForwardKinematics(model, data, q)
    R = data.oMf[frame_id].rotation  # (3, 3): base <- frame
    frame = model.frames[frame_id]
    f_frame = pin.Force(R.T @ F[:3], R.T @ F[3:])  # in the frame's own axes
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    fext[frame.parentJoint] = frame.placement.act(f_frame)  # joint <- frame
    return fext


def forward(model, data, frame_id, q, qd, tau, F, damping=D) -> np.ndarray:
    """qdd of eq. 6: M qdd + C qd + D qd + g = tau + J^T F."""
    fext = external_forces(model, data, frame_id, q, F)
    return np.array(pin.aba(model, data, q, qd, tau - damping * qd, fext))


def random_state(arm, rng):
    lo, hi = arm.limits.position_lo, arm.limits.position_hi
    q = arm.q_home + rng.uniform(-0.4, 0.4, arm.n)
    q = np.clip(q, lo + 0.1, hi - 0.1)
    qd = rng.uniform(-1.0, 1.0, arm.n)
    tau = rng.uniform(-20.0, 20.0, arm.n)
    F = np.concatenate([rng.uniform(-20.0, 20.0, 3), rng.uniform(-2.0, 2.0, 3)])
    return q, qd, tau, F


def estimator(arm, **kw) -> WrenchEstimator:
    params = WrenchParams(damping_Nms_rad=D, **kw)
    return WrenchEstimator(arm.model, arm.new_data(), arm.tool_frame, params)


def test_exact_qdd_recovers_the_applied_wrench(panda):
    rng = np.random.default_rng(6)
    est = estimator(panda)
    data = panda.new_data()
    for i in range(50):
        q, qd, tau, F = random_state(panda, rng)
        qdd = forward(panda.model, data, panda.tool_frame, q, qd, tau, F)
        got = est.step(q, qd, tau, qdd)
        np.testing.assert_allclose(got, F, rtol=0, atol=1e-6, err_msg=f"sample {i}")


def test_rnea_bracket_matches_crba_and_nonlinear_effects(panda):
    """Eq. 7's bracket by RNEA equals M(q) qdd + C(q, qd) qd + g(q) + D qd - tau by CRBA/NLE."""
    rng = np.random.default_rng(7)
    est = estimator(panda)
    model, data = panda.model, panda.new_data()
    for i in range(20):
        q, qd, tau, _ = random_state(panda, rng)
        qdd = rng.uniform(-3.0, 3.0, panda.n)
        est.step(q, qd, tau, qdd)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        nle = pin.nonLinearEffects(model, data, q, qd)
        expected = M @ qdd + nle + D * qd - tau
        np.testing.assert_allclose(est.residual, expected, atol=1e-9, err_msg=f"sample {i}")


def test_no_external_force_gives_zero(panda):
    rng = np.random.default_rng(8)
    est = estimator(panda)
    data = panda.new_data()
    q, qd, tau, _ = random_state(panda, rng)
    qdd = forward(panda.model, data, panda.tool_frame, q, qd, tau, np.zeros(6))
    np.testing.assert_allclose(est.step(q, qd, tau, qdd), np.zeros(6), atol=1e-9)


def simulate(panda, F_ext, seconds=1.0, rate=1000.0, seed=0, ripple_Nm=0.0):
    """A 1 kHz stream of (q, qd, tau) under computed-torque PD tracking.

    ``F_ext`` is a constant wrench (6,) or one per period (steps, 6); ``ripple_Nm``
    adds a torque uniform in +-that to each period's (a drive that jerks). Semi-implicit
    Euler: qd_{k+1} = qd_k + qdd_k dt, q_{k+1} = q_k + qd_{k+1} dt; the sample of
    tick k + 1 is the state then and the torque over the period before it, as the
    simulator's (the first sample is the start at rest, with its holding torque).
    """
    model, data = panda.model, panda.new_data()
    dt = 1.0 / rate
    steps = round(seconds * rate)
    forces = np.broadcast_to(np.asarray(F_ext, dtype=float), (steps, 6))
    q, qd = panda.q_home.copy(), np.zeros(panda.n)
    kp, kd = 100.0, 20.0  # [1/s^2], [1/s]
    rng = np.random.default_rng(seed)
    out = [(q.copy(), qd.copy(), pin.rnea(model, data, q, qd, np.zeros(panda.n)))]
    for k in range(steps):
        t = k * dt
        q_ref = panda.q_home + 0.2 * np.sin(2.0 * np.pi * 0.5 * t) * np.array(
            [1, 0.5, 1, 0.5, 1, 1, 1]
        )
        tau = pin.rnea(model, data, q, qd, kp * (q_ref - q) - kd * qd)  # M a + C qd + g
        tau = tau + rng.uniform(-ripple_Nm, ripple_Nm, panda.n)
        qdd = forward(model, data, panda.tool_frame, q, qd, tau, forces[k])
        qd = qd + qdd * dt
        q = q + qd * dt
        out.append((q.copy(), qd.copy(), tau.copy()))
    return out


@pytest.mark.parametrize("window", [2, 10])
def test_finite_difference_qdd_recovers_the_force(panda, window):
    """qdd from the difference of qd over `window` ticks (the estimate is then
    window/2 ticks late, compared with the force then): after 0.2 s, the force is
    within 0.02 N and the moment within 0.005 N m. (It is not exact: g, C and D are
    taken at the window's middle tick, while semi-implicit Euler takes each period's
    forces at the state its period starts in, half a tick earlier on average.)"""
    F = np.array([3.0, -2.0, 1.0, 0.0, 0.0, 0.0])
    stream = simulate(panda, F)
    est = estimator(panda, qdd_window=window)
    errors = []
    for k, (q, qd, tau) in enumerate(stream):
        got = est.step(q, qd, tau)
        if k >= 200:
            errors.append(got - F)
    err = np.abs(np.array(errors))
    assert err[:, :3].max() < 0.02, f"force error {err[:, :3].max():.4f} N"
    assert err[:, 3:].max() < 0.005, f"moment error {err[:, 3:].max():.4f} N m"


@pytest.mark.parametrize("window", [2, 10])
def test_a_force_that_jumps_every_tick_is_estimated_as_its_window_mean(panda, window):
    """Stick-slip: the force jumps at every tick (uniform in +-5 N about 3 N), and so
    do the torque (+-2 N m) and the arm's acceleration. The estimate of a window is
    the mean force over its periods to 0.05 N rms, 0.2 N at worst (M(q) changes
    within the window, and the state is half a tick off, as above); the torque of
    the window's middle tick alone, paired with the mean acceleration, is off by
    newtons (2.8-3.8 N rms)."""
    rng = np.random.default_rng(4)
    steps = 600
    F = np.zeros((steps, 6))
    F[:, :3] = 3.0 + rng.uniform(-5.0, 5.0, (steps, 3))
    stream = simulate(panda, F, seconds=steps / 1000.0, ripple_Nm=2.0)
    est, instant = estimator(panda, qdd_window=window), estimator(panda)
    errors, one_instant = [], []
    for k, (q, qd, tau) in enumerate(stream):
        est.step(q, qd, tau)
        if k >= 100:
            # sample k closes period k - 1; the window is periods k - L .. k - 1
            mean = F[k - window : k, :3].mean(axis=0)
            errors.append(est.wrench[:3] - mean)
            acc = est.acc
            tau_mid = stream[k - window // 2][2]
            one_instant.append(instant.step(acc.q, acc.qd, tau_mid, acc.qdd)[:3] - mean)
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert rms < 0.05, f"force error {rms:.4f} N rms"
    assert np.abs(errors).max() < 0.2, f"force error {np.abs(errors).max():.4f} N"
    off = float(np.sqrt(np.mean(np.square(one_instant))))
    assert off > 1.0, f"one instant's torque: {off:.3f} N rms"


def test_acceleration_estimator_centred_difference():
    """qd = t^2 (qdd = 2 t) sampled at 1 kHz: exact at the window's middle tick, with
    the mean of the window's last L torques."""
    acc = AccelerationEstimator(1, 1000.0, 4)
    ready = [
        acc.step(np.array([k]), np.array([(k / 1000.0) ** 2]), np.array([-k])) for k in range(6)
    ]
    assert ready == [False, False, False, False, True, True]
    assert acc.q[0] == 3  # the state of tick 5 - 4 / 2
    assert acc.tau[0] == pytest.approx(-3.5)  # the mean of ticks 2 .. 5
    np.testing.assert_allclose(acc.qdd, [2.0 * 3 / 1000.0], rtol=1e-9)
    acc.reset()
    assert not acc.step(np.zeros(1), np.zeros(1), np.zeros(1))


def test_undamped_solve_is_the_pseudo_inverse(panda):
    rng = np.random.default_rng(9)
    J = pin.computeFrameJacobian(
        panda.model, panda.new_data(), panda.q_home, panda.tool_frame, pin.LOCAL_WORLD_ALIGNED
    )
    r = rng.normal(size=panda.n)
    expected = np.linalg.pinv(J.T) @ r
    np.testing.assert_allclose(damped_transpose_solve(J, r, 1e-6, 0.1), expected, atol=1e-10)
    dx = rng.normal(size=6)
    np.testing.assert_allclose(damped_solve(J, dx, 1e-6, 0.1), np.linalg.pinv(J) @ dx, atol=1e-10)


def test_damping_bounds_the_estimate_at_a_singularity(panda):
    """Panda with the elbow stretched (q4 = 0) is singular: the undamped pseudo-inverse
    blows a tiny residual up, the damped one stays within |r| / (2 lambda)."""
    q = np.zeros(panda.n)
    J = pin.computeFrameJacobian(
        panda.model, panda.new_data(), q, panda.tool_frame, pin.LOCAL_WORLD_ALIGNED
    )
    s = np.linalg.svd(J, compute_uv=False)
    assert s[-1] < 1e-6, "the test configuration must be singular"
    rng = np.random.default_rng(10)
    r = rng.normal(size=panda.n) * 0.01
    lam = 0.05
    F = damped_transpose_solve(J, r, 0.05, lam)
    assert np.all(np.isfinite(F))
    # each mode contributes at most s / (s^2 + lambda^2) |r| <= |r| / (2 lambda)
    assert np.linalg.norm(F) <= np.linalg.norm(r) / (2.0 * lam) * np.sqrt(6) + 1e-12


def test_damping_is_continuous_at_the_threshold():
    J = np.diag([1.0, 0.5, 0.1])
    r = np.ones(3)
    just_above = damped_transpose_solve(J * (1 + 1e-9), r, 0.1, 0.05)
    just_below = damped_transpose_solve(J * (1 - 1e-9), r, 0.1, 0.05)
    np.testing.assert_allclose(just_above, just_below, rtol=1e-6)


def test_params_are_validated():
    with pytest.raises(ControllerError, match="damping_Nms_rad: must be >= 0"):
        WrenchParams(damping_Nms_rad=[-1.0])
    with pytest.raises(ControllerError, match="rate_hz: must be > 0"):
        WrenchParams(rate_hz=0.0)
    with pytest.raises(ControllerError, match="qdd_window: must be an even integer >= 2"):
        WrenchParams(qdd_window=3)
    with pytest.raises(ControllerError, match=r"wrench\.gain: unknown parameter; known: rate_hz"):
        params_from_mapping(WrenchParams, {"gain": 1.0}, "wrench")
    with pytest.raises(ControllerError, match="3 values for 7 joints"):
        WrenchParams(damping_Nms_rad=[1.0, 2.0, 3.0]).damping(7)
    assert WrenchParams(damping_Nms_rad=[0.3]).damping(3).tolist() == [0.3, 0.3, 0.3]


def test_bad_frame_is_refused(panda):
    with pytest.raises(ControllerError, match="frame_id"):
        WrenchEstimator(panda.model, panda.new_data(), 10_000, WrenchParams())


def test_plain_solve_between_svds_gives_the_same_wrench(panda):
    """svd_every = 10 (the plain pseudo-inverse between SVDs) against an SVD every step."""
    rng = np.random.default_rng(13)
    every, always = estimator(panda, svd_every=10), estimator(panda, svd_every=1)
    data = panda.new_data()
    for i in range(30):
        q, qd, tau, F = random_state(panda, rng)
        qdd = forward(panda.model, data, panda.tool_frame, q, qd, tau, F)
        np.testing.assert_allclose(
            every.step(q, qd, tau, qdd), always.step(q, qd, tau, qdd), atol=1e-9, err_msg=f"{i}"
        )


def test_near_a_singularity_every_step_is_damped(panda):
    est = estimator(panda, svd_every=10)
    q = np.zeros(panda.n)  # singular: elbow stretched
    r_free = np.zeros(panda.n)
    for _ in range(5):
        F = est.step(q, r_free, -np.ones(panda.n) * 0.01, np.zeros(panda.n))
        assert np.all(np.isfinite(F)) and est._countdown == 0
