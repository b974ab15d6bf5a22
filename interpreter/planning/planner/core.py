"""The planner's shared core: the world as planning goes, and the segment builders.

``PlanContext`` holds what every task domain needs: the robot, the scene, the arm's pose and
gripper opening, the stacks and the plate angle as the ops so far have left them, and the plan
being built. Its builders append segments (``joint_move``, ``cartesian``, ``straight``, ``grip``,
``hold``); ``solve`` turns a point into joint angles or an E0401 diagnostic; ``fail`` records an
error at the current op's span and abandons that op (``PlanError``). The domain modules
(``moves``, ``cubes``, ``pen``, ``plate``) are plain functions over a context.

Units: mm, rad, s inside; every segment keeps the span and call stack of its op.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from armscript.robot import kinematics as kin
from armscript.robot.model import (
    base_direction_help, format_intervals_deg, inner_intervals, nearest_pitch_deg,
)

from ...language import ops as O
from ...language.diagnostics import Diagnostic, error, warning
from ...language.source import span_key
from ...wording import counted
from ..reach_help import (HELP_PITCH_ROOM_DEG, PitchHelp, motion_pitch_help, move_into_reach_words, one_pitch_help,
                          runs_apart_words, runs_share_no_pitch_help)
from ..trajectory import accel_factor, peak_factor, time_scaling

VERTICAL = -math.pi / 2  # the gripper pointing straight down, rad
HORIZONTAL = 0.0
SQUEEZE_MM = 3.0  # the gripper is asked to close this much past the object's width
MIN_MOVE_S = 0.1
AUTO_PITCH_ROOM_DEG = 2.0  # `pitch auto` keeps this far inside the reachable pitches (where there is room)
TOOL_LEVER_MM = 120.0  # a tool acceleration budget: joint acceleration times this lever
BLEND_ACCEL_TRIES = 4  # times a blended path's acceleration budget is lowered to keep the joints within limits
BLEND_ACCEL_ROOM = 0.98  # a blended path's joints accelerate at most this share of their limit...
BLEND_ACCEL_AIM = 0.9  # ...and one that does not is timed again for this share (a joint's peak is not all the budget's)
BLEND_CRUISE_SHARE = 0.9  # a peak where the tool is slower than this share of its speed is its acceleration's
BLEND_SLOW_SPREAD = 5  # periods either side of a peak at speed that the tool is slowed for
#: a straight motion or an arc timed by a speed is stretched for its joints' acceleration at most
#: this many times over (more is not a short lever but a singularity or a jump, which time does not cure)
STRAIGHT_STRETCH_MOST = 4.0
STRAIGHT_BOUND_MARGIN = 1.5  # the bounds from a path's few points are taken this much over, for what lies between
STRAIGHT_JUMP_RAD = math.radians(20)  # a joint turning more than this in a period: a jump (dryrun.JUMP_RAD)
#: The longest motion armscript plans: every control period of it becomes a sample and a timeline
#: row (about 150 bytes each while checking), so two hours is about 110 MB. Holds (``wait``) cost
#: two samples whatever their length and do not count. A longer program is refused at the command
#: that crosses the limit, before anything is sampled.
MAX_MOTION_S = 2 * 3600.0


def _rest_to_rest(step, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The joints' velocity (n + 2, 4) rad/s and acceleration (n + 1, 4) rad/s² for steps (n, 4)
    rad one control period apart, at rest before and after, as the dry run measures them."""
    rest = np.zeros((1, step.shape[1]))
    vel = np.vstack([rest, step / period_s, rest])
    return vel, np.diff(vel, axis=0) / period_s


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
    path: object = None  # callable s (n,) -> (points (n, 3) mm, pitch (n,) rad): the robot's tool point
    tip_mm: float = 0.0  # a drawing's: the pen's tip is this far beyond the tool point (its points are the tip's)
    joint_path: object = None  # a blended joint move: callable tau (n,) in (0, 1] -> q (n, 4) rad
    elbow_up: bool = True
    gripper_start_mm: float = 0.0
    gripper_end_mm: float = 0.0
    force_percent: float = 40.0
    settle: bool = False
    expect_object_mm: float | None = None  # a grip that should stop on an object this wide
    stacks: dict = field(default_factory=dict)  # cubes on each spot while this segment runs
    touching: frozenset = frozenset()  # objects the gripper means to touch here (collision exemptions)
    plate_angle_rad: float = 0.0  # the plate's turn while this segment runs
    carried_mm: float = 0.0  # the side of the cube in the gripper (0: none), an obstacle like any other
    # the held pen's part beyond the tool point, along the tool's x axis (mm; 0: no pen, or its tip at
    # the tool point): a solid like the arm's own parts (collisions.find_hits)
    pen_mm: float = 0.0
    # what the cube in hand stands on (the stack it leaves or lands on, the plate), where the gripper works at it:
    # the carried cube may touch it, and the fingers come near it (not into it: collisions.find_hits)
    resting_on: frozenset = frozenset()
    # how far the plate has turned the cubes of each spot on it, off its centre, since they were put
    # there (rad; only the turned ones): the collision check finds them where they went
    spot_turns: dict = field(default_factory=dict)

    @property
    def still(self) -> bool:
        """Nothing moves (a ``wait``): the sampler stores it as two samples whatever its length."""
        return self.space == "hold" and self.gripper_start_mm == self.gripper_end_mm


