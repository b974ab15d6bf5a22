"""Joint moves blended into each other: ``move to P blend R`` without ``straight``.

Each move is planned as it would be on its own (its target, elbow, pitch, time and profile), then
the moves overlap in time: the next starts before the last has ended, and over the overlap the
joints move by the sum of both (a superposition of their profiles, the classic via-point blend).
Outside the overlaps every sample is the moves' own. An overlap starts no earlier than when the
tool comes within R of the corner (the target passed through) and is shortened until, all through
it, the tool stays within R of the corner and every joint within its planning speed and
acceleration (the dry run checks the samples again like any other). A corner that cannot blend
at all is a stop, as without ``blend``. The segments are cut at the middle of each overlap: each
move keeps its own segment, span and diagnostics.
"""

from __future__ import annotations

import numpy as np

from ...language import ops as O
from ..trajectory import time_scaling
from .core import PlanContext, PlanError, fmt_point

SHRINK = 0.7  # an overlap that breaks a bound is cut to this share and tried again
MAX_TRIES = 16


class _Unblendable(Exception):
    """A move of the chain did not plan to exactly one joint segment (no motion, say)."""


def blended_joint_moves(ctx: PlanContext, ops, i: int, j: int, plan_move) -> bool:
    """Plan joint moves ``i``..``j`` (``plan_move(ctx, op, settle)`` plans one), then blend each
    corner by its move's ``blend``. Returns False, having planned nothing, when a move plans to
    other than one joint segment: each is then planned on its own and reports its own errors."""
    mark = ctx.mark()
    try:
        for k in range(i, j + 1):
            ctx.op_index, ctx.op = k, ops[k]
            before = len(ctx.out.segments)
            plan_move(ctx, ops[k], settle=k == j)
            added = ctx.out.segments[before:]
            if len(added) != 1 or added[0].space != "joint":
                raise _Unblendable
            if np.abs(added[0].q_end - added[0].q_start).max() < 1e-9:  # a move to where it is: no corner
                raise _Unblendable
    except (PlanError, _Unblendable):
        ctx.undo(mark, range(i, j + 1))
        return False
    segs = ctx.out.segments[mark[0]:]
    blends = [float(ops[k].motion.blend_mm or 0.0) for k in range(i, j)]
    chain = _Chain(ctx, segs)
    overlaps = chain.fit(blends)
    chain.cut(overlaps)
    for n, overlap in enumerate(overlaps):
        segs[n].settle = overlap == 0
        corner = fmt_point(chain.corner_mm[n])
        note = (f"blended into the next within {blends[n]:g} mm of ({corner}): the moves overlap "
                f"{overlap * ctx.period:.2f} s" if overlap else
                f"not blended at ({corner}): an overlap would leave {blends[n]:g} mm of the corner or a "
                "joint's speed or acceleration limit; it stops there")
        ctx.out.explain.setdefault(i + n, []).append(note)
    ctx.op_index, ctx.op = i, ops[i]
    return True


