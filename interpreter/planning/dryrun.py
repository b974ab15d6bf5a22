"""The dry run: plan a checked program, sample every motion and prove every sample feasible.

On every sample, vectorized: reachability (IK), joint limits, the table (the tool and every frame
above it), joint speed and acceleration against the servo's limits, and jumps between IK branches.
Each violation becomes one diagnostic at the command's span saying where along the motion (percent
and xyz), which constraint binds and what would fix it.
"""

from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
import dataclasses
from dataclasses import dataclass

import numpy as np

from armscript.robot import kinematics as kin
from armscript.robot import rounding
from armscript.robot.model import base_direction_help, describe_status

from ..language import ops as O
from ..language.diagnostics import Diagnostic, error, warning
from ..language.source import span_key
from ..wording import counted
from . import collisions
from .planner import Plan, plan
from .planner.core import pitch_setting_for, tool_point_to_tip
from .planner.pen import drawing_fit_sets, pen_scope
from .planner.runs import run_points, runs_words, span_index
from .reach_help import PitchHelp, blended_pitch_help, motion_pitch_help, one_pitch_help, runs_share_no_pitch_help
from .sampler import Samples, beyond_tool_mm, sample, sample_pens_mm

JUMP_RAD = math.radians(20)  # more than this in one control period is a jump between branches...
JUMP_TARGET_MM = 5.0  # ...where the Cartesian target moves less than this in that period
TOOL_BELOW_TABLE_TOLERANCE_MM = 0.01  # the tool point stays at z >= 0 (to rounding)


@dataclass
class DryRun:
    plan: Plan
    samples: Samples
    diagnostics: list[Diagnostic]
    rounded: Future | None = None  # the samples' joint ticks, rounded beside the checks (``round_ahead``)

    @property
    def ok(self) -> bool:
        return not any(d.is_error for d in self.diagnostics)

    def joint_ticks(self, robot) -> np.ndarray:
        """The samples' joint ticks (N, 4) int64, rounded for the tool (``rounding.path_ticks``):
        the rounding started beside the checks if there was one, else now, and kept (a picture
        with a run log asks twice: for the timeline's digest and for the deviations)."""
        if self.rounded is None:
            s = self.samples
            self.rounded = Future()
            self.rounded.set_result(rounding.path_ticks(robot, s.q, s.target_mm, s.pitch_rad, s.t_s))
        return self.rounded.result()

    def up_to_first_error(self, ops) -> tuple["DryRun", int | None]:
        """The plan and samples up to and including the first command with an error (of ``ops``,
        the checked program's), for pictures of a failing program; and that command's source
        line (None when every motion is kept: no error, or one at a declaration)."""
        failing = _failed_ops(op_index_by_span(ops), self.diagnostics)
        if not failing:
            return self, None
        first = min(failing)
        keep = [k for k, seg in enumerate(self.plan.segments) if seg.op_index <= first]
        last = keep[-1] if keep else -1
        rows = int(np.searchsorted(self.samples.segment, last, side="right")) if last >= 0 else 1
        cut = Plan(self.plan.segments[:last + 1], self.plan.diagnostics, self.plan.explain, self.plan.ops,
                   self.plan.start_q, self.plan.start_gripper_mm)
        return DryRun(cut, self.samples.head(max(rows, 1)), self.diagnostics), ops[first].span.line


def dry_run(checked, round_ahead: bool = False) -> DryRun:
    """Plan, sample and check (cached on the checked program). With ``round_ahead`` (a caller
    that compiles), the samples' ticks are rounded in a thread while the samples are checked:
    numpy lets go of the GIL in its loops, so on a second CPU the two overlap (the result is the
    same either way; it is dropped if the check finds an error)."""
    cached = getattr(checked, "_dry_run", None)
    if cached is not None:
        return cached
    p = plan(checked)
    s = sample(p, checked.robot)
    scene = collisions.declaration_diagnostics(checked)
    if any(d.is_error for d in scene):  # a scene that cannot exist: the arm's sweep through it would only echo it
        checked._dry_run = DryRun(p, s, list(p.diagnostics) + scene, None)
        return checked._dry_run
    rounded = None
    if round_ahead:
        pool = ThreadPoolExecutor(1, thread_name_prefix="armscript-rounding")
        rounded = pool.submit(rounding.path_ticks, checked.robot, s.q, s.target_mm, s.pitch_rad, s.t_s)
        pool.shutdown(wait=False)  # the thread ends with its one task
    current = _sample_diagnostics(checked, p, s)
    plan_diags = p.diagnostics
    by_span = op_index_by_span(checked.ops)
    # One mistake, one error: the first command that fails is left out (the arm stays where it was)
    # and the rest is checked again from there, so what follows reports its own errors only. A task
    # that changes the world (takes or returns the pen, draws, moves a cube, turns the plate) is
    # kept: left out, what follows would start from a world the program never makes (a `home`
    # from the paper after a `return pen` left out); its errors are told once all the same.
    final, told, left_out = [], frozenset(), frozenset()
    for _ in range(MAX_RECHECK_PASSES):
        new = sorted(_failed_ops(by_span, current) - told)
        if not new:
            break
        final += [d for d in current if _op_of(by_span, d) == new[0]]
        told |= {new[0]}
        if isinstance(checked.ops[new[0]], WORLD_TASKS):
            current = [d for d in current if _op_of(by_span, d) not in told]
            continue
        left_out |= {new[0]}
        again = plan(checked, left_out)
        plan_diags = again.diagnostics
        current = [d for d in _sample_diagnostics(checked, again, sample(again, checked.robot), left_out)
                   if _op_of(by_span, d) not in told]
    diags = _pitch_helps_kept_clear(checked, p, by_span, list(plan_diags) + scene + final + current)
    failed = _failed_ops(by_span, diags)
    diags += _limit_warnings(p, s, checked.robot, failed)
    result = DryRun(p, s, diags, rounded)
    checked._dry_run = result
    return result


