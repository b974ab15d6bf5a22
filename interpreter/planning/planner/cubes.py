"""Cubes: ``move cube`` and ``flip cube`` as sequences of grasp transfers (report §2.2).

A transfer opens, rises, goes above the cube, comes in along the tool's own direction, grips,
lifts, carries, places at the stack's height, releases and retreats. A flip is a sequence of
transfers, each picking at one gripper pitch and placing at another: placing 90° higher than it
picked (vertical, -90°, to horizontal, 0°, in the report) turns the cube a quarter towards the
robot. ``_flip_route`` searches breadth-first for the shortest sequence whose grasps are all
reachable: flip while moving, on the spot, or by a detour to a free point where it can flip.
"""

from __future__ import annotations

import math
import weakref
from collections import deque

import numpy as np

from armscript.robot import collision
from armscript.robot import kinematics as kin
from armscript.robot.model import base_can_face

from ...language import ops as O
from .. import collisions
from ..reach_help import reach_command
from .avoid import clear_joint_move, hits
from .core import SQUEEZE_MM, PlanContext, fmt_point

GRASP_STEP_DEG = 5.0
GRASP_PITCHES_DEG = np.arange(-120.0, 30.0 + 1e-9, GRASP_STEP_DEG)  # from above-behind to slightly up
GRASP_LIMIT_ROOM_DEG = 2.0  # every joint of a grasp pose stays this far inside its limits
APPROACH_MM = 22.0  # the fingers come in along the tool's direction from this far back
# A flipped cube may be let go up to this far short of a quarter turn: released just above the
# table it settles flat (the stock gripper's reachable pitches span a little less than 90° at
# table height on most of the OpenManipulator-X's workspace).
FLIP_TOLERANCE_DEG = 10.0
# How much wider than the cube the fingers open to take it and let it go: the first that keeps them
# clear of what stands beside it (a neighbouring stack, the holder, the knob). 10 mm leaves 5 mm a
# side, more than the 4 mm in all a cube needs (E0312) and room for the arm's error.
OPENINGS_BEYOND_CUBE_MM = (25.0, 16.0, 10.0)
FINGER_WAY_STEP_MM = 3.0  # the fingers' way in and out is probed this finely


def move_cube(ctx: PlanContext, op: O.MoveCubeOp):
    ctx.current_force = op.force_percent
    ctx.touching = frozenset()  # the way to the cube is checked against it; from the reach on it is held
    for name in dict.fromkeys((op.source, op.dest)):
        turned_with_plate(ctx, name)
    _move_cube(ctx, op, op.source, op.dest, op.flip_rad, op.level_from, op.level_to)
    cube_moved(ctx, op)


def cube_moved(ctx: PlanContext, op: O.MoveCubeOp) -> None:
    """The world after ``op``: its source's top cube on its destination (also when its motion
    cannot be planned: the checker's world, and the levels of the later ops, have it moved)."""
    ctx.stacks[op.source] -= 1
    ctx.stacks[op.dest] += 1
    if not ctx.stacks[op.source]:
        ctx.placed_at_angle.pop(op.source, None)
    ctx.placed_at_angle.setdefault(op.dest, ctx.plate_angle)


def flip_cube(ctx: PlanContext, op: O.FlipCubeOp):
    ctx.current_force = op.force_percent
    ctx.touching = frozenset()  # as in move_cube
    turned_with_plate(ctx, op.spot)
    _move_cube(ctx, op, op.spot, op.spot, op.flip_rad, op.level, op.level)


PLATE_TURN_TOLERANCE_DEG = 0.5  # cubes on the plate this far from where they were put are not there


