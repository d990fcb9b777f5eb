"""Time parameterization: a joint path into a joint stream at the controller's rate.

The stream follows the geometric path, starts and ends at rest, rests at the given
stops and keeps every joint within margin * its velocity, acceleration and jerk limits
when checked the way the verifier checks it, by finite differences of the stream:
v_k = (q_(k+1) - q_k) r, a_k = (v_(k+1) - v_k) r, j_k = (a_(k+1) - a_k) r.

Design, per rest-to-rest segment (the path is cut at the stops):

1. **Path** (:func:`smooth_path`). A C2 curve through the samples, arc length sigma
   [rad]: ``q(sigma) = lerp_C(sigma) + sum_i kappa_i w_i Psi((sigma - sigma_i) / w_i)``,
   lerp_C the polyline of control points C, kappa_i its change of slope at knot i and
   Psi the twice-integrated cubic B-spline B3 minus the knot's ramp, so that
   ``q'' = sum_i kappa_i B3((sigma - sigma_i) / w_i) / w_i`` (q''' continuous). Where
   the samples turn smoothly the blends are as wide as the sample spacing, C is solved
   for (a pentadiagonal system) so that q passes through every sample, and q'' is the
   cubic B-spline of the discrete curvature: the curve behaves like an interpolating
   spline, without ripple in q'''. At corners of the polyline C stays on the sample and
   the blend is narrowed until the proven distance bound to the polyline is the
   corner tolerance (PATH_TOLERANCE_RAD unless given). Start, end and stops are passed
   exactly. Between its knots and its blends' piece edges the curve is a polynomial of
   degree 5: it is evaluated from each piece's Taylor coefficients (a lookup and a
   Horner scheme).
2. **Speed profile** (:func:`build_problem`, :func:`solve_problem`). Time-optimal
   x(sigma) = sigma-dot^2 on a grid that resolves every blend (refined where the
   constraints dip or change fast), under the velocity limits, the signed acceleration limits
   and the jerk limits: a cap |q'''| sigma-dot^3 <= 80 % of the limit, and per joint a
   bound on sigma-ddot that leaves the rest of the jerk limit for the filter's ramps.
   Per grid point all bounds on sigma-ddot are lines in x; their minimum is concave,
   so its chord lies below it, and with a chord per point the forward and backward
   passes are affine recursions with closed forms (running minima, exact integration
   over each interval): the passes are vectorized. Then every sharp valley of the
   profile gets a floor and every sharp peak a plateau lasting T (its level in closed
   form), so that no acceleration reverses within the filter's length.
3. **Jerk limit** (:func:`sample_profile`). The path position is filtered with a
   moving average of length T = max_j(a_j / j_j): sigma_f = box_T * sigma. Every step of
   sigma-ddot becomes a ramp of slope step / T (a trapezoid becomes the time-optimal
   S-curve exactly); the filter adds T to each segment's duration.
4. **Sampling and check**. The filtered motion is sampled at t_k = k / rate (the
   segment stretched to whole ticks); the finite differences are checked against
   margin * limit; where they fail the profile is capped locally (x times
   (0.98 / excess)^2 around the tick) and solved again, and as a last resort the segment
   is stretched in time (every derivative scales down). The stream returned always
   passes the check.

All segments of a path go through steps 1 to 4 together, in one set of array
operations (the knots of all segments in one array, their grids side by side on one
arc-length axis; see the speed profile's section); a segment is done at its first
pass and the others go on alone, so each comes out as it would alone.

The reference :func:`toppra_duration` is TOPP-RA (velocity and acceleration only, no
jerk) on the same path at the full limits, refined until converged.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgbsv as _gbsv

from compiler.kinematics.limits import JointLimits

__all__ = [
    "HOLD_TICKS",
    "MAX_SAG_RAD",
    "PATH_TOLERANCE_RAD",
    "PathTimingError",
    "Profile",
    "SmoothPath",
    "SpeedProblem",
    "TimedStream",
    "build_problem",
    "filter_length",
    "sample_profile",
    "smooth_path",
    "solve_problem",
    "time_parameterize",
    "time_parameterize_batch",
    "toppra_duration",
]

PATH_TOLERANCE_RAD = 5e-5
"""Default distance the curve may keep from the samples' polyline at its corners [rad];
where the samples turn smoothly it may sag like a spline (see :func:`smooth_path`).
The compiler sets it per path from the tool tolerance and the arm's reach."""

MAX_SAG_RAD = math.inf
"""Largest distance from the polyline allowed where the samples turn smoothly [rad].

There the curve passes through the samples and sags between them like a spline (the
true path through coarse samples of an arc does too). Set it to 9e-5 to keep the whole
curve within 1e-4 rad of the polyline, at the price of speed on coarse curved paths
(narrow blends make the speed dip at every sample)."""

HOLD_TICKS = 2
"""Periods the arm rests at the start, at each stop and at the end: the rest sample is
streamed HOLD_TICKS + 1 times, so the finite-difference velocity and acceleration there
are exactly zero."""

_JERK_CAP_SHARE = 0.8  # share of the jerk limit the |q'''| sigma-dot^3 term may use
_PLAN_SHARE = 0.995  # plan to this share of margin * limit; check against margin * limit
_CHORD_GROWTH = 1.25  # the second pass may be this much faster than the first [speed]
_FIXES = 4  # local re-solves of a segment that fails the check
_FIX_SHARE = 0.98  # a failing tick's window is slowed to this share of its excess
_STRETCHES = 6  # global time stretches after that (a safeguard)
# grid intervals whose end caps differ more are halved: above 2^(4/3), as near a blend's
# edge the q''' cap grows like (2 - y)^(-4/3) (y in widths), which halving never resolves
_CAP_RATIO = 3.0
_REFINE = 6  # rounds of grid refinement
_HUGE = 1e12  # stands for an unbounded cap or acceleration
_DUPLICATE_RAD = 1e-9  # consecutive samples closer than this are merged
_STRAIGHT_RAD = 1e-12  # a sample this near the middle of its neighbours lies on their line
_GRID_STEP_RAD = 0.01  # longest interval of the speed profile's grid along a straight run
_RUN_SAMPLES = 16  # a straight run's samples merged into one interval, at most
_SMOOTH_ALLOWANCE = 1.0  # sag allowed per unit turn * spacing where samples turn smoothly

_NARROWING = 12  # rounds of narrowing blends that exceed their allowance

# -- the blend kernel -------------------------------------------------------------------
# B3 is the centred cubic B-spline (support [-2, 2], unit area, variance 1/3);
# Psi'' = B3 - delta, Psi(y) = 0 for |y| >= 2. Coefficients for y in [0, 1] (inner)
# and for y in [1, 2] as polynomials in (2 - y) (outer), increasing powers.

_INNER = (
    (7 / 30, -1 / 2, 1 / 3, 0.0, -1 / 12, 1 / 40),  # Psi
    (-1 / 2, 2 / 3, 0.0, -1 / 3, 1 / 8),  # Psi'
    (2 / 3, 0.0, -1.0, 1 / 2),  # B3
    (0.0, -2.0, 3 / 2),  # B3'
    (-2.0, 3.0),  # B3''
    (3.0,),  # B3'''
)
_OUTER = (  # in z = 2 - y
    (0.0, 0.0, 0.0, 0.0, 0.0, 1 / 120),  # Psi = z^5 / 120
    (0.0, 0.0, 0.0, 0.0, -1 / 24),  # Psi' = -z^4 / 24
    (0.0, 0.0, 0.0, 1 / 6),  # B3 = z^3 / 6
    (0.0, 0.0, -1 / 2),  # B3' = -z^2 / 2
    (0.0, 1.0),  # B3'' = z
    (-1.0,),  # B3''' = -1
)
_FALLING = tuple(  # k! / (k - order)!, the weights of the order-th derivative's terms
    tuple(float(math.perm(k, order)) for k in range(6)) for order in range(4)
)
_LATTICE_SUM = 0.25  # max_y sum_k Psi(|y - k|): the deviation per unit kappa * width
# the kernel's derivatives of order 0..5 (rows) from the powers 0..5 of y (inner) or of
# 2 - y (outer) (columns)
_KERNEL_OUTER = np.array([c + (0.0,) * (6 - len(c)) for c in _OUTER])
_KERNEL_INNER_MINUS_OUTER = np.array([c + (0.0,) * (6 - len(c)) for c in _INNER]) - _KERNEL_OUTER


def _psi(y: np.ndarray) -> np.ndarray:
    """The kernel Psi at y >= 0 (0 from y = 2 on)."""
    z = np.maximum(2.0 - y, 0.0)
    outer = z * _OUTER[0][5]  # z^5 / 120, rounded as _horner rounds it
    for _ in range(4):
        outer *= z
    inner = _horner(_INNER[0], np.minimum(y, 1.0))
    return np.where(y < 1.0, inner, outer)


def _horner(coef: tuple[float, ...], y: np.ndarray) -> np.ndarray:
    """sum_k coef[k] y^k."""
    out = np.full_like(y, coef[-1])
    for c in coef[-2::-1]:
        out *= y
        out += c
    return out


def _evaluate(
    coef: np.ndarray, piece: np.ndarray, r: np.ndarray, orders: Sequence[int]
) -> list[np.ndarray]:
    """Derivatives of piecewise polynomials, joints first, (n, m) each.

    coef: Taylor coefficients (6, n, P) of each piece (increasing powers); piece: the
    piece of each point, (m,); r: each point's offset from its piece's centre, (m,).
    """
    table = coef.take(piece, axis=2)  # (6, n, m)
    out = []
    for order in orders:
        weights = _FALLING[order]
        acc = table[5] * weights[5]
        for k in range(4, order - 1, -1):
            acc *= r
            acc += table[k] * weights[k] if weights[k] != 1.0 else table[k]
        out.append(acc)
    return out


