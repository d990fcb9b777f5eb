"""Filters of the wrench estimate: the paper's moving average and a Kalman filter.

The wrench estimate of eq. 7 at 1 kHz is sensitive to disturbances (vibration of
the robot's base, noise of the torque sensors), so it is filtered before it feeds
the tension PID (switchgear sec. IV.B, Fig. 11: estimate and filtered estimate).
Both filters work on a vector of ``dim`` signals at a fixed rate, one sample per
``step``; :func:`make_filter` selects one by name with the parameters a cell file's
``controllers.filter`` section gives::

    filter:
      kind: moving_average
      window: 20
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from filterpy.kalman import KalmanFilter

from controllers.base import (
    ControllerError,
    check_positive,
    params_from_mapping,
)

__all__ = [
    "FILTER_KINDS",
    "Filter",
    "Kalman",
    "KalmanParams",
    "MovingAverage",
    "MovingAverageParams",
    "make_filter",
]


@runtime_checkable
class Filter(Protocol):
    """A causal filter of ``dim`` signals: one sample in, one filtered sample out."""

    dim: int

    def reset(self) -> None:
        """Forget every sample."""
        ...

    def step(self, z: np.ndarray) -> np.ndarray:
        """Filter one sample, shape (dim,); returns the filtered value, shape (dim,)."""
        ...


@dataclass(frozen=True)
class MovingAverageParams:
    """The moving average's window.

    Attributes:
        window: number of samples averaged (at 1 kHz, 40 samples are 40 ms), >= 1.
    """

    window: int = 40

    def __post_init__(self) -> None:
        if isinstance(self.window, bool) or int(self.window) != self.window or self.window < 1:
            raise ControllerError(
                f"window: must be an integer >= 1, got {self.window!r}", field="window"
            )
        object.__setattr__(self, "window", int(self.window))


class MovingAverage:
    """The mean of the last ``window`` samples (switchgear sec. IV.B).

    Until ``window`` samples have come, the mean of those there are. A running sum
    over a ring buffer makes a step O(dim); the sum is recomputed from the buffer
    once per window so rounding errors do not accumulate.

    Args:
        params: the window.
        dim: number of signals.
    """

    def __init__(self, params: MovingAverageParams, dim: int = 1) -> None:
        if dim < 1:
            raise ControllerError(f"dim: must be >= 1, got {dim!r}", field="dim")
        self.params = params
        self.dim = int(dim)
        self._buf = np.zeros((params.window, self.dim))
        self._sum = np.zeros(self.dim)
        self._count = 0
        self._next = 0

    def reset(self) -> None:
        """Forget every sample."""
        self._buf[:] = 0.0
        self._sum[:] = 0.0
        self._count = 0
        self._next = 0

    def step(self, z: np.ndarray) -> np.ndarray:
        """Add one sample (dim,) and return the mean of the window (dim,)."""
        i = self._next
        self._sum += z - self._buf[i]
        self._buf[i] = z
        self._next = i + 1
        if self._next == self.params.window:
            self._next = 0
            self._sum = self._buf.sum(axis=0)  # drop accumulated rounding once per window
        if self._count < self.params.window:
            self._count += 1
        return self._sum / self._count


@dataclass(frozen=True)
class KalmanParams:
    """A Kalman filter of a slowly varying signal (random-walk model, one per signal).

    Attributes:
        process_var: variance the true value drifts by per sample [unit^2], > 0.
        measurement_var: variance of the measurement noise [unit^2], > 0.
        initial_var: variance of the first estimate, the first sample [unit^2], > 0.
    """

    process_var: float = 1e-3
    measurement_var: float = 0.25
    initial_var: float = 1.0

    def __post_init__(self) -> None:
        for name in ("process_var", "measurement_var", "initial_var"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))

    def steady_gain(self) -> float:
        """The gain the filter converges to: the Riccati equation's fixed point."""
        q, r = self.process_var, self.measurement_var
        # P- = P + q, K = P- / (P- + r), P = (1 - K) P-  =>  P-^2 - q P- - q r = 0
        p_pred = 0.5 * (q + np.sqrt(q * q + 4.0 * q * r))
        return float(p_pred / (p_pred + r))


class Kalman:
    """A Kalman filter (filterpy's ``KalmanFilter``) with a random walk per signal.

    State x = the true signals (dim,), F = H = I, Q = ``process_var`` I,
    R = ``measurement_var`` I. The first sample initialises the state.

    Args:
        params: the noise variances.
        dim: number of signals.
    """

    def __init__(self, params: KalmanParams, dim: int = 1) -> None:
        if dim < 1:
            raise ControllerError(f"dim: must be >= 1, got {dim!r}", field="dim")
        self.params = params
        self.dim = int(dim)
        self.kf = KalmanFilter(dim_x=self.dim, dim_z=self.dim)
        self._started = False
        self.reset()

    def reset(self) -> None:
        """Forget every sample."""
        n, p = self.dim, self.params
        kf = self.kf
        kf.F = np.eye(n)
        kf.H = np.eye(n)
        kf.Q = np.eye(n) * p.process_var
        kf.R = np.eye(n) * p.measurement_var
        kf.P = np.eye(n) * p.initial_var
        kf.x = np.zeros((n, 1))
        self._started = False

    @property
    def gain(self) -> np.ndarray:
        """The last update's Kalman gain, shape (dim, dim)."""
        return np.asarray(self.kf.K)

    def step(self, z: np.ndarray) -> np.ndarray:
        """Predict and update with one sample (dim,); the state estimate (dim,)."""
        kf = self.kf
        if not self._started:
            kf.x = np.array(z, dtype=float).reshape(self.dim, 1)
            self._started = True
            return kf.x[:, 0].copy()
        kf.predict()
        kf.update(z)
        return kf.x[:, 0].copy()


FILTER_KINDS: dict[str, tuple[type, type]] = {
    "moving_average": (MovingAverageParams, MovingAverage),
    "kalman": (KalmanParams, Kalman),
}
"""Filters by name: (parameter class, filter class)."""


def make_filter(spec: Mapping[str, Any] | None, dim: int = 1, where: str = "filter") -> Filter:
    """A filter from ``{kind: NAME, <its parameters>}``; no spec is the default moving average.

    Raises:
        ControllerError: an unknown kind (the message lists the known ones) or parameter.
    """
    data = dict(spec or {})
    kind = str(data.pop("kind", "moving_average"))
    if kind not in FILTER_KINDS:
        raise ControllerError(
            f"{where}.kind: unknown filter {kind!r}; known: {', '.join(FILTER_KINDS)}",
            field=f"{where}.kind",
        )
    params_cls, filter_cls = FILTER_KINDS[kind]
    params: Any = params_from_mapping(params_cls, data, where)
    out: Filter = filter_cls(params, dim)
    return out