def turned_with_plate(ctx: PlanContext, name: str) -> None:
    """Fail (``E0316``) if the cubes of spot ``name`` lie on the plate, off its centre, and the
    plate has turned since they were put there: they went round with it, and the spot, a place on
    the table, is not where they are."""
    turn = ctx.spot_turns().get(name, 0.0)  # none at the centre, off the plate, or for an empty spot
    if abs(math.degrees(turn)) <= PLATE_TURN_TOLERANCE_DEG:
        return
    now = collisions.turned_point(ctx.scene, ctx.scene.spots[name].position_mm, turn)
    back = math.degrees(ctx.placed_at_angle[name])
    ctx.fail("E0316", f"the cubes on `{name}` turned with the plate", f"the plate has turned {math.degrees(turn):.0f}° "
             f"since they were put there: they are at ({now[0]:.0f}, {now[1]:.0f}), not at the spot",
             help=f"turn the plate back first (`rotate_plate to {back:g} deg`), or keep cubes at its centre "
                  "(turning does not move them there)")


def _past_the_base_range(ctx: PlanContext, point_mm) -> bool:
    """Whether the base cannot face ``point_mm`` with ``GRASP_LIMIT_ROOM_DEG`` to spare."""
    return not base_can_face(ctx.robot, point_mm, math.radians(GRASP_LIMIT_ROOM_DEG))


def _move_cube(ctx: PlanContext, op, src: str, dst: str, flip_rad: float, level_from: int, level_to: int) -> None:
    spots = ctx.scene.spots
    a = _grasp_point(ctx, spots[src].position_mm, level_from)
    b = _grasp_point(ctx, spots[dst].position_mm, level_to)
    quarter = int(round(flip_rad / (math.pi / 2)))
    quarter = (quarter + 2) % 4 - 2 if abs(quarter) > 2 else quarter  # 270° is -90°
    points = {"src": a, "dst": b}
    masks = {"src": _grasp_mask(ctx, a), "dst": _grasp_mask(ctx, b)}
    route = _flip_route(ctx, masks, quarter)
    if route is None:
        via = _detour_point(ctx, [s.position_mm for s in spots.values()], needs_flip=quarter != 0)
        if via is not None:
            points["via"] = _grasp_point(ctx, via, 0)
            masks["via"] = _grasp_mask(ctx, points["via"])
            route = _flip_route(ctx, masks, quarter)
    if route is None:
        what = {0: "move", 1: "flip towards the robot", -1: "flip away from the robot", 2: "flip by 180°",
                -2: "flip by 180°"}[quarter]
        reach = {name: _format_pitch_set(masks[key]) for name, key in ((src, "src"), (dst, "dst"))}
        # on a stack the grasp is its height up: say so, it may be the height that is out of reach
        at = {key: f"{name} ({_ordinal(level + 1)} cube up, z {points[key][2]:.0f} mm)" if level else name
              for key, name, level in (("src", src, level_from), ("dst", dst, level_to))}
        behind = [name for name, key in ((src, "src"), (dst, "dst")) if not masks[key].any()
                  and _past_the_base_range(ctx, points[key])]
        unreached = next((points[key] for key in ("src", "dst") if not masks[key].any()), points["src"])
        help = ("move the spots to where the arm reaches both from above and from the side "
                "(200-260 mm out), or keep the stacks lower; "
                f"{reach_command(ctx.op.span.file if ctx.op.span else None, float(unreached[2]))} shows where")
        if behind:
            lo, hi = np.degrees(ctx.robot.joint_limits_rad[0])
            names = list(dict.fromkeys(behind))
            it, are = ("it", "is") if len(names) == 1 else ("them", "are")
            help = (f"{' and '.join(f'`{n}`' for n in names)} {are} behind the robot, where the base (which turns "
                    f"{lo:.0f}° to {hi:.0f}°) cannot face {it} with {GRASP_LIMIT_ROOM_DEG:g}° to spare: move {it} a "
                    "little to one side")
        ctx.fail("E0402", f"no sequence of grasps can {what} this cube", "no reachable grasps for it",
                 help=help,
                  notes=(f"grasp pitches reachable at {at['src']}: {reach[src]}; at {at['dst']}: {reach[dst]}",))
    width = ctx.scene.cube_size_mm
    names = {"src": src, "dst": dst, "via": "a detour point"}
    beneath = {"src": _beneath(ctx, src, level_from), "dst": _beneath(ctx, dst, level_to), "via": frozenset()}
    steps = []
    for frm, pa, to, pb in route:
        place = points[to] + np.array([0.0, 0.0, release_lift_mm(width, pa, pb)])
        _transfer(ctx, points[frm], math.radians(pa), place, math.radians(pb), op.motion, width,
                  f"{names[frm]} -> {names[to]}", (beneath[frm], beneath[to]), held=("cube", src, level_from))
        lifted = release_lift_mm(width, pa, pb)
        steps.append(f"{names[frm]} at {pa:.0f}° -> {names[to]} at {pb:.0f}°"
                     + (f" (let go {lifted:.1f} mm higher: it turns {abs(pb - pa):.0f}°, not 90°)" if lifted > 0.05 else ""))
    if quarter == 0:
        strategy = "no flip"
    elif len(route) == 1:
        strategy = "flip while moving"
    elif any("via" in (f, t) for f, _, t, _ in route):
        strategy = f"detour via ({fmt_point(points['via'])}) to flip"
    else:
        strategy = "flip on the spot"
    ctx.explain(f"{strategy}: " + "; ".join(steps) + f"; travel up to z {_travel_z(ctx):.0f} mm")