def _pitch_helps_kept_clear(checked, p: Plan, by_span: dict, diags: list[Diagnostic]) -> list[Diagnostic]:
    """``diags`` with each E0401's help that names a pitch tried on the program: where the arm
    would hit something at that pitch, the help names one that reaches and keeps clear
    (``collisions.pitch_help_kept_clear``), so following it does not trade the error for another;
    and a drawing no one pitch reaches told the ways to move or shrink it that work
    (``drawing_fit.fits_kept_clear``)."""
    from .drawing_fit import FitHelp, fits_kept_clear

    out = []
    for d in diags:
        tried = d.code == "E0401" and isinstance(d.help, (PitchHelp, FitHelp))
        op_index = _command_of(checked.ops, by_span, d) if tried else None
        if op_index is not None and isinstance(d.help, PitchHelp):
            help_ = collisions.tried_once(checked, ("clear pitch", op_index, str(d.help)),
                                          lambda: collisions.pitch_help_kept_clear(checked, p, op_index, d.help))
            d = dataclasses.replace(d, help=help_) if help_ is not d.help else d
        elif op_index is not None and isinstance(checked.ops[op_index], O.DrawOp):
            help_ = collisions.tried_once(checked, ("fit", op_index, str(d.help)),
                                          lambda: fits_kept_clear(checked, p, op_index, d.help))
            d = dataclasses.replace(d, help=help_)
        out.append(d)
    return out


def _command_of(ops, by_span: dict, d: Diagnostic) -> int | None:
    """The index of the op ``d`` is told at, or of the drawing that holds the stroke it is told at."""
    found = _op_of(by_span, d)
    if found is None and d.span is not None:
        key = span_key(d.span)
        found = next((i for i, op in enumerate(ops) if isinstance(op, O.DrawOp)
                      and any(span_key(stroke.span) == key for stroke in op.strokes)), None)
    return found


TIME_HELP_MARGIN = 1.05  # a "more time" help's share over the time the peak scales to: sampling, whole periods,
# and a command's motions peaking differently once stretched
MAX_RECHECK_PASSES = 8  # failing commands left out one by one; past this many, later errors are reported as found
#: the tasks a failing one of which is kept in the later passes (``dry_run``): they change the world
WORLD_TASKS = (O.PickPenOp, O.ReturnPenOp, O.DrawOp, O.MoveCubeOp, O.FlipCubeOp, O.RotatePlateOp, O.GripOp)


def _sample_diagnostics(checked, p: Plan, s: Samples, skip: frozenset = frozenset()) -> list[Diagnostic]:
    """The samples' errors of plan ``p`` (planned with the ops ``skip`` left out)."""
    return _check_samples(p, s, checked.robot, checked, skip) + collisions.check_collisions(checked, p, s)


TIME_HELP_TRIES = 3  # times a "more time" help's `in T` is tried on the command before it is given
TIME_HELP_WIDEN = (2.0, 4.0)  # then, when every try fails, the last one tried times these
TIME_SHRINK_TRIES = 5  # plans that narrow an estimate that passes with room to spare
_WHOLE_TIME_OPS = (O.MoveCubeOp, O.FlipCubeOp, O.RotatePlateOp, O.LineOp, O.ArcOp)  # `in T`: all its motions
_OWN_TIME_OPS = (O.MoveToOp, O.MoveByOp, O.HomeOp)  # `in T`: its one motion


def _verified_time(checked, op_index: int, need_s: float, now_s: float = 0.0, skip: frozenset = frozenset()) -> float:
    """The `in T` (s) to tell for command ``op_index`` of ``checked``, too fast or too sudden as it
    is (taking ``now_s``): ``need_s``, the estimate, tried by planning the program up to that
    command with it (10 % more each time it still fails, ``TIME_HELP_TRIES`` times at most), so
    that following the help makes the command check; an estimate that passes with room to spare
    (a motion squeezed into a few periods overestimates by far) is then narrowed between ``now_s``
    and it, ``TIME_SHRINK_TRIES`` plans at most. Every op of the statement takes the time (a stack's
    cube moves, a repeat's runs, a task's calls), and the program is planned to the last of them.
    The other commands in ``skip`` (failing ones the dry run leaves out) are left out of the trial
    too: the arm starts it from where the dry run does. A command whose `in T` is not its own alone
    (a stroke in a drawing) keeps the estimate.
    When every try fails, twice and four times the last (``TIME_HELP_WIDEN``), then the time the
    command takes without `in` at the set speeds; if that fails too, the longest time tried is
    returned negated: the help then says "more than" it, not a time that was never tried."""
    import dataclasses

    op = checked.ops[op_index]
    if not isinstance(op, _WHOLE_TIME_OPS + _OWN_TIME_OPS):
        return need_s
    field = "command_s" if isinstance(op, _WHOLE_TIME_OPS) else "duration_s"

    def timed(m: O.Motion, t: float | None) -> O.Motion:
        # the motion as `in T` written on the command would make it (None: without `in`, at the
        # set speeds); a command's own `at` gives way to it, since the two cannot go together: its
        # parts then move at the set speeds, as the checker gives them without `at`
        keep_speeds = field == "command_s" or t is None
        speeds = m.unset_speeds or (m.speed_mm_s, m.joint_speed_rad_s)
        return dataclasses.replace(m, **{field: t}, speed_mm_s=speeds[0] if keep_speeds else None,
                                   joint_speed_rad_s=speeds[1] if keep_speeds else None, unset_speeds=None)

    def passes(t: float) -> bool:
        return _trial(checked, op_index, skip, lambda m: timed(m, t))

    lo = now_s  # the longest time known to fail
    for _ in range(TIME_HELP_TRIES):
        if passes(need_s):
            break
        lo, need_s = need_s, math.ceil(need_s * 1.1 * 10) / 10
    else:
        if not TIME_HELP_TRIES:
            return need_s
        # an estimate far short (a step in speed whose size is not all the time's): wider steps
        for factor in TIME_HELP_WIDEN:
            wider = math.ceil(lo * factor * 10) / 10
            if passes(wider):
                need_s = wider
                break
            lo = wider
        else:
            # the time the command takes without `in`, at the set speeds, if that one checks
            own = _trial_plan(checked, op_index, skip, lambda m: timed(m, None))
            own_s = math.ceil(sum(g.duration_s for g in own.segments if g.op_index == op_index)
                              * 10 - 1e-9) / 10
            if getattr(op, "stack", None) is None and own_s > lo and passes(own_s):
                return own_s
            return -lo  # tried, and too short still
    hi = need_s  # fails at lo, passes at hi
    for _ in range(TIME_SHRINK_TRIES):
        if hi <= max(1.25 * lo, lo + 0.2):
            break
        # halved in proportion, not in seconds: an estimate from a motion squeezed into a few
        # periods can be 30 times what it needs (113 s for a cube move that checks in 19.7 s)
        mid = math.ceil((math.sqrt(lo * hi) if lo > 0 else (lo + hi) / 2) * 10) / 10
        if mid >= hi:
            break
        lo, hi = (lo, mid) if passes(mid) else (mid, hi)
    return hi


