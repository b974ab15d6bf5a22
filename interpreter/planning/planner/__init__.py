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
from .core import Plan, PlanContext, PlanError, Segment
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


#: The longest program armscript plans: every control period of it becomes a sample and a timeline
#: row (about 150 bytes each while checking), so two hours is about 110 MB. A longer program is
#: refused at the command that crosses it, before anything is sampled.
MAX_PROGRAM_S = 2 * 3600.0


def plan(checked) -> Plan:
    """Plan every op of a checked program; an op that cannot be planned leaves its diagnostic in
    ``Plan.diagnostics`` and planning goes on with the next. Planning stops at the op that takes
    the program past ``MAX_PROGRAM_S`` (E0309), dropping that op's segments."""
    ctx = PlanContext(checked)
    total = 0.0
    for i, op in enumerate(checked.ops):
        ctx.op_index, ctx.op = i, op
        ctx.touching = frozenset()
        before = len(ctx.out.segments)
        try:
            HANDLERS[type(op)](ctx, op)
        except PlanError:
            pass
        total += sum(s.duration_s for s in ctx.out.segments[before:])
        if total > MAX_PROGRAM_S:
            del ctx.out.segments[before:]
            try:
                ctx.fail("E0309", "the program lasts too long", f"this takes it past {MAX_PROGRAM_S / 3600:g} hours",
                         help="every control period of a program is planned and checked before the arm moves; "
                              "split it into shorter programs, or wait less")
            except PlanError:
                pass
            break
    return ctx.out


__all__ = ["HANDLERS", "MAX_PROGRAM_S", "Plan", "PlanContext", "PlanError", "Segment", "object_alignment", "plan"]