def release_lift_mm(size_mm: float, pick_deg: float, place_deg: float) -> float:
    """How much higher than a flat cube's a cube is let go of when its flip falls short of a
    quarter turn (up to FLIP_TOLERANCE_DEG): tilted by t, its lowest edge is (size/2)(cos t +
    sin t) below its centre, not size/2, so it is released that much higher and drops flat
    instead of being pushed into what it is set on (2.0 mm for a 25 mm cube at 10°)."""
    turn = abs(place_deg - pick_deg)
    if turn < 1e-9:
        return 0.0
    tilt = math.radians(abs(90.0 - turn))
    return size_mm / 2 * (math.cos(tilt) + math.sin(tilt) - 1.0)


def _beneath(ctx: PlanContext, spot: str, level: int) -> frozenset:
    """What a cube at ``level`` of ``spot`` stands on (the collision check lets the carried cube
    touch it while it is lifted off or set down): the cube below, or the plate."""
    if level > 0:
        return frozenset({("cube", spot, level - 1)})
    plate = ctx.scene.plate
    p = np.asarray(ctx.scene.spots[spot].position_mm, dtype=float)
    if plate is not None and np.linalg.norm(p[:2] - plate.center_mm[:2]) < plate.radius_mm + ctx.scene.cube_size_mm:
        return frozenset({("plate",)})
    return frozenset()


def _travel_z(ctx: PlanContext) -> float:
    """Above the tallest stack (with the cube carried) plus the clearance."""
    size = ctx.scene.cube_size_mm
    tops = [ctx.scene.spots[name].position_mm[2] + n * size for name, n in ctx.stacks.items()]
    if ctx.scene.plate is not None:
        tops.append(ctx.scene.plate.center_mm[2] + ctx.scene.plate.knob_height_mm)
    return max(tops + [0.0]) + size + ctx.op.clearance_mm


def _grasp_point(ctx: PlanContext, base, level: int) -> np.ndarray:
    size = ctx.scene.cube_size_mm
    return np.asarray(base, dtype=float) + np.array([0.0, 0.0, level * size + size / 2])


def _highest_above(ctx: PlanContext, point, pitch: float) -> np.ndarray:
    """The highest point straight above ``point`` up to the travel height that is reachable at
    ``pitch`` (``point`` itself when none above it is)."""
    top = max(_travel_z(ctx), point[2])
    pts = np.repeat(np.asarray(point, dtype=float)[None, :], 24, axis=0)
    pts[:, 2] = np.linspace(top, point[2], 24)
    ok = _clear_reach(ctx, pts, np.full(len(pts), pitch))
    return pts[int(np.argmax(ok))] if ok.any() else np.asarray(point, dtype=float)


