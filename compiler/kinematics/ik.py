"""Inverse kinematics on pinocchio: damped least squares, seeded sample by sample.

Each pose of a stream is solved from the previous solution, so the stream stays on
one branch; the arm's redundancy (the null space of the tool Jacobian) pulls the
joints towards the middle of their ranges, away from limits, and the damping keeps
steps bounded near singularities. A pose that does not converge is an error, never
a silently clipped stream.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv as _posv

from compiler.errors import PlanError
from compiler.kinematics.model import ArmModel

__all__ = ["IKOptions", "UnreachableError", "solve_first", "solve_pose", "solve_stream"]


class UnreachableError(PlanError):
    """A tool pose the arm cannot reach within its joint limits.

    Attributes:
        sample: the index of the pose in the stream :func:`solve_stream` was given,
            when it raised the error; ``None`` otherwise.
    """

    sample: int | None = None


@dataclass(frozen=True)
class IKOptions:
    """Settings of the IK solver.

    Attributes:
        tol_position_m: convergence: tool position error [m].
        tol_rotation_rad: convergence: tool rotation error [rad].
        max_iterations: per pose.
        damping: Levenberg-Marquardt damping of J J^T (squared, [1]).
        null_gain: gain of the pull towards mid-range in the null space [1].
        max_step_rad: largest joint change per iteration [rad].
        max_sample_step_rad: largest joint change between two stream samples [rad];
            more means the solver jumped to another branch.
        limit_margin_rad: solutions stay this far inside the joint limits [rad].
        stream_pull: in a stream, the gain of the null-space pull towards mid-range
            applied at every sample (the seed is near the pose there, where the
            pull of ``null_gain`` does not act) [1].
    """

    tol_position_m: float = 1e-8
    tol_rotation_rad: float = 1e-8
    max_iterations: int = 200
    damping: float = 1e-8
    null_gain: float = 0.05
    max_step_rad: float = 0.3
    max_sample_step_rad: float = 0.25
    limit_margin_rad: float = 1e-4
    stream_pull: float = 0.0


def _constants(
    arm: ArmModel, options: IKOptions
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(lo, hi, mid, pull)`` of an arm under these options (cached per arm)."""
    key = (id(arm), options)
    hit = _CONSTANTS.get(key)
    if hit is not None and hit[0] is arm:
        return hit[1]
    # keep a hair inside the limits, so the timed curve through the samples stays in
    lo = arm.limits.position_lo + options.limit_margin_rad
    hi = arm.limits.position_hi - options.limit_margin_rad
    finite = np.isfinite(lo) & np.isfinite(hi)
    mid = np.where(finite, 0.5 * (lo + hi), 0.0)
    span = np.where(finite, hi - lo, 2.0 * np.pi)
    out = (lo, hi, mid, 1.0 / span**2)
    _CONSTANTS[key] = (arm, out)
    return out


