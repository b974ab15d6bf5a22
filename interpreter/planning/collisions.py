"""The dry run's collision check: every sample of every motion against the scene and the arm itself.

The arm's parts are the profile's capsules (``[collision]``); the scene's objects come from the
program and the world state of each segment: every cube of every stack (a box turned to face the
robot, ``cube size`` on a side), the pen holder (a cylinder below the pen), the plate (a disc from
the table up to its top) and its knob. What the gripper means to touch is exempt where it does:
the cube being moved, from the grasp on (``Segment.touching``); the holder while the pen is taken
or returned; the knob while the plate is turned. While a cube is taken or set down, what it stands
on (``Segment.resting_on``) may touch the carried cube, and the fingers, at the cube's own level,
may come near it but not into it. Everything else keeps the margin (the program's
``collision margin`` setting, else the profile's) from every part, and the parts the profile pairs
(``self_pairs``) keep it from each other.

Costs: a cheap bounding-sphere test picks the (sample, part, object) triples that can be within
the margin; only those get the exact distance (``armscript.robot.collision``). Declarations that
overlap (two spots whose cubes intersect, a spot on the robot's base, a spot under the plate) are
errors at the declaration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from armscript.robot import collision as col

from ..language import ops as O
from ..language.diagnostics import Diagnostic, error
from ..language.source import span_key
from .sampler import beyond_tool_mm

if TYPE_CHECKING:  # the planner uses this module's probes, so no import of it at run time
    from .planner import Plan
    from .sampler import Samples

HOLDER_RADIUS_MM = 15.0  # the pen holder: a cylinder this wide ...
HOLDER_BELOW_GRIP_MM = 10.0  # ... up to this far below the pen's grip point
KNOB_RADIUS_MM = 8.0
PEN_WIDTH_MM = 10.0  # the pen's barrel: what sticks out of the fingers is a capsule this wide
PEN = "pen"  # how a diagnostic names the held pen's part beyond the fingers
PART_WORDS = {"base": "base", "upper_arm": "upper arm", "forearm": "forearm", "gripper": "gripper",
              "finger_left": "left finger", "finger_right": "right finger"}


@dataclass(frozen=True)
class SceneObject:
    key: tuple  # ("cube", spot, level) | ("holder",) | ("plate",) | ("knob", angle)
    shape: object  # collision.Box | collision.Cylinder
    words: str  # how a diagnostic names it
    turn_rad: float = 0.0  # a cube on the plate: where the plate's turn since it was put there took it


def scene_objects(scene, stacks: dict, plate_angles, spot_turns: dict | None = None) -> list[SceneObject]:
    """The scene's obstacles: ``stacks[name]`` cubes at each spot (the most it ever holds), the
    pen holder, the plate and its knob at each of ``plate_angles`` (rad). The cubes of a spot on
    the plate, off its centre, stand where the plate took them as well: one set for each of the
    turns ``spot_turns[name]`` (rad) since they were put there."""
    size = scene.cube_size_mm
    out = []
    spot_turns = spot_turns or {}
    for name, spot in scene.spots.items():
        for turn in sorted({0.0} | set(spot_turns.get(name, ()))):
            x, y, z = turned_point(scene, spot.position_mm, turn)
            yaw = math.atan2(y, x)
            for level in range(stacks.get(name, 0)):
                box = col.Box(f"cube {name}{level}", (x, y, z + level * size + size / 2), (size / 2,) * 3, yaw)
                out.append(SceneObject(("cube", name, level), box, f"the stack at {name}", turn))
    if scene.pen_holder_mm is not None:
        hx, hy, hz = scene.pen_holder_mm
        top = max(1.0, hz - HOLDER_BELOW_GRIP_MM)
        out.append(SceneObject(("holder",), col.Cylinder("holder", (hx, hy), HOLDER_RADIUS_MM, (0.0, top)),
                               "the pen holder"))
    if scene.plate is not None:
        c, r, k = scene.plate.center_mm, scene.plate.radius_mm, scene.plate.knob_height_mm
        out.append(SceneObject(("plate",), col.Cylinder("plate", (c[0], c[1]), r, (0.0, c[2])), "the plate"))
        for angle in sorted(set(plate_angles) | {0.0}):
            th = math.pi + angle
            knob = col.Cylinder("knob", (c[0] + r * math.cos(th), c[1] + r * math.sin(th)), KNOB_RADIUS_MM,
                                (c[2], c[2] + k))
            out.append(SceneObject(("knob", angle), knob, "the plate's knob"))
    return out


def turned_point(scene, point_mm, turn_rad: float) -> tuple:
    """``point_mm`` turned by ``turn_rad`` about the plate's centre (as it is without a turn)."""
    if not turn_rad:
        return tuple(point_mm)
    c = scene.plate.center_mm
    dx, dy = point_mm[0] - c[0], point_mm[1] - c[1]
    cos, sin = math.cos(turn_rad), math.sin(turn_rad)
    return (c[0] + cos * dx - sin * dy, c[1] + sin * dx + cos * dy, point_mm[2])


PAPER_BEYOND_DRAWING_MM = 20.0  # the paper reaches at least this far beyond what is drawn on it
TOOL_PARTS = ("gripper", "finger_left", "finger_right")  # the parts that may touch the paper while drawing