class _Chain:
    """The moves of a chain as one function of time (whole periods from the chain's start)."""

    def __init__(self, ctx: PlanContext, segs):
        self.ctx, self.segs = ctx, segs
        self.periods = np.array([int(round(s.duration_s / ctx.period)) for s in segs])
        self.q0 = segs[0].q_start.copy()
        self.deltas = np.array([s.q_end - s.q_start for s in segs])
        self.corner_q = np.array([s.q_end for s in segs[:-1]])
        self.corner_mm = ctx.robot.fk(self.corner_q)[0] if len(self.corner_q) else np.zeros((0, 3))
        self.starts = np.zeros(len(segs), dtype=np.int64)

    def _shares(self, t, starts) -> np.ndarray:
        """(len(t), moves): how far each move is along its profile at times ``t`` (periods)."""
        tau = (np.asarray(t, dtype=float)[:, None] - starts[None, :]) / np.maximum(self.periods, 1)[None, :]
        return np.column_stack([time_scaling(s.profile, tau[:, m], s.ramp) for m, s in enumerate(self.segs)])

    def q_at(self, t, starts=None) -> np.ndarray:
        """Joint angles (len(t), 4) rad at times ``t`` (periods from the chain's start)."""
        starts = self.starts if starts is None else starts
        return self.q0[None, :] + self._shares(t, starts) @ self.deltas

    def _starts(self, overlaps) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.periods[:-1] - np.asarray(overlaps, dtype=np.int64))])

    def fit(self, blends) -> list[int]:
        """The overlap (periods) at each corner: from when the tool comes within its blend of the
        corner, shortened until the bounds hold (the module doc)."""
        ctx = self.ctx
        overlaps = []
        for n, radius in enumerate(blends):
            if radius <= 0:
                overlaps.append(0)
                continue
            near_end = self._periods_within(n, radius, at_end=True)
            near_start = self._periods_within(n + 1, radius, at_end=False)
            overlaps.append(int(min(near_end, near_start, self.periods[n] // 2, self.periods[n + 1] // 2)))
        limits = ctx.profile.limits
        vmax, amax = limits.planning_speed_rad_s, ctx.joint_accel
        for _ in range(MAX_TRIES):
            starts = self._starts(overlaps)
            end = int(starts[-1] + self.periods[-1])
            t = np.arange(end + 1)
            q = self.q_at(t, starts)
            vel = np.vstack([np.zeros((1, 4)), np.diff(q, axis=0) / ctx.period, np.zeros((1, 4))])
            acc = np.abs(np.diff(vel, axis=0)) / ctx.period  # (end + 1, 4): at each sample
            speed = np.abs(vel)
            tool = ctx.robot.fk(q)[0]
            broken = False
            for n, overlap in enumerate(overlaps):
                if overlap == 0:
                    continue
                lo, hi = int(starts[n + 1]), int(starts[n] + self.periods[n])  # the overlap's samples
                near = np.linalg.norm(tool[lo:hi + 1] - self.corner_mm[n], axis=1).max() <= blends[n] + 1e-6
                fast = (speed[lo:hi + 2] > vmax * (1 + 1e-9)).any() or (acc[lo - 1:hi + 2] > amax * (1 + 1e-9)).any()
                if not near or fast:
                    overlaps[n] = int(overlap * SHRINK) if overlap > 1 else 0
                    broken = True
            if not broken:
                break
        else:
            overlaps = [0] * len(overlaps)
        self.starts = self._starts(overlaps)
        return overlaps

    def _periods_within(self, m: int, radius: float, at_end: bool) -> int:
        """How many periods at the end (or the start) of move ``m`` on its own the tool is within
        ``radius`` mm of that end (start)."""
        n = int(self.periods[m])
        tau = np.arange(n + 1) / max(n, 1)
        s = self.segs[m]
        q = s.q_start[None, :] + time_scaling(s.profile, tau, s.ramp)[:, None] * (s.q_end - s.q_start)[None, :]
        tool = self.ctx.robot.fk(q)[0]
        ref = tool[-1] if at_end else tool[0]
        inside = np.linalg.norm(tool - ref, axis=1) <= radius
        order = inside[::-1] if at_end else inside
        return int(np.argmin(order)) if not order.all() else n  # the leading run of True

    def cut(self, overlaps) -> None:
        """Cut the chain into one segment per move at the middle of each overlap, each sampling
        the blended motion (``Segment.joint_path``)."""
        period = self.ctx.period
        cuts = [0] + [int(self.starts[n + 1] + overlaps[n] // 2) for n in range(len(overlaps))]
        cuts.append(int(self.starts[-1] + self.periods[-1]))
        for n, s in enumerate(self.segs):
            a, b = cuts[n], cuts[n + 1]
            s.duration_s = (b - a) * period
            s.q_start, s.q_end = self.q_at([a])[0], self.q_at([b])[0]
            s.joint_path = (lambda tau, a=a, b=b: self.q_at(a + np.asarray(tau, dtype=float) * (b - a)))


def is_joint_move(op) -> bool:
    """A move that may start, carry on or end a chain of blended joint moves: a joint move, or
    `home`."""
    return (isinstance(op, (O.MoveToOp, O.MoveByOp)) and not op.motion.straight) or isinstance(op, O.HomeOp)