def _statement(checked, op_index: int) -> tuple[tuple, frozenset, int]:
    """(the span key of command ``op_index``'s statement, the ops of it: a stack's cube moves, a
    repeat's runs, a task's calls, which share its span, the last of them)."""
    where = span_key(checked.ops[op_index].span)
    same = frozenset(k for k, o in enumerate(checked.ops) if span_key(o.span) == where)
    return where, same, max(same | {op_index})


def _trial_plan(checked, op_index: int, skip: frozenset, change, upto: int | None = None) -> Plan:
    """The plan up to op ``upto`` (default: the last op of command ``op_index``'s statement) with
    ``change`` (Motion -> Motion) made to the motion of every op of the statement, and the failing
    ops of ``skip`` (which the dry run leaves out) left out too."""
    import dataclasses

    _, same, last = _statement(checked, op_index)
    upto = last if upto is None else upto
    ops = [dataclasses.replace(o, motion=change(o.motion)) if k in same else o
           for k, o in enumerate(checked.ops[:upto + 1])]
    return plan(dataclasses.replace(checked, ops=ops), frozenset(k for k in skip if k <= upto and k not in same))


def _trial(checked, op_index: int, skip: frozenset, change) -> bool:
    """Whether command ``op_index`` checks for speed and acceleration with ``change`` made to its
    statement (``_trial_plan``), planned to the statement's last op and to the command after it
    (not one in ``skip``): where the two join, the arm changes its speed from this command's to the
    next's (a reversal is a larger change than a stop), while a plan that ends with the statement
    stops the arm at rest there, as it does where the next command is left out later."""
    where, _, last = _statement(checked, op_index)
    after = next((k for k in range(last + 1, len(checked.ops)) if k not in skip), None)
    for upto in (last, after) if after is not None else (last,):
        p = _trial_plan(checked, op_index, skip, change, upto)
        if [d for d in _check_samples(p, sample(p, checked.robot), checked.robot)
                if d.code in ("E0405", "E0406") and span_key(d.span) == where]:
            return False
    return True


#: a linear motion too sudden whose cure in time would take it more than this many times as long is
#: told `profile quintic` first, where that cures it
LINEAR_TIME_FACTOR = 2.0
#: the alternative a linear motion's "too sudden" help names after the time
QUINTIC_ALTERNATIVE = ", or `profile quintic` (smoother starts and stops)"


def _quintic_cures(checked, op_index: int, skip: frozenset) -> bool:
    """Whether command ``op_index``, too sudden with the `linear` profile, checks with `profile
    quintic` written on it (``_trial``): a linear motion starts and stops at its full speed in one
    period, which more time only makes slower, while a smooth profile starts it from rest."""
    import dataclasses

    if not isinstance(checked.ops[op_index], _WHOLE_TIME_OPS + _OWN_TIME_OPS):
        return False
    return _trial(checked, op_index, skip, lambda m: dataclasses.replace(m, profile="quintic"))


def _segment_op(p: Plan, seg) -> O.Op | None:
    """The op segment ``seg`` of plan ``p`` moves for (None for no segment, or one past the ops)."""
    return p.ops[seg.op_index] if seg is not None and seg.op_index < len(p.ops) else None


def op_index_by_span(ops) -> dict[tuple, int]:
    """``span_key`` of each op's span -> its index: how a diagnostic finds its command."""
    return {span_key(op.span): i for i, op in enumerate(ops)}


def _op_of(by_span: dict, d: Diagnostic) -> int | None:
    """The index of the op a diagnostic is at (by its span), or None."""
    return None if d.span is None else by_span.get(span_key(d.span))


def _failed_ops(by_span: dict, diags) -> frozenset:
    """The ops an error is at."""
    return frozenset(i for d in diags if d.is_error and (i := _op_of(by_span, d)) is not None)


