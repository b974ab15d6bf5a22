"""The turntable: ``rotate_plate by / to / face`` by dragging its knob (report §4).

Each drag turns the plate at most 120°, gripping the knob at one pitch that reaches the whole
circle and the points above its ends; ``face`` uses the report's object alignment (§4.2).
"""

from __future__ import annotations

import math

import numpy as np

from armscript.robot.model import fmt_deg

from ...language import ops as O
from ...wording import counted
from .avoid import clear_joint_move
from .core import SQUEEZE_MM, PlanContext, fmt_point, on_plate_off_centre
from .cubes import GRASP_PITCHES_DEG

KNOB_WIDTH_MM = 12.0  # the plate's knob, where the fingers hold it


def _turn_rad(ctx: PlanContext, op: O.RotatePlateOp) -> float:
    """How far (rad, counter-clockwise) ``op`` turns the plate from where it is now."""
    if op.mode == "by":
        return op.angle_rad
    if op.mode == "to":
        return op.angle_rad - ctx.plate_angle
    return face_turn(op.face_point_mm[:2], ctx.scene.plate.center_mm[:2])[0]


def plate_turned(ctx: PlanContext, op: O.RotatePlateOp) -> None:
    """The world after ``op``, when its drags cannot be planned: the plate at the angle it asks for
    (as the checker's world has it)."""
    ctx.plate_angle += _turn_rad(ctx, op)


def rotate_plate(ctx: PlanContext, op: O.RotatePlateOp):
    plate = ctx.scene.plate
    delta = _turn_rad(ctx, op)
    if op.mode == "face":
        p_new = face_turn(op.face_point_mm[:2], plate.center_mm[:2])[1]
        ctx.explain(f"object alignment (report §4.2): turn {math.degrees(delta):.1f}°, the object ends at "
                    f"({p_new[0]:.0f}, {p_new[1]:.0f})")
    _warn_cubes_on_plate(ctx)
    if abs(delta) < 1e-9:
        ctx.explain("the plate is already there")
        return
    drags = max(1, int(math.ceil(abs(delta) / math.radians(120) - 1e-9)))
    step = delta / drags
    g = ctx.profile.gripper
    c, r = plate.center_mm, plate.radius_mm
    for _ in range(drags):
        start_angle = ctx.plate_angle
        z = _knob(ctx, start_angle)[2]

        def path(s, start=start_angle, step=step, c=c, r=r, z=z):
            th = math.pi + start + step * np.asarray(s)
            return np.stack([c[0] + r * np.cos(th), c[1] + r * np.sin(th), np.full(th.shape, z)], axis=1)

        pitch = _knob_pitch(ctx, path, op.clearance_mm)
        lin = O.Motion(pitch, False, True, None, op.motion.speed_mm_s or 40.0, None, "quintic", 0.25, True)
        carry = O.Motion(pitch, False, True, None, None, None, "quintic", 0.25, False)
        knob = _knob(ctx, start_angle)
        above = knob + np.array([0.0, 0.0, op.clearance_mm])
        ctx.grip(g.opening_mm[1], op.force_percent, "open for the knob")
        ctx.touching = frozenset()  # on the way to it the knob is an obstacle like any other
        clear_joint_move(ctx, ctx.solve(above, pitch, True, "above the knob"), carry, "above the knob")
        ctx.touching = frozenset({("knob",)})  # from here the fingers go round it
        # at the knob's level the fingers come near the plate it stands on, not into it (as at a cube's)
        ctx.resting_on = frozenset({("plate",)})
        ctx.straight(knob, pitch, lin, "down to the knob", settle=True, what="the knob")
        ctx.grip(KNOB_WIDTH_MM - SQUEEZE_MM, op.force_percent, "grip the knob", expect_object_mm=KNOB_WIDTH_MM)
        # the cubes on the plate, off its centre, turn with the knob the fingers hold: where they are
        # beside the fingers does not change in the drag (checked before and after it)
        turning = [name for name in ctx.scene.spots if on_plate_off_centre(ctx.scene, name)]
        riding = frozenset(("cube", name, level) for name in turning for level in range(ctx.stacks.get(name, 0)))
        ctx.touching = ctx.touching | riding
        ctx.plate_angle += step
        end = _knob(ctx, ctx.plate_angle)
        ctx.cartesian(lambda s, path=path, pitch=pitch: (path(s), np.full(np.shape(s), pitch)),
                      abs(step) * r, end, pitch, lin, "drag the knob", settle=True,
                      what="the knob where the turn ends")
        ctx.touching = frozenset({("knob",)})
        ctx.grip(g.opening_mm[1], op.force_percent, "release the knob")
        ctx.straight(end + np.array([0.0, 0.0, op.clearance_mm]), pitch, lin, "up from the knob")
        ctx.resting_on = frozenset()
        ctx.explain(f"drag the knob {math.degrees(step):.1f}° at pitch {fmt_deg(math.degrees(pitch))}")
    ctx.explain(f"plate turned {math.degrees(delta):.1f}° in {counted(drags, 'drag')}, now at "
                f"{math.degrees(ctx.plate_angle):.1f}°")


