"""Moving the tool: ``move to``, ``move by``, ``home``, ``grip`` and ``wait``.

A move is a joint move (the default) or a straight line of the tool (``straight``); the pitch is
the one asked for or, with ``pitch auto``, the reachable one nearest the setting (rad inside).
"""

from __future__ import annotations

import math

import numpy as np

from armscript.robot import kinematics as kin

from armscript.robot.model import fmt_deg

from ...language import ops as O
from ...language.source import span_key
from .core import VERTICAL, PlanContext, fmt_point


def move_to(ctx: PlanContext, op: O.MoveToOp, settle: bool = True):
    _move_to(ctx, op.target_mm, op.motion, "move", settle)


def move_by(ctx: PlanContext, op: O.MoveByOp, settle: bool = True):
    here, _ = ctx.tool()
    # where each run of the statement goes, for a help that names one pitch for all (``runs``)
    ctx.run_starts.setdefault(span_key(op.span), {})[ctx.op_index] = here
    _move_to(ctx, here + op.delta_mm, op.motion, op.word, settle)


def _target_words(what: str) -> str:
    """How an error names a move's target: 'the move target', 'the `move by` target'."""
    return "the move target" if what == "move" else f"the `{what}` target"


def _move_to(ctx: PlanContext, target, motion: O.Motion, what: str, settle: bool = True) -> None:
    pitch = ctx.target_pitch(motion)
    preferred = motion.preferred_pitch_rad(VERTICAL)
    if motion.straight:
        if pitch is None:
            _, pitch0 = ctx.tool()
            q = ctx.solve(target, None, motion.elbow_up, _target_words(what), preferred=pitch0)
            pitch = float(kin.forward(ctx.robot.geometry, q[None, :])[1][0])
        ctx.straight(target, pitch, motion, f"straight {what}", settle=True, what=_target_words(what))
        ctx.explain(f"straight line to ({fmt_point(target)}) at pitch {fmt_deg(math.degrees(pitch))}")
    else:
        q = ctx.solve(target, pitch, motion.elbow_up, _target_words(what), preferred=preferred)
        ctx.joint_move(q, motion, f"joint {what}", settle=settle)
        reached_pitch = float(kin.forward(ctx.robot.geometry, q[None, :])[1][0])
        ctx.explain(f"joint move to ({fmt_point(target)}) at pitch {fmt_deg(math.degrees(reached_pitch))}, "
                    f"elbow {'up' if motion.elbow_up else 'down'}")


def home(ctx: PlanContext, op: O.HomeOp, settle: bool = True):
    ctx.joint_move(np.array(ctx.profile.home_rad), op.motion, "home", settle=settle)
    ctx.explain("joint move to the home pose")


def grip_op(ctx: PlanContext, op: O.GripOp):
    g = ctx.profile.gripper
    opening = {"open": g.opening_mm[1], "close": g.opening_mm[0]}.get(op.mode, op.opening_mm)
    ctx.current_force = op.force_percent
    ctx.grip(opening, op.force_percent, f"grip {op.mode}")
    ctx.explain(f"gripper to {opening:.0f} mm at {op.force_percent:.0f} % force")


def wait(ctx: PlanContext, op: O.WaitOp):
    ctx.hold(op.seconds, "wait")
    ctx.explain(f"hold for {op.seconds:g} s")


# -- straight moves blended into each other -----------------------------------------------------------
def is_straight_move(op) -> bool:
    return isinstance(op, (O.MoveToOp, O.MoveByOp)) and op.motion.straight


def _same_motion(a: O.Motion, b: O.Motion) -> bool:
    """Whether two straight moves can be one blended path: one elbow, one speed, no `in T`, and
    one pitch (each keeps the tool's, or both ask the same)."""
    return motion_difference(a, b) is None


def motion_difference(a: O.Motion, b: O.Motion) -> str | None:
    """What keeps straight move ``b`` from continuing the blended path of ``a``, as a warning says
    it ("the next straight move has another pitch (-90°; this one 0°)"), or None when nothing does."""
    def pitch(m: O.Motion) -> str:
        return "auto" if m.pitch_auto else "the tool's" if m.keep_pitch else fmt_deg(math.degrees(m.pitch_rad))

    if a.pitch_auto or b.pitch_auto:
        return "`pitch auto` chooses each move's pitch on its own (give both one `pitch`)"
    if not (b.keep_pitch or (not a.keep_pitch and a.pitch_rad == b.pitch_rad)):
        return f"the next straight move has another pitch ({pitch(b)}; this one {pitch(a)})"
    if a.elbow_up != b.elbow_up:
        return "the next straight move has the other elbow"
    if a.duration_s is not None or a.command_s is not None:
        return "it has its own time (`in T`): a blended path is timed by its speed"
    if b.duration_s is not None or b.command_s is not None:
        return "the next straight move has its own time (`in T`): a blended path is timed by its speed"
    if a.speed_mm_s != b.speed_mm_s:
        def speed(m):
            return f"{m.speed_mm_s:g} mm/s" if m.speed_mm_s is not None else "a joint speed"
        return f"the next straight move has another speed ({speed(b)}; this one {speed(a)})"
    return None