# -- the checks ------------------------------------------------------------------------------------
def _check_samples(p: Plan, s: Samples, robot, checked=None, skip: frozenset = frozenset()) -> list[Diagnostic]:
    """The kinematic checks of every sample. With ``checked`` (the program), a "more time" help is
    tried on the command before it is given (``_verified_time``)."""
    out: list[Diagnostic] = []
    reported: set[tuple] = set()
    prof = robot.profile

    def report(code: str, row: int, message: str, label: str, help: str | None, kind: str, also: str = ""):
        seg = p.segments[s.segment[row]]
        key = (collisions.statement_key(p, seg), kind)  # one error a statement: a repeat's runs are one
        if key in reported:
            return
        reported.add(key)
        notes = [f"during `{seg.label}`, {100 * s.share[row]:.0f}% of the way, at t = {s.t_s[row]:.2f} s"]
        notes += [also] if also else []
        notes += [f"in a task called at {c}" for c in reversed(seg.call_stack)]
        notes += O.repeat_notes(op) if (op := _segment_op(p, seg)) is not None else ()
        out.append(error(code, message, seg.span, label, notes=notes, help=help))

    # 1. reachability of Cartesian samples
    bad = np.flatnonzero(s.status != kin.IKStatus.OK)
    first_per_segment = _first_per_segment(bad, s.segment)
    for row in first_per_segment:
        reason = describe_status(prof, int(s.status[row]), float(s.excess[row]), int(s.limit_joint[row]),
                                 math.degrees(float(s.pitch_rad[row])))
        seg = p.segments[s.segment[row]]
        where = _xyz(tool_point_to_tip(s.target_mm[row:row + 1], s.pitch_rad[row], seg.tip_mm)[0])  # the pen's, drawing
        help = _pitch_help(p, s, robot, row, checked)
        report("E0401", row, "motion leaves the reachable space", f"at {100 * s.share[row]:.0f}% ({where}): {reason}",
               help, "reach")
    # a command that leaves the reachable space must change its way first (its pitch, its points):
    # its speeds and accelerations, near the edge of the reach or past it, are not told as well
    unreachable_ops = {p.segments[s.segment[row]].op_index for row in first_per_segment}
    valid = np.all(np.isfinite(s.q), axis=1)

    # 2. joint limits (joint-space moves between in-limit poses stay inside; checked all the same)
    lim = robot.joint_limits_rad
    over = (s.q < lim[:, 0] - 1e-9) | (s.q > lim[:, 1] + 1e-9)
    for row in _first_per_segment(np.flatnonzero(over.any(axis=1) & valid), s.segment):
        j = int(np.argmax(over[row]))
        report("E0403", row, f"joint {j + 1} leaves its limits", f"{math.degrees(s.q[row, j]):.1f}° at "
               f"{100 * s.share[row]:.0f}% (limits {math.degrees(lim[j, 0]):.0f}°…{math.degrees(lim[j, 1]):.0f}°)",
               "choose another pitch or elbow", "limit")

    # 3. the table: the tool, the held pen's tip and every frame above them
    z = np.full((len(s), 6), np.nan)  # base, shoulder, elbow, wrist, tool, the pen's tip (NaN: no pen beyond it)
    z[valid, :5] = kin.frame_heights(robot.geometry, s.q[valid], prof.joints[0].origin_mm[2])
    pen = sample_pens_mm(p, s)
    held = np.flatnonzero(valid & (pen > 0))
    if held.size:
        z[held, 5] = beyond_tool_mm(robot.frames(s.q[held]), pen[held])[:, 2]
    clearance = prof.limits.table_clearance_mm
    low_frames = (z[:, 2:4] < clearance - 1e-6).any(axis=1)
    low_tool = z[:, 4] < -TOOL_BELOW_TABLE_TOLERANCE_MM
    low_tip = z[:, 5] < -TOOL_BELOW_TABLE_TOLERANCE_MM  # False where NaN
    low_rows = np.flatnonzero((low_frames | low_tool | low_tip) & valid)
    # below the clearance, how far: the frames against their clearance, the tool and the pen's tip against z = 0
    depth = np.zeros(len(s))
    depth[low_rows] = np.maximum(clearance - z[low_rows, 2:4].min(axis=1),
                                 -np.fmin(z[low_rows, 4], z[low_rows, 5]))
    for first in _first_per_segment(low_rows, s.segment):
        same = low_rows[s.segment[low_rows] == s.segment[first]]
        row = int(same[np.argmax(depth[same])])  # the deepest sample of this motion
        which = ["elbow", "wrist"][int(np.argmin(z[row, 2:4]))] if low_frames[row] else \
            "pen's tip" if low_tip[row] and not low_tool[row] else "tool"
        height = z[row, {"elbow": 2, "wrist": 3, "tool": 4, "pen's tip": 5}[which]]
        tool = robot.fk(s.q[row:row + 1])[0][0]
        where = f"at ({_xyz(tool).rsplit(', ', 1)[0]})" if which == "tool" else f"the tool at ({_xyz(tool)})"
        if which == "pen's tip":
            where += f"; the pen sticks out {pen[row]:g} mm beyond it"
        report("E0404", row, "the arm would hit the table",
               f"the {which} at z {height:.1f} mm, {100 * s.share[row]:.0f}% of the way ({where})",
               _table_help(p, s, z, row, which, clearance), "table")

    # 4. speed, acceleration and branch jumps, by finite differences along the timeline; the arm
    #    is at rest before the first sample and after the last
    dt = np.diff(s.t_s)[:, None]  # one period, or a compact hold's whole length (the arm is still)
    period = prof.control_period_s
    dq = np.diff(s.q, axis=0)
    rows = np.arange(1, len(s))
    finite = np.all(np.isfinite(dq), axis=1)
    # a jump between branches: the joints turn far in a step of a Cartesian path whose target
    # barely moves (a joint move, or a motion squeezed into a few periods, is only too fast)
    target_step = np.linalg.norm(np.diff(s.target_mm, axis=0), axis=1)
    jump = finite & (np.abs(dq) > JUMP_RAD).any(axis=1) & (target_step < JUMP_TARGET_MM)  # False where NaN
    for r in _first_per_segment(rows[jump], s.segment):
        j = int(np.argmax(np.abs(dq[r - 1])))
        report("E0407", r, "the arm would jump between solutions",
               f"joint {j + 1} turns {math.degrees(abs(dq[r - 1, j])):.0f}° in one step at {100 * s.share[r]:.0f}%",
               _jump_help(p, s, robot, r, j, float(dq[r - 1, j])), "jump")
    speed = np.abs(dq) / dt
    vmax = prof.limits.max_speed_rad_s
    # Too fast and too sudden: one error per command, at its first such sample, with the time
    # that cures every motion of it (the worst one's); a command that is both gets the error whose
    # time is longer, the other in a note. A `stack` is several cube moves of one command: one
    # error for all of them, with the worst one's time.
    too_fast: dict[int, tuple] = {}  # the command's first op -> row, message, label, time, help, worst op
    sudden: dict[int, tuple] = {}
    # one statement: all its runs in a repeat, all a stack's cube moves, all the calls of a task it
    # is in (`in T` written on it is every call's: the time told is tried on them all)
    first_of: dict[tuple, int] = {}
    command_of = {i: first_of.setdefault(span_key(op.span), i) for i, op in enumerate(p.ops)}
    stacks = O.stack_moves(p.ops)

    def keep(found: dict, op_index: int, row: int, message: str, label: str, need: float, help: str):
        key = command_of.get(op_index, op_index)
        first = found.get(key)
        if first is None:
            found[key] = (row, message, label, need, help, op_index)
        elif need > first[3]:  # the first place stays; the time and its help are the worst motion's
            found[key] = first[:3] + (need, help, op_index)

    fast = finite & ~jump & (speed > vmax * (1 + 1e-6)).any(axis=1)
    for r in _first_per_segment(rows[fast], s.segment):
        seg_rows = np.flatnonzero(s.segment[1:] == s.segment[r]) if s.segment[r] >= 0 else np.array([r - 1])
        peak = float(np.nanmax(speed[seg_rows])) if seg_rows.size else float(speed[r - 1].max())
        j = int(np.argmax(speed[r - 1]))
        seg = p.segments[s.segment[r]]
        if seg.op_index in unreachable_ops:
            continue
        need = _time_needed(p, seg, peak / vmax)
        keep(too_fast, seg.op_index, r, f"too fast for joint {j + 1}", f"needs {math.degrees(peak):.0f}°/s at "
             f"{100 * s.share[r]:.0f}% (the servo manages {math.degrees(vmax):.0f}°/s)", need,
             f"slow it down: `in {need:g} s` or more")
    if len(s) > 1:
        zero = np.zeros((1, 4))
        vel = np.vstack([zero, dq / dt, zero])  # vel[k]: from sample k-1 to k (at rest before and after)
        acc = np.diff(vel, axis=0) / period  # acc[k]: the change of velocity at sample k
        near_jump = np.concatenate([[False], jump]) | np.concatenate([jump, [False]])
        amax = prof.limits.max_acceleration_rad_s2
        hard = np.all(np.isfinite(acc), axis=1) & ~near_jump & (np.abs(acc) > amax * (1 + 1e-6)).any(axis=1)
        hard_rows = np.flatnonzero(hard)
        # where two motions meet, the one moving faster there starts (or stops) abruptly: each
        # sudden sample is that motion's, and each motion is told once, at its first (grouped by
        # the rows' own segments, a motion's stop at its end was lost where its start had been
        # given to the motion before)
        j_of = np.argmax(np.abs(acc[hard_rows]), axis=1)
        nxt = np.minimum(hard_rows + 1, len(s) - 1)
        here_seg, next_seg = s.segment[hard_rows], s.segment[nxt]
        later = (hard_rows + 1 < len(s)) & ((here_seg < 0) | ((next_seg != here_seg) & (
            np.abs(vel[nxt, j_of]) > np.abs(vel[hard_rows, j_of]))))
        owner_row = np.where(later, hard_rows + 1, hard_rows)
        owner = s.segment[owner_row]
        for i in _first_per_segment(np.arange(hard_rows.size), owner):
            r, j, row = int(hard_rows[i]), int(j_of[i]), int(owner_row[i])
            seg = p.segments[s.segment[row]]
            if seg.op_index in unreachable_ops:
                continue
            op = _segment_op(p, seg)
            # a blended path is timed by the planner, whatever the profile (its own is `linear`, its
            # speeds baked in): naming one would do nothing
            timed_by_blend = getattr(getattr(op, "motion", None), "profile", seg.profile) != seg.profile
            # The time, from this motion's worst sample: a smooth profile's peak acceleration scales
            # with 1/T², a step in velocity (a linear profile's start, a blended path's, a change of
            # speed where two motions meet) with 1/T. The estimate is then tried (``_verified_time``).
            mine = hard_rows[owner == owner[i]]
            k = int(mine[np.argmax(np.abs(acc[mine]).max(axis=1))])
            junction = k + 1 < len(s) and s.segment[k + 1] != s.segment[k]
            power = 1.0 if seg.profile == "linear" or junction else 0.5
            need = _time_needed(p, seg, (float(np.abs(acc[k]).max()) / amax) ** power * TIME_HELP_MARGIN)
            more_time = f"give it more time: `in {need:g} s` or more"
            help = more_time if seg.profile == "quintic" or timed_by_blend else \
                f"{more_time}{QUINTIC_ALTERNATIVE}"
            label = (f"{math.degrees(abs(acc[r, j])):.0f}°/s² at {100 * s.share[row]:.0f}% "
                     f"(limit {math.degrees(amax):.0f}°/s²)")
            keep(sudden, seg.op_index, row, f"too sudden for joint {j + 1}", label, need, help)
    for key in sorted(set(too_fast) | set(sudden)):
        f, a = too_fast.get(key), sudden.get(key)
        both = f is not None and a is not None
        first, other = (f, a) if a is None or (f is not None and f[3] >= a[3]) else (a, f)
        row, message, label, need, help, worst = first
        pen = p.ops[worst] if worst < len(p.ops) and isinstance(p.ops[worst], (O.PickPenOp, O.ReturnPenOp)) else None
        if pen is not None:  # it takes no `in T`: its way to the holder moves as the settings say
            help = _pen_way_help(pen.motion)
        elif checked is not None and worst < len(checked.ops):
            now = sum(g.duration_s for g in p.segments if g.op_index == worst)
            tried = _verified_time(checked, worst, need, now, skip)
            # a `stack`'s `in T` is the whole of its cube moves: each has a share of it
            stack = getattr(p.ops[worst], "stack", None)
            shares = 1 if stack is None else len(stacks[stack])
            told = f"`in {math.ceil(abs(tried) * shares * 10 - 1e-9) / 10:g} s`"
            # a time that works, or (every try failed) more than the longest one tried
            longer = f"{told} or more" if tried > 0 else f"more than {told}"
            help = help.replace(f"`in {need:g} s` or more", longer)
            if first is a and help.endswith(QUINTIC_ALTERNATIVE) and (tried < 0 or tried > LINEAR_TIME_FACTOR * now) \
                    and _quintic_cures(checked, worst, skip):
                # a time that would more than double it, against a step no time takes away
                help = ("write `profile quintic` on the command: a `linear` motion starts and stops at its full speed "
                        f"within one period, which only a far slower one makes gentle enough ({longer})")
        also = f"it is also {other[1]}: {other[2]}" if both else ""
        report("E0405" if first is f else "E0406", row, message, label, help, "speed" if first is f else "accel",
               also)
    return out