def paper_object(checked) -> SceneObject | None:
    """The paper, where the program draws: a sheet from the table up to ``paper at z`` (a board
    when z is above 0), covering every point drawn on it and ``PAPER_BEYOND_DRAWING_MM`` more.
    A trial's program (``trial_program``) has the whole program's, drawings after its cut too."""
    from ..language import ops as O

    if "_paper" in checked.__dict__:
        return checked.__dict__["_paper"]
    z = checked.scene.paper_z_mm
    drawings = [op for op in checked.ops if isinstance(op, O.DrawOp) and op.strokes]
    if z is None or not drawings:
        return None
    from .planner.pen import drawing_points

    pts = np.concatenate([drawing_points(op) for op in drawings])
    lo, hi = pts[:, :2].min(axis=0) - PAPER_BEYOND_DRAWING_MM, pts[:, :2].max(axis=0) + PAPER_BEYOND_DRAWING_MM
    top = max(float(z), 0.5)
    box = col.Box("paper", ((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, top / 2), ((hi[0] - lo[0]) / 2,
                                                                                 (hi[1] - lo[1]) / 2, top / 2))
    return SceneObject(("paper",), box, "the paper")


def trial_program(checked, ops: list, scene=None):
    """``checked`` with ``ops`` (the program up to the command a help is tried on, changed) and,
    given, another ``scene``: what a help's trial plans. The paper stays the whole program's: it
    lies where every drawing is, also those after the cut (``paper_object``)."""
    import dataclasses

    trial = dataclasses.replace(checked, ops=ops, scene=scene if scene is not None else checked.scene)
    trial.__dict__["_paper"] = paper_object(checked)
    return trial


def program_objects(checked, plan: "Plan") -> list[SceneObject]:
    scene = checked.scene
    most = {name: max([s.stacks.get(name, 0) for s in plan.segments] + [scene.initial_stacks.get(name, 0)])
            for name in scene.spots}
    turns: dict[str, set] = {}
    for s in plan.segments:
        for name, turn in s.spot_turns.items():
            turns.setdefault(name, set()).add(turn)
    paper = paper_object(checked)
    return (scene_objects(scene, most, {s.plate_angle_rad for s in plan.segments}, turns)
            + ([paper] if paper else []))


def _active(obj: SceneObject, seg) -> bool:
    """Whether ``obj`` stands in the way of the arm during segment ``seg``."""
    kind = obj.key[0]
    if kind == "cube":
        _, name, level = obj.key
        return (seg.stacks.get(name, 0) > level and obj.key not in seg.touching
                and obj.turn_rad == seg.spot_turns.get(name, 0.0))
    if kind == "knob":
        return obj.key[1] == seg.plate_angle_rad and ("knob",) not in seg.touching
    return obj.key not in seg.touching


def _in_the_way_of_the_carried_cube(obj: SceneObject, seg) -> bool:
    """Whether ``obj`` stands in the way of the cube the gripper carries during ``seg``."""
    if seg.carried_mm <= 0 or obj.key in seg.resting_on:
        return False
    if obj.key[0] == "knob":
        return obj.key[1] == seg.plate_angle_rad
    return _active(obj, seg)


def _bound_radius(shape) -> float:
    if isinstance(shape, col.Box):
        return float(np.linalg.norm(shape.half_mm))
    return math.hypot(shape.radius_mm, (shape.z_mm[1] - shape.z_mm[0]) / 2)


def _center(shape) -> np.ndarray:
    if isinstance(shape, col.Box):
        return np.asarray(shape.center_mm, dtype=float)
    return np.array([shape.center_xy_mm[0], shape.center_xy_mm[1], (shape.z_mm[0] + shape.z_mm[1]) / 2])


@dataclass(frozen=True)
class Hit:
    """The closest approach of one part to one thing, in one world (segment)."""

    distance_mm: float  # negative: that far into it
    sample: int  # index into the samples given
    part: str  # the part's words: "forearm", "carried cube"
    words: str  # what it comes near: "the stack at B", "the upper arm"
    kind: str  # "object" | "self"


CARRIED = "carried cube"


def find_hits(robot, objects: list[SceneObject], worlds: list, world_of: np.ndarray, q: np.ndarray,
              gripper_mm: np.ndarray, margin_mm: float, touched: np.ndarray | None = None,
              self_margin_mm: float | None = None) -> dict[tuple, Hit]:
    """Every place where the arm at joints ``q`` (M, 4) rad, gripper ``gripper_mm`` (M,), comes
    within ``margin_mm`` of an object (or of itself), keyed (world index, kind) with the closest
    hit of each. ``worlds`` are Segment-like (stacks, touching, plate_angle_rad, carried_mm,
    resting_on); ``world_of`` (M,) gives each sample's. ``touched`` (M,) bool, if given, is set
    where any hit is. Vectorized over the samples."""
    model = robot.profile.collision
    hits: dict[tuple, Hit] = {}
    if model is None or len(q) == 0:
        return hits
    frames = robot.frames(q)
    a, b, radius = col.link_points(list(model.links), frames, gripper_mm)
    names = [PART_WORDS.get(link.name, link.name) for link in model.links]
    carried = np.array([w.carried_mm for w in worlds])[world_of]
    holding = carried > 0
    if holding.any():  # the carried cube: a sphere its own width at the tool point (the margin covers its corners)
        tool = frames[:, 4, :3, 3]
        a = np.concatenate([a, tool[:, None, :]], axis=1)
        b = np.concatenate([b, tool[:, None, :]], axis=1)
        radius = np.concatenate([radius, [float(carried[holding].max()) / 2]])
        names = names + [CARRIED]
    carried_col = len(model.links) if holding.any() else -1
    # the held pen's part beyond the tool point: a capsule along the tool's x axis, from the tool
    # point to the tip (its rounded end on the tip), while a pen is held (``Segment.pen_mm``); it
    # pairs with what the gripper does
    pen = np.array([getattr(w, "pen_mm", 0.0) for w in worlds])[world_of]
    with_pen = pen > 0
    pen_col = -1
    if with_pen.any():
        pen_a, pen_b, pen_radius = pen_capsule(frames, pen, float(pen[with_pen].min()))
        a = np.concatenate([a, pen_a[:, None, :]], axis=1)
        b = np.concatenate([b, pen_b[:, None, :]], axis=1)
        radius = np.concatenate([radius, [pen_radius]])
        names = names + [PEN]
        pen_col = a.shape[1] - 1

    self_margin = margin_mm if self_margin_mm is None else self_margin_mm

    def record(kind: str, dist: np.ndarray, part_idx: np.ndarray, sample_idx: np.ndarray, words,
               limit=None) -> None:
        if limit is None:
            limit = margin_mm if kind == "object" else self_margin
        if touched is not None:
            touched[sample_idx[dist < limit]] = True
        for k in np.flatnonzero(dist < limit):
            key = (int(world_of[sample_idx[k]]), kind)
            if key not in hits or dist[k] < hits[key].distance_mm:
                hits[key] = Hit(float(dist[k]), int(sample_idx[k]), names[int(part_idx[k])],
                                words(k) if callable(words) else words, kind)

    tool_cols = [j for j, link in enumerate(model.links) if link.name in TOOL_PARTS]
    finger_cols = np.array([bool(link.finger) for link in model.links] + [False] * (a.shape[1] - len(model.links)))
    # broad phase, in two levels: a box around each part over runs of BROAD_GROUP samples, then
    # each sample's part against the object's bounding sphere, then the exact distance
    m = len(q)
    groups = -(-m // BROAD_GROUP)
    pad = groups * BROAD_GROUP - m
    ends = np.stack([a, b], axis=2)  # (M, L, 2, 3)
    lo, hi = ends.min(axis=2), ends.max(axis=2)
    if pad:
        lo = np.concatenate([lo, np.repeat(lo[-1:], pad, axis=0)])
        hi = np.concatenate([hi, np.repeat(hi[-1:], pad, axis=0)])
    lo = lo.reshape(groups, BROAD_GROUP, -1, 3).min(axis=1)  # (G, L, 3)
    hi = hi.reshape(groups, BROAD_GROUP, -1, 3).max(axis=1)
    for obj in objects:
        paper = obj.key == ("paper",)
        # the paper: the pen's own parts touch it while drawing, the rest of the arm never does
        arm_active = np.ones(len(q), dtype=bool) if paper else np.array([_active(obj, w) for w in worlds])[world_of]
        cube_active = np.array([_in_the_way_of_the_carried_cube(obj, w) for w in worlds])[world_of]
        if not (arm_active.any() or cube_active.any()):
            continue
        center, bound = _center(obj.shape), _bound_radius(obj.shape)
        gap = np.linalg.norm(np.maximum(lo - center, 0.0) + np.maximum(center - hi, 0.0), axis=-1)  # (G, L)
        group_near = (gap - radius[None, :] - bound < margin_mm).any(axis=1)
        if not group_near.any():
            continue
        rows = np.flatnonzero(np.repeat(group_near, BROAD_GROUP)[:m])
        near = np.zeros((m, a.shape[1]), dtype=bool)
        near[rows] = col.point_segment_distance(center[None, None, :], a[rows], b[rows]) - radius[None, :] \
            - bound < margin_mm
        near[:, :len(model.links)] &= arm_active[:, None]
        if pen_col >= 0:
            near[:, pen_col] &= arm_active & with_pen
        if paper:
            drawing = np.array([("paper",) in w.touching for w in worlds])[world_of]
            near[:, tool_cols + ([pen_col] if pen_col >= 0 else [])] &= ~drawing[:, None]
        if carried_col >= 0:
            near[:, carried_col] &= cube_active & holding
        if not near.any():
            continue
        si, li = np.nonzero(near)
        if isinstance(obj.shape, col.Box):  # a box's own axes bound the distance in closed form first
            close = col.segment_box_lower_bound(a[si, li], b[si, li], obj.shape) - radius[li] < margin_mm
            si, li = si[close], li[close]
            if not si.size:
                continue
        d, _ = col.capsule_object_distance(a[si, li][:, None], b[si, li][:, None], radius[li][:, None], obj.shape)
        # the fingers at the level of a cube they take or set down come near what it stands on: not into it
        resting = np.array([obj.key in w.resting_on for w in worlds])[world_of]
        limit = np.where(finger_cols[li] & resting[si], 0.0, margin_mm)
        record("object", d[:, 0], li, si, obj.words, limit)
    pairs = [(i, j, None) for i, j in model.self_pairs]
    if pen_col >= 0:
        gripper = next((k for k, link in enumerate(model.links) if link.name == "gripper"), None)
        pairs += [(i if j == gripper else j, pen_col, with_pen) for i, j in model.self_pairs if gripper in (i, j)]
    for i, j, only in pairs:
        # bounding spheres first: only the poses where the two parts may be within the margin
        ci, cj = (a[:, i] + b[:, i]) / 2, (a[:, j] + b[:, j]) / 2
        reach = (np.linalg.norm(b[:, i] - a[:, i], axis=1) + np.linalg.norm(b[:, j] - a[:, j], axis=1)) / 2
        close = np.linalg.norm(ci - cj, axis=1) - reach - radius[i] - radius[j] < self_margin
        near = np.flatnonzero(close if only is None else close & only)
        if near.size == 0:
            continue
        d = col.capsule_capsule_distance(a[near, i], b[near, i], radius[i], a[near, j], b[near, j], radius[j])
        record("self", d, np.full(d.shape, i), near, f"the {names[j]}")
    return hits


BROAD_GROUP = 16  # samples per box of the first broad-phase level
SWEEP_STEP_MM = 8.0  # the exact check runs where a pass over samples this far apart finds something near


def pen_capsule(frames, pen_mm, shortest_mm: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """The held pen's part beyond the tool point as a capsule, at ``robot.frames`` (N, 5, 4, 4):
    its axis's ends (N, 3) mm, from the tool point along the tool's x axis, and its radius (mm),
    half the pen's width, less for a pen that sticks out less than that (``shortest_mm``, else the
    least of ``pen_mm``), so that its rounded end lies on the tip."""
    pen = np.broadcast_to(np.asarray(pen_mm, dtype=float), frames.shape[:1])
    radius = min(PEN_WIDTH_MM / 2, float(pen.min()) if shortest_mm is None else shortest_mm)
    return frames[:, 4, :3, 3], beyond_tool_mm(frames, np.maximum(pen - radius, 0.0)), radius


def _joint_radii_mm(robot) -> np.ndarray:
    """Per joint (4,), a bound on how far any point of a capsule's axis is from that joint's axis
    (mm): turning the joint by dq moves no such point further than this times dq. The 50 mm
    covers the fingers' sideways offset and the gripper's points beyond the wrist."""
    geo = robot.geometry
    wrist = geo.tool_mm + 50.0 + robot.profile.pen_tip_mm  # and the held pen's tip beyond the tool point
    elbow = geo.forearm_mm + wrist
    shoulder = geo.upper_mm + elbow
    return np.array([geo.shoulder_r_mm + shoulder, shoulder, elbow, wrist])


def sweep_hits(robot, objects: list[SceneObject], worlds: list, world_of: np.ndarray, q: np.ndarray,
               gripper_mm: np.ndarray, margin_mm: float, touched: np.ndarray | None = None,
              self_margin_mm: float | None = None) -> dict[tuple, Hit]:
    """``find_hits`` over many samples, exactly, at a fraction of the cost: a first pass over the
    samples at which the arm has moved ``SWEEP_STEP_MM`` (every point of it, bounded by the joint
    turns times each joint's reach, and the fingers' travel) since the last one kept, with the
    margin widened by that much (and twice that between two moving parts); then the exact check
    on the samples between the neighbours of every kept sample found near something. The first
    and last sample of every world (segment) are kept, so each sample is checked in its own."""
    n = len(q)
    if n < 64:
        return find_hits(robot, objects, worlds, world_of, q, gripper_mm, margin_mm, touched)
    moved = np.zeros(n)
    moved[1:] = np.abs(np.diff(q, axis=0)) @ _joint_radii_mm(robot) + np.abs(np.diff(gripper_mm)) / 2
    travel = np.cumsum(moved)
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    keep[1:] |= np.floor(travel[1:] / SWEEP_STEP_MM) != np.floor(travel[:-1] / SWEEP_STEP_MM)
    keep[1:] |= world_of[1:] != world_of[:-1]  # a world's first sample ...
    keep[:-1] |= world_of[1:] != world_of[:-1]  # ... and its last
    kept = np.flatnonzero(keep)
    # every point of the arm at a sample is less than a step from where it was at the kept sample
    # before it (in the same world): its distance to an object differs by less than a step, to
    # another moving part by less than two
    near = np.zeros(kept.size, dtype=bool)
    find_hits(robot, objects, worlds, world_of[kept], q[kept], gripper_mm[kept], margin_mm + SWEEP_STEP_MM, near,
              self_margin_mm=margin_mm + 2 * SWEEP_STEP_MM)
    if not near.any():
        return {}
    # the exact check: every sample from the kept one before a near one to the kept one after it
    idx = np.flatnonzero(near)
    lo, hi = kept[np.maximum(idx - 1, 0)], kept[np.minimum(idx + 1, kept.size - 1)]
    mark = np.zeros(n + 1, dtype=np.int64)
    np.add.at(mark, lo, 1)
    np.add.at(mark, hi + 1, -1)
    rows = np.flatnonzero(np.cumsum(mark)[:n] > 0)
    sub = None if touched is None else np.zeros(rows.size, dtype=bool)
    found = find_hits(robot, objects, worlds, world_of[rows], q[rows], gripper_mm[rows], margin_mm, sub)
    if touched is not None:
        touched[rows[sub]] = True
    return {key: Hit(h.distance_mm, int(rows[h.sample]), h.part, h.words, h.kind) for key, h in found.items()}


def statement_key(plan: Plan, seg) -> tuple:
    """What one error stands for: the command a segment is planned for, by its statement (its
    op's span: a drawing's is the `draw`, whatever tasks its strokes come from) and the calls the
    command was reached through. The runs of a repeat and a stack's cube moves share it."""
    op = plan.ops[seg.op_index] if 0 <= seg.op_index < len(plan.ops) else seg  # a segment has a span and calls too
    return span_key(op.span), tuple(str(c) for c in op.call_stack)


def describe(hit: Hit, margin_mm: float) -> str:
    """'the forearm passes 3.0 mm into the stack at B' / '... comes within 2.1 mm of ...'."""
    if -0.05 < hit.distance_mm < 0.0:  # into it by less than a rounding's "0.0 mm"
        how = f"touches {hit.words}"
    elif hit.distance_mm < 0:
        how = f"passes {-hit.distance_mm:.1f} mm into {hit.words}"
    else:
        how = f"comes within {hit.distance_mm:.1f} mm of {hit.words} (the margin is {margin_mm:g} mm)"
    return f"the {hit.part} {how}"


def check_collisions(checked, plan: Plan, s: Samples) -> list[Diagnostic]:
    """One diagnostic per command whose samples bring a part of the arm (or the cube it carries)
    within the margin of an object (E0408) or of another part (E0409), at the closest sample. Some
    helps are found by planning the program up to the command with a change (``_spot_room``,
    ``_lift_room``, ``_self_room_help``): their trials sweep the samples themselves."""
    swept = _sweep_program(checked, plan, s)
    if swept is None:
        return []
    found, rows, margin = swept
    # one error a statement (and call of it): a repeat's runs of it and a stack's cube moves are
    # one, told at the first op that hits, at its closest (the repeat's note names that run)
    per_statement: dict[tuple, tuple[int, Hit, int]] = {}  # -> (op index, the closest hit, its row)
    for (seg_index, kind), hit in found.items():
        seg = plan.segments[seg_index]
        key = (statement_key(plan, seg), kind)
        if kind == "object" and hit.part == PART_WORDS.get(BASE_LINK, BASE_LINK):
            key = ((BASE_LINK, hit.words), kind)  # the base stays where it is: one error, at the first command
        known = per_statement.get(key)
        if known is None or (seg.op_index, hit.distance_mm) < (known[0], known[1].distance_mm):
            per_statement[key] = (seg.op_index, hit, int(rows[hit.sample]))
    out = []
    # a command that starts where one told before it left the arm, in the same collision, has that
    # one's error: one mistake, one error (a move that folds the arm, then `home` from there)
    seg_ops = np.array([g.op_index for g in plan.segments] + [-1])  # (the start row's segment, -1, is the last)
    op_of_row = seg_ops[s.segment]
    told_ends: dict[tuple, list] = {}  # (kind, what) -> the poses where the commands told ended
    for (_, kind), (op_index, hit, row) in sorted(per_statement.items(), key=lambda kv: kv[1][2]):
        what = (kind, hit.words if kind == "object" else hit.part + hit.words)
        first = int(np.flatnonzero(op_of_row == op_of_row[row])[0])
        if first > 0 and any(np.allclose(s.q[first - 1], end, atol=1e-9) for end in told_ends.get(what, ())):
            continue  # it starts in that collision, where the command told left the arm
        if row + 1 == len(op_of_row) or op_of_row[row + 1] != op_of_row[row]:  # told where the command ends
            told_ends.setdefault(what, []).append(s.q[row])
        seg = plan.segments[int(s.segment[row])]
        tool = checked.robot.fk(s.q[row:row + 1])[0][0]
        notes = [f"during `{seg.label}`, {100 * s.share[row]:.0f}% of the way, at t = {s.t_s[row]:.2f} s, the tool "
                 f"at ({tool[0]:.0f}, {tool[1]:.0f}, {tool[2]:.0f}) mm"]
        notes += [f"in a task called at {c}" for c in reversed(seg.call_stack)]
        notes += list(O.repeat_notes(checked.ops[seg.op_index])) if seg.op_index < len(checked.ops) else []
        if kind == "object" and hit.part == CARRIED:
            out.append(error("E0408", f"the carried cube would hit {hit.words}", seg.span,
                             "it " + describe(hit, margin).removeprefix(f"the {CARRIED} "),
                             help=_carried_room_help(checked, checked.ops[seg.op_index], hit, margin),
                             notes=tuple(notes)))
        elif kind == "object":
            # over the paper the room between strokes and after the last is the pen's lift, not `clearance`
            pen_over_paper = hit.words == "the paper" and isinstance(checked.ops[seg.op_index],
                                                                      (O.DrawOp, O.ReturnPenOp))
            higher = "`pen lift` (how high the pen rises off the paper)" if pen_over_paper else "`clearance`"
            lift = _pen_lift_before(checked.ops, seg.op_index) if pen_over_paper else None
            if lift is not None:  # the lift (at least) that the closest sample falls short by, then tried
                needed = tried_once(checked, ("lift", op_index), lambda: _lift_room(
                    checked, plan, op_index, lift + margin - hit.distance_mm))
                higher = f"`pen lift` ({needed:g} mm or more)" if needed else higher
            op = checked.ops[seg.op_index]
            at_the_cube = isinstance(op, (O.MoveCubeOp, O.FlipCubeOp)) and seg.label in _AT_THE_CUBE + _UP_FROM_THE_SPOT
            if at_the_cube and hit.words.startswith("the stack at "):
                room = tried_once(checked, ("spot", op_index, hit.words), lambda: _spot_room(
                    checked, plan, op_index, hit.words.removeprefix("the stack at "), tool))
            elif at_the_cube:  # the paper, the holder, the plate: the command's own spot moves away from it
                room = tried_once(checked, ("own spot", op_index, hit.words), lambda: _own_spot_room(
                    checked, plan, op_index, hit.words, tool))
            else:
                room = None
            at_start = bool(np.allclose(s.q[row], plan.start_q, atol=1e-9))
            help_ = _base_room_help(checked, hit, margin) or (_start_room_help(checked, hit) if at_start else None)
            if help_ is None and not at_the_cube and lift is None and isinstance(op, _OWN_PITCH_OPS + _PEN_PITCH_OPS):
                # a command whose pitch the program sets: the pitch nearest its own that keeps clear, tried
                pitch = tried_once(checked, ("object pitch", op_index, hit.words), lambda: _self_room_help(
                    checked, plan, s, op_index, hit.words))
                help_ = f"{pitch} (or a `move to` a point clear of it first)" if pitch else None
            help_ = help_ or _room_help(
                op, higher, hit, margin, s.share[row], seg.label,
                _fingers_opened_less(checked, max(seg.gripper_start_mm, seg.gripper_end_mm)), room)
            out.append(error("E0408", f"the arm would hit {hit.words}", seg.span, describe(hit, margin),
                             help=help_, notes=tuple(notes)))
        else:
            pitch = tried_once(checked, ("pitch", op_index), lambda: _self_room_help(checked, plan, s, op_index))
            out.append(error("E0409", "the arm would hit itself", seg.span, describe(hit, margin),
                             help=pitch or "choose a pose that folds the arm less: another pitch or `elbow`, or a "
                                           "target further from the base", notes=tuple(notes)))
    return out


#: the commands whose travel height is the `clearance` setting, and whose grasps choose their own elbow
_TASKS_WITH_CLEARANCE = (O.MoveCubeOp, O.FlipCubeOp, O.RotatePlateOp)


#: a cube move's segments at the cube's own level, which `clearance` does not lift
_AT_THE_CUBE = ("approach", "reach in", "grip the cube", "place", "release", "back out")
#: and its way straight up from a spot, which `clearance` makes longer but does not move aside
_UP_FROM_THE_SPOT = ("lift", "retreat")


#: how far a neighbouring spot is moved away, in turn, to find the room a cube's grasp needs (mm)
SPOT_ROOM_STEPS_MM = (5.0, 10.0, 15.0, 20.0, 30.0, 40.0)


def tried_once(checked, key: tuple, find):
    """``find()``, once per checked program and ``key``: a help found by planning the program up to
    its command with a change (``_spot_room``, ``_lift_room``, ``_self_room_help``) depends on
    those ops only, so the dry run's later passes over the rest reuse it."""
    memo = checked.__dict__.setdefault("_tried_helps", {})
    if key not in memo:
        memo[key] = find()
    return memo[key]


def _spot_room(checked, plan: Plan, op_index: int, neighbour: str, tool_mm) -> str | None:
    """"at least 10 mm further from `A` (to (200, 46))": how far the spot ``neighbour`` must move
    away from the command's spot the tool is at (``tool_mm``) for ``checked.ops[op_index]`` to
    keep clear of the scene (``_room_by_moving``); None when the furthest does not clear, or the
    neighbour is not a spot."""
    spots = checked.scene.spots
    own = _command_spots(checked.ops[op_index], spots)
    if neighbour not in spots or not own:
        return None
    at = _spot_nearest(own, spots, tool_mm)
    found = _room_by_moving(checked, plan, op_index, neighbour, spots[at].position_mm)
    return None if found is None else f"at least {found[0]:g} mm further from `{at}` (to {_xy(found[1])})"


def _own_spot_room(checked, plan: Plan, op_index: int, obj_words: str, tool_mm) -> tuple[str, str | None] | None:
    """(the spot, "at least 10 mm further from it (to (230, 52))" or None): how far the command's
    spot the tool is at (``tool_mm``) must move away from the object ``obj_words`` ("the paper",
    "the pen holder") for ``checked.ops[op_index]`` to keep clear of the scene at the cube's own
    level (``_room_by_moving``); None for a command without a spot, or an object on which the spot stands."""
    spots = checked.scene.spots
    own = _command_spots(checked.ops[op_index], spots)
    obj = next((o for o in program_objects(checked, plan) if o.words == obj_words), None)
    if not own or obj is None or obj.key[0] not in ("paper", "holder", "plate"):
        return None
    at = _spot_nearest(own, spots, tool_mm)
    nearest = _footprint_nearest(obj.shape, np.asarray(spots[at].position_mm, dtype=float)[:2])
    if nearest is None:  # the spot stands on it (on the plate)
        return None
    found = _room_by_moving(checked, plan, op_index, at, nearest)
    return at, None if found is None else f"at least {found[0]:g} mm further from it (to {_xy(found[1])})"


def _spot_nearest(names: list[str], spots: dict, point_mm) -> str:
    return min(names, key=lambda n: float(np.linalg.norm(np.subtract(spots[n].position_mm, point_mm)[:2])))


def _xy(point_mm) -> str:
    return f"({point_mm[0]:.0f}, {point_mm[1]:.0f})"


def _footprint_nearest(shape, xy) -> np.ndarray | None:
    """The point (2,) mm of ``shape``'s footprint on the table nearest ``xy``, or None when ``xy`` is inside it."""
    if isinstance(shape, col.Box):
        hx, hy, _ = shape.half_mm
        local = col.box_local(np.array([xy[0], xy[1], shape.center_mm[2]], dtype=float), shape)
        if abs(local[0]) < hx and abs(local[1]) < hy:
            return None
        near = np.array([np.clip(local[0], -hx, hx), np.clip(local[1], -hy, hy), 0.0])
        return col.box_world(near, shape)[:2]
    c = np.asarray(shape.center_xy_mm, dtype=float)
    d = xy - c
    dist = float(np.linalg.norm(d))
    return None if dist < shape.radius_mm else c + d / dist * shape.radius_mm


def _room_by_moving(checked, plan: Plan, op_index: int, spot: str, away_from_xy) -> tuple[float, np.ndarray] | None:
    """(the step, where the spot goes): the least of SPOT_ROOM_STEPS_MM by which ``spot`` moved
    straight away from ``away_from_xy`` lets ``checked.ops[op_index]`` keep clear of the scene's
    objects (``_clears_in_trial``), found by planning the program up to that command with the spot
    moved (the furthest, then halving between: four plans at most; a scene that cannot exist does
    not clear); None when the furthest does not clear. The spot moves in whole mm, as the help
    writes it: the point tried is the one told."""
    import dataclasses

    spots = checked.scene.spots
    start = np.asarray(spots[spot].position_mm, dtype=float)
    away = start[:2] - np.asarray(away_from_xy, dtype=float)[:2]
    if float(np.linalg.norm(away)) < 1e-6:
        return None
    away /= np.linalg.norm(away)

    def moved_by(step: float) -> np.ndarray:
        moved = start.copy()
        moved[:2] = np.round(start[:2] + away * step)
        return moved

    def clears(step: float) -> bool:
        scene = dataclasses.replace(checked.scene, spots={**spots, spot: dataclasses.replace(
            spots[spot], position_mm=moved_by(step))})
        trial = trial_program(checked, checked.ops[:op_index + 1], scene)
        return not any(d.is_error for d in declaration_diagnostics(trial)) and \
            _clears_in_trial(trial, plan, op_index, whole=False)

    # the furthest first (none further is tried), then halving between: the nearest that clears
    steps = list(SPOT_ROOM_STEPS_MM)
    if not clears(steps[-1]):
        return None
    lo, hi = -1, len(steps) - 1  # steps[hi] clears; steps[lo] (none at -1) is known not to
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if clears(steps[mid]) else (mid, hi)
    return steps[hi], moved_by(steps[hi])


#: the pitches a command that hits itself is tried at (``_self_room_help``): this far apart (deg), up to
#: this far from its own, at this many of its samples, and the nearest this many that pass planned
SELF_ROOM_STEP_DEG = 5.0
SELF_ROOM_SPAN_DEG = 90.0
SELF_ROOM_POINTS = 24
SELF_ROOM_TRIALS = 6
#: the commands whose pitch the program sets: their own (`pitch` on them, or the setting), or the pen's
_OWN_PITCH_OPS = (O.MoveToOp, O.MoveByOp, O.LineOp, O.ArcOp)
_PEN_PITCH_OPS = (O.DrawOp, O.PickPenOp, O.ReturnPenOp)


def _self_room_help(checked, plan: Plan, s, op_index: int, object_words: str | None = None) -> str | None:
    """'set `pen pitch` to -45°: ...' / '`pitch -60 deg` on the command ...': the pitch nearest the
    command's own with which it keeps clear of itself (or, with ``object_words``, of that object,
    E0408's "the stack at a"), or None. The pitches SELF_ROOM_STEP_DEG apart are screened first at
    SELF_ROOM_POINTS of its samples (the points it reaches, solved at that pitch, clear of the
    margin between the paired parts, or of the scene's objects), then the nearest SELF_ROOM_TRIALS
    that pass are planned (the program up to it, ``_clears_in_trial``: reachable, within the limits
    and clear of everything): the first that clears is told. The pen's pitch is one setting for
    taking, drawing and returning: it is changed on the pen's session (``pen_pitch_scope``)."""
    import dataclasses

    op = checked.ops[op_index]
    if not isinstance(op, _OWN_PITCH_OPS + _PEN_PITCH_OPS) or op.motion is None:
        return None
    mine = [i for i, g in enumerate(plan.segments) if g.op_index == op_index]
    rows = np.flatnonzero(np.isin(s.segment, mine) & np.all(np.isfinite(s.q), axis=1))
    if rows.size == 0:
        return None
    from .planner.pen import pen_pitch_rad

    # the pitch it has: the pen's, or the one the command ends at
    now = math.degrees(pen_pitch_rad(checked.ops, op)) if isinstance(op, _PEN_PITCH_OPS) \
        else float(checked.robot.fk(s.q[rows[-1]:rows[-1] + 1])[1][0])  # (its pitch in degrees)
    # the points the command reaches (the pen's tip on a drawing's rows: its points are the tip's):
    # along its straight paths, and where its joint moves end (the way there is the joints')
    ends = [int(rows[s.segment[rows] == i][-1]) for i in mine if plan.segments[i].space == "joint"
            and (s.segment[rows] == i).any()]
    paths = rows[np.isin(s.segment[rows], [i for i in mine if plan.segments[i].space not in ("joint", "hold")])]
    if paths.size:
        paths = paths[np.linspace(0, paths.size - 1, min(paths.size, SELF_ROOM_POINTS)).astype(int)]
    rows = np.union1d(paths, np.array(ends, dtype=int))
    if rows.size == 0:
        return None
    tips = np.array([plan.segments[i].tip_mm for i in s.segment[rows]])
    robot = checked.robot.pen_robot if tips.any() else checked.robot
    points = robot.fk(s.q[rows])[0]
    elbow_up = plan.segments[int(s.segment[rows[-1]])].elbow_up
    steps = np.arange(SELF_ROOM_STEP_DEG, SELF_ROOM_SPAN_DEG + 1e-9, SELF_ROOM_STEP_DEG)
    now = float(round(now))  # whole degrees, as the help writes them
    candidates = [c for d in steps for c in (now - d, now + d) if -180.0 <= c <= 180.0]
    model = checked.robot.profile.collision
    margin = model.margin_for(checked.scene.collision_margin_mm)
    if object_words is None:  # itself: the world's objects are not screened
        objects, worlds = [], [dataclasses.replace(plan.segments[int(s.segment[rows[-1]])], carried_mm=0.0)]
        world_of = np.zeros(len(rows), dtype=int)
    else:  # the scene, as each sample's segment has it (its stacks, what it may touch)
        objects, worlds = program_objects(checked, plan), list(plan.segments)
        world_of = s.segment[rows]
    passed = []
    for pitch in candidates:
        q = robot.ik(points, pitch, "up" if elbow_up else "down").joints
        if not np.all(np.isfinite(q)):
            continue
        near = np.zeros(len(q), dtype=bool)
        find_hits(checked.robot, objects, worlds, world_of, q, s.gripper_mm[rows], margin, near)
        if not near.any():
            passed.append(pitch)
        if len(passed) >= SELF_ROOM_TRIALS:
            break
    for pitch in passed:
        runs = pitch_runs(checked.ops, op_index)
        ops = with_pitch(checked.ops, runs, math.radians(pitch))
        if _clears_in_trial(trial_program(checked, ops[:max(runs) + 1]), plan, runs):
            why = "the arm folds less there, and keeps clear of itself" if object_words is None else \
                f"the arm keeps clear of {object_words} there"
            if isinstance(op, _PEN_PITCH_OPS):
                return f"set `pen pitch` (in `settings`) to {pitch:g}°: {why}"
            return f"give it `pitch {pitch:g} deg`: {why}"
    return None


#: how many whole millimetres over the first guess a pen lift is tried, in turn (``_lift_room``)
LIFT_ROOM_TRIES = 3


def _lift_room(checked, plan: Plan, op_index: int, guess_mm: float) -> int | None:
    """The least whole `pen lift` (mm), from ``guess_mm`` rounded up (the lift the closest sample
    needs) and up to LIFT_ROOM_TRIES mm more, with which ``checked.ops[op_index]`` (a drawing, or
    the `return pen` after one) keeps clear of everything, found by planning the program up to it
    with that lift; None when none does. The guess alone is not enough: the samples are the
    ticks' poses, and a lift 1 mm higher can bring another sample of the drawing nearest."""
    import dataclasses

    draw_index = next((i for i in range(op_index, -1, -1) if isinstance(checked.ops[i], O.DrawOp)), None)
    if draw_index is None:
        return None
    first = max(1, math.ceil(guess_mm - 1e-6))
    for lift in range(first, first + LIFT_ROOM_TRIES + 1):
        ops = list(checked.ops[:op_index + 1])
        ops[draw_index] = dataclasses.replace(ops[draw_index], pen_lift_mm=float(lift))
        if _clears_in_trial(trial_program(checked, ops), plan, op_index, whole=False):
            return lift
    return None


#: E0401's pitch help, when the arm would hit something at its pitch: how many other pitches are
#: tried (nearest first, this far apart, deg) for one that keeps clear (``pitch_help_kept_clear``)
CLEAR_PITCH_TRIALS = 4
CLEAR_PITCH_STEP_DEG = 5.0


def pitch_help_kept_clear(checked, plan: Plan, op_index: int, help_):
    """E0401's ``help_`` (a ``reach_help.PitchHelp``) for ``checked.ops[op_index]``, tried: the
    program up to the command planned with the pitch (and elbow) it names, on every run of the
    statement, or, for the pen's pitch, on every command that holds the pen. Where the arm would
    hit something with it, or the motion fails on its way (between the samples the help was found
    at, or turning from the tool's pitch), up to CLEAR_PITCH_TRIALS other pitches that reach are tried,
    spread over what reaches, nearest first, and the help names the first that keeps clear; else
    it says the arm would hit that at every pitch tried (it still cures the reach, and the
    collision is told once the reach is cured)."""
    op = checked.ops[op_index]
    pen = help_.setting.startswith("`pen pitch`")
    if not isinstance(op, _PEN_PITCH_OPS if pen else _OWN_PITCH_OPS) or op.motion is None:
        return help_

    runs = pitch_runs(checked.ops, op_index)
    elbow_up = None if help_.elbow is None else help_.elbow == "up"

    def tried(pitch_deg: float):
        ops = with_pitch(checked.ops, runs, math.radians(pitch_deg), elbow_up)
        return trial_outcome(trial_program(checked, ops[:max(runs) + 1]), plan, runs)

    clears, hit = tried(help_.pitch_deg)
    if clears:
        return help_
    # it collides, or the motion fails on the way (a sample between those the help was found at, a
    # pitch that turns on the way from the tool's): the others that reach, nearest first
    others = help_.candidates_deg(CLEAR_PITCH_STEP_DEG, CLEAR_PITCH_TRIALS)
    for pitch in others:
        if tried(pitch)[0]:
            return help_.kept_clear(pitch, hit) if hit else help_.with_pitch(pitch)
    return help_.kept_clear(None, hit, others_tried=bool(others)) if hit else help_


def _clears_in_trial(trial, plan: Plan, op_index, whole: bool = True) -> bool:
    """Whether ``trial`` (the program up to ``trial.ops[op_index]``, changed) plans that command
    without an error ``plan`` did not have, its every sample reachable within the joints' limits
    and clear of everything (not ``whole``: clear of the scene's objects only, what a change of
    the scene or of the pen's lift is tried for, whatever else the command has wrong).
    ``op_index`` may be several commands (every run of one statement, ``_statement_runs``). With
    ``whole`` or several, each must be planned: one that fails has an error at its own span, which
    ``plan`` had an error at too."""
    return trial_outcome(trial, plan, op_index, whole)[0]


def trial_outcome(trial, plan: Plan, op_index, whole: bool = True) -> tuple[bool, str | None]:
    """(``_clears_in_trial``, and what the judged commands would hit when that is why not: "the
    stack at a", "itself"; None when they clear or fail for another reason)."""
    from .planner import plan as make_plan
    from .sampler import sample

    judged = {op_index} if isinstance(op_index, int) else set(op_index)
    p = make_plan(trial)
    known = {span_key(d.span) for d in plan.diagnostics if d.is_error}
    if any(d.is_error and span_key(d.span) not in known for d in p.diagnostics):
        return False, None
    mine = [i for i, g in enumerate(p.segments) if g.op_index in judged]
    if (whole or len(judged) > 1) and {p.segments[i].op_index for i in mine} != judged:
        return False, None  # a command planned nothing: it failed (with an error at a span ``plan`` had one at)
    s = sample(p, trial.robot)
    q = s.q[np.isin(s.segment, mine)]
    lim = trial.robot.joint_limits_rad
    if whole and (not np.isfinite(q).all() or ((q < lim[:, 0] - 1e-9) | (q > lim[:, 1] + 1e-9)).any()):
        return False, None
    swept = _sweep_program(trial, p, s)
    hits = [] if swept is None else [(hit.distance_mm, "itself" if kind == "self" else hit.words)
                                     for (seg, kind), hit in swept[0].items()
                                     if p.segments[seg].op_index in judged and (whole or kind == "object")]
    return (True, None) if not hits else (False, min(hits)[1])


def pitch_runs(ops, op_index: int) -> list[int]:
    """The ops a pitch written for ``ops[op_index]`` is every one's, which a trial of it changes and
    judges: for the pen's commands, those that hold the pen at it (``pen_pitch_scope``); else every
    run of the statement (``_statement_runs``)."""
    return pen_pitch_scope(ops, op_index) if isinstance(ops[op_index], _PEN_PITCH_OPS) else \
        _statement_runs(ops, op_index)


def with_pitch(ops, runs, pitch_rad: float, elbow_up: bool | None = None) -> list:
    """``ops`` with ``pitch_rad`` (and the elbow, given) written on each of ``runs``: a pen
    command's pitch (taking and returning the pen, their `pen pitch` too), else a motion's own
    (no longer `pitch auto` nor the tool's kept)."""
    import dataclasses

    out = list(ops)
    elbow = {} if elbow_up is None else {"elbow_up": elbow_up}
    for k in runs:
        o = out[k]
        if isinstance(o, _PEN_PITCH_OPS):
            extra = {} if isinstance(o, O.DrawOp) else {"pen_pitch_rad": pitch_rad}
            out[k] = dataclasses.replace(o, motion=dataclasses.replace(o.motion, pitch_rad=pitch_rad, **elbow), **extra)
        else:
            out[k] = dataclasses.replace(o, motion=dataclasses.replace(
                o.motion, pitch_rad=pitch_rad, pitch_auto=False, keep_pitch=False, **elbow))
    return out


def pen_pitch_scope(ops, op_index: int) -> list[int]:
    """The pen's commands (with a motion) that a `pen pitch` written for ``ops[op_index]`` holds
    the pen at, which its trial plans with it and judges: the taking of the pen before it through
    its return after it; and, for taking or returning the pen (which take the first drawing's
    pitch), the first drawing's, from its taking to its return."""
    def session(at: int) -> list[int]:
        first = next((k for k in range(at, -1, -1) if isinstance(ops[k], O.PickPenOp)), at)
        last = next((k for k in range(at, len(ops)) if isinstance(ops[k], O.ReturnPenOp)), at)
        return [k for k in range(first, last + 1) if isinstance(ops[k], _PEN_PITCH_OPS) and ops[k].motion is not None]

    scope = set(session(op_index)) | {op_index}
    if isinstance(ops[op_index], (O.PickPenOp, O.ReturnPenOp)):
        drawing = next((k for k, o in enumerate(ops) if isinstance(o, O.DrawOp)), None)
        scope |= set(session(drawing)) if drawing is not None else set()
    return sorted(k for k in scope if ops[k].motion is not None)


def _statement_runs(ops, op_index: int) -> list[int]:
    """The indices of every run of op ``op_index``'s statement (its calls, its repetitions): a
    pitch written on the statement is theirs all."""
    key = span_key(ops[op_index].span)
    return [k for k, o in enumerate(ops) if span_key(o.span) == key]


def _command_spots(op, spots: dict) -> list[str]:
    """The spots a cube command takes from and puts on (a flip's one spot), those that exist."""
    return [n for n in (getattr(op, "source", ""), getattr(op, "dest", ""), getattr(op, "spot", "")) if n in spots]


def _carried_room_help(checked, op, hit: Hit, margin_mm: float) -> str:
    """What to change when the cube in the gripper comes too near ``hit``'s object: spots further
    apart, where the stack it hits is nearer the command's own spots than a cube and the margin
    (else that does not help: a higher `clearance` carries it over), or a spot further from the
    holder or the knob."""
    if not hit.words.startswith("the stack at "):
        return f"leave it room: a spot further from {hit.words}, or a higher `clearance`"
    need = checked.scene.cube_size_mm + margin_mm
    spots = checked.scene.spots
    other = hit.words.removeprefix("the stack at ")
    own = _command_spots(op, spots)
    apart = min((float(np.linalg.norm(np.subtract(spots[n].position_mm, spots[other].position_mm)[:2]))
                 for n in own if n != other and other in spots), default=None)
    if apart is not None and apart >= need:  # far enough apart already: it is carried too low over it
        return (f"a higher `clearance`, so that it is carried over the stack at {other}, or spot `{other}` out of "
                "its way")
    return f"leave it room: spots at least {need:g} mm apart (the cube's width and the margin), or a higher `clearance`"


def _fingers_opened_less(checked, opening_mm: float) -> str:
    """', open only 35 mm round the 25 mm cube,': said when the planner opened the fingers less
    than its usual width to clear a neighbour (planner.cubes.cube_openings_mm), else ''."""
    from .planner.cubes import cube_openings_mm

    size = checked.scene.cube_size_mm
    usual = cube_openings_mm(checked.robot.profile, size)[0]
    if size < opening_mm < usual - 0.5:
        return f", open only {opening_mm:.0f} mm round the {size:g} mm cube,"
    return ""


def _start_room_help(checked, hit: Hit) -> str:
    """The arm is where it starts (the profile's home pose, before the first command moves it), and
    ``hit``'s object stands there: no setting of the command helps, the scene must change."""
    spot = hit.words.removeprefix("the stack at ")
    where = f"spot `{spot}`" if spot in checked.scene.spots else "the plate" if "plate" in hit.words else hit.words
    return (f"the arm is at its start here, the robot profile's home pose, and {hit.words} stands in it: move "
            f"{where} away from the arm's start (`arm plot --geometry` draws both)")


BASE_LINK = "base"  # the collision model's link that turns on the base's axis and does not move off it


def base_link(robot):
    """The profile's collision capsule of the robot's base (``BASE_LINK``), or None without one."""
    model = robot.profile.collision
    return next((link for link in model.links if link.name == BASE_LINK), None) if model else None


def _base_room_help(checked, hit: Hit, margin_mm: float) -> str | None:
    """Where to put what the robot's base comes too near: the base turns about its axis and stays
    where it is, so no pose, pitch or `clearance` takes it further away; None for another part.
    The distance is the base's radius, the object's own reach towards it and the margin: a cube's
    half (cubes face the base), the holder's radius, the plate's (and its knob's, wherever it is)."""
    base = base_link(checked.robot)
    if base is None or hit.part != PART_WORDS.get(BASE_LINK, BASE_LINK):
        return None
    scene = checked.scene
    name = hit.words.removeprefix("the stack at ")
    if name in scene.spots:
        what, xy, reach = f"put spot `{name}`", scene.spots[name].position_mm[:2], scene.cube_size_mm / 2
    elif hit.words == "the pen holder":
        what, xy, reach = "put the pen holder", scene.pen_holder_mm[:2], HOLDER_RADIUS_MM
    elif scene.plate is not None and hit.words in ("the plate", "the plate's knob"):
        knob = KNOB_RADIUS_MM if hit.words == "the plate's knob" else 0.0
        what, xy, reach = "put the plate's centre", scene.plate.center_mm[:2], scene.plate.radius_mm + knob
    else:
        return None
    needed = math.ceil(base.radius_mm + reach + margin_mm)
    xy = np.asarray(xy, dtype=float)
    out = xy / np.linalg.norm(xy) if np.linalg.norm(xy) > 1e-6 else np.array([1.0, 0.0])
    to = np.sign(out) * np.ceil(np.abs(out) * max(needed, float(np.linalg.norm(xy))) - 1e-9) + 0.0  # whole mm, outward
    return (f"the robot's base turns where it stands, so no pose or `clearance` keeps it further off: {what} at "
            f"least {needed} mm from the base's axis (0, 0) (at ({to[0]:.0f}, {to[1]:.0f}))")


def _room_help(op, higher: str, hit: Hit, margin_mm: float, share: float, label: str = "", opened: str = "",
               room: str | None = None) -> str:
    """What to change when the arm comes too near an object during ``op`` (in its segment
    ``label``): what that command lets the program choose (a task's `clearance`, the pen's lift,
    a motion's own target, pitch and elbow, the spots of a cube's neighbours). ``opened``: how
    little the fingers were opened (``_fingers_opened_less``); ``room``: how far a neighbouring
    spot must move (``_spot_room``), or (the command's own spot, how far) from an object that is
    not a stack (``_own_spot_room``)."""
    first = "or a `move to` a point clear of it first"
    if isinstance(op, (O.MoveCubeOp, O.FlipCubeOp)) and label in _AT_THE_CUBE + _UP_FROM_THE_SPOT and (
            hit.words.startswith("the stack") or isinstance(room, tuple)):
        flip = ", or move it without a flip (a flip grips the cube from the side)" if op.flip_rad else ""
        where = "where the cube is set down" if label in ("place", "release", "back out", "retreat") \
            else "where it is taken"
        fingers = "finger" in hit.part
        who, are, them = (f"the fingers{opened}", "are", "them") if fingers else (f"the {hit.part}", "is", "it")
        if isinstance(room, tuple):  # the command's own spot, away from the object
            spot, far = room
            put = f"`{spot}` " + (far.replace("from it", f"from {hit.words}") if far else f"further from {hit.words}")
        else:
            put = f"`{hit.words.removeprefix('the stack at ')}` {room or f'further from {where}'}"
        rise = "rise" if fingers else "rises"
        here = (f"{are} at the cube's own level here, where `clearance` does not lift {them}" if label in _AT_THE_CUBE
                else f"{rise} straight up from the spot here, where `clearance` does not move {them} aside")
        return f"{who} {here}: put spot {put}{flip}"
    at_the_knob = "knob" in label and "above" not in label
    if isinstance(op, O.RotatePlateOp) and at_the_knob and hit.words.startswith("the stack"):
        return ("the fingers open round the knob at the plate's edge, where `clearance` does not lift them: keep "
                "the cubes on the plate nearer its centre, or further from the knob")
    if isinstance(op, _TASKS_WITH_CLEARANCE):
        return f"give it more room: a higher `clearance`, {first}"
    if isinstance(op, (O.DrawOp, O.ReturnPenOp, O.PickPenOp)):
        return (f"give it more room: a higher {higher}, {first}" if higher.startswith("`pen lift`")
                else f"give it more room: another `pen pitch` or `elbow`, {first}")
    short = margin_mm - hit.distance_mm
    if share > 1.0 - 1e-9:  # where the motion ends: its own target is too near
        return (f"its target is too near {hit.words}: move the target {math.ceil(short * 10) / 10:g} mm or more "
                f"further from it, or use another `pitch` or `elbow`")
    return f"keep the path clear of it: another target, `pitch` or `elbow`, {first}"


def _pen_lift_before(ops, index: int) -> float | None:
    """The `pen lift` (mm) of the drawing at ``ops[index]``, or of the last one before it (a
    `return pen` leaves from that drawing's lifted pen)."""
    for op in reversed(ops[:index + 1]):
        if isinstance(op, O.DrawOp):
            return op.pen_lift_mm
    return None


def colliding_rows(checked, plan: Plan, s: Samples) -> np.ndarray:
    """Bool (N,): the samples where some part is within the margin of something (for the plots)."""
    out = np.zeros(len(s), dtype=bool)
    _sweep_program(checked, plan, s, out)
    return out


def _sweep_program(checked, plan: "Plan", s: "Samples", touched: np.ndarray | None = None):
    """``sweep_hits`` over a program's samples that have joints (not the start row): (hits, the
    sample rows they index, the margin), or None when there is nothing to check. ``touched``
    (N,), if given, is set at every sample too near something."""
    model = checked.robot.profile.collision
    if model is None or not plan.segments or len(s) < 2:
        return None
    margin = model.margin_for(checked.scene.collision_margin_mm)
    rows = np.flatnonzero(np.all(np.isfinite(s.q), axis=1) & (s.segment >= 0))
    if rows.size == 0:
        return None
    near = None if touched is None else np.zeros(rows.size, dtype=bool)
    found = sweep_hits(checked.robot, program_objects(checked, plan), plan.segments, s.segment[rows], s.q[rows],
                       s.gripper_mm[rows], margin, near)
    if touched is not None:
        touched[rows[near]] = True
    return found, rows, margin


def declaration_diagnostics(checked) -> list[Diagnostic]:
    """Scenes that cannot exist: spots whose cubes overlap, a spot on the robot's base, under the
    plate or the paper; a pen holder on the base, on a spot's cubes or on the plate; the paper under
    the plate or the holder. Each is an error at the (later) declaration (the paper's, for the paper)."""
    return (_spot_diagnostics(checked) + _holder_diagnostics(checked) + _plate_diagnostics(checked)
            + _paper_diagnostics(checked))


def _paper_diagnostics(checked) -> list[Diagnostic]:
    """The paper (where the program draws, ``paper_object``) under the plate or the pen holder:
    both stand on the table, so no drawing can be made there."""
    scene = checked.scene
    paper = paper_object(checked)
    if paper is None:
        return []
    center, half = np.asarray(paper.shape.center_mm[:2]), np.asarray(paper.shape.half_mm[:2])
    span = scene.paper_span or checked.ops[0].span
    out = []
    others = [o for o in scene_objects(scene, {}, []) if o.key in (("holder",), ("plate",))]
    for obj in others:
        xy, radius = np.asarray(obj.shape.center_xy_mm), obj.shape.radius_mm
        off = np.abs(xy - center) - half  # the disc's centre from the sheet's edges (signed: - inside)
        gap = float(np.linalg.norm(np.maximum(off, 0.0))) if (off > 0).any() else float(off.max())
        if gap >= radius:
            continue
        declared = scene.plate.span if obj.key == ("plate",) else scene.pen_holder_span
        what = obj.words.removeprefix("the ")
        out.append(error("E0313", f"the paper lies under {obj.words}", span,
                         f"{obj.words} reaches {radius - gap:.0f} mm into the paper, which lies "
                         f"{PAPER_BEYOND_DRAWING_MM:g} mm beyond what is drawn on it",
                         help=f"draw at least {math.ceil(radius - gap + 1):.0f} mm further from the {what}, or "
                              f"move the {what}",
                         related=((declared, f"{obj.words} is here"),) if declared is not None else ()))
    return out


def _plate_diagnostics(checked) -> list[Diagnostic]:
    plate = checked.scene.plate
    base = base_link(checked.robot)
    if plate is None or base is None:
        return []
    off = float(np.hypot(plate.center_mm[0], plate.center_mm[1]))
    reach = plate.radius_mm + KNOB_RADIUS_MM  # its knob stands on the edge
    if off >= base.radius_mm + reach:
        return []
    return [error("E0313", "the plate is on the robot's base", plate.span,
                  f"its edge and knob come within {max(off - reach, 0.0):.0f} mm of the base axis; the base is "
                  f"{base.radius_mm:g} mm wide around it",
                  help=f"move its centre at least {base.radius_mm + reach + 5:.0f} mm from (0, 0), or make it smaller")]


def _holder_diagnostics(checked) -> list[Diagnostic]:
    scene = checked.scene
    if scene.pen_holder_mm is None or scene.pen_holder_span is None:
        return []
    holder = next(o for o in scene_objects(scene, {}, []) if o.key == ("holder",)).shape
    hx, hy = holder.center_xy_mm
    out = []
    base = base_link(checked.robot)
    off = math.hypot(hx, hy)
    if base is not None and off < base.radius_mm + holder.radius_mm:
        out.append(error("E0313", "the pen holder is on the robot's base", scene.pen_holder_span,
                         f"{off:.0f} mm from the base axis; the base reaches {base.radius_mm:g} mm around it",
                         help=f"move it out, at least {base.radius_mm + holder.radius_mm + 5:.0f} mm from (0, 0)"))
    tip = checked.robot.profile.pen_tip_mm
    if tip > scene.pen_holder_mm[2] + 1e-9:  # the pen stands in its holder: its tip (at any pitch) above the table
        out.append(error("E0313", "the pen holder is too low for the pen", scene.pen_holder_span,
                         f"the pen's grip point is {scene.pen_holder_mm[2]:g} mm above the table, and its tip "
                         f"{tip:g} mm beyond it (the robot profile's `pen_tip_mm`): it would stand in the table",
                         help=f"raise the holder's grip point to z {math.ceil(tip):.0f} mm or more, or check "
                              "`[drawing] pen_tip_mm` in the robot profile"))
    size = scene.cube_size_mm
    for name, spot in scene.spots.items():
        x, y, z = spot.position_mm
        gap = math.hypot(x - hx, y - hy)
        if gap < holder.radius_mm + size / 2 and z < holder.z_mm[1]:
            out.append(error("E0313", "the pen holder stands where a spot is", scene.pen_holder_span,
                             f"{gap:.0f} mm from spot `{name}`, whose cubes are {size:g} mm wide",
                             help=f"put it at least {holder.radius_mm + size / 2 + 5:.0f} mm from the spot",
                             related=((spot.span, f"`{name}` is here"),)))
    plate = scene.plate
    if plate is not None:
        gap = float(np.hypot(hx - plate.center_mm[0], hy - plate.center_mm[1]))
        if gap < plate.radius_mm + holder.radius_mm:
            out.append(error("E0313", "the pen holder is on the plate", scene.pen_holder_span,
                             f"{gap:.0f} mm from the plate's centre; the plate is {plate.radius_mm:g} mm wide",
                             help="put it beside the plate: it would turn with it",
                             related=((plate.span, "the plate"),)))
    return out


def _spot_diagnostics(checked) -> list[Diagnostic]:
    scene = checked.scene
    out = []
    size = scene.cube_size_mm
    base = base_link(checked.robot)
    spots = list(scene.spots.values())
    paper = paper_object(checked)  # (every drawing's points: once, not per spot)
    for i, spot in enumerate(spots):
        p = np.asarray(spot.position_mm, dtype=float)
        for other in spots[:i]:
            q = np.asarray(other.position_mm, dtype=float)
            gap = float(np.linalg.norm(p[:2] - q[:2]))
            if gap < size and abs(p[2] - q[2]) < size:
                out.append(error("E0313", "two spots overlap", spot.span,
                                 f"{gap:.0f} mm from `{other.name}`, and the cubes are {size:g} mm wide",
                                 help=f"put the spots at least {size:g} mm apart",
                                 related=((other.span, f"`{other.name}` is here"),)))
        if base is not None and float(np.linalg.norm(p[:2])) < base.radius_mm + size / 2 and p[2] < 80.0:
            out.append(error("E0313", "the spot is on the robot's base", spot.span,
                             f"{np.linalg.norm(p[:2]):.0f} mm from the base axis; the base is "
                             f"{base.radius_mm:g} mm wide around it", help="move it out, at least "
                             f"{base.radius_mm + size / 2 + 5:.0f} mm from (0, 0)"))
        if paper is not None and p[2] < paper.shape.half_mm[2] * 2 - 1e-6:
            off = np.abs(p[:2] - np.asarray(paper.shape.center_mm[:2])) - np.asarray(paper.shape.half_mm[:2])
            if np.all(off < size / 2):
                where = "under" if checked.scene.paper_z_mm > 0 else "on"  # (paper on the table: a cube on it)
                out.append(error("E0313", f"the spot is {where} the paper", spot.span,
                                 f"at z {p[2]:g} mm, where the paper (z {checked.scene.paper_z_mm:g} mm, around what "
                                 "is drawn on it) lies", help="move the spot away from the drawing, at least "
                                 f"{PAPER_BEYOND_DRAWING_MM:g} mm beyond it and half a cube more"))
        plate = scene.plate
        if plate is not None:
            off = float(np.linalg.norm(p[:2] - plate.center_mm[:2]))
            if off < plate.radius_mm + size / 2 and p[2] < plate.center_mm[2] - 1e-6:
                out.append(error("E0313", "the spot is under the plate", spot.span,
                                 f"at z {p[2]:g} mm, {off:.0f} mm from the plate's centre; its top is at "
                                 f"z {plate.center_mm[2]:g} mm", help=f"put it on the plate, at z "
                                 f"{plate.center_mm[2]:g} mm, or beside it", related=((plate.span, "the plate"),)))
    return out
