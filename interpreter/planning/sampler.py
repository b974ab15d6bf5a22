"""``sample(plan, robot) -> Samples``: every segment at the control period, all Cartesian samples
solved by IK in one vectorized call.

Rows are samples, columns are joints (or servos): ``q`` is (N, 4) rad, ``gripper_mm`` (N,),
``segment`` (N,) the index of the segment each sample belongs to. The first row is the plan's
start pose at t = 0; segment i's samples follow at its own times, its last one at its end.

Samples are one control period apart, except in a hold (a ``wait``): the arm does not move, so a
hold longer than two periods is two samples, its first period and its end (``t_s`` jumps by a
whole number of periods between them). A wait of an hour costs what a wait of 30 ms does.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from armscript.robot import kinematics as kin

from .trajectory import time_scaling


@dataclass
class Samples:
    t_s: np.ndarray  # (N,)
    q: np.ndarray  # (N, 4) rad; NaN where a Cartesian sample has no solution
    gripper_mm: np.ndarray  # (N,)
    force_percent: np.ndarray  # (N,)
    segment: np.ndarray  # (N,) int; -1 for the start row
    share: np.ndarray  # (N,) how far along its segment, 0..1
    target_mm: np.ndarray  # (N, 3) the Cartesian target, NaN for joint-space samples
    pitch_rad: np.ndarray  # (N,) the Cartesian pitch, NaN for joint-space samples
    status: np.ndarray  # (N,) IKStatus (OK for joint-space samples)
    excess: np.ndarray
    limit_joint: np.ndarray

    def __len__(self) -> int:
        return self.t_s.size

    def head(self, n: int) -> "Samples":
        """The first ``n`` samples (a copy)."""
        return Samples(*(getattr(self, f.name)[:n].copy() for f in fields(self)))


#: A hold of more than this many periods is sampled at its first period and at its end only.
COMPACT_HOLD_PERIODS = 2


def _taus(segment, periods: int) -> np.ndarray:
    """Where along ``segment`` its samples fall (0 < tau <= 1), one per period or a compact hold."""
    if segment.still and periods > COMPACT_HOLD_PERIODS:
        return np.array([1.0 / periods, 1.0])
    return np.arange(1, periods + 1) / periods


def sample(plan, robot) -> Samples:
    period = robot.profile.control_period_s
    periods = [int(round(s.duration_s / period)) for s in plan.segments]
    taus = [_taus(s, k) for s, k in zip(plan.segments, periods)]
    n = 1 + sum(tau.size for tau, k in zip(taus, periods) if k)
    t = np.zeros(n)
    q = np.empty((n, 4))
    grip = np.empty(n)
    force = np.empty(n)
    seg = np.empty(n, dtype=np.int32)
    share = np.zeros(n)
    targets = np.full((n, 3), np.nan)
    pitch = np.full(n, np.nan)
    cart_rows, cart_up, cart_hint = [], [], []
    q[0] = plan.start_q
    grip[0] = plan.start_gripper_mm
    force[0] = plan.segments[0].force_percent if plan.segments else 0.0
    seg[0] = -1
    row = 1
    start_periods = 0
    for i, (s, whole, tau) in enumerate(zip(plan.segments, periods, taus)):
        if whole == 0:
            continue
        k = tau.size
        rows = slice(row, row + k)
        t[rows] = (start_periods + np.rint(tau * whole)) * period
        start_periods += whole
        frac = time_scaling(s.profile, tau, s.ramp)
        seg[rows] = i
        share[rows] = tau
        grip[rows] = s.gripper_start_mm + (s.gripper_end_mm - s.gripper_start_mm) * frac
        force[rows] = s.force_percent
        if s.space == "cartesian":
            pts, pit = s.path(frac)
            targets[rows] = pts
            pitch[rows] = pit
            cart_rows.append(np.arange(row, row + k))
            cart_up.append(np.full(k, s.elbow_up))
            cart_hint.append(np.full(k, s.q_start[0]))
        elif s.joint_path is not None:
            q[rows] = s.joint_path(tau)
        else:
            q[rows] = s.q_start + (s.q_end - s.q_start) * frac[:, None]
        row += k
    status = np.zeros(n, dtype=np.int8)
    excess = np.zeros(n)
    limit_joint = np.full(n, -1, dtype=np.int8)
    if cart_rows:
        idx = np.concatenate(cart_rows)
        raw = kin.inverse(robot.geometry, targets[idx], pitch[idx], np.concatenate(cart_up), np.concatenate(cart_hint))
        q[idx] = raw.q
        status[idx], excess[idx], limit_joint[idx] = raw.status, raw.excess, raw.limit_joint
    return Samples(t, q, grip, force, seg, share, targets, pitch, status, excess, limit_joint)


def tool_tips_mm(robot, plan, samples: Samples) -> np.ndarray:
    """Where the tool is at each sample (N, 3) mm, by the forward kinematics of its joints (NaN
    joints taken as 0, as the views draw them): the robot's tool point, or on a drawing's rows
    (``Segment.tip_mm`` > 0) the pen's tip, that far along the tool frame's x axis."""
    q = np.nan_to_num(samples.q)
    if not len(q):
        return np.zeros((0, 3))
    tips = sample_tips_mm(plan, samples)
    if not tips.any():
        return robot.fk(q)[0]
    return beyond_tool_mm(robot.frames(q), tips)


def beyond_tool_mm(frames, length_mm) -> np.ndarray:
    """(N, 3) mm: the points ``length_mm`` (scalar or (N,)) beyond the tool point along the tool's
    x axis, of ``robot.frames`` (N, 5, 4, 4): where a held pen's tip is."""
    tool = frames[:, 4, :3, 3]
    return tool + np.broadcast_to(np.asarray(length_mm, dtype=float), tool.shape[:1])[:, None] * frames[:, 4, :3, 0]


def sample_tips_mm(plan, samples: Samples) -> np.ndarray:
    """(N,) mm: how far the pen's tip is beyond the tool point at each sample (its segment's
    ``tip_mm``: a drawing's with a pen that sticks out, else 0)."""
    return _per_sample(plan, samples, "tip_mm")


def sample_pens_mm(plan, samples: Samples) -> np.ndarray:
    """(N,) mm: how far the held pen sticks out beyond the tool point at each sample (its segment's
    ``pen_mm``: from `pick pen` to `return pen`, with a pen that sticks out, else 0)."""
    return _per_sample(plan, samples, "pen_mm")


def _per_sample(plan, samples: Samples, field: str) -> np.ndarray:
    """(N,) float: each sample's segment's ``field`` (0 for the start, segment -1)."""
    return np.array([getattr(g, field) for g in plan.segments] + [0.0])[samples.segment]
