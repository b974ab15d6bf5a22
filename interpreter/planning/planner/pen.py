"""The pen: taking and returning it, drawing strokes (lines and arcs) on the paper (report §3).

A drawing lifts the pen only between strokes that do not join; each pen-down is a slow straight
ramp. Arcs are sampled at constant spacing with a trapezoid's short ramps, and on paper their
points are pushed across the base-centre line against the base's play (report §3.3).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math

import numpy as np

from armscript.robot.kinematics import nearest_in_intervals
from armscript.robot.model import common_intervals, fmt_deg, format_intervals_deg, inner_intervals, nearest_pitch_deg

from ...language import ops as O
from ...wording import counted
from .. import collisions
from ..reach_help import reach_command
from .avoid import clear_joint_move
from .core import AUTO_PITCH_ROOM_DEG, HORIZONTAL, SQUEEZE_MM, VERTICAL, PlanContext, fmt_point

PEN_WIDTH_MM = collisions.PEN_WIDTH_MM  # the pen's barrel, where the fingers hold it
PEN_CLEARANCE_MM = 40.0  # the pen comes out of (and goes into) its holder along this much of its length,
PEN_TIP_OUT_MM = 15.0  # or its tip's length beyond the tool point and this much more (a longer pen)
PEN_HANDLING_MM_S = 30.0  # the speed of taking and returning the pen
ARC_RAMP_MM = 5.0  # an arc speeds up and slows down over this much of its length at each end
COMPENSATION_RAMP_MM = 10.0  # where an arc joins another stroke, its base-play push fades over this much
JOIN_MM = 0.5  # a stroke starting this near the last one's end continues it (the pen stays down)
PEN_BLEND_MM = 2.0  # a pen stroke's corners are rounded from this far away unless it says `blend`


def pick_pen(ctx: PlanContext, op: O.PickPenOp):
    ctx.touching = frozenset()  # on the way to it the holder is an obstacle like any other
    holder, above = holder_way_mm(ctx.checked)
    pitch = pen_pitch_rad(ctx.checked.ops, op)
    g = ctx.profile.gripper
    if op.force_percent is not None:
        ctx.current_force = op.force_percent  # the pen is held with the `grip force` setting
    ctx.grip(g.opening_mm[1], ctx.force(), "open for the pen")
    ctx.pitch_scope_mm, ctx.pitch_scope_words = pen_scope(ctx.checked)  # one `pen pitch` for all
    clear_joint_move(ctx, ctx.solve(above, pitch, True, "above the pen holder"), op.motion, "above the pen")
    ctx.touching = frozenset({("holder",)})  # from here the fingers go round the pen in it
    ctx.straight(holder, pitch, _pen_motion(ctx, PEN_HANDLING_MM_S), "down to the pen", settle=True,
                 what="the pen in its holder")
    ctx.grip(PEN_WIDTH_MM - SQUEEZE_MM, ctx.force(), "grip the pen", expect_object_mm=PEN_WIDTH_MM)
    ctx.pen_mm = ctx.profile.pen_tip_mm  # from here what sticks out of the fingers goes with them
    ctx.straight(above, pitch, _pen_motion(ctx, PEN_HANDLING_MM_S), "lift the pen out")
    ctx.explain(f"pen taken from ({fmt_point(holder)}) at pitch {fmt_deg(math.degrees(pitch))}")


def holder_way_mm(checked) -> list[np.ndarray]:
    """[the pen's grip point in its holder, the point above it the pen is taken out to and brought
    back from] (mm), or [] without a holder: PEN_CLEARANCE_MM above, or for a pen whose tip sticks
    out further (the profile's ``pen_tip_mm``), enough to take the tip out."""
    if checked.scene.pen_holder_mm is None:
        return []
    grip = np.asarray(checked.scene.pen_holder_mm, dtype=float)
    out = max(PEN_CLEARANCE_MM, checked.robot.profile.pen_tip_mm + PEN_TIP_OUT_MM)
    return [grip, grip + np.array([0.0, 0.0, out])]


def pen_scope(checked, drawing: O.DrawOp | None = None) -> tuple[np.ndarray, str]:
    """The points (K, 3) mm one `pen pitch` must reach, and how a help names them: a drawing's
    (``drawing``; its tip's points) or the pen's way into and out of its holder (a tool point's),
    and, where the pen's tip is the tool point (the two are solved alike), the other too: every
    drawing of the program and the holder. So the pitch a help names for one cures the others."""
    holder = holder_way_mm(checked)
    alike = checked.robot.profile.pen_tip_mm <= 0
    drawings = [op for op in checked.ops if isinstance(op, O.DrawOp)] if alike else []
    way = "the pen's way into and out of its holder"
    if drawing is not None:
        points = [drawing_points(drawing)] + ([drawing_points(d) for d in drawings if d is not drawing] + holder
                                              if alike else [])
        words = f"the drawing and {way}" if alike and holder else "the drawing"
    else:
        points = holder + [drawing_points(d) for d in drawings]
        words = f"{way} and every drawing" if drawings else way
    points = [np.atleast_2d(p) for p in points]
    return (np.concatenate(points) if points else np.zeros((0, 3))), words


def drawing_fit_sets(checked, drawing: O.DrawOp) -> tuple[np.ndarray, np.ndarray]:
    """(the drawing's points, the points its `pen pitch` must reach as well, which stay where they
    are: the pen's way into its holder and the other drawings, where the pen's tip is the tool
    point; ``pen_scope``): what a help moves or draws smaller to bring a drawing into one pitch's reach."""
    alike = checked.robot.profile.pen_tip_mm <= 0
    fixed = (holder_way_mm(checked) + [drawing_points(d) for d in checked.ops
                                       if isinstance(d, O.DrawOp) and d is not drawing]) if alike else []
    fixed = [np.atleast_2d(p) for p in fixed]
    return drawing_points(drawing), (np.concatenate(fixed) if fixed else np.zeros((0, 3)))


def pen_taken(ctx: PlanContext, op: O.PickPenOp) -> None:
    """The world after ``op`` when its motion cannot be planned: the pen in the closed fingers."""
    g = ctx.profile.gripper
    ctx.gripper_mm = min(max(PEN_WIDTH_MM - SQUEEZE_MM, g.opening_mm[0]), g.opening_mm[1])
    ctx.pen_mm = ctx.profile.pen_tip_mm


def pen_returned(ctx: PlanContext, op: O.ReturnPenOp) -> None:
    """The world after ``op`` when its motion cannot be planned: the pen in its holder, the fingers open."""
    ctx.gripper_mm = ctx.profile.gripper.opening_mm[1]
    ctx.pen_mm = 0.0


def return_pen(ctx: PlanContext, op: O.ReturnPenOp):
    ctx.touching = frozenset()  # on the way to it the holder is an obstacle like any other
    holder, above = holder_way_mm(ctx.checked)
    pitch = pen_pitch_rad(ctx.checked.ops, op)
    ctx.pitch_scope_mm, ctx.pitch_scope_words = pen_scope(ctx.checked)  # one `pen pitch` for all
    clear_joint_move(ctx, ctx.solve(above, pitch, True, "above the pen holder"), op.motion, "above the holder")
    ctx.touching = frozenset({("holder",)})  # from here the pen goes into it
    ctx.straight(holder, pitch, _pen_motion(ctx, PEN_HANDLING_MM_S), "pen into the holder", settle=True,
                 what="the pen holder")
    ctx.grip(ctx.profile.gripper.opening_mm[1], ctx.force(), "release the pen")
    ctx.pen_mm = 0.0
    ctx.straight(above, pitch, _pen_motion(ctx, PEN_HANDLING_MM_S), "up from the holder")
    ctx.explain(f"pen returned to ({fmt_point(holder)})")


def draw(ctx: PlanContext, op: O.DrawOp):
    """The strokes of a drawing, the pen's tip (``profile.pen_tip_mm`` beyond the tool point) on
    their points: every point of the drawing is solved for the tip (``PlanContext.kin_robot``), and
    its segments carry the tool point's path."""
    ctx.tip_mm = ctx.profile.pen_tip_mm
    try:
        _draw(ctx, op)
    finally:
        ctx.tip_mm = 0.0


def _draw(ctx: PlanContext, op: O.DrawOp):
    ctx.touching = frozenset({("paper",)})  # the pen (the gripper's parts) touches the paper, nothing else does
    pitch = op.motion.pitch_rad
    lift = np.array([0.0, 0.0, op.pen_lift_mm])
    pen = _pen_motion(ctx, op.pen_speed_mm_s)
    draw = O.Motion(pitch, False, op.motion.elbow_up, None, op.motion.speed_mm_s, None, op.motion.profile,
                    op.motion.ramp_share, True)
    down = None  # where the pen is down, if it is
    total = 0.0
    ctx.pitch_scope_mm, ctx.pitch_scope_words = pen_scope(ctx.checked, op)  # one `pen pitch` for all
    # which strokes continue the one before (the pen stays down): an arc ramps its base-play
    # compensation in and out where it joins another stroke, so the strokes meet exactly
    ends = [(_stroke_start(ctx, st), _stroke_end(st)) for st in op.strokes]
    joined = [i > 0 and float(np.linalg.norm(ends[i][0] - ends[i - 1][1])) <= JOIN_MM for i in range(len(ends))]
    # joined lines with blends run on through the corners where they meet: drawn as one path
    group = [1] * len(op.strokes)  # how many strokes, from each, are drawn together
    for i in range(len(op.strokes) - 1, -1, -1):
        if (i + 1 < len(op.strokes) and joined[i + 1] and _chains(op.strokes[i]) and _chains(op.strokes[i + 1])
                and op.strokes[i].motion.speed_mm_s == op.strokes[i + 1].motion.speed_mm_s):
            group[i] = group[i + 1] + 1
    i = 0
    while i < len(op.strokes):
        stroke = op.strokes[i]
        ramps = (joined[i], i + 1 < len(joined) and joined[i + 1])
        start = _arc_path(ctx, stroke, pitch, ramps)[1] if isinstance(stroke, O.ArcOp) else ends[i][0]
        if not joined[i] or down is None:
            if down is not None:
                ctx.straight(down + lift, pitch, pen, "pen up", what="the point above the stroke's end")
            travel = O.Motion(pitch, False, draw.elbow_up, None, None, None, "quintic", 0.25, False)
            with _at(ctx, stroke):  # the way to a stroke is the stroke's: its errors point at its line
                # pen up, from stroke to stroke, the gripper keeps its margin from the paper like
                # the rest of the arm (and as on the way back to the holder): only the pen's own
                # ups and downs and the strokes touch it
                ctx.touching = frozenset()
                clear_joint_move(ctx, ctx.solve(start + lift, pitch, draw.elbow_up, "the stroke's start"), travel,
                                 "to the next stroke")  # round a stack in the way, as other task travel
                ctx.touching = frozenset({("paper",)})
                ctx.straight(start, pitch, pen, "pen down", settle=True, what="the stroke's start")
        elif float(np.linalg.norm(ctx.tool()[0] - start)) > 1e-3:  # near enough to join: close the gap slowly
            with _at(ctx, stroke):
                ctx.straight(start, pitch, pen, "join", what="the stroke's start")
        if group[i] > 1:
            chain = list(op.strokes[i:i + group[i]])
            chain_ramps = [(joined[k], k + 1 < len(joined) and joined[k + 1]) for k in range(i, i + group[i])]
            down, length = _blended_strokes(ctx, chain, pitch, stroke_motion(draw, stroke), chain_ramps)
        else:
            down, length = _stroke(ctx, stroke, pitch, stroke_motion(draw, stroke), ramps)
        total += length
        i += group[i]
    if down is not None:
        ctx.straight(down + lift, pitch, pen, "pen up", what="the point above the stroke's end")
    tip = f", the pen's tip {ctx.tip_mm:g} mm beyond the tool point" if ctx.tip_mm else ""
    ctx.explain(f"{counted(len(op.strokes), 'stroke')}, {total:.0f} mm of ink at pitch {fmt_deg(math.degrees(pitch))}, "
                f"pen lift {op.pen_lift_mm:g} mm{tip}")


def line(ctx: PlanContext, op: O.LineOp):
    ctx.pitch_scope_mm, ctx.pitch_scope_words = stroke_points(op), "the line"
    pitch = ctx.target_pitch(op.motion)
    start = op.points_mm[0]
    preferred = op.motion.preferred_pitch_rad(VERTICAL)
    vertex_pitches, how = None, ""
    if pitch is None:  # `pitch auto`: one pitch that reaches the whole line, else one per corner
        pitch, common = auto_pitch(ctx, ctx.pitch_scope_mm, preferred, op.motion.elbow_up)
        if pitch is not None:
            how = f" (pitch auto: it reaches every point; {format_intervals_deg(common)} do)"
        else:
            vertex_pitches = _corner_pitches(ctx, op, preferred)
            pitch = vertex_pitches[0]
            how = " (pitch auto: no single pitch reaches every point, so it varies corner to corner)"
    here, _ = ctx.tool()
    if np.linalg.norm(here - start) > 0.5:
        travel = O.Motion(pitch, False, op.motion.elbow_up, None, None, None, "quintic", 0.25, False)
        ctx.joint_move(ctx.solve(start, pitch, op.motion.elbow_up, "the line's start"), travel, "to the line")
    _, length = _stroke(ctx, op, pitch, op.motion, vertex_pitches=vertex_pitches)
    at = " → ".join(f"{fmt_deg(math.degrees(v))}" for v in vertex_pitches) if vertex_pitches else f"{fmt_deg(math.degrees(pitch))}"
    ctx.explain(f"line of {len(op.points_mm)} points, {length:.0f} mm at pitch {at}{how}")


def arc(ctx: PlanContext, op: O.ArcOp):
    ctx.pitch_scope_mm, ctx.pitch_scope_words = stroke_points(op), "the arc"
    preferred = op.motion.preferred_pitch_rad(VERTICAL)
    pitch, how = ctx.target_pitch(op.motion), ""
    if pitch is None:  # `pitch auto`: the pitch nearest the setting that reaches every point of the arc
        pitch, common = auto_pitch(ctx, ctx.pitch_scope_mm, preferred, op.motion.elbow_up)
        if pitch is None:
            ctx.fail("E0401", "the arc is out of reach", "no pitch reaches every point of it",
                     help=f"keep the arc nearer the robot, or make it smaller; "
                          f"{reach_command(op.span.file if op.span else None, float(op.center_mm[2]))} shows where "
                          "each pitch reaches")
        how = f" (pitch auto: {fmt_deg(math.degrees(pitch))}, which reaches every point; {format_intervals_deg(common)} do)"
    start = _arc_path(ctx, op, pitch)[1]
    here, _ = ctx.tool()
    if np.linalg.norm(here - start) > 1e-3:  # the arc starts at its start: get there first, however near
        travel = O.Motion(pitch, False, op.motion.elbow_up, None, None, None, "quintic", 0.25, False)
        ctx.joint_move(ctx.solve(start, pitch, op.motion.elbow_up, "the arc's start"), travel, "to the arc")
    _arc(ctx, op, pitch, op.motion)
    if how:
        ctx.explain(how.strip(" ()"))


def auto_pitch(ctx: PlanContext, points, preferred_rad: float, elbow_up: bool):
    """(the pitch, rad, nearest ``preferred_rad`` that reaches every one of ``points`` (K, 3) mm,
    ``AUTO_PITCH_ROOM_DEG`` inside where it can; or None) and the intervals (deg) that reach them all."""
    common = common_intervals(ctx.kin_robot.pitch_intervals(points, "up" if elbow_up else "down"))
    best = nearest_pitch_deg(inner_intervals(common, AUTO_PITCH_ROOM_DEG), math.degrees(preferred_rad))
    return (None if best is None else math.radians(best)), common


def _corner_pitches(ctx: PlanContext, op: O.LineOp, preferred_rad: float) -> list[float]:
    """Per corner of a line (the start, each point, the start again if closed), the pitch (rad)
    nearest the preferred one that reaches it; the pitch blends linearly along each leg, and every
    sample of every leg must be reachable so, or the line is refused (E0401)."""
    pts = np.asarray(op.points_mm, dtype=float)
    if op.closed:
        pts = np.vstack([pts, pts[:1]])
    pitches = []
    for k, p in enumerate(pts):
        best, common = auto_pitch(ctx, p[None, :], preferred_rad, op.motion.elbow_up)
        if best is None:  # reached in a sliver with no whole degree in it (as `solve` takes): its nearest pitch
            nearest = nearest_in_intervals(common, math.degrees(preferred_rad))
            if nearest is None:
                ctx.solve(p, None, op.motion.elbow_up, f"the line's point {k + 1}")  # fails with its reasons
            best = preferred_rad if nearest is None else math.radians(nearest)
        pitches.append(best)
    s = np.linspace(0.0, 1.0, 24)
    for k in range(len(pts) - 1):
        legs = pts[k] + (pts[k + 1] - pts[k]) * s[:, None]
        blend = pitches[k] + (pitches[k + 1] - pitches[k]) * s
        if not ctx.kin_robot.feasible(legs, blend, op.motion.elbow_up).all():
            ctx.fail("E0401", "the line is out of reach", "no pitch, fixed or varying along it, reaches all of it",
                     help=f"split it at point {k + 1}, or keep it nearer the robot; "
                          f"{reach_command(op.span.file if op.span else None, float(pts[k][2]))} shows where each "
                          "pitch reaches")
    return pitches


def stroke_points(stroke, per_piece: int = 16) -> np.ndarray:
    """Points (K, 3) mm along a line (every leg, ``per_piece`` a leg) or an arc (``per_piece`` * 2)."""
    if isinstance(stroke, O.LineOp):
        pts = np.asarray(stroke.points_mm, dtype=float)
        if stroke.closed:
            pts = np.vstack([pts, pts[:1]])
        s = np.linspace(0.0, 1.0, per_piece)[:, None]
        return np.concatenate([a + (b - a) * s for a, b in zip(pts[:-1], pts[1:])] or [pts])
    th = np.linspace(stroke.start_rad, stroke.end_rad, 2 * per_piece)
    c = np.asarray(stroke.center_mm, dtype=float)
    return np.column_stack([c[0] + stroke.radius_mm * np.cos(th), c[1] + stroke.radius_mm * np.sin(th),
                            np.full(th.size, c[2])])


def drawing_points(op: O.DrawOp) -> np.ndarray:
    """Points (K, 3) mm a drawing visits: along every stroke, on the paper and lifted by the pen lift."""
    flat = np.concatenate([stroke_points(s) for s in op.strokes]) if op.strokes else np.zeros((0, 3))
    return np.concatenate([flat, flat + np.array([0.0, 0.0, op.pen_lift_mm])])


def stroke_motion(draw: O.Motion, stroke) -> O.Motion:
    """How a stroke of a drawing moves: at its own speed (`at`, else the speed setting) and with
    its own profile; the pitch and elbow are the drawing's (one for all its strokes)."""
    own = stroke.motion
    return dataclasses.replace(draw, speed_mm_s=own.speed_mm_s, joint_speed_rad_s=own.joint_speed_rad_s,
                               profile=own.profile, ramp_share=own.ramp_share)


def _pen_motion(ctx: PlanContext, speed: float) -> O.Motion:
    return O.Motion(None, False, True, None, speed, None, "quintic", 0.25, True)


def pen_pitch_rad(ops, op) -> float:
    """The pitch (rad) the pen's command ``op`` of ``ops`` holds the pen at: a drawing its own; the
    taking and returning the first drawing's (one for all), else the `pen pitch` setting where
    ``op`` is."""
    if isinstance(op, O.DrawOp):
        return op.motion.pitch_rad
    draw = next((o for o in ops if isinstance(o, O.DrawOp)), None)
    if draw is not None:
        return draw.motion.pitch_rad
    return op.pen_pitch_rad if op.pen_pitch_rad is not None else HORIZONTAL


def _stroke_start(ctx: PlanContext, stroke) -> np.ndarray:
    """A stroke's nominal start (an arc's without base-play compensation), mm."""
    if isinstance(stroke, O.LineOp):
        return stroke.points_mm[0]
    c = stroke.center_mm
    return c + stroke.radius_mm * np.array([math.cos(stroke.start_rad), math.sin(stroke.start_rad), 0.0])


def _stroke_end(stroke) -> np.ndarray:
    """A stroke's nominal end, mm (a closed line ends where it starts)."""
    if isinstance(stroke, O.LineOp):
        return stroke.points_mm[0] if stroke.closed else stroke.points_mm[-1]
    c = stroke.center_mm
    return c + stroke.radius_mm * np.array([math.cos(stroke.end_rad), math.sin(stroke.end_rad), 0.0])


@contextlib.contextmanager
def _at(ctx: PlanContext, stroke):
    """Plan as the stroke: its segments and diagnostics carry the stroke's span and call stack (a
    stroke of a task called in the drawing points at its line and the call), not the drawing's."""
    saved, ctx.op = ctx.op, stroke
    try:
        yield
    finally:
        ctx.op = saved


def _stroke(ctx: PlanContext, stroke, pitch: float, motion: O.Motion,
            ramps: tuple[bool, bool] = (False, False), vertex_pitches=None) -> tuple[np.ndarray, float]:
    """Draw one line or arc from where the pen is; returns its end and length."""
    with _at(ctx, stroke):  # diagnostics point at the stroke's own line
        start = len(ctx.out.segments)
        if isinstance(stroke, O.LineOp):
            pts = stroke.points_mm
            if stroke.closed:
                pts = np.vstack([pts, pts[:1]])
            blend = line_blend_mm(stroke)
            if blend > 0 and vertex_pitches is None and len(pts) > 2 and motion.speed_mm_s:
                return _blended_strokes(ctx, [stroke], pitch, motion)
            if blend > 0 and len(pts) > 2 and not motion.speed_mm_s and stroke.motion.blend_mm:
                ctx.warn("W0016", "this line's corners are not blended", "`at` a joint speed",
                         help="a blend is timed by a tool speed: give the line's speed in mm/s (`at 20 mm/s`), or "
                              "drop `blend`; at a joint speed it stops at each corner")
            total = 0.0
            for k, p in enumerate(pts[1:]):
                here, _ = ctx.tool()
                total += float(np.linalg.norm(p - here))
                number = 1 if stroke.closed and k == len(pts) - 2 else k + 2  # a closed line ends at its first point
                ctx.straight(p, pitch if vertex_pitches is None else vertex_pitches[k + 1], motion, "line",
                             what=f"the line's point {number}")
            if stroke.motion.command_s is not None:  # `in T`: the whole line, every leg
                ctx.fit_segments(start, stroke.motion.command_s, "line")
            return pts[-1], total
        return _arc(ctx, stroke, pitch, motion, ramps)


def _chains(stroke) -> bool:
    """Whether a stroke can be drawn as one path with a joined neighbour: a line that blends, or an
    arc, with no `in T` of its own (that would time it apart) and a tool speed (not `at` a joint
    speed); the neighbours also share their speed (``draw``)."""
    if stroke.motion.command_s is not None or stroke.motion.speed_mm_s is None:
        return False
    return isinstance(stroke, O.ArcOp) or line_blend_mm(stroke) > 0


def _blend_of(stroke) -> float:
    """The blend where this stroke meets another (mm): a line's own, an arc's the pen default."""
    return line_blend_mm(stroke) if isinstance(stroke, O.LineOp) else PEN_BLEND_MM


ARC_CHAIN_STEP_MM = 0.25  # an arc in a chain is this dense a polyline; its corners blend back to its curve
ARC_CHAIN_BLEND = 1e9  # blend asked at an arc's own corners: each takes half its legs, its curvature


def line_blend_mm(line: O.LineOp) -> float:
    """How far from each corner a line starts to round it (mm): its `blend`, else the setting's,
    else ``PEN_BLEND_MM`` for a pen stroke and 0 for a line in the air."""
    if line.motion.blend_mm is not None:
        return line.motion.blend_mm
    return PEN_BLEND_MM if line.on_paper else 0.0


def _line_points(line: O.LineOp) -> np.ndarray:
    pts = np.asarray(line.points_mm, dtype=float)
    return np.vstack([pts, pts[:1]]) if line.closed else pts


def _chain_points(ctx: PlanContext, stroke, pitch: float, ramps) -> tuple[np.ndarray, float]:
    """A stroke as a polyline (K, 3) mm, and the blend its own corners ask: a line's points, or an
    arc (its base-play compensation included) ``ARC_CHAIN_STEP_MM`` apart, whose corners, each
    blended over half its legs, give back the arc's own curvature (within a micrometre)."""
    if isinstance(stroke, O.LineOp):
        return _line_points(stroke), line_blend_mm(stroke)
    path, _, _ = _arc_path(ctx, stroke, pitch, ramps)
    length = abs(stroke.end_rad - stroke.start_rad) * stroke.radius_mm
    n = max(8, int(math.ceil(length / ARC_CHAIN_STEP_MM)))
    return path(np.linspace(0.0, 1.0, n + 1))[0], ARC_CHAIN_BLEND


def _trim_ends(pts: np.ndarray, lead_mm: float, tail_mm: float) -> np.ndarray:
    """``pts`` without the points right after the first (before the last) that are nearer to it
    than ``lead_mm`` (``tail_mm``); both ends kept."""
    keep = np.ones(len(pts), dtype=bool)
    if lead_mm > 0:
        far = np.flatnonzero(np.linalg.norm(pts[1:] - pts[0], axis=1) >= lead_mm)
        keep[1:(far[0] + 1 if far.size else len(pts) - 1)] = False
    if tail_mm > 0:
        far = np.flatnonzero(np.linalg.norm(pts[:-1] - pts[-1], axis=1) >= tail_mm)
        keep[(far[-1] + 1 if far.size else 1):-1] = False
    return pts[keep]


def _blended_strokes(ctx: PlanContext, lines: list, pitch: float, motion: O.Motion,
                     ramps: list | None = None) -> tuple[np.ndarray, float]:
    """Strokes drawn one after the other without a stop (each starts where the one before ended),
    their corners blended (``blend.py``): one timed path from where the tool is, cut into one
    Cartesian segment per stroke at the period nearest the middle of the corner where they meet,
    so the tool runs on through that corner too; each segment keeps its own stroke's span. The
    corner where two strokes meet blends by the smaller of their blends; an arc in the chain is
    followed along its own curve (``_chain_points``)."""
    start = len(ctx.out.segments)
    here, _ = ctx.tool()
    pts, blends, cuts = [here[None, :]], [], []
    names = ["start"]  # what each point of the path is, for --explain
    ramps = ramps or [(False, False)] * len(lines)
    for n, line in enumerate(lines):
        own, own_blend = _chain_points(ctx, line, pitch, ramps[n])
        if isinstance(line, O.ArcOp):  # its dense legs would shrink the blend where it meets another stroke
            lead = 2.0 * min(_blend_of(line), _blend_of(lines[n - 1])) if n > 0 else 0.0
            tail = 2.0 * min(_blend_of(line), _blend_of(lines[n + 1])) if n + 1 < len(lines) else 0.0
            own = _trim_ends(own, lead, tail)
        own = own[1:] if n == 0 else own
        first = 1 if n == 0 else 0
        if n > 0:
            cuts.append(sum(len(p) for p in pts) - 1)  # the point where this stroke begins
            meet = min(_blend_of(lines[n - 1]), _blend_of(line))
            blends.append(meet)
            if float(np.linalg.norm(own[0] - pts[-1][-1])) < 1e-6:
                own, first = own[1:], 1  # it starts exactly where the last ended
            else:  # it starts a little away (a join): the gap is a short leg, its corners blend less
                blends.append(meet)
        blends += [own_blend] * (len(own) - 1)
        pts.append(own)
        names += _stroke_point_names(line, own, first, alone=len(lines) == 1)
    pts = np.vstack(pts)
    blends = np.array(blends[:max(len(pts) - 2, 0)])
    b = ctx.blended_path(pts, blends, motion.speed_mm_s, pitch, motion.elbow_up, cuts=cuts)
    ctx.blended_segments(b, lines, pitch, motion, "line")  # each segment (and diagnostic) at its own stroke
    if len(lines) == 1 and lines[0].motion.command_s is not None:  # `in T`: the whole line
        ctx.fit_segments(start, lines[0].motion.command_s, "line")
    shrunk = [c for c in b.corners if 0 < c.used_mm < c.asked_mm - 1e-9 and c.asked_mm < ARC_CHAIN_BLEND]
    stops = [c for c in b.corners if c.used_mm == 0 and c.turn_deg > 1e-3]
    blended = [v for c, v in zip(b.corners, b.corner_speed_mm_s) if c.used_mm > 0]
    note = f"corners blended {max(_blend_of(x) for x in lines):g} mm"
    if len(lines) > 1:
        arcs = sum(isinstance(x, O.ArcOp) for x in lines)
        note += f" through {len(lines)} joined strokes" if arcs else f" through {len(lines)} joined lines"
    if blended:
        note += f", at {min(blended):.0f} mm/s or more"
    where = _point_names(names, pts)
    if shrunk:
        note += "; " + ", ".join(f"{where[c.index]} only {c.used_mm:.2g} mm (a short leg)" for c in shrunk)
    if stops:
        note += "; stops at " + ", ".join(f"{where[c.index]} (it turns {c.turn_deg:.0f}°)" for c in stops)
    if b.joints_note:
        note += "; " + b.joints_note
    ctx.explain(note)
    return pts[-1], b.length_mm


def _stroke_point_names(stroke, own: np.ndarray, first: int, alone: bool) -> list:
    """What --explain calls each of a stroke's chain points ``own`` (mm), the first of them the
    stroke's point ``first``: a lone line's corners by number; in joined strokes a line's points by
    number and an arc's by where they are on it (its start, its end, or its angle in degrees)."""
    where = f"line {stroke.span.line}"
    if isinstance(stroke, O.LineOp):
        return [f"corner {k + 1}" if alone else f"point {k + 1} of the line on {where}"
                for k in range(first, first + len(own))]
    names = []
    for k, p in enumerate(own):
        if k == len(own) - 1:
            names.append(f"the end of the arc on {where}")
        elif k + first == 0:
            names.append(f"the start of the arc on {where}")
        else:
            rel = p[:2] - stroke.center_mm[:2]
            names.append(f"the arc on {where} at {math.degrees(math.atan2(rel[1], rel[0])):.0f}°")
    return names


def _point_names(names: list, pts: np.ndarray) -> list:
    """``names`` for the points ``blended_path`` keeps (it drops a point repeated)."""
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    return [n for n, k in zip(names, keep) if k]


def _arc_path(ctx: PlanContext, arc: O.ArcOp, pitch: float, ramps: tuple[bool, bool] = (False, False)):
    """(path s -> (points, pitch), its start point, its end point) of an arc. On paper the points
    are pushed across the base-centre line against the base's play (report §3.3), by
    ``base_play_gain`` times their distance from that line; at an end that joins another stroke
    (``ramps``: start, end) the push fades in (out) over ``COMPENSATION_RAMP_MM`` of the arc
    (smoothstep), so the strokes meet exactly and the pen never jumps."""
    c, r, a0, a1 = arc.center_mm, arc.radius_mm, arc.start_rad, arc.end_rad
    gain = ctx.profile.base_play_gain if arc.on_paper else 0.0
    to_c = c[:2] / (np.linalg.norm(c[:2]) or 1.0)
    normal = np.array([-to_c[1], to_c[0]])  # across the line from the base to the centre
    length = abs(a1 - a0) * r
    fade = min(0.5, COMPENSATION_RAMP_MM / max(length, 1e-9))  # share of the arc each ramp takes

    def path(s, c=c, r=r, a0=a0, a1=a1, gain=gain, normal=normal, pitch=pitch):
        s = np.asarray(s, dtype=float)
        ang = a0 + (a1 - a0) * s
        pts = c + r * np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)
        if gain:
            d = (pts[:, :2] - c[:2]) @ normal
            weight = np.ones_like(s)
            if ramps[0]:
                weight *= _smoothstep(s / fade)
            if ramps[1]:
                weight *= _smoothstep((1.0 - s) / fade)
            pts[:, :2] += np.outer(d * gain * weight, normal)
        return pts, np.full(ang.shape, pitch)

    ends, _ = path(np.array([0.0, 1.0]))
    return path, ends[0], ends[1]


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _arc(ctx: PlanContext, arc: O.ArcOp, pitch: float, motion: O.Motion,
         ramps: tuple[bool, bool] = (False, False)) -> tuple[np.ndarray, float]:
    r, a0, a1 = arc.radius_mm, arc.start_rad, arc.end_rad
    gain = ctx.profile.base_play_gain if arc.on_paper else 0.0
    path, _, end = _arc_path(ctx, arc, pitch, ramps)
    end = end[None, :]
    length = abs(a1 - a0) * r
    # Report §3.3: points at constant spacing along the arc, so constant speed round the
    # curve: a trapezoid whose ramps cover the first and last ARC_RAMP_MM.
    ramp = min(0.25, max(0.01, ARC_RAMP_MM / max(length, 1e-9)))
    steady = dataclasses.replace(motion, profile="trapezoid", ramp_share=ramp)
    ctx.cartesian(path, length, end[0], pitch, steady, "arc", what="the arc's end")
    if arc.motion.command_s is not None:
        ctx.fit_segments(len(ctx.out.segments) - 1, arc.motion.command_s, "arc")
    seg = ctx.out.segments[-1]
    spacing = length / max(1.0, seg.duration_s / ctx.period)
    ctx.explain(f"arc r {r:g} mm from {math.degrees(a0):g}° to {math.degrees(a1):g}°, "
                f"{int(round(seg.duration_s / ctx.period))} points about {spacing:.2f} mm apart"
                + (f", base-play gain {gain:g}" if gain else ""))
    return end[0], length