@dataclass
class Plan:
    segments: list[Segment] = field(default_factory=list)
    diagnostics: list[Diagnostic] = field(default_factory=list)
    explain: dict[int, list[str]] = field(default_factory=dict)  # op index -> lines
    ops: list = field(default_factory=list)
    start_q: np.ndarray | None = None
    start_gripper_mm: float = 0.0


JOINT_RATE_POINTS = 64  # points of a Cartesian path that measure its joints' speeds (`at S deg/s`)
BELOW_TABLE_MM = 0.5  # a target this far below z 0 is in the table, whatever the pitch: said so


class PlanError(Exception):
    """An op cannot be planned; its diagnostic is already recorded."""


class PlanContext:
    """The world state and the segment builder shared by every task domain (see the module doc)."""

    def __init__(self, checked):
        """Start at the profile's home pose with the gripper open and the scene's initial stacks."""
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
        # spots on the plate, off its centre: the plate's angle (rad) when their cubes were put there
        # (the cubes turn with it, the spots do not: ``cubes.turned_with_plate``)
        self.placed_at_angle: dict[str, float] = {name: 0.0 for name, n in self.stacks.items() if n}
        self.out = Plan(ops=checked.ops, start_q=self.q.copy(), start_gripper_mm=self.gripper_mm)
        self._warned: set = set()  # (code, span, message) of the warnings given (``warn``)
        self.op_index = 0
        self.op = None
        self._failed: set = set()  # (code, span, message, label, notes) of each failure told
        self.current_force = g.default_force_percent
        # what the gripper means to touch during the current op: ("cube", spot, level), ("holder",),
        # ("knob",); the collision check exempts these (the domain modules set it, plan() clears it)
        self.touching: frozenset = frozenset()
        self.pitch_scope_mm = None  # points one pitch setting must reach (a drawing's, a line's), for the help
        self.pitch_scope_words = "the drawing"
        self._span_index = None  # span key -> its ops' indices, for the helps of a task's statements
        self.run_starts: dict = {}  # span key -> {op index: the tool there, mm} of the relative moves planned
        self.carried_mm = 0.0  # the cube in the gripper, from its grip to its release
        self.pen_mm = 0.0  # the held pen's length beyond the tool point, from its grip to its release
        self.resting_on: frozenset = frozenset()  # what the cube in hand stands on, while it is taken or set down
        # while drawing, the tool is the pen's tip, this far beyond the tool point (mm, ``pen.draw``)
        self.tip_mm = 0.0

    @property
    def kin_robot(self):
        """The kinematics the tool's points are solved with: the robot's, or while drawing with a
        pen whose tip is beyond the tool point, ``Robot.pen_robot`` (its tool point the tip)."""
        return self.robot.pen_robot if self.tip_mm else self.robot

    def pose(self) -> tuple:
        """The arm's state (joints, gripper, what it carries and with which force), to restore."""
        return self.q.copy(), self.gripper_mm, self.carried_mm, self.resting_on, self.current_force

    def restore_pose(self, pose: tuple) -> None:
        q, self.gripper_mm, self.carried_mm, self.resting_on, self.current_force = pose
        self.q = q.copy()

    def world_state(self) -> tuple:
        """What the ops change in the scene (the stacks, where their cubes were put, the plate's
        angle, the pen in the gripper), to restore before a failed op's own change is made (``plan``)."""
        return dict(self.stacks), dict(self.placed_at_angle), self.plate_angle, self.pen_mm

    def restore_world(self, state: tuple) -> None:
        stacks, placed, self.plate_angle, self.pen_mm = state
        self.stacks, self.placed_at_angle = dict(stacks), dict(placed)

    def mark(self) -> tuple:
        """Where the plan is now, for ``undo``: its segments, diagnostics and the arm's state."""
        return len(self.out.segments), len(self.out.diagnostics), self.pose(), set(self._warned)

    def undo(self, mark: tuple, op_indices) -> None:
        """Forget what was planned since ``mark``, and the explanations of ``op_indices``."""
        segments, diagnostics, pose, warned = mark
        del self.out.segments[segments:]
        del self.out.diagnostics[diagnostics:]
        self._warned = warned
        self.restore_pose(pose)
        for k in op_indices:
            self.out.explain.pop(k, None)

    def world(self) -> dict:
        """The world a new segment runs in (the Segment fields the collision check reads)."""
        return {"stacks": dict(self.stacks), "touching": self.touching, "plate_angle_rad": self.plate_angle,
                "carried_mm": self.carried_mm, "resting_on": self.resting_on, "spot_turns": self.spot_turns(),
                "pen_mm": self.pen_mm}

    def spot_turns(self) -> dict[str, float]:
        """Per spot whose cubes lie on the plate off its centre, how far (rad, -pi..pi) the plate has
        turned them since they were put there; the spots not turned are left out."""
        out = {}
        for name, angle in self.placed_at_angle.items():
            turn = math.remainder(self.plate_angle - angle, 2 * math.pi)
            if abs(turn) > 1e-9 and self.stacks.get(name) and on_plate_off_centre(self.scene, name):
                out[name] = turn
        return out

    def explain(self, text: str) -> None:
        self.out.explain.setdefault(self.op_index, []).append(text)

    def periods(self, duration_s: float) -> int:
        """The whole control periods (at least 1) of a motion of ``duration_s`` about to be solved
        at each of them (``_refuse_too_long`` first, before an array of its periods is made)."""
        self._refuse_too_long(duration_s)
        return max(1, round(duration_s / self.period))

    def _refuse_too_long(self, duration_s: float) -> None:
        """E0309 for one motion longer than ``MAX_MOTION_S`` alone (a speed of a billionth of a
        mm/s; one so small that the time is infinite): refused where it is timed, before anything
        is made of its periods. (A program whose motions add up past it is refused in ``plan``.)"""
        if not duration_s <= MAX_MOTION_S:  # (NaN and infinity too)
            hours = f"{duration_s / 3600:.3g} hours" if math.isfinite(duration_s) else "forever"
            self.fail("E0309", "the program lasts too long",
                      f"this motion alone would take {hours} (the most is {MAX_MOTION_S / 3600:g} hours of motion)",
                      help="every control period of a motion is planned and checked before the arm moves: "
                           "give it a higher speed or a shorter `in`")

    def fail(self, code: str, message: str, label: str, help: str | None = None, notes=()) -> None:
        notes = tuple(notes) + tuple(f"in a task called at {s}" for s in reversed(self.op.call_stack))
        which = O.repeat_notes(self.op)
        found = error(code, message, self.op.span, label, notes=notes + which, help=help)
        # the same failure of one statement planned again (a stack's moves, a repeat's later runs) is
        # told once, with the first repetition it happens in; a stack's cube moves are one command,
        # whose first failing move is told (their notes differ by the cube's height)
        one_command = getattr(self.op, "stack", None) is not None
        key = (code, self.op.span, message, label, () if one_command else notes)
        if key not in self._failed:
            self._failed.add(key)
            self.out.diagnostics.append(found)
        raise PlanError

    def warn(self, code: str, message: str, label: str, help: str | None = None) -> None:
        """A warning at the op's span, once for each message: a command planned again (in a loop,
        a task called twice) does not repeat it, even where its label differs from time to time."""
        key = (code, self.op.span, message)
        if key not in self._warned:
            self._warned.add(key)
            self.out.diagnostics.append(warning(code, message, self.op.span, label, help=help))

    def tool(self) -> tuple[np.ndarray, float]:
        pos, pitch = kin.forward(self.kin_robot.geometry, self.q[None, :])
        return pos[0], float(pitch[0])

    def solve(self, point, pitch: float | None, elbow_up: bool, what: str, preferred: float = VERTICAL) -> np.ndarray:
        """Joint angles reaching ``point`` (mm) at ``pitch`` (rad; None: the reachable pitch nearest
        ``preferred``), or an E0401 diagnostic saying why not and what pitches would work."""
        p = np.asarray(point, dtype=float)[None, :]
        elbow = "up" if elbow_up else "down"
        if pitch is None:
            intervals = self.kin_robot.pitch_intervals(p, elbow)[0]
            best = kin.nearest_in_intervals(inner_intervals(intervals, AUTO_PITCH_ROOM_DEG), math.degrees(preferred))
            if best is None:
                self._unreachable(p[0], None, elbow, what, [])
            pitch = math.radians(best)
        res = self.kin_robot.ik(p, pitch_deg=math.degrees(pitch), elbow=elbow, base_hint_rad=self.q[0])
        if not res.reachable[0]:
            self._unreachable(p[0], pitch, elbow, what, res.pitch_intervals_deg[0], res.reason(0))
        return res.joints[0]

    def _unreachable(self, point, pitch, elbow, what, intervals, reason=None) -> None:
        x, y, z = point
        where = f"({x:.0f}, {y:.0f}, {z:.0f}) mm"
        if z < -BELOW_TABLE_MM:  # no pitch helps: the table is in the way
            op = self.op
            down = isinstance(op, O.MoveByOp) and op.word == "down"
            room = -op.delta_mm[2] + z if down else 0.0  # how far above the table it starts
            instead = ("go down less" + (f": `down {room:.0f} mm` reaches the table" if room >= 1 else "")
                       if down else "raise the target")
            self.fail("E0404", f"{what} is below the table", f"z {z:.0f} mm, {-z:.0f} mm into the table",
                      help=f"{instead}; the tool goes no lower than the table, z 0",
                      notes=(f"the target is {where}",))
        setting = self.pitch_setting()
        preferred = math.degrees(pitch) if pitch is not None else -90.0
        scope = self.pitch_scope_mm is not None and len(self.pitch_scope_mm) and setting
        behind = base_direction_help(self.robot, point)
        calls = self.calls_help(point, elbow, preferred, setting) if setting and not behind else None
        if behind:
            help = behind
        elif calls is not None:  # a task's statement: one pitch on it for every call
            help = calls
        elif scope:  # one pitch for a line, an arc or a drawing: it must reach all of it
            from .pen import drawing_fit_sets

            drawing = self.checked.ops[self.op_index] if self.op_index < len(self.checked.ops) else None
            fit = drawing_fit_sets(self.checked, drawing) if isinstance(drawing, O.DrawOp) else None
            help = motion_pitch_help(self.kin_robot, self.pitch_scope_mm, point, elbow, preferred, setting,
                                     self.pitch_scope_words, self.op.span.file if self.op.span else None, fit)
        elif intervals:
            best = nearest_pitch_deg(inner_intervals(intervals, HELP_PITCH_ROOM_DEG), preferred)
            other = "down" if elbow == "up" else "up"
            alt = self.kin_robot.pitch_intervals(point[None, :], other)[0] if best is None and setting else []
            alt_best = nearest_pitch_deg(inner_intervals(alt, HELP_PITCH_ROOM_DEG), preferred)
            if setting and best is not None:
                help = PitchHelp(setting, best, None, "there", intervals)
            elif alt_best is not None:  # this elbow reaches it at no whole degree: the other does
                help = PitchHelp(setting, alt_best, other, "there", alt)
            else:
                help = f"reachable there with pitch {format_intervals_deg(intervals)}"
        else:
            other = "down" if elbow == "up" else "up"
            alt = self.kin_robot.pitch_intervals(point[None, :], other)[0]
            # the other elbow's pitch nearest the one asked, as one to write (the dry run tries it on
            # the program, and names one that keeps clear where it would hit something)
            alt_best = nearest_pitch_deg(inner_intervals(alt, HELP_PITCH_ROOM_DEG), preferred) if setting else None
            if alt_best is not None:
                help = PitchHelp(setting, alt_best, other, "there", alt)
            else:
                help = (f"reachable with elbow {other} and pitch {format_intervals_deg(alt)}" if alt
                        else f"no pitch and no elbow reaches it: {move_into_reach_words(self.kin_robot, point)}")
        label = reason or f"no pitch reaches {where}"
        self.fail("E0401", f"{what} is out of reach", label, help=help, notes=(f"the target is {where}",))

    def calls_help(self, point, elbow: str, preferred_deg: float, setting: str) -> str | None:
        """E0401's help for a statement that runs more than once (in a task called with other
        arguments, in a repeat): the one pitch that reaches what every run reaches
        (``runs.run_points``), so following it for one run does not put another out of reach; for a
        move's target no pitch reaches in every run, what each run's needs, and for a line's or an
        arc's, what this run's needs (``reach_help.runs_share_no_pitch_help``); None when there is
        nothing to share, or this run alone has no pitch."""
        from .runs import run_points, runs_words, span_index

        if self._span_index is None:
            self._span_index = span_index(self.checked.ops)
        calls = run_points(self.checked.ops, self.op_index, self._span_index,
                           self.run_starts.get(span_key(self.op.span)))
        if calls is None:
            return None
        points, n = calls
        what = "the target" if isinstance(self.op, (O.MoveToOp, O.MoveByOp)) else \
            f"every point of {self.pitch_scope_words}"
        runs = runs_words(self.op)
        every = np.vstack([points, np.asarray(point, dtype=float)[None, :]])
        one = one_pitch_help(self.kin_robot, every, elbow, preferred_deg, setting, f"{what} in all {n} {runs}")
        if one is None and isinstance(self.op, (O.MoveToOp, O.MoveByOp)):
            # no pitch written on it reaches every run's target: one run's pitch would move the error
            # to another, so say what each needs instead of naming one
            targets = list({tuple(np.round(t, 3)): t for t in every}.values())
            each = [f"({t[0]:.0f}, {t[1]:.0f}, {t[2]:.0f}) mm {format_intervals_deg(iv)}"
                    for t, iv in zip(targets, self.kin_robot.pitch_intervals(np.array(targets), elbow))]
            return (f"no one pitch reaches {what} in all {n} {runs} (with elbow {elbow}): {', '.join(each)}; "
                    f"{runs_apart_words(bool(self.op.repeats))}, or bring the targets nearer each other")
        if one is None and self.pitch_scope_mm is not None and len(self.pitch_scope_mm):  # a line's, an arc's
            return runs_share_no_pitch_help(self.kin_robot, self.pitch_scope_mm, elbow, what, f"{n} {runs}",
                                            bool(self.op.repeats))
        return one

    def fit_segments(self, start: int, seconds: float, what: str, shares: int = 1) -> None:
        """Make the segments from ``start`` on take ``seconds`` in all (a command's `in T`): the
        grips and holds keep their time, the motions share the rest in proportion to the time
        they were planned with (so their speeds keep their ratios), in whole control periods.
        ``shares``: the command's `in T` is split in this many equal shares, ``seconds`` each (a
        stack's cube moves)."""
        said = (f"`in {seconds:g} s` is the whole {what}" if shares == 1 else
                f"`in {seconds * shares:g} s` is the whole stack, {seconds:.2f} s for each of its {shares} cube moves")
        segs = self.out.segments[start:]
        moving = [s for s in segs if s.space in ("joint", "cartesian")]
        fixed = sum(s.duration_s for s in segs if s.space not in ("joint", "cartesian"))
        periods = int(round((seconds - fixed) / self.period))
        if not moving:
            return
        planned = np.array([s.duration_s for s in moving])
        if periods < len(moving):
            floor_s = fixed + len(moving) * self.period
            each = " each" if shares > 1 else ""
            # what it takes without `in T`, at the set speeds: a time the speeds were chosen for
            own = "" if shares > 1 else \
                f"; without `in` it takes {math.ceil((fixed + planned.sum()) * 10 - 1e-9) / 10:g} s at the set speeds"
            self.fail("E0314", "not enough time for the command", said,
                      help=(f"give it at least {math.ceil(shares * floor_s * 10) / 10:g} s: its grips and holds alone "
                            f"take {fixed:.2f} s{each}" if fixed else f"give it at least {shares * floor_s:g} s") + own)
        share = planned / planned.sum() * periods
        whole = np.maximum(1, np.floor(share)).astype(int)
        order = np.argsort(-(share - np.floor(share)))
        k = 0
        while whole.sum() < periods:
            whole[order[k % len(order)]] += 1
            k += 1
        while whole.sum() > periods:
            big = int(np.argmax(whole))
            whole[big] -= 1
        for seg, n in zip(moving, whole):
            seg.duration_s = n * self.period
        self.explain(f"{said}: its {counted(len(moving), 'motion')} fitted to "
                     f"{periods * self.period:.2f} s (planned {planned.sum():.2f} s)" +
                     (f", grips and holds {fixed:.2f} s" if fixed else ""))

    def pitch_setting(self) -> str:
        """The setting that governs the current op's pitch, as help text names it ('' when the
        planner chooses it, as for cube grasps)."""
        return pitch_setting_for(self.op)

    def reachable(self, points, pitch: float, elbow_up: bool = True) -> bool:
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        return bool(self.kin_robot.feasible(pts, pitch, elbow_up).all())

    def duration(self, distance: float, speed: float | None, motion: O.Motion | None, profile: str,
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
        else:  # no time and no speed to time it by: never a jump (the dry run judges one period's speed)
            d = self.period if distance > 0 else 0.0
        self._refuse_too_long(d)
        return math.ceil(d / self.period - 1e-9) * self.period

    @property
    def joint_accel(self) -> float:
        return self.profile.limits.max_acceleration_rad_s2 * self.profile.limits.speed_margin

    def joint_move(self, q_end: np.ndarray, motion: O.Motion, label: str, settle: bool = False) -> None:
        q_end = np.asarray(q_end, dtype=float)
        delta = float(np.max(np.abs(q_end - self.q)))
        if delta < 1e-9 and (motion.duration_s is None):
            return
        speed = motion.joint_speed_rad_s
        if speed is None and motion.speed_mm_s is not None:  # a tool speed for a joint move: by the tool path
            p0, _ = self.tool()
            p1, _ = kin.forward(self.kin_robot.geometry, q_end[None, :])
            distance, speed = float(np.linalg.norm(p1[0] - p0)), motion.speed_mm_s
            if distance < 1e-6:
                distance, speed = delta, self.profile.limits.planning_speed_rad_s
        else:
            distance = delta
            speed = min(speed or self.profile.limits.planning_speed_rad_s, self.profile.limits.planning_speed_rad_s)
        accel = self.joint_accel if distance == delta else self.joint_accel * TOOL_LEVER_MM
        duration = self.duration(distance, speed, motion, motion.profile, motion.ramp_share, accel)
        if distance != delta and motion.duration_s is None:
            # timed by the tool's straight distance, which can be short where the joints turn far
            # (a pitch or an elbow changed about one point): never faster than the joints go
            joints = self.duration(delta, self.profile.limits.planning_speed_rad_s, motion, motion.profile,
                                   motion.ramp_share, self.joint_accel)
            if joints > duration:
                self.explain(f"`{label}` timed for the joints' speed and acceleration: {joints:.2f} s, "
                             f"not {duration:.2f} s")
                duration = joints
        self.out.segments.append(Segment(
            self.op_index, self.op.span, self.op.call_stack, label, "joint", duration, motion.profile,
            motion.ramp_share, q_start=self.q.copy(), q_end=q_end.copy(), elbow_up=motion.elbow_up,
            gripper_start_mm=self.gripper_mm, gripper_end_mm=self.gripper_mm, force_percent=self.force(),
            settle=settle, **self.world()))
        self.q = q_end.copy()

    def cartesian(self, path, length_mm: float, end_point, end_pitch: float, motion: O.Motion, label: str,
                  speed: float | None = None, settle: bool = False, duration_s: float | None = None,
                  what: str | None = None) -> None:
        """A Cartesian segment; ``path(s)`` gives points and pitch for s in [0, 1]. ``duration_s``
        (whole periods): a path that carries its own timing (a blended line), else the time the
        motion's speed and profile take over ``length_mm``."""
        if length_mm < 1e-6 and motion.duration_s is None:
            return
        if self.tip_mm:  # the path is the pen tip's: the segment's (the samples', the timeline's) is the tool point's
            path = _tool_path(path, self.tip_mm)
        speed = speed or motion.speed_mm_s
        if duration_s is None and speed is None and motion.duration_s is None and motion.joint_speed_rad_s:
            # `at S deg/s` on a Cartesian motion: the fastest joint, where it is fastest, turns at S
            duration_s = self.duration(self._peak_joint_rate(path, motion.elbow_up), motion.joint_speed_rad_s,
                                       motion, motion.profile, motion.ramp_share, self.joint_accel)
        duration = duration_s if duration_s is not None else self.duration(
            length_mm, speed, motion, motion.profile, motion.ramp_share, self.joint_accel * TOOL_LEVER_MM)
        q_end = self.solve(end_point, end_pitch, motion.elbow_up, what or f"the end of the {label}")
        if duration_s is None and motion.duration_s is None and speed is not None and motion.profile != "linear":
            # timed by the tool's speed and budget: where the arm folds or reaches far, its lever
            # is shorter than the budget's, and a joint would turn or accelerate past its limits
            timed = self._timed_for_joints(path, duration, motion.profile, motion.ramp_share, motion.elbow_up)
            if timed > duration:
                self.explain(f"`{label}` timed for the joints' speed and acceleration: {timed:.2f} s, "
                             f"not {duration:.2f} s")
                duration = timed
        self.out.segments.append(Segment(
            self.op_index, self.op.span, self.op.call_stack, label, "cartesian", duration, motion.profile,
            motion.ramp_share, q_start=self.q.copy(), q_end=q_end, path=path, tip_mm=self.tip_mm,
            elbow_up=motion.elbow_up,
            gripper_start_mm=self.gripper_mm, gripper_end_mm=self.gripper_mm, force_percent=self.force(),
            settle=settle, **self.world()))
        self.q = q_end.copy()

    def _timed_for_joints(self, path, duration_s: float, profile: str, ramp: float, elbow_up: bool) -> float:
        """``duration_s`` (whole periods) for a Cartesian ``path`` at ``profile``, or a longer one
        where a joint would turn faster than its servo's speed or accelerate past its limit (past
        BLEND_ACCEL_ROOM of either): speeds scale with 1 / T and a smooth profile's accelerations
        with 1 / T², so it is stretched for the larger of the peaks' shares of BLEND_ACCEL_AIM of
        the limits (at most BLEND_ACCEL_TRIES times and STRAIGHT_STRETCH_MOST over; after those
        the first timing stays, and the dry run reports what is left, as for a blended line)."""
        vmax, amax = self.profile.limits.max_speed_rad_s, self.profile.limits.max_acceleration_rad_s2
        bounds = self._joint_motion_bounds(path, duration_s, profile, ramp, elbow_up)
        if bounds is not None and bounds[0] <= vmax * BLEND_ACCEL_ROOM and bounds[1] <= amax * BLEND_ACCEL_ROOM:
            return duration_s  # far within the limits everywhere: no need to solve every period
        timed = duration_s
        for attempt in range(BLEND_ACCEL_TRIES + 1):
            peaks = self._peak_joint_motion(path, timed, profile, ramp, elbow_up)
            if peaks is None or (peaks[0] <= vmax * BLEND_ACCEL_ROOM and peaks[1] <= amax * BLEND_ACCEL_ROOM):
                return timed
            stretch = max(peaks[0] / (vmax * BLEND_ACCEL_AIM), math.sqrt(peaks[1] / (amax * BLEND_ACCEL_AIM)), 1.0)
            if attempt == BLEND_ACCEL_TRIES or timed * stretch > duration_s * STRAIGHT_STRETCH_MOST:
                return duration_s  # not a lever a little short: what is left, the dry run reports
            timed = math.ceil(timed * stretch / self.period - 1e-9) * self.period
        return duration_s

    def _joint_motion_bounds(self, path, duration_s: float, profile: str, ramp: float, elbow_up: bool):
        """Bounds (rad/s, rad/s²) of the joints' speed and acceleration along a Cartesian ``path``
        taken in ``duration_s`` at ``profile``, from JOINT_RATE_POINTS points of it: with s(t) the
        profile's progress, q' = q_s s' and q'' = q_ss s'² + q_s s'', and s' and s'' at most the
        profile's peak factors over T and T², each derivative taken at its largest
        (STRAIGHT_BOUND_MARGIN over, for what lies between the points). None when a point is out
        of reach."""
        s = np.linspace(0.0, 1.0, JOINT_RATE_POINTS)
        points, pitch = path(s)
        raw = kin.inverse(self.kin_robot.geometry, points, pitch, elbow_up, self.q[0])
        if (raw.status != kin.IKStatus.OK).any():
            return None
        ds = s[1] - s[0]
        dq = np.remainder(np.diff(raw.q, axis=0) + math.pi, 2 * math.pi) - math.pi
        q_s = float(np.abs(dq).max()) / ds
        q_ss = float(np.abs(np.diff(dq, axis=0)).max()) / (ds * ds) if len(dq) > 1 else 0.0
        speed, accel = peak_factor(profile, ramp) / duration_s, (accel_factor(profile, ramp) or 0.0) / duration_s ** 2
        return (STRAIGHT_BOUND_MARGIN * q_s * speed,
                STRAIGHT_BOUND_MARGIN * (q_ss * speed * speed + q_s * accel))

    def _peak_joint_motion(self, path, duration_s: float, profile: str, ramp: float, elbow_up: bool):
        """The largest joint speed (rad/s) and acceleration (rad/s²) along a Cartesian ``path``
        taken in ``duration_s`` at ``profile``, at every control period as the dry run measures
        them (at rest before and after); None when a point is out of reach or a joint jumps between
        solutions (the dry run reports those: E0401, E0407)."""
        n = self.periods(duration_s)
        frac = time_scaling(profile, np.arange(n + 1) / n, ramp)
        points, pitch = path(frac)
        raw = kin.inverse(self.kin_robot.geometry, points, pitch, elbow_up, self.q[0])
        if (raw.status != kin.IKStatus.OK).any():
            return None
        step = np.remainder(np.diff(raw.q, axis=0) + math.pi, 2 * math.pi) - math.pi  # (the way round)
        if step.size and float(np.abs(step).max()) > STRAIGHT_JUMP_RAD:
            return None
        vel, acc = _rest_to_rest(step, self.period)
        return float(np.abs(vel).max()), float(np.abs(acc).max())

    def _peak_joint_rate(self, path, elbow_up: bool) -> float:
        """The fastest any joint turns along ``path`` (s in [0, 1] -> points, pitch), in rad per
        unit of s, from ``JOINT_RATE_POINTS`` points of it (unreachable ones left out: the dry
        run reports them)."""
        s = np.linspace(0.0, 1.0, JOINT_RATE_POINTS)
        pts, pitch = path(s)
        res = self.robot.ik(pts, pitch_deg=np.degrees(pitch), elbow="up" if elbow_up else "down",
                            base_hint_rad=self.q[0])
        ok = res.reachable
        if ok.sum() < 2:
            return 0.0
        rate = np.abs(np.diff(res.joints[ok], axis=0)) / np.diff(s[ok])[:, None]
        return float(rate.max())

    def blended_segments(self, blended, owners, pitch: float, motion: O.Motion, label: str, op_indices=None,
                         settle_last: bool = False, notes=None) -> None:
        """One Cartesian segment per part of a blended path (``blend.BlendedPath``) from where the
        tool is, each at its owner's span (``owners[k]`` becomes ``self.op``, and ``op_indices[k]``,
        when given, ``self.op_index``; ``notes[k]``, when given, is explained there), with the
        pitch turning from the tool's to ``pitch`` (rad) along the whole path; the op in force
        before is restored after."""
        pitch_at = self._blend_pitch(blended, pitch)
        timed = dataclasses.replace(motion, profile="linear", duration_s=None)
        total, done = blended.duration_s, 0.0
        saved = (self.op_index, self.op)
        try:
            for k, (owner, part) in enumerate(zip(owners, blended.parts)):
                self.op = owner
                if op_indices is not None:
                    self.op_index = op_indices[k]

                def path(s, geometry=part.path, a=done / total, share=part.duration_s / total):
                    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
                    return geometry(s), pitch_at(a + share * s)

                done += part.duration_s
                self.cartesian(path, part.length_mm, part.end_mm, float(pitch_at(np.array([done / total]))[0]),
                               timed, label,
                               settle=settle_last and k == len(blended.parts) - 1, duration_s=part.duration_s)
                if notes is not None and notes[k]:
                    self.explain(notes[k])
        finally:
            self.op_index, self.op = saved

    def _blend_pitch(self, blended, pitch: float):
        """Time share -> pitch (rad) along a blended path: from the tool's to ``pitch``, the shorter
        way round, in step with the length done (so it starts and stops with the tool, as a
        straight move's does)."""
        pitch0 = self.tool()[1]
        d_pitch = math.remainder(pitch - pitch0, 2 * math.pi)
        return lambda s: pitch0 + d_pitch * blended.progress(s)

    def blended_path(self, points_mm, blend_mm, speed_mm_s: float, pitch: float, elbow_up: bool,
                     cuts=()):
        """``blend.blended_path`` from where the tool is (the pitch turning to ``pitch`` as
        ``blended_segments`` turns it), timed again where a joint would accelerate past
        ``BLEND_ACCEL_ROOM`` of its limit: the tool's acceleration budget (joint acceleration times
        ``TOOL_LEVER_MM``, a lever that is short where the arm folds or reaches far) lowered for a
        peak below cruising speed, the speed lowered around a peak at cruising speed (docs/planning.md,
        "Blended corners"). After ``BLEND_ACCEL_TRIES`` the first timing stays, and the dry run
        reports what is left. ``joints_note`` says what was done, for ``--explain``."""
        from .blend import blended_path

        budget = accel = self.joint_accel * TOOL_LEVER_MM
        first = b = blended_path(points_mm, blend_mm, speed_mm_s, accel, self.period, cuts=cuts)
        limit = self.profile.limits.max_acceleration_rad_s2
        slow_u, slow_share = np.array([0.0, b.length_mm]), np.ones(2)
        for attempt in range(BLEND_ACCEL_TRIES + 1):
            found = self._joint_accel_along(b, pitch, elbow_up)
            if found is None or found[0].max() <= limit * BLEND_ACCEL_ROOM:
                break
            if attempt == BLEND_ACCEL_TRIES:
                return first  # what is left, the dry run reports at the first timing
            ratio, u, v = found[0] / (limit * BLEND_ACCEL_AIM), found[1], found[2]
            over = ratio > BLEND_ACCEL_ROOM / BLEND_ACCEL_AIM
            # below its cruising speed (starting, stopping, in a fillet) the tool's speed is the budget's doing
            ramp = over & (v < BLEND_CRUISE_SHARE * speed_mm_s * np.interp(u, slow_u, slow_share))
            if ramp.any():
                accel /= float(ratio[ramp].max())
            cruise = over & ~ramp  # moving: the speed's (the joints' acceleration grows with its square)
            if cruise.any():
                near = np.convolve(cruise, np.ones(2 * BLEND_SLOW_SPREAD + 1), "same") > 0
                share = np.where(near, 1.0 / np.sqrt(np.maximum(ratio, 1.0)), 1.0)
                slow_share = np.interp(u, slow_u, slow_share) * share
                slow_u = u
            b = blended_path(points_mm, blend_mm, speed_mm_s, accel, self.period, cuts=cuts,
                             slow=(slow_u, slow_share))
        if b is first:
            return b
        slowest = float(slow_share.min()) * speed_mm_s
        how = (["starts and stops more gently"] if accel < budget else []) + \
            ([f"slowed to {slowest:.0f} mm/s where they need it"] if slowest < speed_mm_s - 0.5 else [])
        return dataclasses.replace(b, joints_note="timed for the joints' acceleration: " + ", ".join(how))

    def _joint_accel_along(self, blended, pitch: float, elbow_up: bool):
        """Along a blended path, at every control period as the dry run measures it (at rest
        before and after): the largest joint acceleration (n,) rad/s², the distance done (n,) mm
        and the tool's speed (n,) mm/s. None when a point is out of reach (the dry run reports it)."""
        n = self.periods(blended.duration_s)
        s = np.arange(n + 1) / n
        res = self.kin_robot.ik(blended.path(s), pitch_deg=np.degrees(self._blend_pitch(blended, pitch)(s)),
                            elbow="up" if elbow_up else "down", base_hint_rad=self.q[0])
        if not res.reachable.all():
            return None
        _, acc = _rest_to_rest(np.diff(np.unwrap(res.joints, axis=0), axis=0), self.period)
        acc = np.abs(acc).max(axis=1)
        u = blended.progress(s) * blended.length_mm
        speed = np.gradient(u, self.period) if n > 1 else np.zeros_like(u)
        return acc, u, speed

    def straight(self, target, pitch: float | None, motion: O.Motion, label: str, speed: float | None = None,
                 settle: bool = False, what: str | None = None) -> None:
        """A straight line of the tool from where it is to ``target``, pitch blending to ``pitch``;
        ``what`` names the target in an error (else the segment's ``label``)."""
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
        self.cartesian(path, length, p1, pitch0 + d_pitch, motion, label, speed, settle, what=what)

    def grip(self, opening_mm: float, force: float, label: str, expect_object_mm: float | None = None) -> None:
        g = self.profile.gripper
        opening = min(max(opening_mm, g.opening_mm[0]), g.opening_mm[1])
        duration = math.ceil(g.move_time_s / self.period - 1e-9) * self.period
        self.out.segments.append(Segment(
            self.op_index, self.op.span, self.op.call_stack, label, "hold", duration, "cubic",
            q_start=self.q.copy(), q_end=self.q.copy(), gripper_start_mm=self.gripper_mm, gripper_end_mm=opening,
            force_percent=force, settle=True, expect_object_mm=expect_object_mm, **self.world()))
        self.gripper_mm = opening

    def hold(self, seconds: float, label: str) -> None:
        duration = math.ceil(seconds / self.period - 1e-9) * self.period
        if duration <= 0:
            return
        self.out.segments.append(Segment(
            self.op_index, self.op.span, self.op.call_stack, label, "hold", duration, "linear",
            q_start=self.q.copy(), q_end=self.q.copy(), gripper_start_mm=self.gripper_mm,
            gripper_end_mm=self.gripper_mm, force_percent=self.force(), **self.world()))

    def force(self) -> float:
        """The grip force (percent) the gripper holds with now: the last one asked for."""
        return self.current_force

    def target_pitch(self, motion: O.Motion) -> float | None:
        """The pitch (rad) a motion ends at: the one asked for, the tool's present one (`up`/`down`
        without `pitch`), or None for `pitch auto`."""
        if motion.keep_pitch:
            return self.tool()[1]
        return None if motion.pitch_auto else motion.pitch_rad


PLATE_CENTRE_MM = 5.0  # cubes this near the plate's centre stay where they are when it turns


def tip_to_tool_point(points, pitch, tip_mm: float) -> np.ndarray:
    """Where the robot's tool point is (N, 3) mm when a pen's tip, ``tip_mm`` beyond it along the
    tool's x axis, is at ``points`` (N, 3) mm at ``pitch`` (rad, scalar or (N,)): that far back along
    the axis, which lies in the arm's vertical plane through the base axis and the point."""
    pts = np.array(points, dtype=float)
    if not tip_mm:
        return pts
    pitch = np.broadcast_to(np.asarray(pitch, dtype=float), pts.shape[:1])
    heading = np.arctan2(pts[:, 1], pts[:, 0])
    along = tip_mm * np.cos(pitch)
    pts[:, 0] -= along * np.cos(heading)
    pts[:, 1] -= along * np.sin(heading)
    pts[:, 2] -= tip_mm * np.sin(pitch)
    return pts


def tool_point_to_tip(points, pitch, tip_mm: float) -> np.ndarray:
    """The inverse of ``tip_to_tool_point``: where the pen's tip is (N, 3) mm when the robot's tool
    point is at ``points`` at ``pitch`` (rad)."""
    return tip_to_tool_point(points, pitch, -tip_mm)


def _tool_path(path, tip_mm: float):
    """``path`` (s -> the pen tip's points, pitch) as the robot's tool point follows it."""
    def tool_path(s):
        points, pitch = path(s)
        return tip_to_tool_point(points, pitch, tip_mm), pitch
    return tool_path


def on_plate_off_centre(scene, name: str) -> bool:
    """Whether the cubes of spot ``name`` stand on the plate, off its centre (they turn with it)."""
    plate = scene.plate
    if plate is None:
        return False
    pos = np.asarray(scene.spots[name].position_mm, dtype=float)
    c = np.asarray(plate.center_mm, dtype=float)
    return PLATE_CENTRE_MM < float(np.linalg.norm(pos[:2] - c[:2])) < plate.radius_mm and pos[2] >= c[2] - 1e-6


def pitch_setting_for(op) -> str:
    """What sets ``op``'s pitch, as help text names it: the `pen pitch` setting for the pen, the
    command's own `pitch` for a relative move that keeps the tool's, else `pitch` on the command or
    in the settings; '' when the planner chooses it (cube grasps, the plate's knob)."""
    if isinstance(op, (O.DrawOp, O.PickPenOp, O.ReturnPenOp)) or getattr(op, "on_paper", False):
        return "`pen pitch` (in `settings`: the pen uses it, not `pitch`)"
    if isinstance(op, O.MoveByOp) and op.motion.keep_pitch:
        return f"a `pitch` on the `{op.word}` (it keeps the tool's without one)"
    if isinstance(op, (O.MoveToOp, O.MoveByOp, O.LineOp, O.ArcOp, O.HomeOp)):
        return "`pitch` (on the command or in `settings`)"
    return ""


def fmt_point(p) -> str:
    """'x, y, z' rounded to whole mm, for explanations and notes."""
    return ", ".join(f"{v:.0f}" for v in p)
