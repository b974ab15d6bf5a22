"""Joint angles <-> servo ticks, and gripper opening <-> ticks, vectorized.

``tick = zero_tick + direction * (angle_rad + offset_rad) * ticks_per_rev / 2pi``, per joint,
with the profile's calibration. Ticks are rounded to the nearest integer when sent to a servo.
"""

from __future__ import annotations

import numpy as np

from .errors import ServoRangeError
from .profile import Gripper, RobotProfile


def _scale(profile: RobotProfile) -> tuple[np.ndarray, np.ndarray, float]:
    s = profile.servo
    return np.asarray(s.direction, float), np.asarray(s.offset_rad, float), s.ticks_per_rev / (2 * np.pi)


def joints_to_ticks_float(profile: RobotProfile, q_rad: np.ndarray) -> np.ndarray:
    """Exact (unrounded) ticks (N, 4) for joint angles (N, 4) rad; no limit check."""
    gain, zero = tick_gain_and_zero(profile)
    out = np.multiply(q_rad, gain, dtype=float)
    out += zero
    return out


def tick_gain_and_zero(profile: RobotProfile) -> tuple[np.ndarray, np.ndarray]:
    """(gain, zero), each (4,): exact ticks are ``gain * q_rad + zero`` per joint."""
    direction, offset, per_rad = _scale(profile)
    gain = direction * per_rad
    return gain, profile.servo.zero_tick + gain * offset


_CHUNK = 16384


def joints_to_ticks_unchecked(profile: RobotProfile, q_rad: np.ndarray) -> np.ndarray:
    """Rounded ticks (N, 4) int64 for joint angles (N, 4) rad, with no check; NaN rows come out as
    garbage, for the caller to mask. Works joint-major in cache-sized chunks (a third faster)."""
    gain, zero = tick_gain_and_zero(profile)
    gain, zero = gain[:, None], zero[:, None]
    q_t = np.asarray(q_rad, dtype=float).reshape(-1, 4).T
    n = q_t.shape[1]
    ticks_t = np.empty((4, n), dtype=np.int64)
    work = np.empty((4, min(n, _CHUNK)))
    with np.errstate(invalid="ignore"):
        for a in range(0, n, _CHUNK):
            b = min(a + _CHUNK, n)
            exact = work[:, :b - a]
            np.multiply(q_t[:, a:b], gain, out=exact)
            exact += zero
            np.rint(exact, out=ticks_t[:, a:b], casting="unsafe")
    return ticks_t.T.reshape(np.shape(q_rad))


def joints_to_ticks(profile: RobotProfile, q_rad: np.ndarray, check: bool = True) -> np.ndarray:
    """Ticks (N, 4) int64 for joint angles (N, 4) rad.

    With ``check`` (the default) an angle outside its joint limit, or a tick outside the servo's
    range, raises ``ServoRangeError`` naming the first offending row and joint.
    """
    q = np.atleast_2d(np.asarray(q_rad, dtype=float))
    if check:
        check_joint_limits(profile, q)
    ticks = joints_to_ticks_unchecked(profile, q)
    if check:
        _check_tick_range(profile, ticks)
    return ticks


def ticks_to_joints(profile: RobotProfile, ticks: np.ndarray, check: bool = True) -> np.ndarray:
    """Joint angles (N, 4) rad for ticks (N, 4); with ``check``, ticks outside the range raise."""
    t = np.atleast_2d(np.asarray(ticks, dtype=float))
    if check:
        _check_tick_range(profile, t)
    direction, offset, per_rad = _scale(profile)
    return (t - profile.servo.zero_tick) / (direction * per_rad) - offset


def check_joint_limits(profile: RobotProfile, q_rad: np.ndarray) -> None:
    """Raise ``ServoRangeError`` for the first angle (row-major) outside its joint limit."""
    q = np.atleast_2d(np.asarray(q_rad, dtype=float))
    lim = profile.joint_limits_rad
    bad = ~((q >= lim[:, 0] - 1e-9) & (q <= lim[:, 1] + 1e-9))  # NaN counts as bad
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        joint = profile.joints[col].name
        lo, hi = np.degrees(lim[col])
        raise ServoRangeError(
            f"joint {col + 1} ({joint}) angle {np.degrees(q[row, col]):.2f} deg is outside its limits "
            f"{lo:.2f}..{hi:.2f} deg{_which_row(q, row)}", row, joint,
            help="choose a pose inside the joint limits of the robot profile")


def _which_row(values: np.ndarray, row: int) -> str:
    """" (row N)" where ``values`` has several rows (a timeline's samples); "" for one pose."""
    return f" (row {row})" if np.ndim(values) > 1 and len(values) > 1 else ""


def _check_tick_range(profile: RobotProfile, ticks: np.ndarray) -> None:
    lo, hi = profile.servo.tick_range
    bad = ~((ticks >= lo) & (ticks <= hi))
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        joint = profile.joints[col].name
        raise ServoRangeError(
            f"joint {col + 1} ({joint}) tick {ticks[row, col]:.0f} is outside the servo range {lo}..{hi}"
            f"{_which_row(ticks, row)}", row, joint,
            help=f"ticks of this servo go from {lo} to {hi}; if angles map outside, check the servo "
                 "offset_deg and direction in the robot profile")


def gripper_mm_to_ticks(gripper: Gripper, opening_mm: np.ndarray) -> np.ndarray:
    """Gripper ticks (int64) for an opening between the fingers in mm, clipped to the stroke."""
    lo, hi = gripper.opening_mm
    mm = np.clip(np.asarray(opening_mm, dtype=float), lo, hi)
    share = (mm - lo) / (hi - lo)
    return np.rint(gripper.closed_tick + share * (gripper.open_tick - gripper.closed_tick)).astype(np.int64)


def gripper_ticks_to_mm(gripper: Gripper, ticks: np.ndarray) -> np.ndarray:
    """Opening in mm for gripper ticks (not clipped: a closed grip on nothing reads below 0 %)."""
    lo, hi = gripper.opening_mm
    share = (np.asarray(ticks, dtype=float) - gripper.closed_tick) / (gripper.open_tick - gripper.closed_tick)
    return lo + share * (hi - lo)


CURRENT_UNIT_MA = 2.69  # XM430 Goal Current unit


def force_percent_to_current_units(gripper: Gripper, percent: np.ndarray) -> np.ndarray:
    """Goal Current register value (2.69 mA units, int64) for a grip force in percent of the maximum."""
    p = np.clip(np.asarray(percent, dtype=float), 0.0, 100.0)
    return np.rint(p / 100.0 * gripper.max_current_ma / CURRENT_UNIT_MA).astype(np.int64)