def _grasp_geometry(ctx: PlanContext, contact, pitch) -> dict:
    """The points of a grasp at ``pitch`` (rad, scalar or (M,)): the fingers come in along the
    tool's own direction from ``approach``, and leave straight up to ``lift``."""
    contact = np.asarray(contact, dtype=float)
    radial = contact[:2]
    norm = float(np.linalg.norm(radial))
    r_hat = radial / norm if norm > 1e-9 else np.array([1.0, 0.0])
    p = np.atleast_1d(np.asarray(pitch, dtype=float))
    tool_dir = np.stack([np.cos(p) * r_hat[0], np.cos(p) * r_hat[1], np.sin(p)], axis=1)  # (M, 3)
    approach = contact - tool_dir * APPROACH_MM
    rise = np.maximum(0.0, ctx.op.clearance_mm - (approach[:, 2] - contact[2]))
    pre = approach + np.stack([np.zeros_like(rise), np.zeros_like(rise), rise], axis=1)
    lift = np.repeat((contact + np.array([0.0, 0.0, ctx.op.clearance_mm]))[None, :], p.size, axis=0)
    return {"contact": np.repeat(contact[None, :], p.size, axis=0), "approach": approach, "pre": pre, "lift": lift}


def _grasp_mask(ctx: PlanContext, contact) -> np.ndarray:
    """Which of GRASP_PITCHES reach every point of a grasp of a cube at ``contact`` with the
    elbow and wrist clear of the table."""
    pitches = np.radians(GRASP_PITCHES_DEG)
    geo = _grasp_geometry(ctx, contact, pitches)
    ok = _clear_reach(ctx, np.concatenate(list(geo.values())), np.tile(pitches, len(geo)))  # one batch
    return ok.reshape(len(geo), pitches.size).all(axis=0)


_REACH_MEMO: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()  # Robot -> {key: mask}
REACH_MEMO_SIZE = 4096  # answers kept per robot (a few hundred bytes each)


def _clear_reach(ctx: PlanContext, points, pitches) -> np.ndarray:
    """Reachable at ``pitches`` with the elbow up and every joint ``GRASP_LIMIT_ROOM_DEG`` inside
    its limits, every frame above the tool clear of the table,
    and (with the profile's collision model) no part of the arm within the margin of another,
    the gripper open: grasps that fold the arm into itself are never chosen.

    A pure function of the robot, the points, the pitches and the collision margin: answers are
    kept per robot, so a process that checks a program again (the language server, after an
    edit) does not search the same grasps again."""
    points = np.ascontiguousarray(points, dtype=float)
    pitches = np.ascontiguousarray(pitches, dtype=float)
    memo = _REACH_MEMO.setdefault(ctx.robot, {})
    key = (points.tobytes(), pitches.tobytes(), ctx.scene.collision_margin_mm)
    found = memo.get(key)
    if found is None:
        if len(memo) >= REACH_MEMO_SIZE:
            memo.clear()
        found = memo[key] = _clear_reach_now(ctx, points, pitches)
    return found.copy()