def _pen_way_help(motion: O.Motion) -> str:
    """What makes the way to the pen holder (`pick pen`, `return pen`) slower or smoother: it
    takes no motion option, and moves at the settings' `profile` and `joint speed`."""
    if motion.profile != "quintic":
        return (f"`pick pen` and `return pen` take no `in`: their way to the holder moves at the settings' "
                f"`profile` ({motion.profile} here): set `profile quintic` in `settings` (smoother starts and stops)")
    return ("`pick pen` and `return pen` take no `in`: their way to the holder moves at the settings' "
            "`joint speed`: set a lower one in `settings`")


def _time_needed(p: Plan, seg, factor: float) -> float:
    """The `in T` that makes ``seg`` take ``factor`` times as long: on a command whose `in T` is
    the whole command's (a cube move, a flip, a plate turn, a line of several legs given one), its
    motions ``factor`` times as long and its grips and holds as they are (``fit_segments``); else
    the segment's own. Rounded up to 0.1 s."""
    from .planner import WHOLE_COMMAND_OPS

    op = _segment_op(p, seg)
    given = getattr(getattr(op, "motion", None), "command_s", None)
    if given is None and type(op) not in WHOLE_COMMAND_OPS:
        return math.ceil(seg.duration_s * factor * 10 - 1e-9) / 10
    mine = [g for g in p.segments if g.op_index == seg.op_index]
    moving = sum(g.duration_s for g in mine if g.space in ("joint", "cartesian"))
    fixed = sum(g.duration_s for g in mine if g.space not in ("joint", "cartesian"))
    return math.ceil((fixed + moving * factor) * 10 - 1e-9) / 10


