"""Time scaling: the share ``s`` of a motion done at time share ``tau`` (both 0..1), vectorized.

- linear: constant speed (peak = average);
- cubic: 3τ² − 2τ³ (zero speed at the ends, peak 1.5 × average);
- quintic: minimum jerk 10τ³ − 15τ⁴ + 6τ⁵ (zero speed and acceleration at the ends, peak 1.875 ×);
- trapezoid: constant acceleration for ``ramp`` of the time at each end (peak 1/(1 − ramp) ×).

``peak_factor`` turns a speed limit into a duration: ``duration = peak_factor · distance / speed``
makes the *peak* speed the one asked for.
"""

from __future__ import annotations

import math

import numpy as np


def time_scaling(profile: str, tau: np.ndarray, ramp: float = 0.25) -> np.ndarray:
    t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    if profile == "linear":
        return t
    if profile == "cubic":
        return t * t * (3 - 2 * t)
    if profile == "quintic":
        return t ** 3 * (10 + t * (-15 + 6 * t))
    if profile == "trapezoid":
        r = min(max(ramp, 1e-6), 0.5)
        v = 1.0 / (1.0 - r)  # peak speed in units of distance per total time
        a = v / r
        out = np.where(t < r, 0.5 * a * t * t, v * (t - r / 2))
        return np.where(t > 1 - r, 1.0 - 0.5 * a * (1 - t) ** 2, out)
    raise ValueError(f"unknown profile {profile!r}")


def peak_factor(profile: str, ramp: float = 0.25) -> float:
    """Peak speed of the profile as a multiple of its average speed."""
    if profile == "linear":
        return 1.0
    if profile == "cubic":
        return 1.5
    if profile == "quintic":
        return 1.875
    if profile == "trapezoid":
        return 1.0 / (1.0 - min(max(ramp, 1e-6), 0.5))
    raise ValueError(f"unknown profile {profile!r}")


def sample_times(duration_s: float, period_s: float) -> np.ndarray:
    """Sample times within a segment: period_s apart, the last one at the end (excluded start)."""
    n = max(1, int(np.ceil(duration_s / period_s - 1e-9)))
    return np.minimum(np.arange(1, n + 1) * period_s, duration_s)


def accel_factor(profile: str, ramp: float = 0.25) -> float | None:
    """Peak acceleration as a multiple of distance / duration²; None for linear (a speed step)."""
    if profile == "linear":
        return None
    if profile == "cubic":
        return 6.0
    if profile == "quintic":
        return 10.0 / math.sqrt(3.0)
    if profile == "trapezoid":
        r = min(max(ramp, 1e-6), 0.5)
        return 1.0 / ((1.0 - r) * r)
    raise ValueError(f"unknown profile {profile!r}")