def _clear_reach_now(ctx: PlanContext, points, pitches) -> np.ndarray:
    raw = kin.inverse(ctx.robot.geometry, points, pitches, True)
    ok = raw.status == kin.IKStatus.OK
    if ok.any():  # a grasp keeps room from every joint limit, for the settle correction and for error
        lim = ctx.robot.joint_limits_rad
        room = math.radians(GRASP_LIMIT_ROOM_DEG)
        ok[ok] = ((raw.q[ok] >= lim[:, 0] + room) & (raw.q[ok] <= lim[:, 1] - room)).all(axis=1)
    if ok.any():
        frames = ctx.robot.frames(raw.q[ok])
        clear = (frames[:, 2:4, 2, 3] >= ctx.profile.limits.table_clearance_mm).all(axis=1)
        ok[ok] = clear
        frames = frames[clear]
    model = ctx.profile.collision
    if ok.any() and model is not None and model.self_pairs:
        d, _ = collision.self_distances(model, frames, np.full(len(frames), ctx.profile.gripper.opening_mm[1]))
        ok[ok] = d.min(axis=1) >= model.margin_for(ctx.scene.collision_margin_mm)
    return ok


def _transfer(ctx: PlanContext, a, pitch_a: float, b, pitch_b: float, motion: O.Motion, width: float,
              label: str, beneath: tuple = (frozenset(), frozenset()), held: tuple | None = None) -> None:
    """Pick the cube at point a with the gripper at pitch_a, place it at b at pitch_b; from the
    grip to the release it is an obstacle in the gripper, free to touch only what it stands on
    (``beneath``: at a, at b) while it is lifted off and set down. The gripper may touch the cube
    ``held`` (its collision key) from the approach on, for the rest of the command; the way to
    its first grasp is checked against it."""
    carry = O.Motion(None, False, True, None, None, motion.joint_speed_rad_s, motion.profile, motion.ramp_share,
                     False)
    lin = O.Motion(None, False, True, None, motion.speed_mm_s or 50.0, None, motion.profile, motion.ramp_share,
                   True)
    ga = {k: v[0] for k, v in _grasp_geometry(ctx, a, pitch_a).items()}
    gb = {k: v[0] for k, v in _grasp_geometry(ctx, b, pitch_b).items()}
    pre_a = _highest_above(ctx, ga["pre"], pitch_a)
    touching = ctx.touching | {held} if held is not None else ctx.touching
    take_mm = _opening(ctx, [pre_a, ga["approach"], ga["contact"]], pitch_a, touching, beneath[0],
                       f"to take the cube ({label})", now_mm=ctx.gripper_mm)
    if abs(ctx.gripper_mm - take_mm) > 1e-6:
        ctx.grip(take_mm, ctx.op.force_percent, "open")
    clear_joint_move(ctx, ctx.solve(pre_a, pitch_a, True, f"above the cube ({label})"), carry, f"above {label}")
    ctx.touching = touching
    # from the approach to the lift, and from the place to the back-out, the fingers work at the cube's
    # own level: they come near what it stands on, not into it (the margin does not apply there)
    ctx.resting_on = beneath[0]
    ctx.straight(ga["approach"], pitch_a, lin, "approach")
    ctx.straight(ga["contact"], pitch_a, lin, "reach in", settle=True)
    ctx.current_force = ctx.op.force_percent
    ctx.grip(width - SQUEEZE_MM, ctx.op.force_percent, "grip the cube", expect_object_mm=width)
    ctx.carried_mm = width
    ctx.straight(_highest_above(ctx, ga["lift"], pitch_a), pitch_a, lin, "lift")
    ctx.resting_on = frozenset()
    lift_b = _highest_above(ctx, gb["lift"], pitch_b)
    clear_joint_move(ctx, ctx.solve(lift_b, pitch_b, True, f"above the place ({label})"), carry, "carry")
    ctx.resting_on = beneath[1]
    ctx.straight(gb["contact"], pitch_b, lin, "place", settle=True)
    ctx.carried_mm = 0.0
    retreat = _highest_above(ctx, gb["pre"], pitch_b)
    let_go_mm = _opening(ctx, [gb["contact"], gb["approach"], retreat], pitch_b, ctx.touching, beneath[1],
                         f"to let the cube go ({label})")
    ctx.grip(let_go_mm, ctx.op.force_percent, "release")
    ctx.straight(gb["approach"], pitch_b, lin, "back out")
    ctx.resting_on = frozenset()
    ctx.straight(retreat, pitch_b, lin, "retreat")