LIMIT_WARNING_DEG = 1.0  # a joint this near its limit is warned of (W0013)


def _limit_warnings(p: Plan, s: Samples, robot, failed_ops=frozenset()) -> list[Diagnostic]:
    """W0013 for each joint that comes within ``LIMIT_WARNING_DEG`` of a limit (inside it: beyond
    is E0403), at the first command that takes it there (not one that has an error already:
    ``failed_ops``, their op indices)."""
    lim = robot.joint_limits_rad
    valid = np.all(np.isfinite(s.q), axis=1) & (s.segment >= 0)
    if failed_ops:
        op_of = np.array([seg.op_index for seg in p.segments] + [-1])
        valid &= ~np.isin(op_of[s.segment], list(failed_ops))
    if not valid.any():
        return []
    q = s.q[valid]
    rows = np.flatnonzero(valid)
    room = np.minimum(q - lim[:, 0], lim[:, 1] - q)  # (M, 4) rad, negative beyond a limit
    near = (room < math.radians(LIMIT_WARNING_DEG)) & (room >= -1e-9)
    out = []
    for j in range(4):
        hits = np.flatnonzero(near[:, j])
        if hits.size == 0:
            continue
        row = int(rows[hits[0]])
        seg = p.segments[int(s.segment[row])]
        side = 0 if q[hits[0], j] - lim[j, 0] < lim[j, 1] - q[hits[0], j] else 1
        name = robot.profile.joints[j].name
        out.append(warning("W0013", f"joint {j + 1} ({name}) at its limit", seg.span,
                           f"{math.degrees(float(room[hits, j].min())):.1f}° from its limit of "
                           f"{math.degrees(lim[j, side]):.1f}° at {100 * s.share[row]:.0f}%",
                           help=f"a joint at its limit has no room for the end-of-move correction or for the arm's "
                                f"play; keep {LIMIT_WARNING_DEG:g}° or more away: another pitch, elbow or target",
                           notes=(f"during `{seg.label}`, at t = {s.t_s[row]:.2f} s",)))
    return out


