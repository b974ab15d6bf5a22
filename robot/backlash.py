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
from typing import NamedTuple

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


class FromRest(NamedTuple):
    q_rad: np.ndarray  # (M, 4) the link goals: the held pose first, the goals, the last goal after
    lead_ticks: np.ndarray  # (M, 4) the motors' lead over them
    side: np.ndarray  # (4,) the side each motor leads on after
    lead_after_ticks: np.ndarray  # (4,) its lead after
    held_before: int  # how many of the goals are the held pose, first


def from_rest(robot, q0_rad, side, q_goals_rad) -> FromRest:
    """A move from rest at the held link pose ``q0_rad`` (4,), its motors leading on ``side`` (4,)
    (+1, -1, or 0 for a joint with no side yet), through the link goals ``q_goals_rad`` (N, 4), one
    period apart (a jog step's). Returns (``FromRest``) the goals with the lead, the side after,
    and the lead after:

    - the link goals (M, 4) rad: the held pose repeated first while a motor that turns back
      crosses its play (the link stands meanwhile), and the last goal repeated after, until every
      crossing is done, so that the next move starts from a whole lead;
    - the motors' lead over them (M, 4) float ticks (``offsets_ticks``'s S-curves), continuous
      with the lead the motors hold now;
    - the side (4,) each motor leads on after the move;
    - its lead (4,) ticks.

    Without play in the profile: the goals as given, no lead."""
    prof = robot.profile
    goals = np.asarray(q_goals_rad, dtype=float).reshape(-1, 4)
    side = np.sign(np.asarray(side, dtype=float))
    play = play_ticks(prof)
    if not play.any() or not len(goals):
        return FromRest(goals, np.zeros(goals.shape), side, 0.5 * play * side, 0)
    gain, _ = servo_map.tick_gain_and_zero(prof)
    q0 = np.asarray(q0_rad, dtype=float)
    step = np.diff(np.vstack([q0, goals]) * gain, axis=0)
    moved = np.abs(step) > MOVING_TICKS
    first = np.array([np.sign(step[np.argmax(moved[:, j]), j]) if moved[:, j].any() else 0.0 for j in range(4)])
    last = np.array([np.sign(step[len(step) - 1 - np.argmax(moved[::-1, j]), j]) if moved[:, j].any() else side[j]
                     for j in range(4)])
    half = (take_up_samples(prof) + 1) // 2
    changes = (play > 0) & (first != 0) & (first != side)
    before = int(half[changes].max()) + 1 if changes.any() else 0  # the crossing, centred on the first step
    after = int(half.max()) + 1  # (a turn late in the move finishes its crossing standing)
    # a history that arrives at q0 on ``side``, so the S-curves start from the lead held now
    history = q0[None, :] - (np.arange(int(half.max()) + 1, 0, -1)[:, None] * 2 * MOVING_TICKS * side / gain)
    path = np.vstack([history, np.repeat(q0[None, :], before + 1, axis=0), goals,
                      np.repeat(goals[-1:], after, axis=0)])
    lead = offsets_ticks(robot, path)
    keep = len(history) + 1  # from the first goal after the held pose
    new_side = np.where(play > 0, last, 0.0)
    return FromRest(path[keep:], lead[keep:], new_side, 0.5 * play * new_side, before)