def _opening(ctx: PlanContext, way, pitch: float, touching: frozenset, resting_on: frozenset, what: str,
             now_mm: float | None = None) -> float:
    """How wide (mm) the fingers open for their way ``way`` (tool points, mm, at ``pitch`` rad) in
    to a cube or out from it: the gripper as it is (``now_mm``) if at least the widest of
    OPENINGS_BEYOND_CUBE_MM, else the widest of them that keeps the fingers clear of what stands
    beside the cube (the cube itself is in ``touching``, what it stands on in ``resting_on``). A
    narrower one is explained. When none is clear it is the one that comes least near (the widest
    of equals), and the dry run reports the hit."""
    widths = cube_openings_mm(ctx.profile, ctx.scene.cube_size_mm)
    if now_mm is not None and now_mm >= widths[0] - 1e-6:
        widths = [now_mm] + widths[1 if now_mm - widths[0] < 1e-6 else 0:]  # open wide enough already
    if ctx.profile.collision is None:
        return widths[0]
    way = np.asarray(way, dtype=float)
    legs = [np.linspace(p, q, max(2, int(math.ceil(np.linalg.norm(q - p) / FINGER_WAY_STEP_MM)) + 1))
            for p, q in zip(way[:-1], way[1:])]
    points = np.concatenate(legs)
    raw = kin.inverse(ctx.robot.geometry, points, np.full(len(points), pitch), True)
    if not (raw.status == kin.IKStatus.OK).all():
        return widths[0]  # a way out of reach: the plan itself says so where it goes there
    world = {**ctx.world(), "touching": touching, "resting_on": resting_on, "carried_mm": 0.0}
    found = []
    for width in widths:
        found.append(hits(ctx, [raw.q], gripper_mm=width, world=world)[0])
        if found[-1] is None:
            break
    if found[-1] is None:
        chosen, still = len(found) - 1, ""
    else:  # none clears: the one that comes least near (the widest of equals), and the dry run says the rest
        depth = [-hit.distance_mm for hit in found]
        chosen = next(i for i, d in enumerate(depth) if d <= min(depth) + 0.05)
        still = f", and still {collisions.describe(found[chosen], _margin_mm(ctx)).removeprefix('the ')}"
    if chosen == 0:
        return widths[0]
    ctx.explain(f"the fingers open {widths[chosen]:.0f} mm {what}, not {widths[0]:.0f} mm: opened wider, "
                f"{collisions.describe(found[0], _margin_mm(ctx))}{still}")
    return widths[chosen]


def cube_openings_mm(profile, size_mm: float) -> list[float]:
    """The openings (mm) the fingers may take a cube of ``size_mm`` with, the usual one first:
    OPENINGS_BEYOND_CUBE_MM wider than it, as far as the gripper opens."""
    return [min(profile.gripper.opening_mm[1], size_mm + extra) for extra in OPENINGS_BEYOND_CUBE_MM]


def _margin_mm(ctx: PlanContext) -> float:
    """The collision margin the program's scene asks for (mm)."""
    return ctx.profile.collision.margin_for(ctx.scene.collision_margin_mm)