def _table_help(p: Plan, s: Samples, z: np.ndarray, row: int, which: str, clearance_mm: float) -> str:
    """What to do about the ``which`` ("tool", "elbow", "wrist") of the motion of ``row`` below the
    table (``z``: the frames' heights, mm, per sample). A tool whose motion ends below the table
    needs its target raised (no pitch or elbow helps); a `down` is told how far it can go. The held
    pen's tip ("pen's tip") is told as the tool is, for the tool point above it."""
    if which == "pen's tip":
        rows = np.flatnonzero((s.segment == s.segment[row]) & np.isfinite(z[:, 5]))
        end_z = float(z[rows[-1], 5]) if rows.size else float(z[row, 5])
        if end_z < -TOOL_BELOW_TABLE_TOLERANCE_MM:
            return (f"raise the target {math.ceil(-end_z - 1e-9):.0f} mm or more: the held pen's tip, beyond the tool "
                    "point, goes no lower than the table, z 0")
        return "the pen's tip dips below the table between the motion's ends: raise the path, or go straight"
    if which == "tool":
        rows = np.flatnonzero((s.segment == s.segment[row]) & np.isfinite(z[:, 4]))
        end_z = float(z[rows[-1], 4]) if rows.size else float(z[row, 4])
        seg = p.segments[s.segment[row]] if s.segment[row] >= 0 else None
        op = _segment_op(p, seg)
        if end_z < -TOOL_BELOW_TABLE_TOLERANCE_MM:
            if isinstance(op, O.MoveByOp) and op.word == "down":
                room = -float(op.delta_mm[2]) + end_z  # how far above the table it starts
                reach = f": `down {math.floor(room):.0f} mm` reaches the table" if room >= 1 else ""
                return f"go down less{reach}; the tool goes no lower than the table, z 0"
            return f"raise the target (it is at z {end_z:.0f} mm): the tool goes no lower than the table, z 0"
        if isinstance(op, (O.MoveToOp, O.MoveByOp, O.HomeOp)) and seg.space == "joint":
            return ("the joint move dips below the table between its ends: go straight (`straight`), or use "
                    "another pitch or elbow")
        return "the path dips below the table between its ends: use another pitch or elbow, or raise the path"
    return f"keep the {which} above {clearance_mm:g} mm: raise the target, or use another pitch or elbow"


def _jump_help(p: Plan, s: Samples, robot, row: int, joint: int, step_rad: float) -> str:
    """What to do about a jump between IK solutions in the motion of ``row``: ``joint`` (0-based)
    turned ``step_rad`` in one step."""
    near = _over_the_base_axis(s.target_mm[s.segment == s.segment[row]])
    if near is not None:
        return (f"this path passes {_axis_words(near)}: go round it through a point to one "
                "side of the axis, or go there with a joint move (without `straight`)")
    lo, hi = np.degrees(robot.joint_limits_rad[0])
    if joint == 0 and abs(step_rad) > math.pi and hi - lo >= 359.0:
        # the base's angle wraps: the path goes round behind the robot, past the base's range
        x, y = s.target_mm[row][:2]
        op = _segment_op(p, p.segments[s.segment[row]] if s.segment[row] >= 0 else None)
        instead = ("place the plate so that the knob's circle stays off the line behind the robot (y = 0, x < 0), "
                   "or turn it by less") if isinstance(op, O.RotatePlateOp) \
            else "keep the path off the line behind the robot (y = 0, x < 0): go round in front of it"
        return (f"this path goes round behind the robot (at ({x:.0f}, {y:.0f}) mm), where the base would have to "
                f"turn past {hi:.0f}° (it turns {lo:.0f}°…{hi:.0f}°): {instead}")
    return "keep the path away from the base axis and from the reach limit, or change the elbow"


PITCH_HELP_POINTS = 48  # the samples of a motion the whole-motion pitch is searched over


def _pitch_help(p: Plan, s: Samples, robot, row: int, checked=None) -> str:
    """What to change when a Cartesian motion leaves the reachable space at ``row``: one pitch
    that reaches every point of the motion (rounded inward, so it works), named by the setting
    that governs it (`pen pitch` while drawing, `pitch` otherwise); else the pitches at the
    failing point. With ``checked``, a pen command's pitch reaches the rest of the pen's too
    (``pen.pen_scope``)."""
    seg_index = int(s.segment[row])
    seg = p.segments[seg_index]
    elbow = "up" if seg.elbow_up else "down"
    op = _segment_op(p, seg)
    setting = pitch_setting_for(op) or "`pitch` (on the command or in `settings`)"
    rows = np.flatnonzero(s.segment == seg_index)
    targets = s.target_mm
    if seg.tip_mm:  # a drawing's pen tip beyond the tool point: its points, and the kinematics that reach them
        robot, targets = robot.pen_robot, s.target_mm.copy()
        targets[rows] = tool_point_to_tip(s.target_mm[rows], s.pitch_rad[rows], seg.tip_mm)
    behind = base_direction_help(robot, targets[row])
    if behind is not None:  # no pitch helps: the base cannot face it
        return behind
    over_axis = _over_the_base_axis(targets[rows])
    if over_axis is not None:  # no pitch helps: the base would turn half a turn at once there
        return (f"this path passes {_axis_words(over_axis)}, where the base would "
                "turn 180° at once: no pitch draws it; go round it through a point to one side of the axis, or go "
                "there with a joint move (without `straight`)")
    rows = rows[np.linspace(0, rows.size - 1, min(rows.size, PITCH_HELP_POINTS)).astype(int)]
    pitches = s.pitch_rad[rows]
    turn = float(pitches[-1] - pitches[0])
    if isinstance(op, (O.MoveToOp, O.MoveByOp)) and abs(turn) > math.radians(0.5):
        # a straight move turns the tool from the pitch it starts at to its own: the pitch to name
        # is its own, with the start's as it is
        return blended_pitch_help(robot, targets[rows], (pitches - pitches[0]) / turn,
                                  math.degrees(float(pitches[0])), elbow, math.degrees(float(pitches[-1])), setting)
    points, words = targets[rows], "this motion"
    calls = run_points(p.ops, seg.op_index, span_index(p.ops)) if isinstance(op, (O.LineOp, O.ArcOp)) else None
    if calls is not None:  # a line or arc that runs more than once: one pitch on it for every run
        runs = f"{calls[1]} {runs_words(op)}"
        one = one_pitch_help(robot, np.vstack([points, calls[0]]), elbow, math.degrees(float(s.pitch_rad[row])),
                             setting, f"every point of this motion in all {runs}")
        one = one or runs_share_no_pitch_help(robot, points, elbow, "every point of this motion", runs,
                                              bool(op.repeats))
        if one is not None:
            return one
    fit = None
    if isinstance(op, (O.DrawOp, O.PickPenOp, O.ReturnPenOp)) and checked is not None:
        # one `pen pitch` takes the pen, draws and returns it: the help's must reach all of them
        scope, words = pen_scope(checked, op if isinstance(op, O.DrawOp) else None)
        points = np.vstack([points, scope])
        words = words if isinstance(op, O.DrawOp) else f"this motion and {words}"
        fit = drawing_fit_sets(checked, op) if isinstance(op, O.DrawOp) else None
    return motion_pitch_help(robot, points, targets[row], elbow, math.degrees(float(s.pitch_rad[row])),
                             setting, words, seg.span.file if seg.span else None, fit)


