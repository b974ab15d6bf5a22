"""``plan(checked) -> Plan``: ops to motion segments, tracking the world as it goes.

Every segment keeps the span of the source line it came from. Joint-space segments interpolate
joint angles; Cartesian segments carry a path ``s -> (points, pitch)`` that the sampler solves by
IK at every sample. Durations are whole control periods, so segments meet on the timeline's grid.

Cube tasks follow the report (§2.2): open, rise, go above the cube, descend, grip, lift, carry,
place at the stack's height, release, retreat. A flip is a sequence of transfers, each picking at
one gripper pitch and placing at another: placing 90° higher than it picked (vertical, -90°, to
horizontal, 0°, in the report) turns the cube a quarter towards the robot. The planner searches for
the shortest sequence whose grasps are all reachable: flip while moving, on the spot, or by a
detour to a free point where it can flip.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from armscript.robot import kinematics as kin
from armscript.robot.model import format_intervals_deg

from ..language import ops as O
from ..language.diagnostics import Diagnostic, error, warning
from .trajectory import accel_factor, peak_factor

VERTICAL = -math.pi / 2
HORIZONTAL = 0.0
GRASP_STEP_DEG = 5.0
GRASP_PITCHES_DEG = np.arange(-120.0, 30.0 + 1e-9, GRASP_STEP_DEG)  # from above-behind to slightly up
APPROACH_MM = 22.0  # the fingers come in along the tool's direction from this far back
# A flipped cube may be let go up to this far short of a quarter turn: released just above the
# table it settles flat (the stock gripper's reachable pitches span a little less than 90° at
# table height on most of the OpenManipulator-X's workspace).
FLIP_TOLERANCE_DEG = 10.0
SQUEEZE_MM = 3.0  # the gripper is asked to close this much past the object's width
MIN_MOVE_S = 0.1
PEN_WIDTH_MM = 10.0  # the pen's barrel, where the fingers hold it
PEN_CLEARANCE_MM = 40.0  # the pen comes out of (and goes into) its holder along this much of its length
PEN_HANDLING_MM_S = 30.0  # the speed of taking and returning the pen
KNOB_WIDTH_MM = 12.0  # the plate's knob, where the fingers hold it
ARC_RAMP_MM = 5.0  # an arc speeds up and slows down over this much of its length at each end
TOOL_LEVER_MM = 120.0  # a tool acceleration budget: joint acceleration times this lever

@dataclass
class Segment:
    """One motion between two poses. ``space``: joint | cartesian | hold."""

    op_index: int
    span: object
    call_stack: tuple
    label: str
    space: str
    duration_s: float
    profile: str = "quintic"
    ramp: float = 0.25
    q_start: np.ndarray | None = None
    q_end: np.ndarray | None = None
    path: object = None  # callable s (n,) -> (points (n, 3) mm, pitch (n,) rad)
    elbow_up: bool = True
    gripper_start_mm: float = 0.0
    gripper_end_mm: float = 0.0
    force_percent: float = 40.0
    settle: bool = False
    expect_object_mm: float | None = None  # a grip that should stop on an object this wide


@dataclass
class Plan:
    segments: list[Segment] = field(default_factory=list)
    diagnostics: list[Diagnostic] = field(default_factory=list)
    explain: dict[int, list[str]] = field(default_factory=dict)  # op index -> lines
    ops: list = field(default_factory=list)
    start_q: np.ndarray | None = None
    start_gripper_mm: float = 0.0


class PlanError(Exception):
    """An op cannot be planned; its diagnostic is already recorded."""


def plan(checked) -> Plan:
    return _Planner(checked).run()


class _Planner:
    def __init__(self, checked):
        self.checked = checked
        self.robot = checked.robot
        self.profile = checked.robot.profile
        self.scene: O.Scene = checked.scene
        self.period = self.profile.control_period_s
        self.q = np.array(self.profile.home_rad, dtype=float)
        g = self.profile.gripper
        self.gripper_mm = g.opening_mm[1]
        self.stacks = dict(self.scene.initial_stacks)
        self.plate_angle = 0.0
        self.out = Plan(ops=checked.ops, start_q=self.q.copy(), start_gripper_mm=self.gripper_mm)
        self.op_index = 0
        self.op = None
        self._current_force = g.default_force_percent

    # -- driver -----------------------------------------------------------------------------------
    def run(self) -> Plan:
        for i, op in enumerate(self.checked.ops):
            self.op_index, self.op = i, op
            try:
                getattr(self, "_op_" + type(op).__name__)(op)
            except PlanError:
                pass
        return self.out

    def explain(self, text: str) -> None:
        self.out.explain.setdefault(self.op_index, []).append(text)

    def fail(self, code: str, message: str, label: str, help: str | None = None, notes=()) -> None:
        notes = tuple(notes) + tuple(f"in a task called at {s}" for s in reversed(self.op.call_stack))
        self.out.diagnostics.append(error(code, message, self.op.span, label, notes=notes, help=help))
        raise PlanError

    def warn(self, code: str, message: str, label: str, help: str | None = None) -> None:
        self.out.diagnostics.append(warning(code, message, self.op.span, label, help=help))

    # -- poses ------------------------------------------------------------------------------------
    def tool(self) -> tuple[np.ndarray, float]:
        pos, pitch = kin.forward(self.robot.geometry, self.q[None, :])
        return pos[0], float(pitch[0])

    def solve(self, point, pitch: float | None, elbow_up: bool, what: str, preferred: float = VERTICAL) -> np.ndarray:
        """Joint angles reaching ``point`` (mm) at ``pitch`` (rad; None: the reachable pitch nearest
        ``preferred``), or an E0401 diagnostic saying why not and what pitches would work."""
        p = np.asarray(point, dtype=float)[None, :]
        elbow = "up" if elbow_up else "down"
        if pitch is None:
            intervals = self.robot.pitch_intervals(p, elbow)[0]
            best = kin.nearest_in_intervals(intervals, math.degrees(preferred))
            if best is None:
                self._unreachable(p[0], None, elbow, what, [])
            pitch = math.radians(best)
        res = self.robot.ik(p, pitch_deg=math.degrees(pitch), elbow=elbow, base_hint_rad=self.q[0])
        if not res.reachable[0]:
            self._unreachable(p[0], pitch, elbow, what, res.pitch_intervals_deg[0], res.reason(0))
        return res.joints[0]

    def _unreachable(self, point, pitch, elbow, what, intervals, reason=None) -> None:
        x, y, z = point
        where = f"({x:.0f}, {y:.0f}, {z:.0f}) mm"
        if intervals:
            help = f"reachable there with pitch {format_intervals_deg(intervals)}"
        else:
            other = "down" if elbow == "up" else "up"
            alt = self.robot.pitch_intervals(point[None, :], other)[0]
            help = (f"reachable with elbow {other} and pitch {format_intervals_deg(alt)}" if alt
                    else "no pitch and no elbow reaches it: move it closer to the robot")
        label = reason or f"no pitch reaches {where}"
        self.fail("E0401", f"{what} is out of reach", label, help=help, notes=(f"the target is {where}",))

    def reachable(self, points, pitch: float, elbow_up: bool = True) -> bool:
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        return bool(self.robot.feasible(pts, pitch, elbow_up).all())

    # -- segment builders -------------------------------------------------------------------------
    def _duration(self, distance: float, speed: float | None, motion: O.Motion | None, profile: str,
                  ramp: float, accel: float | None = None) -> float:
        """Whole control periods long enough that the peak speed is ``speed`` and the peak
        acceleration at most ``accel`` (both in the unit of ``distance`` per s and s²)."""
        if motion is not None and motion.duration_s is not None:
            d = motion.duration_s
        elif speed and distance > 0:
            d = max(MIN_MOVE_S, peak_factor(profile, ramp) * distance / speed)
            factor = accel_factor(profile, ramp)
            if accel and factor:
                d = max(d, math.sqrt(factor * distance / accel))
        else:
            d = 0.0
        return math.ceil(d / self.period - 1e-9) * self.period

    @property
    def _joint_accel(self) -> float:
        return self.profile.limits.max_acceleration_rad_s2 * self.profile.limits.speed_margin

    def joint_move(self, q_end: np.ndarray, motion: O.Motion, label: str, settle: bool = False) -> None:
        q_end = np.asarray(q_end, dtype=float)
        delta = float(np.max(np.abs(q_end - self.q)))
        if delta < 1e-9 and (motion.duration_s is None):
            return
        speed = motion.joint_speed_rad_s
        if speed is None and motion.speed_mm_s is not None:  # a tool speed for a joint move: by the tool path
            p0, _ = self.tool()
            p1, _ = kin.forward(self.robot.geometry, q_end[None, :])
            distance, speed = float(np.linalg.norm(p1[0] - p0)), motion.speed_mm_s
            if distance < 1e-6:
                distance, speed = delta, self.profile.limits.planning_speed_rad_s
        else:
            distance = delta
            speed = min(speed or self.profile.limits.planning_speed_rad_s, self.profile.limits.planning_speed_rad_s)
        accel = self._joint_accel if distance == delta else self._joint_accel * TOOL_LEVER_MM
        duration = self._duration(distance, speed, motion, motion.profile, motion.ramp_share, accel)
        self.out.segments.append(Segment(
            self.op_index, self.op.span, self.op.call_stack, label, "joint", duration, motion.profile,
            motion.ramp_share, q_start=self.q.copy(), q_end=q_end.copy(), elbow_up=motion.elbow_up,
            gripper_start_mm=self.gripper_mm, gripper_end_mm=self.gripper_mm, force_percent=self._force(),
            settle=settle))
        self.q = q_end.copy()

    def cartesian(self, path, length_mm: float, end_point, end_pitch: float, motion: O.Motion, label: str,
                  speed: float | None = None, settle: bool = False) -> None:
        """A Cartesian segment; ``path(s)`` gives points and pitch for s in [0, 1]."""
        if length_mm < 1e-6 and motion.duration_s is None:
            return
        duration = self._duration(length_mm, speed or motion.speed_mm_s, motion, motion.profile, motion.ramp_share,
                                  self._joint_accel * TOOL_LEVER_MM)
        q_end = self.solve(end_point, end_pitch, motion.elbow_up, label)
        self.out.segments.append(Segment(
            self.op_index, self.op.span, self.op.call_stack, label, "cartesian", duration, motion.profile,
            motion.ramp_share, q_start=self.q.copy(), q_end=q_end, path=path, elbow_up=motion.elbow_up,
            gripper_start_mm=self.gripper_mm, gripper_end_mm=self.gripper_mm, force_percent=self._force(),
            settle=settle))
        self.q = q_end.copy()

    def straight(self, target, pitch: float | None, motion: O.Motion, label: str, speed: float | None = None,
                 settle: bool = False) -> None:
        """A straight line of the tool from where it is to ``target``, pitch blending to ``pitch``."""
        p0, pitch0 = self.tool()
        p1 = np.asarray(target, dtype=float)
        if pitch is None:
            pitch = pitch0
        # keep the pitch continuous: blend by the shorter way round
        d_pitch = math.remainder(pitch - pitch0, 2 * math.pi)

        def path(s, p0=p0, p1=p1, pitch0=pitch0, d_pitch=d_pitch):
            s = np.asarray(s)[:, None]
            return p0 + (p1 - p0) * s, pitch0 + d_pitch * s[:, 0]

        length = float(np.linalg.norm(p1 - p0)) + abs(d_pitch) * self.profile.tool_mm[0]
        self.cartesian(path, length, p1, pitch0 + d_pitch, motion, label, speed, settle)

    def grip(self, opening_mm: float, force: float, label: str, expect_object_mm: float | None = None) -> None:
        g = self.profile.gripper
        opening = min(max(opening_mm, g.opening_mm[0]), g.opening_mm[1])
        duration = math.ceil(g.move_time_s / self.period - 1e-9) * self.period
        self.out.segments.append(Segment(
            self.op_index, self.op.span, self.op.call_stack, label, "hold", duration, "cubic",
            q_start=self.q.copy(), q_end=self.q.copy(), gripper_start_mm=self.gripper_mm, gripper_end_mm=opening,
            force_percent=force, settle=True, expect_object_mm=expect_object_mm))
        self.gripper_mm = opening

    def hold(self, seconds: float, label: str) -> None:
        duration = math.ceil(seconds / self.period - 1e-9) * self.period
        if duration <= 0:
            return
        self.out.segments.append(Segment(
            self.op_index, self.op.span, self.op.call_stack, label, "hold", duration, "linear",
            q_start=self.q.copy(), q_end=self.q.copy(), gripper_start_mm=self.gripper_mm,
            gripper_end_mm=self.gripper_mm, force_percent=self._force()))

    def _force(self) -> float:
        """The grip force (percent) the gripper holds with now: the last one asked for."""
        return self._current_force

    # -- ops: moving ------------------------------------------------------------------------------
    def _target_pitch(self, motion: O.Motion) -> float | None:
        return None if motion.pitch_auto else motion.pitch_rad

    def _op_MoveToOp(self, op: O.MoveToOp):
        self._move_to(op.target_mm, op.motion, "move")

    def _op_MoveByOp(self, op: O.MoveByOp):
        here, _ = self.tool()
        self._move_to(here + op.delta_mm, op.motion, "move by")

    def _move_to(self, target, motion: O.Motion, what: str) -> None:
        pitch = self._target_pitch(motion)
        preferred = motion.pitch_rad if motion.pitch_rad is not None else VERTICAL
        if motion.straight:
            if pitch is None:
                _, pitch0 = self.tool()
                q = self.solve(target, None, motion.elbow_up, f"the {what} target", preferred=pitch0)
                pitch = float(kin.forward(self.robot.geometry, q[None, :])[1][0])
            self.straight(target, pitch, motion, f"straight {what}", settle=True)
            self.explain(f"straight line to ({_fmt_point(target)}) at pitch {math.degrees(pitch):.0f}°")
        else:
            q = self.solve(target, pitch, motion.elbow_up, f"the {what} target", preferred=preferred)
            self.joint_move(q, motion, f"joint {what}", settle=True)
            reached_pitch = float(kin.forward(self.robot.geometry, q[None, :])[1][0])
            self.explain(f"joint move to ({_fmt_point(target)}) at pitch {math.degrees(reached_pitch):.0f}°, "
                         f"elbow {'up' if motion.elbow_up else 'down'}")

    def _op_HomeOp(self, op: O.HomeOp):
        self.joint_move(np.array(self.profile.home_rad), op.motion, "home", settle=True)
        self.explain("joint move to the home pose")

    def _op_GripOp(self, op: O.GripOp):
        g = self.profile.gripper
        opening = {"open": g.opening_mm[1], "close": g.opening_mm[0]}.get(op.mode, op.opening_mm)
        self._current_force = op.force_percent
        self.grip(opening, op.force_percent, f"grip {op.mode}")
        self.explain(f"gripper to {opening:.0f} mm at {op.force_percent:.0f} % force")

    def _op_WaitOp(self, op: O.WaitOp):
        self.hold(op.seconds, "wait")
        self.explain(f"hold for {op.seconds:g} s")

    # -- ops: cubes -------------------------------------------------------------------------------
    def _travel_z(self) -> float:
        """Above the tallest stack (with the cube carried) plus the clearance."""
        size = self.scene.cube_size_mm
        tops = [self.scene.spots[name].position_mm[2] + n * size for name, n in self.stacks.items()]
        if self.scene.plate is not None:
            tops.append(self.scene.plate.center_mm[2] + self.scene.plate.knob_height_mm)
        return max(tops + [0.0]) + size + self.op.clearance_mm

    def _grasp_point(self, base, level: int) -> np.ndarray:
        size = self.scene.cube_size_mm
        return np.asarray(base, dtype=float) + np.array([0.0, 0.0, level * size + size / 2])

    def _highest_above(self, point, pitch: float) -> np.ndarray:
        """The highest point straight above ``point`` up to the travel height that is reachable at
        ``pitch`` (``point`` itself when none above it is)."""
        top = max(self._travel_z(), point[2])
        pts = np.repeat(np.asarray(point, dtype=float)[None, :], 24, axis=0)
        pts[:, 2] = np.linspace(top, point[2], 24)
        ok = self.robot.feasible(pts, pitch, True)
        return pts[int(np.argmax(ok))] if ok.any() else np.asarray(point, dtype=float)

    def _grasp_geometry(self, contact, pitch) -> dict:
        """The points of a grasp at ``pitch`` (rad, scalar or (M,)): the fingers come in along the
        tool's own direction from ``approach``, and leave straight up to ``lift``."""
        contact = np.asarray(contact, dtype=float)
        radial = contact[:2]
        norm = float(np.linalg.norm(radial))
        r_hat = radial / norm if norm > 1e-9 else np.array([1.0, 0.0])
        p = np.atleast_1d(np.asarray(pitch, dtype=float))
        tool_dir = np.stack([np.cos(p) * r_hat[0], np.cos(p) * r_hat[1], np.sin(p)], axis=1)  # (M, 3)
        approach = contact - tool_dir * APPROACH_MM
        rise = np.maximum(0.0, self.op.clearance_mm - (approach[:, 2] - contact[2]))
        pre = approach + np.stack([np.zeros_like(rise), np.zeros_like(rise), rise], axis=1)
        lift = np.repeat((contact + np.array([0.0, 0.0, self.op.clearance_mm]))[None, :], p.size, axis=0)
        return {"contact": np.repeat(contact[None, :], p.size, axis=0), "approach": approach, "pre": pre, "lift": lift}

    def _grasp_mask(self, contact) -> np.ndarray:
        """Which of GRASP_PITCHES reach every point of a grasp of a cube at ``contact`` with the
        elbow and wrist clear of the table."""
        pitches = np.radians(GRASP_PITCHES_DEG)
        geo = self._grasp_geometry(contact, pitches)
        ok = np.ones(pitches.size, dtype=bool)
        for pts in geo.values():
            ok &= self._clear_reach(pts, pitches)
        return ok

    def _clear_reach(self, points, pitches) -> np.ndarray:
        """Reachable at ``pitches`` with the elbow up and every frame above the tool clear of the table."""
        raw = kin.inverse(self.robot.geometry, points, pitches, True)
        ok = raw.status == kin.IKStatus.OK
        if ok.any():
            frames = self.robot.frames(raw.q[ok])
            ok[ok] = (frames[:, 2:4, 2, 3] >= self.profile.limits.table_clearance_mm).all(axis=1)
        return ok

    def _transfer(self, a, pitch_a: float, b, pitch_b: float, motion: O.Motion, width: float, label: str) -> None:
        """Pick the cube at point a with the gripper at pitch_a, place it at b at pitch_b."""
        size = self.scene.cube_size_mm
        g = self.profile.gripper
        open_mm = min(g.opening_mm[1], size + 25.0)
        if self.gripper_mm < open_mm - 1e-6:
            self.grip(open_mm, self.op.force_percent, "open")
        carry = O.Motion(None, False, True, None, None, motion.joint_speed_rad_s, motion.profile, motion.ramp_share,
                         False)
        lin = O.Motion(None, False, True, None, motion.speed_mm_s or 50.0, None, motion.profile, motion.ramp_share,
                       True)
        ga = {k: v[0] for k, v in self._grasp_geometry(a, pitch_a).items()}
        gb = {k: v[0] for k, v in self._grasp_geometry(b, pitch_b).items()}
        pre_a = self._highest_above(ga["pre"], pitch_a)
        self.joint_move(self.solve(pre_a, pitch_a, True, f"above the cube ({label})"), carry, f"above {label}")
        self.straight(ga["approach"], pitch_a, lin, "approach")
        self.straight(ga["contact"], pitch_a, lin, "reach in", settle=True)
        self._current_force = self.op.force_percent
        self.grip(width - SQUEEZE_MM, self.op.force_percent, "grip the cube", expect_object_mm=width)
        self.straight(self._highest_above(ga["lift"], pitch_a), pitch_a, lin, "lift")
        lift_b = self._highest_above(gb["lift"], pitch_b)
        self.joint_move(self.solve(lift_b, pitch_b, True, f"above the place ({label})"), carry, "carry")
        self.straight(gb["contact"], pitch_b, lin, "place", settle=True)
        self.grip(open_mm, self.op.force_percent, "release")
        self.straight(gb["approach"], pitch_b, lin, "back out")
        self.straight(self._highest_above(gb["pre"], pitch_b), pitch_b, lin, "retreat")

    def _flip_route(self, masks: dict, quarter_turns: int):
        """Shortest sequence of transfers from 'src' to 'dst' turning the cube ``quarter_turns``
        (+1: the place pitch is 90° above the pick pitch, a quarter towards the robot).

        ``masks`` maps each location to its reachable grasp pitches (GRASP_PITCHES_DEG). Returns
        [(from, pitch_deg, to, pitch_deg), ...] with pick pitches as near -90° as they can be."""
        from collections import deque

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
                return [self._choose_pitches(masks, r, pairs) for r in route]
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

    @staticmethod
    def _choose_pitches(masks, transfer, pairs):
        frm, to, step = transfer
        ok, k = pairs(frm, to, step)
        candidates = GRASP_PITCHES_DEG[ok]
        pick = float(candidates[np.argmin(np.abs(candidates + 90.0))])
        return frm, pick, to, pick + k * GRASP_STEP_DEG

    def _detour_point(self, avoid: list, needs_flip: bool) -> np.ndarray | None:
        """A free table point, away from every spot and the plate, where a cube can be flipped."""
        size = self.scene.cube_size_mm
        shift = int(round((90 - FLIP_TOLERANCE_DEG) / GRASP_STEP_DEG))
        for r in np.arange(180.0, 330.0, 10.0):
            for deg in sorted(range(-60, 61, 10), key=abs):
                ang = math.radians(deg)
                p = np.array([r * math.cos(ang), r * math.sin(ang), 0.0])
                if any(np.linalg.norm(p[:2] - q[:2]) < 2.5 * size for q in avoid):
                    continue
                plate = self.scene.plate
                if plate is not None and np.linalg.norm(p[:2] - plate.center_mm[:2]) < plate.radius_mm + size:
                    continue
                m = self._grasp_mask(self._grasp_point(p, 0))
                if not needs_flip and m.any() or (m[:-shift] & m[shift:]).any():
                    return p
        return None

    def _move_cube(self, op, src: str, dst: str, flip_rad: float, level_from: int, level_to: int) -> None:
        spots = self.scene.spots
        a = self._grasp_point(spots[src].position_mm, level_from)
        b = self._grasp_point(spots[dst].position_mm, level_to)
        quarter = int(round(flip_rad / (math.pi / 2)))
        quarter = (quarter + 2) % 4 - 2 if abs(quarter) > 2 else quarter  # 270° is -90°
        points = {"src": a, "dst": b}
        masks = {"src": self._grasp_mask(a), "dst": self._grasp_mask(b)}
        route = self._flip_route(masks, quarter)
        if route is None:
            via = self._detour_point([s.position_mm for s in spots.values()], needs_flip=quarter != 0)
            if via is not None:
                points["via"] = self._grasp_point(via, 0)
                masks["via"] = self._grasp_mask(points["via"])
                route = self._flip_route(masks, quarter)
        if route is None:
            what = {0: "move", 1: "flip towards the robot", -1: "flip away from the robot", 2: "flip by 180°",
                    -2: "flip by 180°"}[quarter]
            reach = {name: _format_pitch_set(masks[key]) for name, key in ((src, "src"), (dst, "dst"))}
            self.fail("E0402", f"no sequence of grasps can {what} this cube", "no reachable grasps for it",
                      help="move the spots to where the arm reaches both from above and from the side "
                           "(200-260 mm out); `arm reach` shows where",
                      notes=(f"grasp pitches reachable at {src}: {reach[src]}; at {dst}: {reach[dst]}",))
        width = self.scene.cube_size_mm
        names = {"src": src, "dst": dst, "via": "a detour point"}
        steps = []
        for frm, pa, to, pb in route:
            self._transfer(points[frm], math.radians(pa), points[to], math.radians(pb), op.motion, width,
                           f"{names[frm]} -> {names[to]}")
            steps.append(f"{names[frm]} at {pa:.0f}° -> {names[to]} at {pb:.0f}°")
        if quarter == 0:
            strategy = "no flip"
        elif len(route) == 1:
            strategy = "flip while moving"
        elif any("via" in (f, t) for f, _, t, _ in route):
            strategy = f"detour via ({_fmt_point(points['via'])}) to flip"
        else:
            strategy = "flip on the spot"
        self.explain(f"{strategy}: " + "; ".join(steps) + f"; travel up to z {self._travel_z():.0f} mm")

    def _op_MoveCubeOp(self, op: O.MoveCubeOp):
        self._current_force = op.force_percent
        self._move_cube(op, op.source, op.dest, op.flip_rad, op.level_from, op.level_to)
        self.stacks[op.source] -= 1
        self.stacks[op.dest] += 1

    def _op_FlipCubeOp(self, op: O.FlipCubeOp):
        self._current_force = op.force_percent
        self._move_cube(op, op.spot, op.spot, op.flip_rad, op.level, op.level)

    # -- ops: the pen -----------------------------------------------------------------------------
    def _pen_motion(self, speed: float) -> O.Motion:
        return O.Motion(None, False, True, None, speed, None, "quintic", 0.25, True)

    def _op_PickPenOp(self, op: O.PickPenOp):
        holder = self.scene.pen_holder_mm
        pitch = self._pen_pitch()
        g = self.profile.gripper
        self.grip(g.opening_mm[1], self._force(), "open for the pen")
        above = holder + np.array([0.0, 0.0, PEN_CLEARANCE_MM])
        self.joint_move(self.solve(above, pitch, True, "above the pen holder"), op.motion, "above the pen")
        self.straight(holder, pitch, self._pen_motion(PEN_HANDLING_MM_S), "down to the pen", settle=True)
        self.grip(PEN_WIDTH_MM - SQUEEZE_MM, self._force(), "grip the pen", expect_object_mm=PEN_WIDTH_MM)
        self.straight(above, pitch, self._pen_motion(PEN_HANDLING_MM_S), "lift the pen out")
        self.explain(f"pen taken from ({_fmt_point(holder)}) at pitch {math.degrees(pitch):.0f}°")

    def _op_ReturnPenOp(self, op: O.ReturnPenOp):
        holder = self.scene.pen_holder_mm
        pitch = self._pen_pitch()
        above = holder + np.array([0.0, 0.0, PEN_CLEARANCE_MM])
        self.joint_move(self.solve(above, pitch, True, "above the pen holder"), op.motion, "above the holder")
        self.straight(holder, pitch, self._pen_motion(PEN_HANDLING_MM_S), "pen into the holder", settle=True)
        self.grip(self.profile.gripper.opening_mm[1], self._force(), "release the pen")
        self.straight(above, pitch, self._pen_motion(PEN_HANDLING_MM_S), "up from the holder")
        self.explain(f"pen returned to ({_fmt_point(holder)})")

    def _pen_pitch(self) -> float:
        draw = next((o for o in self.checked.ops if isinstance(o, O.DrawOp)), None)
        return draw.motion.pitch_rad if draw is not None else HORIZONTAL

    def _op_DrawOp(self, op: O.DrawOp):
        pitch = op.motion.pitch_rad
        lift = np.array([0.0, 0.0, op.pen_lift_mm])
        pen = self._pen_motion(op.pen_speed_mm_s)
        draw = O.Motion(pitch, False, op.motion.elbow_up, None, op.motion.speed_mm_s, None, op.motion.profile,
                        op.motion.ramp_share, True)
        down = None  # where the pen is down, if it is
        total = 0.0
        for stroke in op.strokes:
            start = self._stroke_start(stroke)
            if down is None or np.linalg.norm(start - down) > 0.5:
                if down is not None:
                    self.straight(down + lift, pitch, pen, "pen up")
                travel = O.Motion(pitch, False, draw.elbow_up, None, None, None, "quintic", 0.25, False)
                self.joint_move(self.solve(start + lift, pitch, draw.elbow_up, "the stroke's start"), travel,
                                "to the next stroke")
                self.straight(start, pitch, pen, "pen down", settle=True)
            down, length = self._stroke(stroke, pitch, draw)
            total += length
        if down is not None:
            self.straight(down + lift, pitch, pen, "pen up")
        self.explain(f"{len(op.strokes)} strokes, {total:.0f} mm of ink at pitch {math.degrees(pitch):.0f}°, "
                     f"pen lift {op.pen_lift_mm:g} mm")

    def _stroke_start(self, stroke) -> np.ndarray:
        if isinstance(stroke, O.LineOp):
            return stroke.points_mm[0]
        c = stroke.center_mm
        return c + stroke.radius_mm * np.array([math.cos(stroke.start_rad), math.sin(stroke.start_rad), 0.0])

    def _stroke(self, stroke, pitch: float, motion: O.Motion) -> tuple[np.ndarray, float]:
        """Draw one line or arc from where the pen is; returns its end and length."""
        saved, self.op = self.op, stroke  # diagnostics point at the stroke's own line
        try:
            if isinstance(stroke, O.LineOp):
                pts = stroke.points_mm
                if stroke.closed:
                    pts = np.vstack([pts, pts[:1]])
                total = 0.0
                for p in pts[1:]:
                    here, _ = self.tool()
                    total += float(np.linalg.norm(p - here))
                    self.straight(p, pitch, stroke.motion if stroke.motion.duration_s else motion, "line")
                return pts[-1], total
            return self._arc(stroke, pitch, motion)
        finally:
            self.op = saved

    def _arc(self, arc: O.ArcOp, pitch: float, motion: O.Motion) -> tuple[np.ndarray, float]:
        c, r, a0, a1 = arc.center_mm, arc.radius_mm, arc.start_rad, arc.end_rad
        gain = self.profile.base_play_gain if arc.on_paper else 0.0
        to_c = c[:2] / (np.linalg.norm(c[:2]) or 1.0)
        normal = np.array([-to_c[1], to_c[0]])  # across the line from the base to the centre

        def path(s, c=c, r=r, a0=a0, a1=a1, gain=gain, normal=normal, pitch=pitch):
            ang = a0 + (a1 - a0) * np.asarray(s)
            pts = c + r * np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)
            if gain:
                # report §3.3: push points away from the base-centre line against the base's play
                d = (pts[:, :2] - c[:2]) @ normal
                pts[:, :2] += np.outer(d * gain, normal)
            return pts, np.full(ang.shape, pitch)

        end, _ = path(np.array([1.0]))
        length = abs(a1 - a0) * r
        # Report §3.3: points at constant spacing along the arc, so constant speed round the
        # curve: a trapezoid whose ramps cover the first and last ARC_RAMP_MM.
        base = arc.motion if arc.motion.duration_s else motion
        ramp = min(0.25, max(0.01, ARC_RAMP_MM / max(length, 1e-9)))
        steady = dataclasses.replace(base, profile="trapezoid", ramp_share=ramp)
        self.cartesian(path, length, end[0], pitch, steady, "arc")
        seg = self.out.segments[-1]
        spacing = length / max(1.0, seg.duration_s / self.period)
        self.explain(f"arc r {r:g} mm from {math.degrees(a0):g}° to {math.degrees(a1):g}°, "
                     f"{int(round(seg.duration_s / self.period))} points about {spacing:.2f} mm apart"
                     + (f", base-play gain {gain:g}" if gain else ""))
        return end[0], length

    def _op_LineOp(self, op: O.LineOp):
        pitch = self._target_pitch(op.motion)
        start = op.points_mm[0]
        preferred = op.motion.pitch_rad if op.motion.pitch_rad is not None else VERTICAL
        if pitch is None:
            q = self.solve(start, None, op.motion.elbow_up, "the line's start", preferred=preferred)
            pitch = float(kin.forward(self.robot.geometry, q[None, :])[1][0])
        here, _ = self.tool()
        if np.linalg.norm(here - start) > 0.5:
            travel = O.Motion(pitch, False, op.motion.elbow_up, None, None, None, "quintic", 0.25, False)
            self.joint_move(self.solve(start, pitch, op.motion.elbow_up, "the line's start"), travel, "to the line")
        _, length = self._stroke(op, pitch, op.motion)
        self.explain(f"line of {len(op.points_mm)} points, {length:.0f} mm at pitch {math.degrees(pitch):.0f}°")

    def _op_ArcOp(self, op: O.ArcOp):
        pitch = op.motion.pitch_rad if op.motion.pitch_rad is not None else VERTICAL
        start = self._stroke_start(op)
        here, _ = self.tool()
        if np.linalg.norm(here - start) > 0.5:
            travel = O.Motion(pitch, False, op.motion.elbow_up, None, None, None, "quintic", 0.25, False)
            self.joint_move(self.solve(start, pitch, op.motion.elbow_up, "the arc's start"), travel, "to the arc")
        self._arc(op, pitch, op.motion)

    # -- ops: the plate ---------------------------------------------------------------------------
    def _knob(self, angle: float) -> np.ndarray:
        plate = self.scene.plate
        theta = math.pi + angle  # at angle 0 the knob is on the robot's side of the centre
        return plate.center_mm + np.array([plate.radius_mm * math.cos(theta), plate.radius_mm * math.sin(theta),
                                           plate.knob_height_mm / 2])

    def _op_RotatePlateOp(self, op: O.RotatePlateOp):
        plate = self.scene.plate
        if op.mode == "by":
            delta = op.angle_rad
        elif op.mode == "to":
            delta = op.angle_rad - self.plate_angle
        else:
            theta, p_new = object_alignment(op.face_point_mm[:2] - plate.center_mm[:2], float(np.linalg.norm(
                plate.center_mm[:2])))
            delta = theta
            self.explain(f"object alignment (report §4.2): turn {math.degrees(theta):.1f}°, the object ends at "
                         f"({p_new[0] + plate.center_mm[0]:.0f}, {p_new[1] + plate.center_mm[1]:.0f})")
        self._warn_cubes_on_plate()
        if abs(delta) < 1e-9:
            self.explain("the plate is already there")
            return
        drags = max(1, int(math.ceil(abs(delta) / math.radians(120) - 1e-9)))
        step = delta / drags
        g = self.profile.gripper
        c, r = plate.center_mm, plate.radius_mm
        for _ in range(drags):
            start_angle = self.plate_angle
            z = self._knob(start_angle)[2]

            def path(s, start=start_angle, step=step, c=c, r=r, z=z):
                th = math.pi + start + step * np.asarray(s)
                return np.stack([c[0] + r * np.cos(th), c[1] + r * np.sin(th), np.full(th.shape, z)], axis=1)

            pitch = self._knob_pitch(path, op.clearance_mm)
            lin = O.Motion(pitch, False, True, None, op.motion.speed_mm_s or 40.0, None, "quintic", 0.25, True)
            carry = O.Motion(pitch, False, True, None, None, None, "quintic", 0.25, False)
            knob = self._knob(start_angle)
            above = knob + np.array([0.0, 0.0, op.clearance_mm])
            self.grip(g.opening_mm[1], op.force_percent, "open for the knob")
            self.joint_move(self.solve(above, pitch, True, "above the knob"), carry, "above the knob")
            self.straight(knob, pitch, lin, "down to the knob", settle=True)
            self.grip(KNOB_WIDTH_MM - SQUEEZE_MM, op.force_percent, "grip the knob", expect_object_mm=KNOB_WIDTH_MM)
            self.plate_angle += step
            end = self._knob(self.plate_angle)
            self.cartesian(lambda s, path=path, pitch=pitch: (path(s), np.full(np.shape(s), pitch)),
                           abs(step) * r, end, pitch, lin, "drag the knob", settle=True)
            self.grip(g.opening_mm[1], op.force_percent, "release the knob")
            self.straight(end + np.array([0.0, 0.0, op.clearance_mm]), pitch, lin, "up from the knob")
            self.explain(f"drag the knob {math.degrees(step):.1f}° at pitch {math.degrees(pitch):.0f}°")
        self.explain(f"plate turned {math.degrees(delta):.1f}° in {drags} drag{'s' if drags > 1 else ''}, now at "
                     f"{math.degrees(self.plate_angle):.1f}°")

    def _knob_pitch(self, path, clearance_mm: float) -> float:
        """One gripper pitch that reaches the whole drag and the points above its ends, as near
        vertical as it can be; E0401 if there is none."""
        pts = path(np.linspace(0.0, 1.0, 17))
        pts = np.vstack([pts, pts[[0, -1]] + np.array([0.0, 0.0, clearance_mm])])
        pitches = np.radians(GRASP_PITCHES_DEG)
        ok = self.robot.feasible(pts[:, None, :], pitches[None, :], True).all(axis=0)
        if not ok.any():
            per_point = self.robot.feasible(pts[:, None, :], pitches[None, :], True).any(axis=1)
            worst = pts[int(np.argmin(per_point))] if not per_point.all() else pts[0]
            self.fail("E0401", "the knob's circle is out of reach", "no one pitch reaches all of it",
                      help="put the plate nearer the robot, or turn it in smaller steps",
                      notes=(f"for example ({_fmt_point(worst)}) mm",))
        candidates = GRASP_PITCHES_DEG[ok]
        return math.radians(float(candidates[np.argmin(np.abs(candidates + 90.0))]))

    def _warn_cubes_on_plate(self) -> None:
        plate = self.scene.plate
        for name, n in self.stacks.items():
            pos = self.scene.spots[name].position_mm
            off = np.linalg.norm(pos[:2] - plate.center_mm[:2])
            if n and 5.0 < off < plate.radius_mm:
                self.warn("W0011", f"cubes on spot `{name}` turn with the plate", "the plate turns under them",
                          help="armscript tracks spots, not places on the plate: keep cubes at its centre")


def object_alignment(p_mm: np.ndarray, d_mm: float) -> tuple[float, np.ndarray]:
    """The report's §4.2: the plate turn that makes an object at ``p`` (relative to the plate's
    centre, mm) face the robot, for a plate whose centre is ``d`` mm from the robot on its x axis.

    θ = atan(|p| / d) · sign(p_y);  p_new = R(θ) p.  Returns (θ rad, p_new).
    """
    p = np.asarray(p_mm, dtype=float)
    theta = math.atan(np.linalg.norm(p) / d_mm) * (np.sign(p[1]) if p[1] else 0.0)
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    return theta, rot @ p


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


def _fmt_point(p) -> str:
    return ", ".join(f"{v:.0f}" for v in p)
