"""The pen and the plate: ``pick pen``, ``return pen``, ``draw`` with its strokes, ``line``, ``arc``
and ``rotate_plate``; strokes on paper are put at the paper's height.
"""

from __future__ import annotations

import math

import numpy as np

from .. import ast
from .. import ops as O
from .core import Abort, Checker
from .cubes import require_free_gripper


def pick_pen(ck: Checker, s):
    if ck.pen_holder is None:
        if "pen holder" in ck.scene_decls:  # declared, with an error of its own: the pen is taken as held
            ck.pen_held_since = s.span
            raise Abort
        ck.err("E0306", "there is no pen holder", s.span, "nothing to pick",
               help="declare it: `pen holder at (x, y, z)`")
        raise Abort
    if ck.pen_held_since is not None:
        ck.err("E0304", "the pen is already held", s.span, "picked again",
               related=((ck.pen_held_since, "picked up here"),),
               help="remove this `pick pen`, or `return pen` before it")
        raise Abort
    ck.settings_used.add("grips")
    ck.settings_used.add("pen")  # `pen pitch` takes it (and returns it)
    ck.command(O.PickPenOp(s.span, ck.call_stack, ck.motion(()), ck.settings["grip force"], ck.settings["pen pitch"]))
    ck.pen_held_since = s.span


def return_pen(ck: Checker, s):
    if ck.pen_held_since is None:
        ck.err("E0302", "the pen is not held", s.span, "nothing to return", help="`pick pen` first")
        raise Abort
    ck.command(O.ReturnPenOp(s.span, ck.call_stack, ck.motion(()), ck.settings["pen pitch"]))
    ck.pen_held_since = None


def draw(ck: Checker, s):
    if ck.paper_z is None:
        if "paper" in ck.scene_decls:  # declared, with an error of its own
            raise Abort
        ck.err("E0307", "there is no paper", s.span, "drawing on nothing", help="declare it: `paper at z 15 mm`")
        raise Abort
    if ck.pen_held_since is None:
        ck.err("E0302", "drawing without holding the pen", s.span, "the pen is not held",
               help="`pick pen` before drawing")
        raise Abort
    ck.settings_used.add("draw")
    strokes = []
    if ck.drawing is not None:  # a task that draws, called inside a drawing
        ck.err("E0108", "`draw` cannot go inside `draw`", s.span, "a drawing in a drawing",
               help="call the task's strokes without their own `draw`, or call the task outside the drawing")
        raise Abort
    ck.drawing = strokes  # its lines and arcs, also those of the tasks and repeats inside it
    errors_before = ck.error_count()
    try:
        ck.block(s.body)
    finally:
        ck.drawing = None
    if not strokes:
        if ck.error_count() == errors_before:  # (not when its strokes had errors of their own)
            ck.warn("W0018", "the drawing draws nothing", s.span, "no line or arc",
                    help="add strokes (`line ... -> ...`, `arc ...`), or remove the drawing")
        return
    pen_motion = O.Motion(ck.settings["pen pitch"], False, ck.settings["elbow"] == "up", None,
                          ck.settings["speed"], None, ck.settings["profile"], ck.settings["ramp"] / 100, True)
    ck.command(O.DrawOp(s.span, ck.call_stack, tuple(strokes), ck.settings["pen lift"],
                        ck.settings["pen speed"], pen_motion))


def line(ck: Checker, s):
    """A line or an arc: a stroke of the drawing being checked (``Checker.drawing``), or a motion
    in the air."""
    if ck.drawing is not None:
        ck.drawing.append(_stroke(ck, s, on_paper=True))
    else:
        ck.command(_stroke(ck, s, on_paper=False))


arc = line


