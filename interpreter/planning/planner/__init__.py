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


def plan(checked) -> Plan:
    """Plan every op of a checked program; an op that cannot be planned leaves its diagnostic in
    ``Plan.diagnostics`` and planning goes on with the next."""
    ctx = PlanContext(checked)
    for i, op in enumerate(checked.ops):
        ctx.op_index, ctx.op = i, op
        try:
            HANDLERS[type(op)](ctx, op)
        except PlanError:
            pass
    return ctx.out


__all__ = ["HANDLERS", "Plan", "PlanContext", "PlanError", "Segment", "object_alignment", "plan"]