@dataclass(frozen=True)
class SmoothPath:
    """A C2 path through the samples of a joint path; arc length sigma.

    ``q(sigma) = lerp(sigma) + sum_i kappa_i w_i Psi((sigma - sigma_i) / w_i)``, lerp the
    polyline through the control points, kappa_i its change of slope at knot i, Psi
    the kernel (see the module docstring); the control points are solved for so that
    q passes through every smoothly turning sample (see :func:`smooth_path`).

    Attributes:
        sigma: arc length of each knot along the samples' polyline [rad], shape (K,).
        points: the samples (distinct consecutive ones) [rad], shape (K, n).
        index: the sample index in q_path of each knot, shape (K,): the first of a
            run of equal samples.
        index_last: the last sample index of each knot's run of equal samples (K,).
        control: the control points [rad], shape (K, n); equal to ``points`` at the
            ends and at corners.
        slope: slope of the control polyline per segment, shape (K - 1, n).
        kappa: change of ``slope`` at each knot, shape (K, n); 0 at both ends.
        width: scale of each knot's blend [rad], shape (K,); the blend reaches
            2 * width either side; 0 at both ends.
        bound: proven bound on |q(sigma) - polyline(sigma)| per segment [rad], (K - 1,).
    """

    sigma: np.ndarray
    points: np.ndarray
    index: np.ndarray
    index_last: np.ndarray
    control: np.ndarray
    slope: np.ndarray
    kappa: np.ndarray
    width: np.ndarray
    bound: np.ndarray

    @property
    def length(self) -> float:
        """Arc length of the samples' polyline [rad]."""
        return float(self.sigma[-1])

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.points.shape[1])

    def __call__(self, sigma: np.ndarray, order: int = 0) -> np.ndarray:
        """d^order q / d sigma^order at arc lengths ``sigma``, shape (m,) -> (m, n).

        Orders 0 (position [rad]) to 3 ([rad^-2]); sigma is clipped to [0, length].
        """
        return self.derivatives(sigma, (order,))[0]

    def derivatives(self, sigma: np.ndarray, orders: Sequence[int]) -> list[np.ndarray]:
        """Several derivatives at once (see :meth:`__call__`), each (m, n)."""
        return [d.T for d in self.joint_rows(sigma, orders)]

    def joint_rows(self, sigma: np.ndarray, orders: Sequence[int]) -> list[np.ndarray]:
        """Several derivatives at once, joints first: each (n, m), C-contiguous.

        The curve is a polynomial of degree 5 between the knots and the blends' piece
        edges (sigma_i +- w_i, +- 2 w_i); each piece is kept as its Taylor coefficients
        at its centre, so that evaluation is a lookup and a Horner scheme.
        """
        breaks, centre, coef = self._pieces
        s = np.clip(np.asarray(sigma, dtype=float), 0.0, self.length)
        piece = np.searchsorted(breaks, s, side="right") - 1
        np.clip(piece, 0, centre.size - 1, out=piece)
        return _evaluate(coef, piece, s - centre[piece], orders)

    @functools.cached_property
    def _pieces(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Breakpoints (P + 1,), centres (P,) and coefficients (6, n, P) of the pieces."""
        left, centre, coef = _piece_table([self], np.zeros(1))
        breaks = np.concatenate((left, [self.length]))
        for arr in (breaks, centre, coef):
            arr.setflags(write=False)
        return breaks, centre, coef

    def sample_index(self, sigma: np.ndarray) -> np.ndarray:
        """The path parameter in sample-index units of q_path at arc lengths ``sigma``.

        Linear in sigma between knots, from the last sample of a knot's run of equal
        samples to the first of the next knot's: the run is passed in no time.
        """
        s = np.clip(np.asarray(sigma, dtype=float), 0.0, self.length)
        k = np.clip(np.searchsorted(self.sigma, s, side="right") - 1, 0, self.sigma.size - 2)
        h = self.sigma[k + 1] - self.sigma[k]
        frac = np.clip((s - self.sigma[k]) / h, 0.0, 1.0)
        start = self.index_last[k].astype(float)
        return start + frac * (self.index[k + 1] - start)

    def grid(self) -> np.ndarray:
        """Grid in sigma for the speed profile, shape (G,), from 0 to the length.

        The knots (where |q''| peaks), the middle of every interval, and around each
        narrow blend the points where |q'''| peaks (2/3 and 4/3 of its width out) and
        its edges (2 widths out).
        """
        h = np.diff(self.sigma)
        parts = [self.sigma, self.sigma[:-1] + 0.5 * h]
        long = h > 2.0 * _GRID_STEP_RAD  # (straight runs): at most this far apart
        if long.any():
            m = np.ceil(h[long] / _GRID_STEP_RAD).astype(np.intp)
            at = np.repeat(self.sigma[:-1][long], m)
            k = np.arange(int(m.sum())) - np.repeat(np.cumsum(m) - m, m)
            parts.append(at + k * np.repeat(h[long] / m, m))
        w = self.width[1:-1]
        narrow = w < 0.4 * np.minimum(h[:-1], h[1:])
        centre = self.sigma[1:-1][narrow & (w > 0.0)]
        wn = w[narrow & (w > 0.0)]
        for frac in (-2.0, -4 / 3, -2 / 3, 2 / 3, 4 / 3, 2.0):
            parts.append(centre + frac * wn)
        g = np.unique(np.concatenate(parts))
        keep = np.concatenate(([True], np.diff(g) > 1e-9 * max(self.length, 1e-300)))
        g = g[keep]
        g[-1] = self.length
        return g


def _piece_table(
    paths: Sequence[SmoothPath], offset: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The curves of ``paths`` as piecewise polynomials, path s shifted by offset[s].

    Each curve is a polynomial of degree 5 between its knots and its blends' piece
    edges (sigma_i +- w_i, +- 2 w_i); each piece is kept as its Taylor coefficients at
    its centre, from the four blends that may reach it. Returns the pieces' left ends
    (P,) and centres (P,), shifted, all paths in a row, and the coefficients
    (6, n, P), increasing powers.
    """
    S, n = len(paths), paths[0].n
    counts = np.array([p.sigma.shape[0] for p in paths])
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    last = first + counts - 1
    length = np.array([p.length for p in paths])
    if S == 1:
        sig, width, kappa = paths[0].sigma, paths[0].width, paths[0].kappa
        control, slope = paths[0].control, paths[0].slope
    else:
        sig = np.concatenate([p.sigma for p in paths])  # each path's own arc length
        width = np.concatenate([p.width for p in paths])
        kappa = np.concatenate([p.kappa for p in paths])
        control = np.concatenate([p.control for p in paths])
        slope = np.concatenate([p.slope for p in paths])
    owner = np.repeat(np.arange(S), counts)  # of each knot
    # the breakpoints of each path, sorted and merged where they coincide but for
    # round-off (a blend as wide as the spacing)
    blended = np.flatnonzero(width > 0.0)
    wb, sb = width[blended], sig[blended]
    edge = np.concatenate((sig, sb - 2.0 * wb, sb - wb, sb + wb, sb + 2.0 * wb))
    edge_owner = np.concatenate((owner, *(4 * (owner[blended],))))
    np.clip(edge, 0.0, length[edge_owner], out=edge)
    order = np.argsort(edge + offset[edge_owner], kind="stable")
    edge, edge_owner = edge[order], edge_owner[order]
    keep = np.empty(edge.size, dtype=bool)
    keep[0] = True
    np.greater(np.diff(edge), 1e-12 * length[edge_owner[1:]], out=keep[1:])
    change = np.flatnonzero(edge_owner[1:] != edge_owner[:-1])
    keep[change] = keep[change + 1] = keep[-1] = True  # each path's ends
    edge, edge_owner = edge[keep], edge_owner[keep]
    inside = edge_owner[:-1] == edge_owner[1:]
    left, owner_p = edge[:-1][inside], edge_owner[:-1][inside]
    centre = 0.5 * (left + edge[1:][inside])
    P = centre.size
    # the knot interval of each piece, and the four knots whose blends may reach it
    seg = np.searchsorted(sig + offset[owner], centre + offset[owner_p], side="right") - 1
    np.clip(seg, first[owner_p], last[owner_p] - 1, out=seg)
    interior = np.ones(sig.size, dtype=bool)
    interior[first] = interior[last] = False
    knot = np.arange(-1, 3)[:, None] + seg  # (4, P)
    np.clip(knot, 0, sig.size - 1, out=knot)
    d = centre - sig[knot]
    w = width[knot]
    y = np.abs(d)
    active = interior[knot] & (y < 2.0 * w) & (owner[knot] == owner_p)
    w[~active] = 1.0
    y /= w
    inner = (y < 1.0).ravel()
    t = np.where(active, y, 2.0).ravel()  # the kernel vanishes at y = 2
    np.subtract(2.0, t, out=t, where=~inner)  # the outer pieces are polynomials in 2 - y
    power = np.empty((6, t.size))
    power[0] = 1.0
    for k in range(1, 6):
        np.multiply(power[k - 1], t, out=power[k])
    value = _KERNEL_OUTER @ power  # (6 orders, 4 P)
    value += inner * (_KERNEL_INNER_MINUS_OUTER @ power)
    # the kernel's order-th derivative in sigma: times w^(1 - order) sign^order / order!
    ratio = np.where(d >= 0.0, 1.0, -1.0).ravel() / w.ravel()
    scale = w.ravel() * active.ravel()
    value[0] *= scale
    for k in range(1, 6):
        scale = scale * ratio
        scale *= 1.0 / k
        value[k] *= scale
    kappa_rows = np.ascontiguousarray(kappa.T)  # (n, K)
    coef = value[:, None, :P] * kappa_rows.take(knot[0], axis=1)
    for o in range(1, 4):
        coef += value[:, None, o * P : (o + 1) * P] * kappa_rows.take(knot[o], axis=1)
    # the control polyline (the slope of the interval that starts at each knot)
    starts = np.ones(sig.size, dtype=bool)
    starts[last] = False
    rows = np.zeros((n, sig.size))
    rows[:, starts] = slope.T
    along = rows.take(seg, axis=1)
    coef[0] += control.T.take(seg, axis=1) + (centre - sig[seg]) * along
    coef[1] += along
    return left + offset[owner_p], centre + offset[owner_p], coef


def _control_points(
    pts: np.ndarray,
    sigma: np.ndarray,
    width: np.ndarray,
    through: np.ndarray,
    first: np.ndarray,
    last: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Control points C that make the blended curve pass through ``pts`` where asked.

    At knots k with ``through[k]``: q(sigma_k) = C_k + sum_i kappa_i(C) w_i
    Psi(|sigma_k - sigma_i| / w_i) = P_k; elsewhere C_k = P_k (the blend cuts the
    corner). The system is linear in C and pentadiagonal (a blend reaches at most the
    neighbouring knots). The knots of several paths may be stacked, ``first`` and
    ``last`` the ends of each (their blends are 0): the system is then block-diagonal.

    Returns:
        control (K, n), slope (K - 1, n), kappa (K, n).
    """
    K = pts.shape[0]
    h = np.diff(sigma)
    # LAPACK's band storage: A[r, c] at ab[4 + r - c, c], two rows for the fill-in
    ab = np.zeros((7, K), order="F")
    ab[4] = 1.0
    if K > 2:
        inv = 1.0 / h
        e = (inv[:-1], -(inv[:-1] + inv[1:]), inv[1:])  # of C_(i-1), C_i, C_(i+1) in kappa_i
        wi = width[1:-1]  # of the interior knots i = 1 .. K - 2
        blended = wi > 0.0
        wi_safe = np.where(blended, wi, 1.0)
        # the blend of knot i at knots i + 1, i, i - 1 (di = -1, 0, 1): Psi(|dsigma| / w_i)
        c = np.empty((3, K - 2))
        c[1] = _INNER[0][0]  # Psi(0)
        c[0::2] = _psi(np.concatenate((h[1:], h[:-1])).reshape(2, K - 2) / wi_safe)
        c[0] *= through[2:]
        c[1] *= through[1:-1]
        c[2] *= through[:-2]
        c *= np.where(blended, wi, 0.0)
        for di in (-1, 0, 1):
            for m in (-1, 0, 1):
                # row k = i - di, column i + m: band row 4 + k - (i + m) = 4 - di - m
                ab[4 - di - m, 1 + m : K - 1 + m] += c[di + 1] * e[m + 1]
    _, _, control, info = _gbsv(2, 2, ab, pts)
    if info != 0:  # pragma: no cover - the blends keep the system diagonally dominant
        raise np.linalg.LinAlgError(f"control points: singular system (info {info})")
    control[first], control[last] = pts[first], pts[last]
    slope = (control[1:] - control[:-1]) / h[:, None]
    kappa = np.zeros_like(pts)
    kappa[1:-1] = slope[1:] - slope[:-1]
    kappa[first] = kappa[last] = 0.0
    return control, slope, kappa


def _deviation_bound(
    pts: np.ndarray, control: np.ndarray, kappa: np.ndarray, width: np.ndarray
) -> np.ndarray:
    """Proven bound on |q - polyline| per segment (K - 1,) [rad].

    |q - lerp_P| <= |q - lerp_C| + |lerp_C - lerp_P|: the blends of the four knots that
    reach a segment move the curve by at most 1/4 max |kappa_i| w_i (the lattice sum of
    Psi), and the control polyline is off by at most the larger end's |C_k - P_k|.
    """
    reach = np.linalg.norm(kappa, axis=1) * width  # (K,)
    padded = np.concatenate(([0.0], reach, [0.0, 0.0]))  # padded[k + 1] = reach[k]
    seg = np.arange(pts.shape[0] - 1)
    blend = np.maximum.reduce([padded[seg], padded[seg + 1], padded[seg + 2], padded[seg + 3]])
    off = np.linalg.norm(control - pts, axis=1)
    return _LATTICE_SUM * blend + np.maximum(off[:-1], off[1:])


def smooth_path(
    q_path: np.ndarray, tolerance: float = PATH_TOLERANCE_RAD, first_index: int = 0
) -> SmoothPath:
    """The C2 path through samples ``q_path`` (N, n) [rad] (the module's step 1).

    Consecutive samples closer than 1e-9 rad are merged. A sample turns smoothly when
    its turn k (the change of unit direction there) is at most twice each
    neighbour's; the curve passes through it, and its blend starts as wide as the
    spacing allows (the smallest of the four segments it reaches; half an end
    segment). At other samples (corners) the control point is the sample and the
    blend starts at ``tolerance / (k / 4)``. Each segment may then leave the polyline
    by its allowance: ``max(tolerance, min(k h, MAX_SAG_RAD))`` (h the shorter segment
    at the sample) where both its samples turn smoothly (k h is eight times the chord
    sag of a smooth curve so sampled: it lets full blends pass), ``tolerance``
    elsewhere. Blends that break the proven bound (:attr:`SmoothPath.bound`) are
    narrowed until none does.

    Args:
        q_path: the samples [rad], shape (N, n).
        tolerance: the allowed distance to the polyline at corners [rad], > 0.
        first_index: the sample index of ``q_path[0]`` (for :meth:`SmoothPath.sample_index`).

    Raises:
        ValueError: fewer than two distinct samples, or a tolerance that is not > 0.
    """
    return _smooth_paths([np.asarray(q_path, dtype=float)], tolerance, [first_index])[0]


def _smooth_paths(
    pieces: Sequence[np.ndarray],
    tolerance: float | Sequence[float],
    first_index: Sequence[int],
) -> list[SmoothPath]:
    """:func:`smooth_path` of several sample arrays at once (one array for all knots).

    The knots of all pieces are stacked; every quantity of a knot or of an interval
    only looks at its own piece's neighbours, the control points of all pieces are
    one block-diagonal banded system and the narrowing runs until no piece needs
    more, so each path is exactly as :func:`smooth_path` makes it alone.
    ``tolerance``: one for all pieces, or one per piece.
    """
    S = len(pieces)
    tol = np.broadcast_to(np.asarray(tolerance, dtype=float), (S,))
    for value in tol:
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"tolerance: must be finite and > 0, got {float(value)!r}")
    q = np.concatenate(pieces) if S > 1 else pieces[0]
    N = np.array([p.shape[0] for p in pieces])
    head = np.concatenate(([0], np.cumsum(N)[:-1]))  # first sample of each piece
    step = np.linalg.norm(q[1:] - q[:-1], axis=1)
    distinct = np.empty(q.shape[0], dtype=bool)
    distinct[0] = True
    np.greater(step, _DUPLICATE_RAD, out=distinct[1:])
    distinct[head] = True
    keep = distinct.nonzero()[0]
    pts = q[keep]
    counts = np.add.reduceat(distinct.astype(np.intp), head)
    owner = np.repeat(np.arange(S), counts)
    if counts.min() < 2:
        raise ValueError("path segment of zero length: need two distinct samples")
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))  # first knot of each piece
    last = first + counts - 1
    idx = keep - head[owner] + np.asarray(first_index)[owner]
    # the last sample of each knot's run of equal samples: before the next knot, or
    # its piece's last sample
    run_end = np.empty_like(keep)
    run_end[:-1] = keep[1:] - 1
    run_end[-1] = q.shape[0] - 1
    piece_last = np.cumsum(counts) - 1  # the last knot of each piece
    run_end[piece_last] = head + N - 1
    idx_last = run_end - head[owner] + np.asarray(first_index)[owner]
    # interior knots of a straight, evenly spaced run (a joint-space move sampled
    # finely for its tool path) are dropped: the polyline and the sample index, linear
    # in arc length between the run's ends, are the same without them
    if pts.shape[0] > 2:
        second = np.abs(pts[2:] - 2.0 * pts[1:-1] + pts[:-2]).max(axis=1)
        on_line = np.zeros(pts.shape[0], dtype=bool)
        on_line[1:-1] = (
            (second <= _STRAIGHT_RAD)
            & (owner[:-2] == owner[2:])
            & (idx[1:-1] == idx_last[1:-1])
            & (idx[1:-1] - idx_last[:-2] == idx[2:] - idx_last[1:-1])
        )
        if on_line.any():
            # every _RUN_SAMPLES-th sample of a run stays a knot: the intervals stay short
            # enough for what varies along the run (a tool speed cap)
            at = np.arange(on_line.size)
            last_knot = np.maximum.accumulate(np.where(on_line, 0, at))
            on_line &= (at - last_knot) % _RUN_SAMPLES != 0
            kept = ~on_line
            pts, owner, idx, idx_last = pts[kept], owner[kept], idx[kept], idx_last[kept]
            counts = np.bincount(owner, minlength=S)
            first = np.concatenate(([0], np.cumsum(counts)[:-1]))
            last = first + counts - 1
    K = pts.shape[0]
    tol_k = tol[owner]  # each knot's piece's tolerance
    inner = np.ones(K, dtype=bool)  # the interior knots of each piece
    inner[first] = inner[last] = False
    d = pts[1:] - pts[:-1]  # interval k joins knots k and k + 1 (not across pieces)
    h = np.linalg.norm(d, axis=1)
    within = np.ones(K - 1, dtype=bool)  # the intervals inside a piece
    within[last[:-1]] = False
    h_safe = np.where(within, h, 1.0)
    u = d / h_safe[:, None]
    turn = np.zeros(K)
    turn[1:-1] = np.linalg.norm(u[1:] - u[:-1], axis=1)
    turn[~inner] = 0.0
    # a sample turns smoothly when its turn is at most twice its neighbours' (not a
    # corner); there the curve may sag like a spline, elsewhere only by the tolerance
    # (a piece's end has no turn of its own: there only the inner neighbour counts)
    smooth = np.zeros(K, dtype=bool)
    beside = np.where(inner, turn, np.inf)
    neighbour = np.minimum(beside[:-2], beside[2:])
    smooth[1:-1] = turn[1:-1] <= 2.0 * np.where(np.isfinite(neighbour), neighbour, 0.0)
    smooth &= inner
    hk = np.zeros(K)
    hk[1:-1] = np.minimum(h[:-1], h[1:])
    hk[~inner] = 0.0
    sag = np.minimum(_SMOOTH_ALLOWANCE * turn * hk, MAX_SAG_RAD)
    per_knot = np.where(smooth, np.maximum(tol_k, sag), tol_k)
    # an end segment sags like its inner neighbour when that one turns smoothly: the
    # curve leaves the end sample along the spline, not along the first chord
    two = counts > 2
    ends_in = np.concatenate((first[two] + 1, last[two] - 1))
    ends_out = np.concatenate((first[two], last[two]))
    per_knot[ends_out] = np.where(smooth[ends_in], per_knot[ends_in], tol_k[ends_out])
    allowance = np.minimum(per_knot[:-1], per_knot[1:])
    # arc length from each piece's start
    sigma = np.empty(K)
    for a, b in zip(first, last, strict=True):
        sigma[a] = 0.0
        np.cumsum(h[a:b], out=sigma[a + 1 : b + 1])
    width = np.zeros(K)
    hp = np.concatenate(([np.inf], np.where(within, h, np.inf), [np.inf]))  # hp[i + 1] = h_i
    i = inner.nonzero()[0]
    if i.size:
        width[i] = np.minimum.reduce([hp[i - 1], hp[i], hp[i + 1], hp[i + 2]])
        second, before_last = first + 1, last - 1
        three = counts > 2
        width[second[three]] = np.minimum(width[second[three]], 0.5 * h[first[three]])
        width[before_last[three]] = np.minimum(width[before_last[three]], 0.5 * h[last[three] - 1])
        corner = i[~smooth[i]]
        width[corner] = np.minimum(
            width[corner], tol_k[corner] / (_LATTICE_SUM * np.maximum(turn[corner], 1e-300))
        )
        width[turn == 0.0] = 0.0
    interval_owner = owner[:-1]
    todo = np.ones(S, dtype=bool)  # the pieces whose blends may still break the bound
    for _ in range(_NARROWING):
        control, slope, kappa = _control_points(pts, sigma, width, smooth, first, last)
        bound = _deviation_bound(pts, control, kappa, width)
        failing = (bound > allowance) & within
        bad = failing.nonzero()[0]
        if bad.size == 0:
            todo[:] = False
            break
        # each knot reaching a failing segment keeps a blend term <= half its allowance
        reach = _LATTICE_SUM * np.linalg.norm(kappa, axis=1) * width
        limit = np.full(K, np.inf)
        for offset in (-1, 0, 1, 2):
            k = bad + offset
            ok = (k >= 0) & (k <= K - 1)
            ok[ok] = inner[k[ok]]
            np.minimum.at(limit, k[ok], 0.5 * allowance[bad[ok]])
        over = reach > limit
        over_piece = np.bincount(owner[over], minlength=S) > 0
        # pieces where the control points' offset dominates: narrow the ends
        halve = bad[~over_piece[interval_owner[bad]]]
        ends = np.concatenate([halve, halve + 1])
        ends = np.unique(ends[inner[ends]])
        width[ends] *= 0.5
        scaled = (over & over_piece[owner]).nonzero()[0]
        width[scaled] *= limit[scaled] / reach[scaled]
    else:  # pragma: no cover - the halving converges long before
        todo = np.bincount(interval_owner[bad], minlength=S) > 0
        width[todo[owner]] = 0.0
        control, slope, kappa = _control_points(pts, sigma, width, smooth, first, last)
        bound = _deviation_bound(pts, control, kappa, width)
    out = []
    for s in range(S):
        a, b = first[s], last[s] + 1
        arrays = dict(
            sigma=sigma[a:b].copy(),
            points=pts[a:b].copy(),
            index=idx[a:b].copy(),
            index_last=idx_last[a:b].copy(),
            control=control[a:b].copy(),
            slope=slope[a : b - 1].copy(),
            kappa=kappa[a:b].copy(),
            width=width[a:b].copy(),
            bound=bound[a : b - 1].copy(),
        )
        for arr in arrays.values():
            arr.setflags(write=False)
        out.append(SmoothPath(**arrays))
    return out


# -- the speed profile ------------------------------------------------------------------
#
# The segments of a path are planned together, on one grid: each segment's arc length
# is shifted by the lengths of those before it plus _GAP_RAD (no grid point ever lies
# in between), its cap is 0 at both ends (so the passes start afresh at each
# segment), and in time the segments are 4 filter lengths apart (no window of T
# reaches across). Every step is then one set of array operations for all segments.

_GAP_RAD = 1.0  # arc length between two segments on a shared grid [rad]
_GAP_FILTERS = 4.0  # time between two segments on a shared grid [filter lengths]


@dataclass(frozen=True)
class _Layout:
    """Where the segments of a shared grid lie on its arc-length axis.

    Attributes:
        start: arc length of each segment's first grid point, (S,).
        end: of its last grid point, (S,).
        length: each segment's length, (S,) (end - start but for round-off).
    """

    start: np.ndarray
    end: np.ndarray
    length: np.ndarray

    @staticmethod
    def single(sigma: np.ndarray) -> _Layout:
        """The layout of a grid that holds one segment."""
        first, last = np.array([sigma[0]]), np.array([sigma[-1]])
        return _Layout(start=first, end=last, length=last - first)

    def ends(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices of each segment's first and last point in grid ``sigma``."""
        return np.searchsorted(sigma, self.start), np.searchsorted(sigma, self.end)

    def gaps(self, sigma: np.ndarray) -> np.ndarray:
        """Indices of the intervals of ``sigma`` between segments."""
        return np.searchsorted(sigma, self.end[:-1])

    def subset(self, keep: np.ndarray) -> _Layout:
        """The layout of the segments ``keep`` (a mask) only."""
        if keep.all():
            return self
        return _Layout(start=self.start[keep], end=self.end[keep], length=self.length[keep])


class _Curves:
    """The paths of several segments as one piecewise polynomial on a shared axis.

    Segment s occupies arc lengths offset[s] .. offset[s] + length[s] (see
    :class:`_Layout`); :meth:`rows` evaluates any of them there.
    """

    def __init__(self, paths: Sequence[SmoothPath]) -> None:
        self.paths = list(paths)
        self.length = np.array([p.length for p in self.paths])
        self.offset = np.concatenate(([0.0], np.cumsum(self.length[:-1] + _GAP_RAD)))
        self.left, self.centre, self.coef = _piece_table(self.paths, self.offset)
        self.n = self.paths[0].n

    def layout(self, grid: np.ndarray) -> _Layout:
        """The layout of a grid built from the segments' own (shifted) grids."""
        first = np.searchsorted(grid, self.offset)
        last = np.concatenate((first[1:] - 1, [grid.size - 1]))
        return _Layout(start=grid[first], end=grid[last], length=self.length)

    def _locate(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The piece of each shared arc length and the offset from its centre."""
        piece = self.left.searchsorted(sigma, side="right") - 1
        np.minimum(np.maximum(piece, 0, out=piece), self.left.size - 1, out=piece)
        return piece, sigma - self.centre[piece]

    def rows(self, sigma: np.ndarray, orders: Sequence[int]) -> list[np.ndarray]:
        """Derivatives of the given orders at shared arc lengths, joints first, (n, m)."""
        return _evaluate(self.coef, *self._locate(sigma), orders)

    def position(self, sigma: np.ndarray) -> np.ndarray:
        """The joints at sorted shared arc lengths, (n, m) (as ``rows(sigma, (0,))``)."""
        piece = _interval(self.left, sigma)
        r = sigma - self.centre[piece]
        coef = self.coef
        q = coef[5].take(piece, axis=1)
        for k in range(4, -1, -1):  # Horner, a coefficient plane at a time
            q *= r
            q += coef[k].take(piece, axis=1)
        return q


def _interval(breaks: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The interval of sorted ``breaks`` that holds each of the sorted ``x``.

    searchsorted(breaks, x, "right") - 1 clipped to the intervals; where the breaks
    increase strictly, by np.interp, which walks sorted queries in step (twice as fast):
    an x within round-off of a break may then get the interval that starts there (the
    functions evaluated are continuous there).
    """
    if (breaks[1:] > breaks[:-1]).all():
        k = np.interp(x, breaks, np.arange(breaks.size, dtype=float)).astype(np.intp)
        return np.minimum(k, breaks.size - 1, out=k)
    k = breaks.searchsorted(x, side="right") - 1
    return np.minimum(np.maximum(k, 0, out=k), breaks.size - 1, out=k)


def _envelope(cap: np.ndarray, k: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The largest F <= cap with F[g+1] <= exp(-k[g]) F[g] + b[g]; k >= 0, b >= 0.

    Closed form F_g = P_g (R_g + min_(j<=g) (cap_j / P_j - R_j)), P the running product
    of exp(-k) and R the running sum of b / P; in blocks that keep P within exp(-600).
    """
    G = cap.shape[0]
    logp = np.empty(G)
    logp[0] = 0.0
    np.cumsum(k, out=logp[1:])  # -log P, non-decreasing
    out = np.empty(G)
    start, carry = 0, math.inf
    while start < G:
        stop = G
        if logp[-1] > logp[start] + 600.0:
            stop = max(int(np.searchsorted(logp, logp[start] + 600.0, side="right")), start + 1)
        c = cap[start:stop].copy()
        c[0] = min(c[0], carry)
        p = np.exp(logp[start] - logp[start:stop])
        r = np.empty(stop - start)
        r[0] = 0.0
        np.cumsum(b[start : stop - 1] / p[1:], out=r[1:])
        c /= p
        c -= r
        np.minimum.accumulate(c, out=c)
        c += r
        c *= p
        out[start:stop] = c
        if stop < G:
            carry = math.exp(-k[stop - 1]) * out[stop - 1] + b[stop - 1]
        start = stop
    return np.minimum(out, cap, out=out)


def _step(ds: np.ndarray, chords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k, b) of x_next <= exp(-k) x + b: the largest x after ds at full acceleration.

    With the bound alpha + beta x (beta <= 0; the smaller of the interval's two ends,
    so that it holds at both) frozen over the interval, dx/dsigma =
    2 (alpha + beta x) integrates exactly: k = 2 ds |beta|, b = alpha (1 - exp(-k)) /
    |beta| (-> 2 ds alpha as beta -> 0). Unlike the explicit Euler step of TOPP-RA it
    stays monotone and exact where the bound falls steeply with x (sharp curves).

    chords: rows alpha, beta of one or more bounds, (2 B, G); returns (B, G - 1) each.
    """
    # the bound of both ends of the interval: it holds at both grid points
    both = np.minimum(chords[:, :-1], chords[:, 1:])
    alpha, beta = both[0::2], both[1::2]
    k = beta * (-2.0 * ds)
    small = k <= 1e-12
    gain = np.expm1(-k)
    gain /= np.where(small, -1.0, -k)  # (1 - exp(-k)) / k
    gain[small] = 1.0
    gain *= alpha
    gain *= 2.0 * ds
    return k, gain


def _topp(ds: np.ndarray, cap: np.ndarray, chords: np.ndarray) -> np.ndarray:
    """Time-optimal x = sigma-dot^2 at the grid points, rest to rest.

    x_g <= cap_g; on interval g the path accelerates at most alpha_up + beta_up x and
    brakes at most alpha_down + beta_down x, the bounds of stage g (see :func:`_step`);
    chords: rows alpha_up, beta_up, alpha_down, beta_down, (4, G). The forward and the
    backward pass are one envelope, the backward one reversed after the forward one
    (the cap is 0 at the ends, so the second starts afresh).
    """
    G = cap.shape[0]
    k, b = _step(ds, chords)
    k2 = np.empty(2 * G - 1)
    b2 = np.empty(2 * G - 1)
    k2[: G - 1], k2[G - 1], k2[G:] = k[0], 0.0, k[1, ::-1]
    b2[: G - 1], b2[G - 1], b2[G:] = b[0], 0.0, b[1, ::-1]
    both = _envelope(np.concatenate((cap, cap[::-1])), k2, b2)
    return np.minimum(both[:G], both[: G - 1 : -1])


def _times(ds: np.ndarray, x: np.ndarray, gaps: np.ndarray, T: float) -> np.ndarray:
    """Time at each grid point [s] of profile x (constant sigma-ddot per interval).

    The intervals ``gaps`` (between segments) last _GAP_FILTERS * T.
    """
    v = np.sqrt(np.maximum(x, 0.0))
    dt = v[:-1] + v[1:]
    np.maximum(dt, 1e-300, out=dt)
    np.divide(2.0 * ds, dt, out=dt)
    dt[gaps] = _GAP_FILTERS * T
    t = np.empty(x.shape[0])
    t[0] = 0.0
    np.cumsum(dt, out=t[1:])
    return t


@dataclass(frozen=True)
class SpeedProblem:
    """The constraints of one segment's speed profile at its grid (step 2, built).

    Attributes:
        sigma: grid of arc lengths [rad], shape (G,), from 0 to the segment's length.
        cap: bound on x = sigma-dot^2 [rad^2/s^2], shape (G,); 0 at both ends.
        up: (alpha, beta): sigma-ddot <= alpha + beta x [rad/s^2], each (G,), beta <= 0.
        down: (alpha, beta): -sigma-ddot <= alpha + beta x, each (G,).
        filter_s: length T of the moving-average filter [s].
    """

    sigma: np.ndarray
    cap: np.ndarray
    up: tuple[np.ndarray, np.ndarray]
    down: tuple[np.ndarray, np.ndarray]
    filter_s: float


@dataclass(frozen=True)
class Profile:
    """A rest-to-rest speed profile of one segment, before the filter (step 2, solved).

    Attributes:
        sigma: grid of arc lengths [rad], shape (G,).
        x: squared path speed sigma-dot^2 at the grid [rad^2/s^2], shape (G,).
        t: time at each grid point [s], shape (G,); sigma-ddot is constant in between.
        filter_s: length T of the moving-average filter [s].
    """

    sigma: np.ndarray
    x: np.ndarray
    t: np.ndarray
    filter_s: float

    @property
    def duration_s(self) -> float:
        """Duration of the filtered motion [s]: the profile's plus the filter's."""
        return float(self.t[-1]) + self.filter_s


def _packed(problem: SpeedProblem) -> np.ndarray:
    """Rows sigma, cap, alpha_up, beta_up, alpha_down, beta_down of a problem, (6, G)."""
    return np.stack((problem.sigma, problem.cap, *problem.up, *problem.down))


def _unpacked(rows: np.ndarray, filter_s: float) -> SpeedProblem:
    """The problem of :func:`_packed` rows (views of them)."""
    return SpeedProblem(
        sigma=rows[0],
        cap=rows[1],
        up=(rows[2], rows[3]),
        down=(rows[4], rows[5]),
        filter_s=filter_s,
    )


def _chords(
    d1: np.ndarray,
    d2: np.ndarray,
    d3: np.ndarray,
    curv: np.ndarray,
    lim: tuple[np.ndarray, ...],
    T: float,
    cap: np.ndarray,
    inv: np.ndarray,
    a0: np.ndarray,
) -> np.ndarray:
    """Chords bounding sigma-ddot on [0, cap], at each grid point.

    Per joint, sigma-ddot is bounded by two lines in x: the acceleration limit,
    (a - c x) / |q'| with c = sign(q') q'' (+c up, -c down), and the jerk left for
    the filter's ramps, T (j - |q'''| sqrt(cap) x) / (|q'| + 3 T |q''| sqrt(cap)),
    a lower bound on [0, cap] of T (j - |q'''| x^1.5) / (|q'| + 3 T |q''| sqrt(x)).
    The minimum of lines is concave in x, so its chord over [0, cap] lies below it.

    Args:
        d1: magnitudes of q' at the grid, (n, G) (joints first: numpy reduces over a
            leading axis much faster).
        d2: magnitudes of q'', (n, G).
        d3: magnitudes of q''', (n, G).
        curv: sign(q'_j) q''_j, (n, G).
        lim: the planning limits v, a, j, (n, 1) each.
        T: the filter's length [s].
        cap: the bound on x, (G,): :func:`_x_limit` or lower, 0 where the path rests
            (the segments' ends).
        inv: 1 / max(d1, 1e-12), (n, G).
        a0: the acceleration bound at x = 0, the min over joints of a * inv, (G,).

    Returns:
        Rows cap, alpha_up, beta_up, alpha_down, beta_down, (5, G): sigma-ddot <=
        alpha + beta x and -sigma-ddot <= alpha + beta x for x in [0, cap].
    """
    _, a, j = lim
    out = np.empty((5, d1.shape[1]))
    out[0] = cap
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.sqrt(cap)
        jinv = T / (d1 + (3.0 * T) * d2 * root)  # (n, G)
        # per joint, bounds at x = 0 and at x = cap
        alpha = np.minimum(a0, (j * jinv).min(axis=0))
        np.minimum(np.maximum(alpha, 0.0, out=alpha), _HUGE, out=alpha)
        j_cap = ((j - d3 * (root * cap)) * jinv).min(axis=0)
        positive = cap > 0.0
        safe = np.where(positive, cap, 1.0)
        for row, sign in ((1, 1.0), (3, -1.0)):
            at_cap = ((a - (sign * cap) * curv) * inv).min(axis=0)
            np.minimum(at_cap, j_cap, out=at_cap)
            np.minimum(np.maximum(at_cap, 0.0, out=at_cap), _HUGE, out=at_cap)
            beta = np.where(positive, (at_cap - alpha) / safe, 0.0)
            out[row] = np.where(beta > 0.0, np.minimum(alpha, at_cap), alpha)
            out[row + 1] = np.minimum(beta, 0.0)
    return out


def _x_limit(
    d1: np.ndarray, d2: np.ndarray, d3: np.ndarray, lim: tuple[np.ndarray, ...]
) -> np.ndarray:
    """The cap on x alone (velocity, curvature, the q''' jerk term), (G,); d (n, G)."""
    v, a, j = lim
    with np.errstate(divide="ignore"):
        worst = (d1 / v).max(axis=0)
        worst *= worst
        np.maximum(worst, (d2 / a).max(axis=0), out=worst)
        np.maximum(worst, (d3 / (_JERK_CAP_SHARE * j)).max(axis=0) ** (2.0 / 3.0), out=worst)
        return 1.0 / worst


def _joint_rows(curves: _Curves, sigma: np.ndarray) -> list[np.ndarray]:
    """|q'|, |q''|, |q'''| and sign(q') q'' at ``sigma``, joints first, (n, m) each."""
    q1, q2, q3 = curves.rows(sigma, (1, 2, 3))
    curv = np.sign(q1) * q2
    np.abs(q1, out=q1)
    np.abs(q2, out=q2)
    np.abs(q3, out=q3)
    return [q1, q2, q3, curv]


def _refined_grid(
    curves: _Curves, grid: np.ndarray, lim: tuple[np.ndarray, ...], gaps: np.ndarray
) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """The grid, halved where the cap dips between grid points; coefficients.

    An interval is halved when the cap at its middle is below 90 % of the smaller
    cap at its ends or the caps at its ends differ by more than _CAP_RATIO (a stage's
    constraint holds for its whole interval): up to _REFINE rounds, each on the
    halves of the previous round. The intervals ``gaps`` (between segments) are left
    alone. Returns the grid, :func:`_joint_rows` and :func:`_x_limit` on it.
    """
    rows = _joint_rows(curves, grid)
    cap = _x_limit(rows[0], rows[1], rows[2], lim)
    # intervals whose end caps agree within 10 % need no look at their middle unless a
    # blend edge or peak lies inside: those are on the grid already (SmoothPath.grid)
    lo_cap, hi_cap = np.minimum(cap[:-1], cap[1:]), np.maximum(cap[:-1], cap[1:])
    wide = hi_cap > 1.1 * lo_cap
    wide[gaps] = False
    todo = wide.nonzero()[0]
    left, right = grid[todo], grid[todo + 1]
    cap_l, cap_r = cap[todo], cap[todo + 1]
    added: list[tuple[np.ndarray, list[np.ndarray], np.ndarray]] = []
    for _ in range(_REFINE):
        if left.size == 0:
            break
        mid = 0.5 * (left + right)
        new_rows = _joint_rows(curves, mid)
        cm = _x_limit(new_rows[0], new_rows[1], new_rows[2], lim)
        lo_end, hi_end = np.minimum(cap_l, cap_r), np.maximum(cap_l, cap_r)
        split = ((cm < 0.9 * lo_end) | (hi_end > _CAP_RATIO * lo_end)).nonzero()[0]
        if split.size == 0:
            break
        mid, cm = mid[split], cm[split]
        added.append((mid, [r.take(split, axis=1) for r in new_rows], cm))
        # the halves of each split interval
        left = np.concatenate((left[split], mid))
        right = np.concatenate((mid, right[split]))
        cap_l, cap_r = np.concatenate((cap_l[split], cm)), np.concatenate((cm, cap_r[split]))
    if not added:
        return grid, rows, cap
    grid = np.concatenate([grid] + [m for m, _, _ in added])
    order = np.argsort(grid, kind="stable")
    merged = [
        np.concatenate([rows[i]] + [r[i] for _, r, _ in added], axis=1).take(order, axis=1)
        for i in range(4)
    ]
    cap = np.concatenate([cap] + [c for _, _, c in added]).take(order)
    return grid[order], merged, cap


def filter_length(limits: JointLimits) -> float:
    """The jerk filter's length T = max_j(a_j / j_j) [s]: what it adds to each segment."""
    return float(np.max(limits.acceleration / limits.jerk))


def _plan_limits(limits: JointLimits, margin: float) -> tuple[tuple[np.ndarray, ...], float]:
    """The planning limits v, a, j as (n, 1) columns, and the filter's length T [s]."""
    lim = tuple(
        (np.asarray(x) * (margin * _PLAN_SHARE))[:, None]
        for x in (limits.velocity, limits.acceleration, limits.jerk)
    )
    return lim, filter_length(limits)


def _build(
    curves: _Curves,
    limits: JointLimits,
    margin: float,
    speed_caps: Sequence[np.ndarray] | None = None,
) -> tuple[np.ndarray, _Layout]:
    """The packed problem (see :func:`_packed`) of all segments of ``curves``.

    ``speed_caps``: per path, the largest sigma-dot on each of its knot intervals
    [rad/s] (a tool speed limit), (K - 1,) each. See :func:`build_problem`.
    """
    lim, T = _plan_limits(limits, margin)
    grid = np.concatenate([p.grid() + o for p, o in zip(curves.paths, curves.offset, strict=True)])
    layout = curves.layout(grid)
    grid, (d1, d2, d3, curv), xcap = _refined_grid(curves, grid, lim, layout.gaps(grid))
    first, last = layout.ends(grid)
    cap = np.minimum(xcap, _HUGE)
    if speed_caps is not None:
        # each grid point takes the cap of its knot interval (the lower one at a knot)
        knots = np.concatenate(
            [p.sigma + o for p, o in zip(curves.paths, curves.offset, strict=True)]
        )
        caps = np.concatenate([np.append(c, np.inf) for c in speed_caps])
        k = np.clip(np.searchsorted(knots, grid, side="right") - 1, 0, knots.size - 1)
        at_knot = np.minimum(caps[k], caps[np.maximum(k - 1, 0)])
        on_knot = np.isclose(grid, knots[k], rtol=0.0, atol=1e-12)
        sdot = np.where(on_knot, at_knot, caps[k])
        np.minimum(cap, _PLAN_SHARE**2 * sdot * sdot, out=cap)
    cap[first] = cap[last] = 0.0
    inv = 1.0 / np.maximum(d1, 1.0 / _HUGE)
    a0 = (lim[1] * inv).min(axis=0)
    chords = _chords(d1, d2, d3, curv, lim, T, cap, inv, a0)
    x1 = _topp(grid[1:] - grid[:-1], cap, chords[1:])
    top = np.minimum(cap, _CHORD_GROWTH**2 * np.maximum(x1, 1e-12 * np.maximum(cap, 1.0)))
    rows = np.empty((6, grid.size))
    rows[0] = grid
    rows[1:] = _chords(d1, d2, d3, curv, lim, T, np.minimum(cap, top), inv, a0)
    return rows, layout


def build_problem(path: SmoothPath, limits: JointLimits, margin: float = 0.95) -> SpeedProblem:
    """The speed-profile constraints of one rest-to-rest segment.

    The chords of the acceleration bounds are drawn first over [0, cap], then, after
    a first solution x1, over [0, min(cap, 1.25^2 x1)] with that as the new cap: the
    second problem admits x1, so its solution is at least as fast.

    Args:
        path: the segment's path.
        limits: the arm's limits; velocity, acceleration and jerk must be finite.
        margin: the share of each limit planned for, in (0, 1].
    """
    rows, _ = _build(_Curves([path]), limits, margin)
    return _unpacked(rows, _plan_limits(limits, margin)[1])


def _runs(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signs of the intervals' slopes, and the (start, end) of each sign change."""
    dx = x[1:] - x[:-1]
    tiny = 1e-12 * max(1.0, float(x.max()))
    sign = (dx > tiny).view(np.int8) - (dx < -tiny).view(np.int8)
    nz = sign.nonzero()[0]
    return sign, nz[:-1], nz[1:]


def _reversal_sizes(
    sigma: np.ndarray,
    x: np.ndarray,
    t: np.ndarray,
    first: np.ndarray,
    second: np.ndarray,
    T: float,
) -> np.ndarray:
    """Size of each turn of sigma-ddot: max |u| before plus max |u| after, within T.

    t: the times of the grid points; first, second: the last interval before each turn
    and the first after it.
    """
    u = np.empty(x.size)
    np.divide(x[1:] - x[:-1], 2.0 * (sigma[1:] - sigma[:-1]), out=u[:-1])
    np.abs(u, out=u)
    u[-1] = 0.0
    u[~np.isfinite(u)] = 0.0  # the intervals between segments (of no x)
    mid = 0.5 * (t[:-1] + t[1:])  # time of each interval
    lo = np.minimum(np.searchsorted(mid, mid[first] - T), first)
    hi = np.maximum(np.searchsorted(mid, mid[second] + T, side="right") - 1, second)
    # max |u| over lo..first and over second..hi, in one reduction
    top = np.maximum.reduceat(u, np.stack((lo, first + 1, second, hi + 1), axis=1).ravel())
    return top[0::4] + top[2::4]


def _flatten_valleys(
    sigma: np.ndarray, x: np.ndarray, t: np.ndarray, T: float, allow: np.ndarray, layout: _Layout
) -> np.ndarray | None:
    """Caps (sigma_lo, sigma_hi, level), (3, C), that give each sharp valley a floor T long.

    A valley is sharp when braking turns into accelerating by more than ``allow``
    (the bound on sigma-ddot at x = 0, per grid point) within T: the filter would
    ramp that step in T, beyond the jerk limit. None when there is none.
    """
    sign, first, second = _runs(x)
    valley = (sign[first] < 0) & (sign[second] > 0)
    if not valley.any():
        return None
    first, second = first[valley], second[valley]
    size = _reversal_sizes(sigma, x, t, first, second, T)
    lo, hi = first + 1, second  # the floor: grid points lo..hi at the bottom (flat)
    bounds = np.stack([lo, hi + 1], axis=1).ravel()
    allowed = np.minimum.reduceat(allow, np.minimum(bounds, allow.size - 1))[::2]
    level = x[lo]
    need = T * np.sqrt(np.maximum(level, 0.0))
    width = sigma[hi] - sigma[lo]
    sharp = ((size > allowed) & (level > 0.0) & (width < need)).nonzero()[0]
    if sharp.size == 0:
        return None
    lo, hi, level = lo[sharp], hi[sharp], level[sharp]
    grow = 0.5 * (need[sharp] - width[sharp]) * 1.001
    seg = np.searchsorted(layout.start, sigma[lo], side="right") - 1  # within its segment
    return np.stack(
        (
            np.maximum(sigma[lo] - grow, layout.start[seg]),
            np.minimum(sigma[hi] + grow, layout.end[seg]),
            level,
        )
    )


def _spans(start: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """The concatenated ranges start_i .. stop_i (inclusive)."""
    length = stop - start + 1
    offsets = np.repeat(start - np.concatenate(([0], np.cumsum(length)[:-1])), length)
    return np.arange(int(length.sum())) + offsets


def _merged(grid: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sorted ``points`` not on ``grid`` and where they go into it (for np.insert)."""
    pts = np.sort(points)
    pos = grid.searchsorted(pts)
    new = grid[np.minimum(pos, grid.size - 1)] != pts
    new[1:] &= pts[1:] != pts[:-1]
    return pts[new], pos[new]


def _inserted(rows: np.ndarray, pos: np.ndarray, values: np.ndarray) -> np.ndarray:
    """np.insert(rows, pos, values, axis=-1) for sorted positions ``pos``."""
    at = pos + np.arange(pos.size)
    old = np.ones(rows.shape[-1] + pos.size, dtype=bool)
    old[at] = False
    out = np.empty(rows.shape[:-1] + old.shape)
    out[..., old] = rows
    out[..., at] = values
    return out


def _lower(x: np.ndarray, i0: np.ndarray, i1: np.ndarray, level: np.ndarray) -> None:
    """x[i0_j : i1_j + 1] = min(x there, level_j) for each j with i1_j >= i0_j, in place."""
    keep = i1 >= i0
    i0, i1, level = i0[keep], i1[keep], level[keep]
    idx = _spans(i0, i1)
    rep = np.repeat(level, i1 - i0 + 1)
    if np.all(i0[1:] > i1[:-1]):  # sorted and disjoint (the usual case)
        x[idx] = np.minimum(x[idx], rep)
    else:
        np.minimum.at(x, idx, rep)


def _cut_peaks(
    sigma: np.ndarray, x: np.ndarray, t: np.ndarray, T: float, allow: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(sigma, x) with each peak (accelerating turning into braking) cut to a plateau T long.

    x is piecewise linear in sigma, so a cut at level l crosses the rising run at
    sigma_lo(l) and the falling one at sigma_hi(l) and lasts (sigma_hi - sigma_lo) /
    sqrt(l), which falls as l rises. Between two consecutive values of x on either run
    both crossings are linear in l: the level is found among those values, then solved
    for in closed form, for all peaks at once. It never goes below the higher of the
    two valleys around the peak (there the reversal is gone: braking, flat, braking).
    The crossings join the grid; min(x, level) between them needs no new solution.
    """
    sign, first, second = _runs(x)
    peak = (sign[first] > 0) & (sign[second] < 0)
    if not peak.any():
        return sigma, x
    first, second = first[peak], second[peak]
    sharp = _reversal_sizes(sigma, x, t, first, second, T) > allow[second]
    if not sharp.any():
        return sigma, x
    first, second = first[sharp], second[sharp]
    up_end, down_start = first + 1, second
    falling, rising = (sign < 0).nonzero()[0], (sign > 0).nonzero()[0]
    k = np.searchsorted(falling, up_end - 1) - 1
    lo = np.where(k >= 0, falling[np.maximum(k, 0)] + 1, 0)
    k = np.searchsorted(rising, down_start)
    hi = np.where(k < rising.size, rising[np.minimum(k, rising.size - 1)], x.size - 1)
    P = int(first.size)
    top = x[down_start]
    floor = np.maximum(x[lo], x[hi])
    # keys 4 p + x / max(x) (rising) and 4 p + 2 - x / max(x) (falling): one sorted
    # array each for all peaks p
    scale = 1.0 / max(float(x.max()), 1e-300)
    base = 4.0 * np.arange(P)
    up_n, dn_n = up_end - lo + 1, hi - down_start + 1
    up_idx, dn_idx = _spans(lo, up_end), _spans(down_start, hi)
    up_key = np.repeat(base, up_n) + scale * x[up_idx]
    dn_key = np.repeat(base + 2.0, dn_n) - scale * x[dn_idx]
    up_s, dn_s = sigma[up_idx], sigma[dn_idx]

    def crossings(peaks: np.ndarray, level: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s_up = np.interp(base[peaks] + scale * level, up_key, up_s)
        return s_up, np.interp(base[peaks] + 2.0 - scale * level, dn_key, dn_s)

    # the plateau at every value of x on the runs between the floor and the top, and
    # at the top
    owner = np.concatenate((np.repeat(np.arange(P), up_n), np.repeat(np.arange(P), dn_n)))
    level = np.concatenate((x[up_idx], x[dn_idx]))
    inside = (level >= floor[owner]) & (level <= top[owner])
    owner = np.concatenate((owner[inside], np.arange(P)))
    level = np.concatenate((level[inside], top))
    s_up, s_dn = crossings(owner, level)
    good = s_dn - s_up >= T * np.sqrt(np.maximum(level, 1e-300))
    idx = (~good[-P:]).nonzero()[0]  # the top does not last T: cut
    if idx.size == 0:
        return sigma, x
    below = np.full(P, -np.inf)  # the highest level that lasts T
    np.maximum.at(below, owner[good], level[good])
    above = np.full(P, np.inf)  # the lowest that does not
    np.minimum.at(above, owner[~good], level[~good])
    lo_l, hi_l = below[idx], above[idx]
    cut = np.isfinite(lo_l)  # else not even the floor lasts T: cut at the floor
    lo_l = np.where(cut, lo_l, floor[idx])
    s_up, s_dn = crossings(np.concatenate((idx, idx)), np.concatenate((lo_l, hi_l)))
    w = s_dn - s_up
    w_lo, w_hi = w[: idx.size], w[idx.size :]
    # w(l) = w_lo - B (l - lo_l) = A - B l = T sqrt(l): B u^2 + T u - A = 0, u = sqrt(l)
    span = hi_l - lo_l
    cut &= span > 0.0  # else (x not monotone within tiny) the lower of the two
    B = np.maximum((w_lo - w_hi) / np.where(cut, span, 1.0), 0.0)
    A = np.maximum(w_lo + B * lo_l, 0.0)
    u = 2.0 * A / (T + np.sqrt(T * T + 4.0 * A * B))
    level = np.minimum(lo_l, hi_l)
    level[cut] = np.minimum(np.maximum(u * u * (1.0 - 1e-12), lo_l), hi_l)[cut]
    s_up, s_dn = crossings(idx, level)
    pts, pos = _merged(sigma, np.concatenate((s_up, s_dn)))
    # x is linear in sigma between grid points: so it is at the new ones
    new, out = _inserted(np.stack((sigma, x)), pos, np.stack((pts, np.interp(pts, sigma, x))))
    i0 = new.searchsorted(s_up, side="left")
    i1 = new.searchsorted(s_dn, side="right") - 1
    _lower(out, i0, i1, level)
    return new, out


def _with_points(rows: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The packed problem (see :func:`_packed`) on its grid plus ``points``.

    A new point inside interval g takes the cap linearly interpolated between the
    interval's ends (x is linear in sigma there, so this keeps every profile that fits
    the old grid) and the tighter of the ends' acceleration chords. Returns new rows.
    """
    g = rows[0]
    pts, pos = _merged(g, points)
    if pts.size == 0:
        return rows.copy()
    right = np.minimum(np.maximum(pos, 1), g.size - 1)
    values = np.empty((6, pts.size))
    values[0] = pts
    values[1] = np.interp(pts, g, rows[1])
    np.minimum(rows[2:, right - 1], rows[2:, right], out=values[2:])
    return _inserted(rows, pos, values)


def _capped(
    rows: np.ndarray, lo: np.ndarray, hi: np.ndarray, level: np.ndarray, layout: _Layout
) -> np.ndarray:
    """The packed problem with x <= level_i on each [lo_i, hi_i] (grid points added there)."""
    rows = _with_points(rows, np.concatenate((lo, hi)))
    g, cap = rows[0], rows[1]
    order = np.argsort(lo, kind="stable")
    lo, hi, level = lo[order], hi[order], level[order]
    _lower(cap, g.searchsorted(lo, side="left"), g.searchsorted(hi, side="right") - 1, level)
    for ends in layout.ends(g):
        cap[ends] = 0.0
    return rows


def _solve(rows: np.ndarray, T: float, layout: _Layout) -> tuple[np.ndarray, Profile]:
    """:func:`solve_problem` on packed rows (see :func:`_packed`) of segments ``layout``."""
    x = _topp(rows[0, 1:] - rows[0, :-1], rows[1], rows[2:])
    for _ in range(3):
        t = _times(rows[0, 1:] - rows[0, :-1], x, layout.gaps(rows[0]), T)
        floors = _flatten_valleys(rows[0], x, t, T, np.minimum(rows[2], rows[4]), layout)
        if floors is None:
            break
        rows = _capped(rows, floors[0], floors[1], floors[2], layout)
        x = _topp(rows[0, 1:] - rows[0, :-1], rows[1], rows[2:])
    t = _times(rows[0, 1:] - rows[0, :-1], x, layout.gaps(rows[0]), T)
    sigma, x = _cut_peaks(rows[0], x, t, T, np.minimum(rows[2], rows[4]))
    if sigma is not rows[0]:
        t = _times(sigma[1:] - sigma[:-1], x, layout.gaps(sigma), T)
    return rows, Profile(sigma=sigma, x=x, t=t, filter_s=T)


def solve_problem(problem: SpeedProblem) -> tuple[SpeedProblem, Profile]:
    """The time-optimal profile, valleys floored and peaks cut to last the filter's T.

    Returns the problem with the valleys' floors added as caps (to cap further on it)
    and the profile.
    """
    T = problem.filter_s
    rows, profile = _solve(_packed(problem), T, _Layout.single(problem.sigma))
    return _unpacked(rows, T), profile


def _slow_down(
    rows: np.ndarray,
    profile: Profile,
    layout: _Layout,
    sigma_ticks: np.ndarray,
    tick_first: np.ndarray,
    excess: np.ndarray,
    rate_hz: float,
) -> np.ndarray:
    """The packed problem capped to the profile slowed where ticks fail.

    A tick k that fails by e (speed-equivalent, see :func:`_excess`) caps x at
    (0.98 / e)^2 x_profile over the arc its stencils and the filter reach: from
    T + 4 ticks before k to T + 7 ticks after, within its segment. Overlapping fixes
    take the tightest. tick_first: the index of each segment's first tick, and the
    number of ticks at the end, (S + 1,).
    """
    k = (excess > 1.0).nonzero()[0]
    seg = np.searchsorted(tick_first, k, side="right") - 1
    reach = math.ceil(profile.filter_s * rate_hz) + 4
    lo = sigma_ticks[np.maximum(k - reach, tick_first[seg])]
    hi = sigma_ticks[np.minimum(k + 3 + reach, tick_first[seg + 1] - 1)]
    rows = _with_points(rows, np.concatenate((lo, hi)))
    g = rows[0]
    i0 = np.searchsorted(g, lo, side="left")
    i1 = np.searchsorted(g, hi, side="right") - 1
    keep = i1 >= i0
    idx = _spans(i0[keep], i1[keep])
    factor = np.repeat((_FIX_SHARE / excess[k[keep]]) ** 2, (i1 - i0 + 1)[keep])
    scale = np.ones(g.size)
    np.minimum.at(scale, idx, factor)
    slowed = (scale < 1.0).nonzero()[0]
    cap = rows[1]
    slow = np.interp(g[slowed], profile.sigma, profile.x) * scale[slowed]
    cap[slowed] = np.minimum(cap[slowed], slow)
    for ends in layout.ends(g):
        cap[ends] = 0.0
    return rows


def _sample(
    profile: Profile, layout: _Layout, rate_hz: float, stretch: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Filtered arc length at the ticks of every segment (see :func:`sample_profile`).

    Returns the shared arc length of every tick, all segments in a row, and the index
    of each segment's first tick followed by the number of ticks, (S + 1,).
    """
    T = profile.filter_s
    t, sg = profile.t, profile.sigma
    first, last = layout.ends(sg)
    S = first.size
    t0, t1 = t[first], t[last]
    duration = t1 - t0 + T
    ticks = np.maximum(np.ceil(duration * stretch * rate_hz - 1e-9), 1.0).astype(np.int64)
    counts = ticks + 1
    tick_first = np.concatenate(([0], np.cumsum(counts)))
    seg = np.repeat(np.arange(S), counts)
    tau = np.arange(tick_first[-1]) - tick_first[seg]
    tau = tau * (duration / ticks)[seg]
    tau += t0[seg]
    # each segment's sigma(t) from its own start, at rest for T before it (at 0) and
    # after it (at its length): a point more at each end; then sigma-dot and
    # sigma-ddot, and the time integral of sigma, restarted at each segment
    points = np.empty((3, sg.size))
    points[0] = t
    np.subtract(sg, np.repeat(layout.start, last - first + 1), out=points[1])
    np.sqrt(np.maximum(profile.x, 0.0), out=points[2])
    rest = np.zeros((3, 2 * S))
    rest[0, 0::2], rest[0, 1::2], rest[1, 1::2] = t0 - T, t1 + T, layout.length
    at = np.stack((first, last + 1), axis=1).ravel()
    te, se, ve = _inserted(points, at, rest)
    dt = te[1:] - te[:-1]
    coef = np.empty((4, te.size))  # the integral's Taylor coefficients at each point
    ue = coef[3, :-1]
    np.divide(ve[1:] - ve[:-1], np.where(dt > 0.0, dt, 1.0), out=ue)  # sigma-ddot
    inc = ue * dt
    inc *= 1.0 / 3.0
    inc += ve[:-1]
    inc *= 0.5 * dt
    inc += se[:-1]
    inc *= dt
    if S > 1:  # the time between segments: back to 0
        gaps = last[:-1] + 2 * np.arange(S - 1) + 2
        inc[gaps] = 0.0
        inc[gaps] = -np.add.reduceat(inc, first + 2 * np.arange(S))[:-1]
    coef[0, 0] = 0.0
    np.cumsum(inc, out=coef[0, 1:])
    coef[1] = se
    np.multiply(ve, 0.5, out=coef[2])
    coef[3, -1] = 0.0
    coef[3] *= 1.0 / 6.0
    query = np.concatenate((tau, tau - T))
    k = _interval(te, query)
    r = query - te[k]
    c = coef.take(k, axis=1)
    integral = c[3] * r
    integral += c[2]
    integral *= r
    integral += c[1]
    integral *= r
    integral += c[0]
    M = tau.size
    sigma = integral[:M] - integral[M:]
    sigma /= T
    sigma[tick_first[:-1]] = 0.0
    sigma[tick_first[1:] - 1] = layout.length
    sigma += layout.start[seg]
    np.maximum.accumulate(sigma, out=sigma)
    np.minimum(sigma, layout.end[seg], out=sigma)
    return sigma, tick_first


def sample_profile(profile: Profile, rate_hz: float, stretch: float = 1.0) -> np.ndarray:
    """Filtered arc length at the ticks of one segment, shape (K + 1,).

    sigma_f(tau) = (1/T) int_(tau-T)^tau sigma(t) dt over the profile's sigma(t); the
    motion lasts ``stretch * duration_s`` rounded up to whole ticks (time stretched to
    fit) and runs exactly from 0 to the segment's length.
    """
    sigma, _ = _sample(profile, _Layout.single(profile.sigma), rate_hz, np.array([stretch]))
    return sigma


# -- the stream -------------------------------------------------------------------------


@dataclass(frozen=True)
class TimedStream:
    """A joint stream at the controller's rate.

    Attributes:
        t: time of each tick [s], shape (M,), t[k] = k / rate_hz.
        q: joint positions [rad], shape (M, n).
        s: path parameter at each tick in sample-index units of q_path (0 .. N-1),
            shape (M,), non-decreasing; a stop index appears at its rest ticks.
        rate_hz: the controller rate [Hz].
    """

    t: np.ndarray
    q: np.ndarray
    s: np.ndarray
    rate_hz: float

    @property
    def duration_s(self) -> float:
        """Time from the first to the last tick [s]."""
        return float(self.t[-1])


def _as_path(q_path: np.ndarray, limits: JointLimits) -> np.ndarray:
    """q_path as a float (N, n) array within the position limits, or ValueError."""
    try:
        q = np.array(q_path, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"q_path: not an array of numbers ({exc})") from exc
    if q.ndim != 2 or q.shape[0] < 2:
        raise ValueError(f"q_path: expected shape (N, n) with N >= 2, got {q.shape}")
    if q.shape[1] != limits.n:
        raise ValueError(f"q_path: {q.shape[1]} joints per sample, the limits have {limits.n}")
    bad = ~np.isfinite(q)
    if bad.any():
        k, jj = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"q_path: sample {k}, joint {jj} is not finite ({q[k, jj]!r})")
    outside = (q < limits.position_lo) | (q > limits.position_hi)
    if outside.any():
        k, jj = (int(i) for i in np.argwhere(outside)[0])
        raise ValueError(
            f"q_path: sample {k}, joint {jj} at {q[k, jj]:.6f} rad is outside the position "
            f"limits [{limits.position_lo[jj]:.6f}, {limits.position_hi[jj]:.6f}]"
        )
    return q


def _segments(stops: Sequence[int], N: int) -> list[int]:
    """Sorted segment bounds 0, stops..., N - 1, or ValueError for a bad stop."""
    inner = set()
    for stop in stops:
        if isinstance(stop, bool) or not isinstance(stop, int | np.integer):
            raise ValueError(f"stops: expected sample indices (int), got {stop!r}")
        if not 0 <= int(stop) < N:
            raise ValueError(f"stops: index {int(stop)} outside the path's samples 0..{N - 1}")
        inner.add(int(stop))
    return sorted(inner | {0, N - 1})


def _check_settings(limits: JointLimits, rate_hz: float, margin: float) -> None:
    if isinstance(rate_hz, bool) or not (
        isinstance(rate_hz, int | float) and math.isfinite(rate_hz) and rate_hz > 0
    ):
        raise ValueError(f"rate_hz: must be a finite number > 0, got {rate_hz!r}")
    if isinstance(margin, bool) or not (isinstance(margin, int | float) and 0.0 < margin <= 1.0):
        raise ValueError(f"margin: must be in (0, 1], got {margin!r}")
    for name in ("velocity", "acceleration", "jerk"):
        arr = getattr(limits, name)
        if not np.isfinite(arr).all():
            jj = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise ValueError(f"limits.{name} of joint {jj} is unset (inf): need a finite limit")


def _excess(q: np.ndarray, rate_hz: float, lim: tuple[np.ndarray, ...]) -> np.ndarray:
    """Per tick, the largest speed-equivalent excess of the finite differences.

    q (n, M) [rad], joints first; lim: v, a, j limits, (n,) each. Returns, per tick,
    the max over joints of |v|/v_max, sqrt(|a|/a_max), cbrt(|j|/j_max) for the
    stencils that start at that tick, shape (M,): > 1 fails; slowing down by that
    factor fixes it.
    """
    out = np.zeros(q.shape[1])
    d = q
    for order, (limit, power) in enumerate(zip(lim, (1.0, 0.5, 1.0 / 3.0), strict=True)):
        d = d[:, 1:] - d[:, :-1]
        if d.shape[1] == 0:
            break
        ratio = np.abs(d)
        ratio *= (rate_hz ** (order + 1) / limit)[:, None]
        top = ratio.max(axis=0)
        if power != 1.0:
            top **= power
        np.maximum(out[: top.size], top, out=out[: top.size])
    return out


def _streams(
    paths: Sequence[SmoothPath],
    limits: JointLimits,
    rate_hz: float,
    margin: float,
    speed_caps: Sequence[np.ndarray] | None = None,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Arc length and joints at each tick of each segment, within margin * limits.

    All segments are planned, sampled and checked together on one grid (see the
    speed profile's section); each is done at its first pass, and the others go on
    alone. Returns per segment sigma (K + 1,) and q (K + 1, n), both exact at the
    segment's ends.
    """
    lim = tuple(np.asarray(x) * margin for x in (limits.velocity, limits.acceleration, limits.jerk))
    curves = _Curves(paths)
    rows, layout = _build(curves, limits, margin, speed_caps)
    T = _plan_limits(limits, margin)[1]
    pad = HOLD_TICKS
    ends = np.stack([p.points[[0, -1]].T for p in paths])  # (S, n, 2): first, last
    active = np.arange(len(paths))  # the segments still planned, in order
    stretch = np.ones(len(paths))
    done: list[tuple[np.ndarray, np.ndarray] | None] = [None] * len(paths)

    def check(profile: Profile) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample the active segments, keep those that pass; ticks and their excess."""
        sigma, tick_first = _sample(profile, layout, rate_hz, stretch[active])
        # the joints at each tick, each segment after HOLD_TICKS more periods at rest
        # and before as many and one (no stencil of its ticks reaches the next one)
        counts = np.diff(tick_first)
        block = counts + (2 * pad + 1)
        seg = np.repeat(np.arange(active.size), block)
        local = np.arange(seg.size) - np.repeat(np.cumsum(block) - block, block)
        at = np.minimum(np.maximum(local - pad, 0), counts[seg] - 1)
        q = curves.position(sigma.take(tick_first[seg] + at))
        q[:, local < pad + 1] = ends[active[seg[local < pad + 1]], :, 0].T
        tail = local >= counts[seg] + pad - 1
        q[:, tail] = ends[active[seg[tail]], :, 1].T
        excess = _excess(q, rate_hz, lim)
        start = np.cumsum(block) - block + pad
        excess = excess.take(_spans(start, start + counts - 1))
        worst = np.maximum.reduceat(excess, tick_first[:-1])
        for i in (worst <= 1.0).nonzero()[0]:
            a, b = start[i], start[i] + counts[i]
            ticks = sigma[tick_first[i] : tick_first[i + 1]] - layout.start[i]
            done[active[i]] = (ticks, q[:, a:b].T)
        return sigma, excess, tick_first

    rows, profile = _solve(rows, T, layout)
    sigma, excess, tick_first = check(profile)
    for _ in range(_FIXES):
        todo = np.array([done[i] is None for i in active])
        if not todo.any():
            return [d for d in done if d is not None]
        excess = np.where(np.repeat(todo, np.diff(tick_first)), excess, 0.0)
        rows = _slow_down(rows, profile, layout, sigma, tick_first, excess, rate_hz)
        rows, layout, active = _subset(rows, layout, todo), layout.subset(todo), active[todo]
        rows, profile = _solve(rows, T, layout)
        sigma, excess, tick_first = check(profile)
    for _ in range(_STRETCHES):
        todo = np.array([done[i] is None for i in active])
        if not todo.any():
            break
        worst = np.maximum.reduceat(excess, tick_first[:-1])
        stretch[active] = np.where(todo, stretch[active] * worst * 1.001, stretch[active])
        sigma, excess, tick_first = check(profile)
    if any(d is None for d in done):  # pragma: no cover - a safeguard, not an expected outcome
        raise ValueError(
            f"time parameterization: finite differences exceed the limits by {excess.max():.3f}"
        )
    return [d for d in done if d is not None]


def _interval_caps(sample_caps: np.ndarray, path: SmoothPath) -> np.ndarray:
    """A path's cap per knot interval: the least of its samples' intervals' caps."""
    lo = path.index_last[:-1]
    hi = np.maximum(path.index[1:], lo + 1)
    return np.array([sample_caps[a:b].min() for a, b in zip(lo, hi, strict=True)])


def _subset(rows: np.ndarray, layout: _Layout, keep: np.ndarray) -> np.ndarray:
    """The packed rows (see :func:`_packed`) of the segments ``keep`` (a mask) only."""
    if keep.all():
        return rows
    first, last = layout.ends(rows[0])
    return rows.take(_spans(first[keep], last[keep]), axis=1)


def time_parameterize(
    q_path: np.ndarray,
    limits: JointLimits,
    rate_hz: float,
    stops: Sequence[int] = (),
    margin: float = 0.95,
    tolerance: float = PATH_TOLERANCE_RAD,
    speed_cap: np.ndarray | None = None,
) -> TimedStream:
    """A joint stream at ``rate_hz`` along ``q_path`` within ``margin`` of the limits.

    Args:
        q_path: samples of the geometric path [rad], shape (N, n), N >= 2.
        limits: the arm's limits; velocity, acceleration and jerk must be finite.
        rate_hz: the controller rate [Hz] (1000 for a Panda, 250 for YuMi over EGM).
        stops: sample indices where the arm comes to rest (insertion bottoms, grasps).
        margin: share of each velocity, acceleration and jerk limit the stream may use,
            checked by finite differences at ``rate_hz``; in (0, 1].
        tolerance: the distance the curve may keep from the polyline at its corners
            [rad] (see :func:`smooth_path`), > 0.
        speed_cap: per interval of the samples (N - 1,), the largest speed along the
            path [rad/s of its arc length], e.g. a tool speed limit over the tool's
            distance per radian there; ``None``: no cap but the limits'.

    Returns:
        The stream: t_k = k / rate_hz from 0; it rests (the sample streamed
        HOLD_TICKS + 1 times) at the start, at each stop and at the end. Its q lies on
        the curve of :func:`smooth_path`: through every smoothly turning sample,
        within ``tolerance`` of the polyline at corners.

    Raises:
        ValueError: a path that is not finite or not (N >= 2, n), a sample outside the
            position limits, a stop index that is not a sample, an unset (inf)
            velocity, acceleration or jerk limit, a rate or margin out of range, or a
            curve that leaves the position limits between samples (a sample on a
            limit where the path turns back).
    """
    return time_parameterize_batch(
        [q_path],
        limits,
        rate_hz,
        stops=[stops],
        margin=margin,
        tolerances=[tolerance],
        speed_caps=[speed_cap],
    )[0]


class PathTimingError(ValueError):
    """A path of :func:`time_parameterize_batch` cannot be timed; ``index`` names it."""

    def __init__(self, index: int, message: str) -> None:
        super().__init__(message)
        self.index = index


def time_parameterize_batch(
    q_paths: Sequence[np.ndarray],
    limits: JointLimits,
    rate_hz: float,
    *,
    stops: Sequence[Sequence[int]] | None = None,
    margin: float = 0.95,
    tolerances: Sequence[float] | None = None,
    speed_caps: Sequence[np.ndarray | None] | None = None,
) -> list[TimedStream]:
    """:func:`time_parameterize` of several paths of one arm (or arms) at once.

    The segments of all paths are smoothed, planned, sampled and checked together
    (one set of array operations for all), which saves most of the per-call work on
    many short paths, such as the steps of a board plan. Every path goes through the
    same steps as in :func:`time_parameterize` and every stream passes the same check,
    but the streams are not bit for bit those of paths timed one by one: the shared
    grid's arc-length offsets change round-off, which can move one of the planner's
    local slow-downs (on the board examples a stream came out within 0.12 s of its
    duration alone, either way, most to the tick).

    Args:
        q_paths: the paths, each (N_i, n) with the same n.
        limits: as for :func:`time_parameterize`, for every path.
        rate_hz: likewise.
        stops: per path, as for :func:`time_parameterize`; ``None``: none.
        margin: as for :func:`time_parameterize`, for every path.
        tolerances: per path; ``None``: PATH_TOLERANCE_RAD for each.
        speed_caps: per path (an entry may be ``None``); ``None``: no caps.

    Raises:
        PathTimingError: a path cannot be timed (``index`` names it; the message is
            :func:`time_parameterize`'s).
        ValueError: a rate or margin out of range, an unset limit.
    """
    _check_settings(limits, rate_hz, margin)
    count = len(q_paths)
    stops = [()] * count if stops is None else stops
    tolerances = [PATH_TOLERANCE_RAD] * count if tolerances is None else tolerances
    speed_caps = [None] * count if speed_caps is None else speed_caps
    for name, given in (("stops", stops), ("tolerances", tolerances), ("speed_caps", speed_caps)):
        if len(given) != count:
            raise ValueError(f"{name}: {len(given)} entries for {count} paths")
    hold = HOLD_TICKS
    paths_q: list[np.ndarray] = []
    layouts: list[tuple[list[tuple[int, int]], list[bool]]] = []
    pieces_q: list[np.ndarray] = []
    piece_first: list[int] = []
    piece_tol: list[float] = []
    owners: list[int] = []
    for k, q_path in enumerate(q_paths):
        try:
            q = _as_path(q_path, limits)
            bounds = _segments(stops[k], q.shape[0])
            tol = float(tolerances[k])
            if not (math.isfinite(tol) and tol > 0.0):
                raise ValueError(f"tolerance: must be finite and > 0, got {tol!r}")
        except ValueError as exc:
            raise PathTimingError(k, str(exc)) from None
        pieces = list(itertools.pairwise(bounds))
        step = np.linalg.norm(q[1:] - q[:-1], axis=1)
        moving = [step[b0:b1].max() > 1e-12 for b0, b1 in pieces]
        for (b0, b1), m in zip(pieces, moving, strict=True):
            if m:
                pieces_q.append(q[b0 : b1 + 1])
                piece_first.append(b0)
                piece_tol.append(tol)
                owners.append(k)
        paths_q.append(q)
        layouts.append((pieces, moving))
    paths: list[SmoothPath] = []
    if pieces_q:
        try:
            paths = _smooth_paths(pieces_q, piece_tol, piece_first)
        except ValueError:  # a piece of zero length: find its path
            for piece, first, tol, k in zip(pieces_q, piece_first, piece_tol, owners, strict=True):
                try:
                    _smooth_paths([piece], tol, [first])
                except ValueError as exc:
                    raise PathTimingError(k, str(exc)) from None
            raise
    caps: list[np.ndarray] | None = None
    if any(c is not None for c in speed_caps) and paths:
        caps = []
        for path, k in zip(paths, owners, strict=True):
            sc_in = speed_caps[k]
            n_samples = paths_q[k].shape[0]
            if sc_in is None:
                caps.append(np.full(len(path.sigma) - 1, np.inf))
                continue
            sc = np.asarray(sc_in, dtype=float)
            if sc.shape != (n_samples - 1,):
                raise PathTimingError(
                    k, f"speed_cap: expected {n_samples - 1} values, got {sc.shape}"
                )
            bad = np.flatnonzero(~(sc > 0.0))
            if bad.size:
                raise PathTimingError(
                    k, f"speed_cap: interval {int(bad[0])} is {sc[bad[0]]!r}, not > 0"
                )
            caps.append(_interval_caps(sc, path))
    streams = iter(_streams(paths, limits, float(rate_hz), margin, caps) if paths else [])
    path_iter = iter(paths)
    out: list[TimedStream] = []
    for k, (q, (pieces, moving)) in enumerate(zip(paths_q, layouts, strict=True)):
        qs: list[np.ndarray] = [np.repeat(q[:1], hold, axis=0)]
        ss: list[np.ndarray] = [np.zeros(hold)]
        for (b0, b1), m in zip(pieces, moving, strict=True):
            if not m:
                seg_q, seg_s = q[b1 : b1 + 1], np.array([float(b1)])  # no motion: rest on
            else:
                path = next(path_iter)
                sigma, seg_q = next(streams)
                seg_s = path.sample_index(sigma)
                seg_s[0], seg_s[-1] = float(b0), float(b1)
                seg_q, seg_s = seg_q[1:], seg_s[1:]  # its first tick is the previous rest
            qs += [seg_q, np.repeat(seg_q[-1:], hold, axis=0)]
            ss += [seg_s, np.full(hold, float(b1))]
        q_out = np.concatenate([q[:1], *qs])
        s_out = np.concatenate([[0.0], *ss])
        outside = (q_out < limits.position_lo) | (q_out > limits.position_hi)
        if outside.any():
            i, jj = (int(v) for v in np.argwhere(outside)[0])
            raise PathTimingError(
                k,
                f"q_path: the curve near sample {s_out[i]:.1f} takes joint {jj} to "
                f"{q_out[i, jj]:.6f} rad, outside the position limits "
                f"[{limits.position_lo[jj]:.6f}, {limits.position_hi[jj]:.6f}]",
            )
        t = np.arange(q_out.shape[0]) / float(rate_hz)
        for arr in (t, q_out, s_out):
            arr.setflags(write=False)
        out.append(TimedStream(t=t, q=q_out, s=s_out, rate_hz=float(rate_hz)))
    return out


# -- the reference ----------------------------------------------------------------------


def toppra_duration(
    q_path: np.ndarray,
    limits: JointLimits,
    stops: Sequence[int] = (),
    tolerance: float = PATH_TOLERANCE_RAD,
    speed_cap: np.ndarray | None = None,
) -> float:
    """Time-optimal duration [s] under velocity and acceleration limits, no jerk.

    TOPP-RA (its ``seidel`` solver) on the same blended path as
    :func:`time_parameterize` (the same corner ``tolerance``, the same ``speed_cap``
    on the path speed, as joint velocity limits that vary along the path), rest to
    rest between the stops, at the full limits. The grid starts as the planner's and
    is refined by halving every interval until the duration changes by less than
    0.1 %. No holds are counted.

    Raises:
        ValueError: bad input as for :func:`time_parameterize`, an unset velocity or
            acceleration limit, or TOPP-RA failing.
    """
    import toppra.algorithm  # heavy, and only the reference needs it
    import toppra.constraint
    import toppra.interpolator

    for name in ("velocity", "acceleration"):
        if not np.isfinite(getattr(limits, name)).all():
            raise ValueError(f"limits.{name}: the reference needs finite limits")
    q = _as_path(q_path, limits)
    bounds = _segments(stops, q.shape[0])

    class _Path(toppra.interpolator.AbstractGeometricPath):
        def __init__(self, path: SmoothPath) -> None:
            self._path = path

        def __call__(self, ss: np.ndarray | float, order: int = 0) -> np.ndarray:
            out = self._path(np.atleast_1d(np.asarray(ss, dtype=float)), order)
            return out[0] if np.ndim(ss) == 0 else out

        @property
        def dof(self) -> int:
            return self._path.n

        @property
        def path_interval(self) -> np.ndarray:
            return np.array([0.0, self._path.length])

    constraints = [
        toppra.constraint.JointVelocityConstraint(
            np.stack([-limits.velocity, limits.velocity], axis=1)
        ),
        toppra.constraint.JointAccelerationConstraint(
            np.stack([-limits.acceleration, limits.acceleration], axis=1)
        ),
    ]
    total = 0.0
    for b0, b1 in itertools.pairwise(bounds):
        piece = q[b0 : b1 + 1]
        if np.linalg.norm(np.diff(piece, axis=0), axis=1).max() <= 1e-12:
            continue
        path = smooth_path(piece, tolerance, b0)
        grid = path.grid()
        piece_constraints = constraints
        if speed_cap is not None:
            caps = _interval_caps(np.asarray(speed_cap, dtype=float), path)
            finite = np.isfinite(caps)
            if finite.any():

                def vlim(ss: float, path: SmoothPath = path, caps: np.ndarray = caps) -> np.ndarray:
                    k = int(
                        np.clip(np.searchsorted(path.sigma, ss, side="right") - 1, 0, caps.size - 1)
                    )
                    d1 = np.abs(path(np.array([ss]), 1)[0])
                    if np.isfinite(caps[k]):
                        v = np.minimum(limits.velocity, np.maximum(d1 * caps[k], 1e-9))
                    else:
                        v = limits.velocity
                    return np.stack([-v, v], axis=1)

                piece_constraints = [
                    toppra.constraint.JointVelocityConstraintVarying(vlim),
                    *constraints,
                ]
        previous = math.inf
        duration = math.inf
        for _ in range(8):
            algo = toppra.algorithm.TOPPRA(
                piece_constraints, _Path(path), gridpoints=grid, solver_wrapper="seidel"
            )
            _, sd, _ = algo.compute_parameterization(0.0, 0.0)
            if sd is None or not np.all(np.isfinite(sd)):
                raise ValueError("toppra_duration: TOPP-RA failed on the path")
            duration = float(np.sum(2.0 * np.diff(grid) / np.maximum(sd[:-1] + sd[1:], 1e-300)))
            if abs(duration - previous) < 1e-3 * duration:
                break
            previous = duration
            grid = np.sort(np.concatenate([grid, 0.5 * (grid[:-1] + grid[1:])]))
        total += duration
    return total