def rotate_plate(ck: Checker, s):
    if ck.plate is None:
        if "plate" in ck.scene_decls:  # declared, with an error of its own
            raise Abort
        ck.err("E0305", "there is no plate", s.span, "nothing to turn",
               help="declare it: `plate center (x, y, z) radius R knob height H`")
        raise Abort
    require_free_gripper(ck, s, "turn the plate")
    ck.settings_used.add("cubes")
    motion = ck.motion(s.options, kind="cartesian", whole_command=True)
    ck.unused_options(s.options, PLATE_CHOOSES, "on `rotate_plate`")
    if motion.joint_speed_rad_s is not None:
        at = next(o.span for o in s.options if o.kind == "at")
        ck.warn("W0015", "a joint speed does nothing on `rotate_plate`", at, "not used",
                help="the knob is dragged at a tool speed: give it in mm/s (`at 30 mm/s`)")
    if s.mode == "face":
        point = ck.point(s.value, size=None)
        plate = ck.plate
        off_mm = float(np.linalg.norm(point[:2] - plate.center_mm[:2]))
        if off_mm > plate.radius_mm + 1e-9:
            ck.err("E0315", "the point to face is not on the plate", s.value.span,
                   f"{off_mm:.0f} mm from the plate's centre; its radius is {plate.radius_mm:g} mm",
                   related=((plate.span, "the plate is declared here"),),
                   help=f"give the point of the object on the plate: within {plate.radius_mm:g} mm of "
                        f"({plate.center_mm[0]:g}, {plate.center_mm[1]:g})")
            raise Abort
        op = O.RotatePlateOp(s.span, ck.call_stack, "face", 0.0, point, motion, ck.settings["clearance"],
                             ck.settings["grip force"])
    else:
        angle = ck.scalar(s.value, "angle")
        if s.mode == "by" and angle == 0:
            ck.warn("W0010", "turns the plate by 0°", s.value.span, "does nothing",
                    help="drop it, or turn by the angle you mean")
        elif s.mode == "by" and abs(math.remainder(angle, 2 * math.pi)) < 1e-9:
            ck.warn("W0010", f"turns the plate by {math.degrees(angle):g}°: it ends as it was", s.value.span,
                    "whole turns", help="a whole turn brings everything on the plate back where it was (the "
                                        "arm drags the knob all the way round for it); drop it, or turn by the "
                                        "angle you mean")
        op = O.RotatePlateOp(s.span, ck.call_stack, s.mode, angle, None, motion,
                             ck.settings["clearance"], ck.settings["grip force"])
    ck.command(op)


PLATE_CHOOSES = {  # a plate turn's options that its planner sets itself
    "pitch": "the planner chooses the pitch that keeps the gripper clear of the plate",
    "elbow": "the knob is dragged elbow up",
    "straight": "the drags are straight already, and the moves between them joint moves",
    "profile": "each drag starts and ends smoothly (quintic)",
}
DRAWING_OWNS = {  # a stroke's options that a drawing sets once for all its strokes: what to set instead
    "pitch": "a drawing has one pitch for all its strokes, pen up and down: set `pen pitch` in `settings` "
             "before it",
    "elbow": "a drawing has one elbow for all its strokes: set `elbow` in `settings` before it",
}


def _stroke(ck: Checker, s, on_paper: bool):
    z = ck.paper_z if on_paper else None
    if on_paper:
        ck.unused_options(s.options, DRAWING_OWNS, "on a stroke of a drawing", "the drawing's is used")
    if isinstance(s, ast.Line):
        pts = [ck.point(p, size=2 if on_paper else 3, stroke=True) for p in s.points]
        pts = np.array(pts)
        if on_paper:
            pts[:, 2] = z
        ck.settings_used.add("lines")
        if len(pts) < 2:
            ck.err("E0214", "a line needs two points", s.span, "one point" + (", closed on itself" if s.closed else ""),
                   help="give the line another point: `line a -> b`")
            raise Abort
        if np.abs(pts - pts[0]).max() < 1e-9:  # a line of one place: it draws nothing and goes nowhere
            where = ", ".join(f"{v:g}" for v in pts[0][:2 if on_paper else 3])
            ck.err("E0214", "a line needs two different points", s.span, f"every point is ({where})",
                   help="give the line a point elsewhere; to go there, `move to` it")
            raise Abort
        return O.LineOp(s.span, ck.call_stack, pts, s.closed, on_paper,
                        ck.motion(s.options, straight_default=True, kind="cartesian", whole_command=True, blends=True))
    center = ck.point(s.center, size=2 if on_paper else 3, stroke=True)
    if on_paper:
        center[2] = z
    radius = ck.scalar(s.radius, "length", positive=True, allow_zero=False, what="the arc's radius")
    start, end = ck.scalar(s.start, "angle"), ck.scalar(s.end, "angle")
    if start == end:
        ck.err("E0214", "an arc needs two different angles", s.span, "from and to are the same",
               help="a whole circle is `from 0 deg to 360 deg`")
        raise Abort
    return O.ArcOp(s.span, ck.call_stack, center, radius, start, end, on_paper,
                   ck.motion(s.options, straight_default=True, kind="cartesian", whole_command=True))
