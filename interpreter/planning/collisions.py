"""The dry run's collision check: every sample of every motion against the scene and the arm itself.

The arm's parts are the profile's capsules (``[collision]``); the scene's objects come from the
program and the world state of each segment: every cube of every stack (a box turned to face the
robot, ``cube size`` on a side), the pen holder (a cylinder below the pen), the plate (a disc from
the table up to its top) and its knob. What the gripper means to touch is exempt where it does:
the cube being moved, from the grasp on (``Segment.touching``); the holder while the pen is taken
or returned; the knob while the plate is turned. Everything else keeps the margin (the program's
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

import numpy as np

from armscript.robot import collision as col

from ..language.diagnostics import Diagnostic, error
from .planner import Plan
from .sampler import Samples

HOLDER_RADIUS_MM = 15.0  # the pen holder: a cylinder this wide ...
HOLDER_BELOW_GRIP_MM = 10.0  # ... up to this far below the pen's grip point
KNOB_RADIUS_MM = 8.0
PART_WORDS = {"base": "base", "upper_arm": "upper arm", "forearm": "forearm", "gripper": "gripper",
              "finger_left": "left finger", "finger_right": "right finger"}


@dataclass(frozen=True)
class SceneObject:
    key: tuple  # ("cube", spot, level) | ("holder",) | ("plate",) | ("knob", angle)
    shape: object  # collision.Box | collision.Cylinder
    words: str  # how a diagnostic names it


def _objects(checked, plan: Plan) -> list[SceneObject]:
    scene = checked.scene
    size = scene.cube_size_mm
    out = []
    most = {name: max([s.stacks.get(name, 0) for s in plan.segments] + [scene.initial_stacks.get(name, 0)])
            for name in scene.spots}
    for name, spot in scene.spots.items():
        x, y, z = spot.position_mm
        yaw = math.atan2(y, x)
        for level in range(most[name]):
            box = col.Box(f"cube {name}{level}", (x, y, z + level * size + size / 2), (size / 2,) * 3, yaw)
            out.append(SceneObject(("cube", name, level), box, f"the stack at {name}"))
    if scene.pen_holder_mm is not None:
        hx, hy, hz = scene.pen_holder_mm
        top = max(1.0, hz - HOLDER_BELOW_GRIP_MM)
        out.append(SceneObject(("holder",), col.Cylinder("holder", (hx, hy), HOLDER_RADIUS_MM, (0.0, top)),
                               "the pen holder"))
    if scene.plate is not None:
        c, r, k = scene.plate.center_mm, scene.plate.radius_mm, scene.plate.knob_height_mm
        out.append(SceneObject(("plate",), col.Cylinder("plate", (c[0], c[1]), r, (0.0, c[2])), "the plate"))
        for angle in sorted({s.plate_angle_rad for s in plan.segments} | {0.0}):
            th = math.pi + angle
            knob = col.Cylinder("knob", (c[0] + r * math.cos(th), c[1] + r * math.sin(th)), KNOB_RADIUS_MM,
                                (c[2], c[2] + k))
            out.append(SceneObject(("knob", angle), knob, "the plate's knob"))
    return out


def _active(obj: SceneObject, seg) -> bool:
    """Whether ``obj`` stands in the way during segment ``seg``."""
    kind = obj.key[0]
    if kind == "cube":
        _, name, level = obj.key
        return seg.stacks.get(name, 0) > level and obj.key not in seg.touching
    if kind == "knob":
        return obj.key[1] == seg.plate_angle_rad and ("knob",) not in seg.touching
    return obj.key not in seg.touching


def _bound_radius(shape) -> float:
    if isinstance(shape, col.Box):
        return float(np.linalg.norm(shape.half_mm))
    return math.hypot(shape.radius_mm, (shape.z_mm[1] - shape.z_mm[0]) / 2)


def _center(shape) -> np.ndarray:
    if isinstance(shape, col.Box):
        return np.asarray(shape.center_mm, dtype=float)
    return np.array([shape.center_xy_mm[0], shape.center_xy_mm[1], (shape.z_mm[0] + shape.z_mm[1]) / 2])


def check_collisions(checked, plan: Plan, s: Samples) -> list[Diagnostic]:
    """One diagnostic per command whose samples bring a part of the arm within the margin of an
    object (E0408) or of another part (E0409), at the closest sample."""
    model = checked.robot.profile.collision
    if model is None or not plan.segments or len(s) < 2:
        return []
    margin = model.margin_for(checked.scene.collision_margin_mm)
    ok = np.all(np.isfinite(s.q), axis=1)
    rows = np.flatnonzero(ok & (s.segment >= 0))
    if rows.size == 0:
        return []
    frames = checked.robot.frames(s.q[rows])
    a, b, radius = col.link_points(list(model.links), frames, s.gripper_mm[rows])
    seg_of = s.segment[rows]
    hits: dict[tuple, tuple] = {}  # (op_index, kind) -> (distance, row, part, words)

    def record(kind: str, dist: np.ndarray, part_idx: np.ndarray, sample_idx: np.ndarray, words) -> None:
        bad = dist < margin
        if not bad.any():
            return
        for k in np.flatnonzero(bad):
            seg = plan.segments[int(seg_of[sample_idx[k]])]
            key = (seg.op_index, kind)
            if key not in hits or dist[k] < hits[key][0]:
                hits[key] = (float(dist[k]), int(rows[sample_idx[k]]), int(part_idx[k]),
                             words(k) if callable(words) else words)

    for obj in _objects(checked, plan):
        seg_active = np.array([_active(obj, seg) for seg in plan.segments])
        active = seg_active[seg_of]
        if not active.any():
            continue
        center, bound = _center(obj.shape), _bound_radius(obj.shape)
        near = col.point_segment_distance(center[None, None, :], a, b) - radius[None, :] - bound < margin
        near &= active[:, None]
        if not near.any():
            continue
        si, li = np.nonzero(near)
        d, _ = col.capsule_object_distance(a[si, li][:, None], b[si, li][:, None], radius[li][:, None], obj.shape)
        record("object", d[:, 0], li, si, obj.words)
    names = model.links
    for i, j in model.self_pairs:
        # bounding spheres first: only the poses where the two parts may be within the margin
        ci, cj = (a[:, i] + b[:, i]) / 2, (a[:, j] + b[:, j]) / 2
        reach = (np.linalg.norm(b[:, i] - a[:, i], axis=1) + np.linalg.norm(b[:, j] - a[:, j], axis=1)) / 2
        near = np.flatnonzero(np.linalg.norm(ci - cj, axis=1) - reach - radius[i] - radius[j] < margin)
        if near.size == 0:
            continue
        d = col.capsule_capsule_distance(a[near, i], b[near, i], radius[i], a[near, j], b[near, j], radius[j])
        record("self", d, np.full(d.shape, i), near,
               lambda k, i=i, j=j: f"the {PART_WORDS.get(names[j].name, names[j].name)}")
    out = []
    for (op_index, kind), (dist, row, part, words) in sorted(hits.items(), key=lambda kv: kv[1][1]):
        seg = plan.segments[int(s.segment[row])]
        part_words = PART_WORDS.get(model.links[part].name, model.links[part].name)
        how = (f"passes {-dist:.1f} mm into {words}" if dist < 0 else
               f"comes within {dist:.1f} mm of {words} (the margin is {margin:g} mm)")
        pct = 100 * s.share[row]
        tool = checked.robot.fk(s.q[row:row + 1])[0][0]
        notes = [f"during `{seg.label}`, {pct:.0f}% of the way, at t = {s.t_s[row]:.2f} s, the tool at "
                 f"({tool[0]:.0f}, {tool[1]:.0f}, {tool[2]:.0f}) mm"]
        notes += [f"in a task called at {c}" for c in reversed(seg.call_stack)]
        if kind == "object":
            out.append(error("E0408", f"the arm would hit {words}", seg.span, f"the {part_words} {how}",
                             help="give it more room: a higher `clearance`, the other `elbow`, or a `move to` "
                                  "a point clear of it first", notes=tuple(notes)))
        else:
            out.append(error("E0409", "the arm would hit itself", seg.span, f"the {part_words} {how}",
                             help="choose a pose that folds the arm less: another pitch or `elbow`, or a target "
                                  "further from the base", notes=tuple(notes)))
    return out


def declaration_diagnostics(checked) -> list[Diagnostic]:
    """Scenes that cannot exist: spots whose cubes overlap, a spot on the robot's base, under the
    plate. Each is an error at the (later) declaration."""
    scene = checked.scene
    out = []
    size = scene.cube_size_mm
    model = checked.robot.profile.collision
    base = next((link for link in model.links if link.name == "base"), None) if model else None
    spots = list(scene.spots.values())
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
        plate = scene.plate
        if plate is not None:
            off = float(np.linalg.norm(p[:2] - plate.center_mm[:2]))
            if off < plate.radius_mm + size / 2 and p[2] < plate.center_mm[2] - 1e-6:
                out.append(error("E0313", "the spot is under the plate", spot.span,
                                 f"at z {p[2]:g} mm, {off:.0f} mm from the plate's centre; its top is at "
                                 f"z {plate.center_mm[2]:g} mm", help=f"put it on the plate, at z "
                                 f"{plate.center_mm[2]:g} mm, or beside it", related=((plate.span, "the plate"),)))
    return out
