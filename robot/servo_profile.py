"""The shape of a Dynamixel's motion profile, as the XM430's firmware plans it (e-Manual, Profile
Velocity and Profile Acceleration; ../shared/reference/dynamixel.md §3): a move from rest, ramping
up for ``accel_s``, cruising, ramping down for ``accel_s``, ``total_s`` long in all (a triangle when
``accel_s`` is half of it, a rectangle when it is 0). Both the emulator's servos and the runtime's
lag compensation use it.
"""

from __future__ import annotations


def share_done(elapsed_s: float, accel_s: float, total_s: float) -> float:
    """The share (0..1) of a profiled move done ``elapsed_s`` after it started."""
    if total_s <= 0 or elapsed_s >= total_s:
        return 1.0
    if elapsed_s <= 0:
        return 0.0
    ta = min(accel_s, total_s / 2)
    if ta <= 0:
        return elapsed_s / total_s
    v = 1.0 / (total_s - ta)  # cruise speed, shares a second
    if elapsed_s < ta:
        return 0.5 * v / ta * elapsed_s * elapsed_s
    if elapsed_s < total_s - ta:
        return 0.5 * v * ta + v * (elapsed_s - ta)
    rest = total_s - elapsed_s
    return 1.0 - 0.5 * v / ta * rest * rest


def streaming_lag_periods(total_ms: float, accel_ms: float, period_ms: float) -> float:
    """How many control periods a servo trails goals streamed once a period through its time-based
    profile (``total_ms`` long, ramping for ``accel_ms``), at a constant speed.

    Each goal re-plans the profile from where the servo is, so one period later it has done the
    share s = ``share_done(period)`` of the way: x[k+1] = x[k] + s (g[k] - x[k]). With goals
    advancing v a period, the gap settles where it stops growing, g - x = v / s: the servo is
    1 / s periods behind (2 for ROBOTIS's 20 ms / 10 ms at 100 Hz). At a standstill it arrives.
    """
    s = share_done(period_ms / 1000.0, accel_ms / 1000.0, total_ms / 1000.0)
    return 1.0 / s if s > 0 else 0.0