BASE_AXIS_MM = 10.0  # a Cartesian path this near the base's axis, across it, turns the base half a turn


def _over_the_base_axis(target_mm: np.ndarray) -> float | None:
    """How near (mm) a path of tool targets (K, 3) passes the base's axis if it goes across it
    within ``BASE_AXIS_MM`` (its heading about the axis turns by more than 120° along it); None
    otherwise."""
    xy = np.asarray(target_mm, dtype=float)[:, :2]
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if len(xy) < 2:
        return None
    near = float(np.hypot(xy[:, 0], xy[:, 1]).min())
    heading = np.unwrap(np.arctan2(xy[:, 1], xy[:, 0]))
    return near if near < BASE_AXIS_MM and float(np.ptp(heading)) > np.radians(120) else None


def _axis_words(near_mm: float) -> str:
    return "right over the base's axis" if near_mm < 0.5 else f"within {near_mm:.0f} mm of the base's axis"


def _first_per_segment(rows: np.ndarray, segment: np.ndarray) -> list[int]:
    """The first row of each segment among ``rows`` (a handful: one per failing segment)."""
    if rows.size == 0:
        return []
    segs = segment[rows]
    keep = np.ones(rows.size, dtype=bool)
    keep[1:] = segs[1:] != segs[:-1]
    return [int(r) for r in rows[keep] if segment[r] >= 0]


def _xyz(p) -> str:
    p = np.round(np.asarray(p, dtype=float).ravel()) + 0.0  # + 0.0: never "-0"
    return f"{p[0]:.0f}, {p[1]:.0f}, {p[2]:.0f}"


# -- reporting -------------------------------------------------------------------------------------
def summary(checked) -> str:
    """': 12 motions, 34.2 s, 3,421 samples; margin to the joint limits at the closest: j1 40°, ...'
    for the ok line: how many degrees each joint stays inside its limits, at its closest to one."""
    d = dry_run(checked)
    s = d.samples
    if not d.ok or len(s) < 2:
        return ""
    lim = checked.robot.joint_limits_rad
    margin = np.minimum(s.q - lim[:, 0], lim[:, 1] - s.q).min(axis=0)
    closest = ", ".join(f"j{i + 1} {math.degrees(m):.0f}°" for i, m in enumerate(margin))
    motions = sum(1 for seg in d.plan.segments if seg.space != "hold")
    return (f" — {counted(motions, 'motion')}, {s.t_s[-1]:.1f} s, {counted(len(s), 'sample')}; "
            f"margin to the joint limits at the closest: {closest}")


def explain(checked) -> list[str]:
    """Per source line: what the planner chose (strategy, heights, durations)."""
    d = dry_run(checked)
    lines = []
    prof = checked.robot.profile
    if any(prof.servo.backlash_rad):
        from armscript.robot import backlash

        lead = ", ".join(f"{j.name} {p / 2:.1f}" for j, p in zip(prof.joints, backlash.play_ticks(prof)))
        turns = "/".join(str(int(n)) for n in backlash.take_up_samples(prof))
        lines.append(f"     = backlash (the profile's servo.backlash_deg): each motor leads its link by half the "
                     f"play in its direction of motion ({lead} ticks), changing sides across a turn over "
                     f"{turns} periods")
    src = checked.source
    durations: dict[int, float] = {}
    for seg in d.plan.segments:
        durations[seg.op_index] = durations.get(seg.op_index, 0.0) + seg.duration_s
    stacks = O.stack_moves(checked.ops)
    for i, op in enumerate(checked.ops):
        text = src.line_text(op.span.line).strip() if src else ""
        which = ""
        if getattr(op, "stack", None) is not None and len(stacks[op.stack]) > 1:
            which += f" (cube {stacks[op.stack].index(i) + 1} of {len(stacks[op.stack])})"
        if op.call_stack:  # a task's line: which call of it
            which += f" (called at line {op.call_stack[0].line})"
        if op.repeats:  # a repeat's line: which run of it
            which += " (" + ", ".join(f"repetition {k} of {n}" for _, k, n in op.repeats) + ")"
        lines.append(f"{op.span.line:>4} | {text}{which}   [{durations.get(i, 0.0):.2f} s]")
        for e in d.plan.explain.get(i, []):
            lines.append(f"     = {e}")
    return lines
