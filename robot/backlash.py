"""Backlash compensation: each motor leads its link by half the play, in the way the link moves.

A servo's encoder sees its motor; the link after the gearbox (and so the tool) trails the motor by
up to half the play, on the side the motor last pushed it from. The compiled ticks are the
motors': for the link to be where the plan puts it, the motor is half its joint's play
(``[servo] backlash_deg`` in the profile) ahead of it in the direction the joint last moved.

Where a joint turns back, its motor crosses the play while the link stands. The offset changes
sides along an S-curve centred on the turn (a triangle kernel over the side), long enough that it
adds at most ``TAKE_UP_ACCEL_SHARE`` of the joint's acceleration limit (``take_up_samples``):
around the turn the link is off by up to half the play, for half the curve before the turn and
half after (without the compensation it is off by half the play all along; a curve that started
at the turn would leave it off by up to all of it, after the turn). Through a held pose the
curve stands still, so a held pose stays one pose; where a joint turns back at a hold, the link
stops short of the held pose by up to half the play. A joint that has not moved yet has no side:
no offset.

This is the compensation CNC controllers give a leadscrew (LinuxCNC's BACKLASH, Marlin's
BACKLASH_COMPENSATION), on a joint. It needs the play to be known. The XM430's datasheet gives
0.25° for a new gearbox. The report found much more at the OpenManipulator-X's base (its §3.3).
``programs/play.arm`` draws marks to measure it (docs/robot-profile.md).
"""

from __future__ import annotations

import math

import numpy as np

from . import servo_map

TAKE_UP_ACCEL_SHARE = 0.1  # of the joint's acceleration limit, the most a turn's take-up adds
MOVING_TICKS = 1e-3  # a joint that moves less than this between samples keeps its direction


def play_ticks(profile) -> np.ndarray:
    """Each joint's play (4,) in ticks (unsigned)."""
    return np.asarray(profile.servo.backlash_rad, dtype=float) * profile.servo.ticks_per_rev / (2 * math.pi)


def take_up_samples(profile) -> np.ndarray:
    """Per joint (4,), the odd number of control periods over which the offset changes sides at a
    turn: an S-curve of T s across the play p peaks at 4p/T² of acceleration and 2p/T of speed,
    so T = sqrt(4p / (share · a_max)), at least three periods."""
    share_accel = TAKE_UP_ACCEL_SHARE * profile.limits.max_acceleration_rad_s2
    t_s = np.sqrt(4.0 * np.asarray(profile.servo.backlash_rad, dtype=float) / share_accel)
    n = np.maximum(3, np.ceil(t_s / profile.control_period_s)).astype(int)
    return n + (n % 2 == 0)


def offsets_ticks(robot, q_rad, t_s=None) -> np.ndarray:
    """The motors' lead over their links (N, 4) float ticks for the samples ``q_rad`` (N, 4) at
    ``t_s`` (N,) s, one control period apart but where a pose is held (two samples of the same
    pose further apart; default: all one period apart): +half the play for a joint whose ticks
    last rose, -half for one whose ticks last fell, and across a turn an S-curve from one to the
    other centred on the turn. The curve stands still through a hold, so a held pose stays one
    pose. Zeros for a profile without play; NaN rows (no solution) keep the side they find."""
    prof = robot.profile
    play = play_ticks(prof)
    q = np.asarray(q_rad, dtype=float).reshape(-1, 4)
    out = np.zeros(q.shape)
    if not play.any() or len(q) < 2:
        return out
    gain, zero = servo_map.tick_gain_and_zero(prof)
    ticks = q * gain + zero
    step = np.diff(ticks, axis=0)
    moving = np.abs(step) > MOVING_TICKS  # NaN compares False: a row without a solution keeps the side
    # the side at each sample: the direction of the last step that moved (0 before the first)
    last = np.where(moving, np.arange(1, len(q))[:, None], 0)
    last = np.maximum.accumulate(np.vstack([np.zeros((1, 4), dtype=int), last]), axis=0)
    sign = np.vstack([np.zeros((1, 4)), np.sign(np.nan_to_num(step))])
    side = np.take_along_axis(sign, last, axis=0)
    # a held pose's second sample (the same pose, later than a period) takes the first's offset:
    # the S-curves run over the other samples only
    held = np.zeros(len(q), dtype=bool)
    if t_s is not None:
        t = np.asarray(t_s, dtype=float)
        held[1:] = (np.diff(t) > 1.5 * prof.control_period_s) & np.all(step == 0, axis=1)
    runs = np.flatnonzero(~held)
    for j in np.flatnonzero(play):
        half = (int(take_up_samples(prof)[j]) + 1) // 2
        kernel = np.convolve(np.ones(half), np.ones(half))
        kernel /= kernel.sum()
        padded = np.pad(side[runs, j], (len(kernel) // 2,), mode="edge")
        out[runs, j] = 0.5 * play[j] * np.convolve(padded, kernel, mode="valid")  # centred on the turn
    if held.any():
        source = np.maximum.accumulate(np.where(held, 0, np.arange(len(q))))
        out = out[source]
    return out