def _flip_route(ctx: PlanContext, masks: dict, quarter_turns: int):
    """Shortest sequence of transfers from 'src' to 'dst' turning the cube ``quarter_turns``
    (+1: the place pitch is 90° above the pick pitch, a quarter towards the robot).

    ``masks`` maps each location to its reachable grasp pitches (GRASP_PITCHES_DEG). Returns
    [(from, pitch_deg, to, pitch_deg), ...] with pick pitches as near -90° as they can be."""
    n = GRASP_PITCHES_DEG.size
    shifts = [int(round(d / GRASP_STEP_DEG)) for d in np.arange(90.0, 90.0 - FLIP_TOLERANCE_DEG - 1e-9,
                                                                -GRASP_STEP_DEG)]

    def pairs(a: str, b: str, step: int):
        """(pick index mask, place offset in grid steps) for the best turn available."""
        ma, mb = masks[a], masks[b]
        for k in ([0] if step == 0 else [step * sh for sh in shifts]):
            ok = np.zeros(n, dtype=bool)
            if k >= 0:
                ok[:n - k] = ma[:n - k] & mb[k:]
            else:
                ok[-k:] = ma[-k:] & mb[:n + k]
            if ok.any():
                return ok, k
        return np.zeros(n, dtype=bool), 0

    start = ("src", 0)
    queue = deque([(start, [])])
    seen = {start}
    while queue:
        (loc, turns), route = queue.popleft()
        if loc == "dst" and turns == quarter_turns and route:
            return [_choose_pitches(masks, r, pairs) for r in route]
        if len(route) >= 4:
            continue
        for nxt in masks:
            for step in (0, 1, -1):
                if nxt == loc and step == 0:
                    continue  # putting it back as it was does nothing
                state = (nxt, turns + step)
                if abs(state[1]) > 2 or state in seen or not pairs(loc, nxt, step)[0].any():
                    continue
                seen.add(state)
                queue.append((state, route + [(loc, nxt, step)]))
    return None


def _choose_pitches(masks, transfer, pairs):
    """The pick and place pitches (deg) of one transfer: the pick as near vertical as allowed."""
    frm, to, step = transfer
    ok, k = pairs(frm, to, step)
    candidates = GRASP_PITCHES_DEG[ok]
    pick = float(candidates[np.argmin(np.abs(candidates + 90.0))])
    return frm, pick, to, pick + k * GRASP_STEP_DEG


HOLDER_ROOM_MM = 40.0  # a detour point keeps this much more than a spot's room from the pen holder


def _detour_point(ctx: PlanContext, avoid: list, needs_flip: bool) -> np.ndarray | None:
    """A free table point, away from every spot, the plate and the pen holder, where a cube can be
    flipped."""
    size = ctx.scene.cube_size_mm
    shift = int(round((90 - FLIP_TOLERANCE_DEG) / GRASP_STEP_DEG))
    for r in np.arange(180.0, 330.0, 10.0):
        for deg in sorted(range(-60, 61, 10), key=abs):
            ang = math.radians(deg)
            p = np.array([r * math.cos(ang), r * math.sin(ang), 0.0])
            if any(np.linalg.norm(p[:2] - q[:2]) < 2.5 * size for q in avoid):
                continue
            plate = ctx.scene.plate
            if plate is not None and np.linalg.norm(p[:2] - plate.center_mm[:2]) < plate.radius_mm + size:
                continue
            holder = ctx.scene.pen_holder_mm  # a flip there swings the open fingers round it
            if holder is not None and np.linalg.norm(p[:2] - np.asarray(holder)[:2]) < 2.5 * size + HOLDER_ROOM_MM:
                continue
            m = _grasp_mask(ctx, _grasp_point(ctx, p, 0))
            if not needs_flip and m.any() or (m[:-shift] & m[shift:]).any():
                return p
    return None


def _format_pitch_set(mask: np.ndarray) -> str:
    """'-120°…-15°' style text for the grasp pitches a mask allows, 'none' when empty."""
    if not mask.any():
        return "none"
    runs, start = [], None
    for i, ok in enumerate(list(mask) + [False]):
        if ok and start is None:
            start = i
        elif not ok and start is not None:
            runs.append((GRASP_PITCHES_DEG[start], GRASP_PITCHES_DEG[i - 1]))
            start = None
    return ", ".join(f"{lo:.0f}°…{hi:.0f}°" if lo != hi else f"{lo:.0f}°" for lo, hi in runs)


def _ordinal(n: int) -> str:
    return f"{n}{'th' if 10 <= n % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(n % 10, 'th')}"
