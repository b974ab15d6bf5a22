"""``plan(checked) -> Plan``: ops to motion segments, tracking the world as it goes.

Every segment keeps the span of the source line it came from. Joint-space segments interpolate
joint angles; Cartesian segments carry a path ``s -> (points, pitch)`` that the sampler solves by
IK at every sample. Durations are whole control periods, so segments meet on the timeline's grid.

The work is split by task domain over one shared core (``core.PlanContext``: the world state and
the segment builders): ``moves`` (move, home, grip, wait), ``cubes`` (moving and flipping cubes),
``pen`` (the pen and its strokes) and ``plate`` (the turntable). ``HANDLERS`` maps each op type
to the function that plans it.
"""

from __future__ import annotations

from ...language import ops as O
from . import cubes, moves, pen, plate
from .core import MAX_MOTION_S, Plan, PlanContext, PlanError, Segment
from .plate import object_alignment

HANDLERS = {
    O.MoveToOp: moves.move_to,
    O.MoveByOp: moves.move_by,
    O.HomeOp: moves.home,
    O.GripOp: moves.grip_op,
    O.WaitOp: moves.wait,
    O.MoveCubeOp: cubes.move_cube,
    O.FlipCubeOp: cubes.flip_cube,
    O.PickPenOp: pen.pick_pen,
    O.ReturnPenOp: pen.return_pen,
    O.DrawOp: pen.draw,
    O.LineOp: pen.line,
    O.ArcOp: pen.arc,
    O.RotatePlateOp: plate.rotate_plate,
}


#: What a command changes in the world, made for one whose motion cannot be planned (or that the dry
#: run leaves out): the checker's world, and so the later ops (which cube of a stack they take), has it
WORLD_CHANGES = {O.MoveCubeOp: cubes.cube_moved, O.RotatePlateOp: plate.plate_turned, O.PickPenOp: pen.pen_taken,
                 O.ReturnPenOp: pen.pen_returned}


#: Commands whose `in T` is fitted here, over all their segments (lines and arcs fit their strokes
#: themselves, without the travel to their start): what the help calls them.
WHOLE_COMMAND_OPS = {O.MoveCubeOp: "cube move", O.FlipCubeOp: "flip", O.RotatePlateOp: "turn of the plate"}

#: The longest program, waits included: a week (an arm is not left holding a pose longer unattended).
MAX_PROGRAM_S = 7 * 24 * 3600.0


def plan(checked, skip: frozenset = frozenset()) -> Plan:
    """Plan every op of a checked program; an op that cannot be planned leaves its diagnostic in
    ``Plan.diagnostics`` and planning goes on with the next, from the pose before it (one mistake,
    one error). Ops in ``skip`` (indices: ones the dry run found failing) are planned for their
    diagnostics and world changes, but leave no segments and the arm where it was. Planning stops
    at the op that takes the program's motion past ``MAX_MOTION_S``, or the whole program past
    ``MAX_PROGRAM_S`` (E0309), dropping that op's segments."""
    ctx = PlanContext(checked)
    total = moving = 0.0
    consumed = -1  # the last op planned with an earlier one (moves blended into each other)
    stacks = O.stack_moves(checked.ops)
    for i, op in enumerate(checked.ops):
        if i <= consumed:
            continue
        ctx.op_index, ctx.op = i, op
        ctx.touching = frozenset()
        ctx.pitch_scope_mm = None
        before = len(ctx.out.segments)
        pose, world = ctx.pose(), ctx.world_state()
        try:
            end = moves.chain_end(checked.ops, i, skip)
            if end is not None and moves.blended_chain(ctx, checked.ops, i, end):
                consumed = end
                ctx.op_index, ctx.op = i, op
            else:
                end = i
                ctx.op_index, ctx.op = i, op  # a chain that could not be blended may have left another
                HANDLERS[type(op)](ctx, op)
            why = moves.unused_blend(checked.ops, end)
            if why is not None:  # given once at its move (``PlanContext.warn``), in a loop too
                ctx.op_index, ctx.op = end, checked.ops[end]
                kind = ("a straight move with the same speed, pitch and elbow" if moves.is_straight_move(checked.ops[end])
                        else "a joint move (`move to`, `move by`) or `home`")
                ctx.warn("W0014", "this blend has nothing to blend into", f"`blend` here, but {why}",
                         help=f"the tool stops here as without it; follow it with {kind}, or drop `blend`")
                ctx.op_index, ctx.op = i, op
            whole = getattr(getattr(op, "motion", None), "command_s", None)
            if whole is not None and type(op) in WHOLE_COMMAND_OPS:
                stack = getattr(op, "stack", None)  # `in T` on a stack: this cube move's share of it
                shares = 1 if stack is None else len(stacks[stack])
                ctx.fit_segments(before, whole, WHOLE_COMMAND_OPS[type(op)], shares)
            failed = i in skip
        except PlanError:
            failed = True
        if failed:  # the next op starts where this one started, in the world it leaves
            del ctx.out.segments[before:]
            ctx.restore_pose(pose)
            ctx.restore_world(world)
            if type(op) in WORLD_CHANGES:
                WORLD_CHANGES[type(op)](ctx, op)
        added = ctx.out.segments[before:]
        total += sum(s.duration_s for s in added)
        moving += sum(s.duration_s for s in added if not s.still)
        if moving > MAX_MOTION_S or total > MAX_PROGRAM_S:
            del ctx.out.segments[before:]
            if moving > MAX_MOTION_S:
                why = f"this takes its motion past {MAX_MOTION_S / 3600:g} hours (waits not counted)"
                help_ = ("every control period of a motion is planned and checked before the arm moves; split "
                         "the program into shorter ones")
            else:
                why = f"this takes it past {MAX_PROGRAM_S / 86400:g} days"
                help_ = "split the program into shorter ones, or wait less"
            try:
                ctx.fail("E0309", "the program lasts too long", why, help=help_)
            except PlanError:
                pass
            break
    return ctx.out


__all__ = ["HANDLERS", "MAX_MOTION_S", "MAX_PROGRAM_S", "Plan", "PlanContext", "PlanError", "Segment", "object_alignment", "plan"]