_CONSTANTS: dict[
    tuple[int, IKOptions],
    tuple[ArmModel, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
] = {}


def solve_pose(
    arm: ArmModel,
    T_base_tool: np.ndarray,
    q_seed: np.ndarray,
    options: IKOptions = IKOptions(),
    data: object | None = None,
    max_iterations: int | None = None,
    first_pull: float = 0.0,
    give_up: tuple[int, float] | None = None,
    stall: tuple[int, int, float] | None = None,
) -> tuple[np.ndarray, bool, float]:
    """Solve one tool pose from a seed.

    Args:
        arm: the arm.
        T_base_tool: the pose (4, 4) in the arm's base frame.
        q_seed: the seed [rad], clipped into the limits.
        options: solver settings.
        data: a pinocchio data object of the arm's model to reuse.
        max_iterations: overrides ``options.max_iterations``.
        first_pull: gain of a pull towards mid-range in the null space on the first
            iteration even when the seed is already near the pose (streams use it so
            that the redundancy keeps a long path away from the limits).
        give_up: ``(iteration, error)``: stop at that iteration when the error
            (position [m] + rotation [rad]) is still above that; a search over many
            seeds uses it to drop seeds stuck against the limits early.
        stall: ``(iteration, window, ratio)``: from that iteration on, stop when the
            error is still above ``ratio`` times what it was ``window`` iterations
            before (a seed that has stalled, most often against a joint limit); such
            a search spends most of its iterations on seeds that never converge.

    Returns:
        (q [rad] shape (n,), converged, final error = position [m] + rotation [rad]).
    """
    model = arm.model
    d = model.createData() if data is None else data
    fid = arm.tool_frame
    lo, hi, mid, inv_span2 = _constants(arm, options)
    target = pin.SE3(np.asarray(T_base_tool[:3, :3]), np.asarray(T_base_tool[:3, 3]))
    q = np.minimum(np.maximum(np.asarray(q_seed, dtype=float), lo), hi)
    err_norm = math.inf
    tol_p2 = options.tol_position_m**2
    tol_r2 = options.tol_rotation_rad**2
    max_step = options.max_step_rad
    max_step2 = max_step * max_step
    damping = _damping(options.damping)
    K: np.ndarray | None = None  # damped pseudo-inverse J^T (J J^T + lambda I)^-1, (n, 6)
    n_it = options.max_iterations if max_iterations is None else max_iterations
    history: list[float] = []  # the error at each iteration (only with ``stall``)
    if stall is not None and not (0 < stall[1] <= stall[0] and 0.0 < stall[2] <= 1.0):
        raise ValueError(
            f"stall: expected (iteration, window, ratio) with 0 < window <= iteration and "
            f"0 < ratio <= 1, got {stall!r}"
        )
    # (the loop runs on small arrays: plain floats and in-place operations where they
    # save numpy's per-call overhead)
    for it in range(n_it):
        if K is None:
            pin.computeJointJacobians(model, d, q)  # forward kinematics and joint Jacobians
        else:
            pin.forwardKinematics(model, d, q)
        current = pin.updateFramePlacement(model, d, fid)
        err = pin.log6(current.actInv(target)).vector  # (6,) in the tool frame
        ex, ey, ez, rx, ry, rz = err.tolist()
        e_p2 = ex * ex + ey * ey + ez * ez
        e_r2 = rx * rx + ry * ry + rz * rz
        if e_p2 < tol_p2 and e_r2 < tol_r2 and not (it == 0 and first_pull > 0.0):
            return q, True, math.sqrt(e_p2) + math.sqrt(e_r2)
        err_norm = math.sqrt(e_p2) + math.sqrt(e_r2)
        if give_up is not None and it == give_up[0] and err_norm > give_up[1]:
            break
        if stall is not None:
            history.append(err_norm)
            if it >= stall[0] and err_norm > stall[2] * history[it - stall[1]]:
                break
        far = err_norm > 1e-4
        if K is None or far:
            if K is not None:
                pin.computeJointJacobians(model, d, q)
            J = pin.getFrameJacobian(model, d, fid, pin.ReferenceFrame.LOCAL)  # (6, n)
            JJt = J @ J.T
            JJt += damping
            _, X, info = _posv(JJt, J)  # JJt X = J; JJt is symmetric positive definite
            K = X.T if info == 0 else np.linalg.solve(JJt, J).T  # (n, 6)
            dq = K @ err
            gain = options.null_gain if far else (first_pull if it == 0 else 0.0)
            if gain > 0.0:  # shape the redundancy: a pull in the null space
                z = mid - q
                z *= gain * inv_span2
                dq += z
                dq -= K @ (J @ z)
        else:
            dq = K @ err  # near the pose: reuse the factorisation (chord iterations)
        if float(dq @ dq) > max_step2:
            step = max(float(dq.max()), -float(dq.min()))
            if step > max_step:
                dq *= max_step / step
        q = q + dq
        np.maximum(q, lo, out=q)
        np.minimum(q, hi, out=q)
    return q, False, err_norm


@functools.cache
def _damping(value: float) -> np.ndarray:
    """``value`` times the 6 x 6 identity, read-only."""
    out = value * np.eye(6)
    out.setflags(write=False)
    return out


def _pose_text(T: np.ndarray) -> str:
    p = T[:3, 3]
    return "[" + ", ".join(f"{v:.4f}" for v in p) + "] m"


def _stream_error(where: list[str] | None, k: int, T: np.ndarray, what: str) -> UnreachableError:
    """The error of pose ``k`` of a stream: its label, the pose and ``what`` is wrong."""
    label = where[k] if where is not None else f"sample {k}"
    exc = UnreachableError(f"{label}: tool pose at {_pose_text(T)} {what}")
    exc.sample = k
    return exc


def solve_stream(
    arm: ArmModel,
    T_base_tool: np.ndarray,
    q_seed: np.ndarray | None = None,
    options: IKOptions = IKOptions(),
    where: list[str] | None = None,
) -> np.ndarray:
    """Solve a stream of tool poses (M, 4, 4), each seeded from the previous solution.

    Args:
        arm: the arm.
        T_base_tool: the poses [m], shape (M, 4, 4), in the arm's base frame.
        q_seed: the seed of the first pose; the arm's home when ``None``.
        options: solver settings.
        where: per pose, a description for errors (``"segment 2 (fix), point 3"``).

    Returns:
        Joint positions [rad], shape (M, n).

    Raises:
        UnreachableError: a pose does not converge within the joint limits, or the
            solution jumps between branches; names the pose and ``where``.
    """
    d = arm.new_data()
    q = arm.q_home if q_seed is None else np.asarray(q_seed, dtype=float)
    out = np.empty((len(T_base_tool), arm.n))
    lo, hi = arm.limits.position_lo, arm.limits.position_hi
    jump = options.max_sample_step_rad
    model, fid = arm.model, arm.tool_frame
    J: np.ndarray | None = None  # the tool Jacobian near the last solution
    tiny = 1e-12 * np.eye(6)  # keeps J J^T invertible at a singularity
    for k, T in enumerate(T_base_tool):
        # predict from the last two solutions: the path is smooth, so this saves
        # iterations. Only the step's part that moves the tool: its part in the null
        # space would carry on a self-motion of the redundant arm (elbow swinging
        # round, joints 1 and 3 turning against each other) that the poses never ask for
        if k < 2 or J is None:
            guess = q
        else:
            step = out[k - 1] - out[k - 2]
            guess = out[k - 1] + J.T @ np.linalg.solve(J @ J.T + tiny, J @ step)
            np.maximum(guess, lo, out=guess)
            np.minimum(guess, hi, out=guess)
        # the first pose is where the arm starts: no pull there, so the stream joins on
        pull = options.stream_pull if k > 0 else 0.0
        q_new, ok, err = solve_pose(arm, T, guess, options, d, first_pull=pull)
        if not ok:
            raise _stream_error(
                where,
                k,
                T,
                f"is unreachable for arm {arm.name} (residual {err:.2e} after "
                f"{options.max_iterations} iterations)",
            )
        if k > 0:
            step = q_new - q
            if max(float(step.max()), -float(step.min())) > jump:
                raise _stream_error(
                    where,
                    k,
                    T,
                    f"needs a joint jump of {float(np.max(np.abs(step))):.3f} rad "
                    f"for arm {arm.name} (branch change)",
                )
        q = q_new
        out[k] = q
        # the Jacobian of the solve's last full iteration (most often at its seed, a
        # small step from the solution): only its row space matters for the prediction
        J = pin.getFrameJacobian(model, d, fid, pin.ReferenceFrame.LOCAL)
    return out


_HOME_SCORE = 0.25
"""A solution from the home seed is taken when its sum of squared offsets from the
middle of the ranges, in spans, is below this (each joint within about a fifth of its
span of the middle): on the example jobs no random seed did better by more than 0.02,
and the search costs more than the whole stream's IK."""


def solve_first(
    arm: ArmModel,
    T_base_tool: np.ndarray,
    options: IKOptions = IKOptions(),
    tries: int = 64,
) -> tuple[np.ndarray, bool]:
    """Solve a pose with no previous solution: the home seed, then fixed random seeds.

    The home seed's solution is taken when it lies well inside the ranges
    (``_HOME_SCORE``); otherwise, among the converged solutions of at least eight seeds,
    the one nearest the middle of the joint ranges. The seeds come from a fixed
    generator, so the result is reproducible.

    Returns:
        (q [rad], converged).
    """
    d = arm.new_data()
    lo, hi = arm.limits.position_lo, arm.limits.position_hi
    finite = np.isfinite(lo) & np.isfinite(hi)
    mid = np.where(finite, 0.5 * (lo + hi), 0.0)
    span = np.where(finite, hi - lo, 2.0 * np.pi)
    rng = np.random.default_rng(0)
    lo_s = np.where(finite, lo, -np.pi)
    hi_s = np.where(finite, hi, np.pi)
    best: np.ndarray | None = None
    best_score = np.inf
    for k in range(tries):
        seed = arm.q_home if k == 0 else rng.uniform(lo_s, hi_s)
        q, ok, _ = solve_pose(arm, T_base_tool, seed, options, d, 200 if k == 0 else 60)
        if ok:
            score = float(np.sum(((q - mid) / span) ** 2))
            if score < best_score:
                best, best_score = q, score
            if (k == 0 and score < _HOME_SCORE) or (k >= 7 and best is not None):
                break  # home converged well inside the ranges, or enough tries
    if best is None:
        return np.asarray(arm.q_home, dtype=float), False
    return best, True