def chain_end(ops, i: int, skip=frozenset()) -> int | None:
    """The last op of the moves from op ``i`` on that blend into each other (each but the last has
    `blend R` above 0): straight moves into straight moves of the same motion, joint moves into
    joint moves. None when op ``i`` starts no such chain."""
    from .joint_blend import is_joint_move

    first = ops[i]
    straight = is_straight_move(first)
    if i in skip or not (straight or is_joint_move(first)) or not (first.motion.blend_mm or 0.0) > 0:
        return None
    if straight and first.motion.speed_mm_s is None:  # a blended path is timed by a tool speed
        return None
    j = i
    while j + 1 < len(ops) and (ops[j].motion.blend_mm or 0.0) > 0:
        nxt = ops[j + 1]
        joins = (is_straight_move(nxt) and _same_motion(first.motion, nxt.motion)) if straight else is_joint_move(nxt)
        if j + 1 in skip or not joins:
            break
        j += 1
    return j if j > i else None


def unused_blend(ops, k: int) -> str | None:
    """Why move ``k``'s `blend` has nothing to blend into (the last move of its chain with a blend
    above 0), or None when it has none or blends."""
    from .joint_blend import is_joint_move

    op = ops[k]
    if not (is_straight_move(op) or is_joint_move(op)) or not (op.motion.blend_mm or 0.0) > 0:
        return None
    nxt = ops[k + 1] if k + 1 < len(ops) else None
    if nxt is None:
        return "it is the last command"
    if is_straight_move(op):
        if op.motion.duration_s is not None or op.motion.command_s is not None:
            return "it has its own time (`in T`): a blended path is timed by its speed"
        if op.motion.speed_mm_s is None:
            return "it moves at a joint speed (a blend is timed by a tool speed: give `at` in mm/s)"
        if not is_straight_move(nxt):
            return "the next command is not a straight move"
        return motion_difference(op.motion, nxt.motion)
    return None if is_joint_move(nxt) else "the next command is not a joint move or `home`"


def blended_chain(ctx: PlanContext, ops, i: int, j: int) -> bool:
    """Plan the chain ``i``..``j`` (``chain_end``) blended; False, having planned nothing, when it
    cannot be (each move is then planned on its own)."""
    if is_straight_move(ops[i]):
        return blended_moves(ctx, ops, i, j)
    from .joint_blend import blended_joint_moves

    def plan_move(c, op, settle):
        if isinstance(op, O.HomeOp):
            home(c, op, settle)
        else:
            (move_to if isinstance(op, O.MoveToOp) else move_by)(c, op, settle)

    return blended_joint_moves(ctx, ops, i, j, plan_move)


def blended_moves(ctx: PlanContext, ops, i: int, j: int) -> bool:
    """Plan straight moves ``i``..``j`` as one path whose corners (each move's target but the
    last) are blended by each move's `blend`: one segment per move, cut at the period nearest the
    middle of each corner, the tool settling only at the end. Returns False, having planned
    nothing, when they cannot be (a target out of reach, a move of no length): each is then
    planned on its own, and reports its own errors."""
    from .core import PlanError

    here, pitch0 = ctx.tool()
    motion = ops[i].motion
    pitch = pitch0 if motion.keep_pitch else motion.pitch_rad
    targets, p = [], here
    for k, op in enumerate(ops[i:j + 1], start=i):
        if isinstance(op, O.MoveByOp):  # where each run of it starts, as ``move_by`` records it (``runs``)
            ctx.run_starts.setdefault(span_key(op.span), {})[k] = np.asarray(p, dtype=float)
        p = op.target_mm if isinstance(op, O.MoveToOp) else p + op.delta_mm
        targets.append(np.asarray(p, dtype=float))
    pts = np.vstack([here[None, :]] + [t[None, :] for t in targets])
    if (np.linalg.norm(np.diff(pts, axis=0), axis=1) < 1e-6).any():
        return False
    blends = [op.motion.blend_mm for op in ops[i:j]]
    b = ctx.blended_path(pts, blends, motion.speed_mm_s, pitch, motion.elbow_up, cuts=range(1, j - i + 1))
    if len(b.parts) != j - i + 1:
        return False
    mark = ctx.mark()
    notes = []
    for n in range(j - i + 1):
        note = f"straight line to ({fmt_point(targets[n])})"
        corner = b.corners[n] if n < j - i else None
        if corner is not None:
            if corner.used_mm > 0:
                note += f", blended {corner.used_mm:.2g} mm into the next at {b.corner_speed_mm_s[n]:.0f} mm/s"
            elif corner.turn_deg < 1e-3:  # the next goes straight on: nothing to round, no stop
                note += f", straight on into the next at {b.corner_speed_mm_s[n]:.0f} mm/s"
            else:
                note += f" (it turns back {corner.turn_deg:.0f}°: a stop)"
        if n == j - i and b.joints_note:
            note += "; " + b.joints_note
        notes.append(note)
    try:  # each segment (and diagnostic, and explanation) at its own move
        ctx.blended_segments(b, ops[i:j + 1], pitch, motion, "straight move", op_indices=range(i, j + 1),
                             settle_last=True, notes=notes)
    except PlanError:
        ctx.undo(mark, range(i, j + 1))
        return False
    return True