def _knob(ctx: PlanContext, angle: float) -> np.ndarray:
    plate = ctx.scene.plate
    theta = math.pi + angle  # at angle 0 the knob is on the robot's side of the centre
    return plate.center_mm + np.array([plate.radius_mm * math.cos(theta), plate.radius_mm * math.sin(theta),
                                       plate.knob_height_mm / 2])


def _knob_pitch(ctx: PlanContext, path, clearance_mm: float) -> float:
    """One gripper pitch that reaches the whole drag and the points above its ends, as near
    vertical as it can be; E0401 if there is none."""
    pts = path(np.linspace(0.0, 1.0, 17))
    pts = np.vstack([pts, pts[[0, -1]] + np.array([0.0, 0.0, clearance_mm])])
    pitches = np.radians(GRASP_PITCHES_DEG)
    ok = ctx.robot.feasible(pts[:, None, :], pitches[None, :], True).all(axis=0)
    if not ok.any():
        per_point = ctx.robot.feasible(pts[:, None, :], pitches[None, :], True).any(axis=1)
        worst = pts[int(np.argmin(per_point))] if not per_point.all() else pts[0]
        ctx.fail("E0401", "the knob's circle is out of reach", "no one pitch reaches all of it",
                 help=f"put the plate {_plate_way(ctx, worst, pitches)} the robot, or turn it in smaller steps",
                 notes=(f"for example ({fmt_point(worst)}) mm",))
    candidates = GRASP_PITCHES_DEG[ok]
    return math.radians(float(candidates[np.argmin(np.abs(candidates + 90.0))]))


#: how far (share of its distance from the base) a knob point out of reach is moved in and out, to
#: see which way the plate should go (``_plate_way``)
PLATE_WAY_SHARE = 0.1


def _plate_way(ctx: PlanContext, point_mm, pitches) -> str:
    """'nearer' or 'further from': the way a point of the knob's circle out of reach comes into
    it, moved towards the base or away from it by PLATE_WAY_SHARE (the one with more reachable
    pitches; where the point lies against the plate's centre says nothing at its sides)."""
    def reached(share: float) -> int:
        p = np.array([point_mm[0] * share, point_mm[1] * share, point_mm[2]])
        return int(ctx.robot.feasible(p[None, None, :], pitches[None, :], True).sum())

    nearer, further = reached(1.0 - PLATE_WAY_SHARE), reached(1.0 + PLATE_WAY_SHARE)
    if nearer == further:  # neither says: the side of the plate's centre the point is on
        near_side = math.hypot(*point_mm[:2]) < math.hypot(*ctx.scene.plate.center_mm[:2])
        return "further from" if near_side else "nearer"
    return "nearer" if nearer > further else "further from"


def _warn_cubes_on_plate(ctx: PlanContext) -> None:
    plate = ctx.scene.plate
    for name, n in ctx.stacks.items():
        pos = ctx.scene.spots[name].position_mm
        off = np.linalg.norm(pos[:2] - plate.center_mm[:2])
        if n and 5.0 < off < plate.radius_mm:
            ctx.warn("W0011", f"cubes on spot `{name}` turn with the plate", "the plate turns under them",
                     help="armscript tracks spots, not places on the plate: keep cubes at its centre; moving "
                          "them before the plate turns back is an error (E0316)")


def face_turn(point_mm, center_mm) -> tuple[float, np.ndarray]:
    """The plate turn (rad) that makes the object at ``point_mm`` (x, y on the table) face the
    robot, and where the object ends (x, y mm): the report's object alignment (§4.2) in the frame
    whose x axis runs from the robot through the plate's centre. The report's plate stands on the
    robot's x axis; a plate beside it is the same turn, seen from the line the robot sees it on."""
    c = np.asarray(center_mm, dtype=float)
    phi = math.atan2(c[1], c[0])
    to_plate = np.array([[math.cos(phi), math.sin(phi)], [-math.sin(phi), math.cos(phi)]])  # R(-phi)
    p = to_plate @ (np.asarray(point_mm, dtype=float) - c)
    if abs(p[1]) < 1e-9:  # on the line through the centre: the frame's rounding is no side of it
        p[1] = 0.0
    theta, p_new = object_alignment(p, float(np.linalg.norm(c)))
    return theta, c + to_plate.T @ p_new


def object_alignment(p_mm: np.ndarray, d_mm: float) -> tuple[float, np.ndarray]:
    """The report's §4.2: the plate turn that makes an object at ``p`` (relative to the plate's
    centre, mm) face the robot, for a plate whose centre is ``d`` mm from the robot on its x axis.

    θ = atan(|p| / d) · sign(p_y);  p_new = R(θ) p.  Returns (θ rad, p_new).
    """
    p = np.asarray(p_mm, dtype=float)
    theta = math.atan(np.linalg.norm(p) / d_mm) * (np.sign(p[1]) if p[1] else 0.0)
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    return theta, rot @ p
