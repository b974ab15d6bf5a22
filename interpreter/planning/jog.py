"""Jog steps: one small move of the tool (x, y, z in mm, pitch in deg), of one joint (deg) or of
the gripper (mm), planned as goals one control period apart and checked as the dry run checks a
program's samples: every sample reachable with the arm's present elbow, inside the joint limits,
above the table, clear of the arm itself and of the scene, within the jog speed and acceleration.
A step that fails a check is refused with the reason, and nothing is sent.

Reduced speed, as a teach pendant's T1 mode: the joints move at most ``JOG_SPEED_SHARE`` of the
profile's speed and acceleration limits, the tool at most ``JOG_TOOL_SPEED_MM_S``. A tool step is
straight in space (pitch interpolated), a joint step turns that joint alone; both follow a
quintic time law, at rest at both ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from armscript.robot import backlash, servo_map
from armscript.robot import kinematics as kin

from . import collisions

JOG_SPEED_SHARE = 0.25  # of the profile's joint speed and acceleration limits
JOG_TOOL_SPEED_MM_S = 50.0  # the tool's top speed on a jog step
QUINTIC_PEAK_SPEED = 1.875  # a quintic's peak speed over its mean speed
QUINTIC_PEAK_ACCEL = 5.7735  # a quintic's peak acceleration, times T^2 over its length
TOOL_AXES = ("x", "y", "z", "pitch")


@dataclass(frozen=True)
class JogWorld:
    """The one world a jog step moves in (Segment-like, for ``collisions.find_hits``): the cubes
    stand as the program places them at its start, nothing is carried, nothing may be touched."""

    stacks: dict = field(default_factory=dict)
    touching: tuple = ()
    plate_angle_rad: float = 0.0
    carried_mm: float = 0.0
    resting_on: tuple = ()
    spot_turns: dict = field(default_factory=dict)


@dataclass(frozen=True)
class JogStep:
    """``q`` (N, 4) rad and ``gripper_mm`` (N,): the goals after the start, one period apart,
    ending at the target; empty and ``refused`` (a sentence) when the step is not allowed."""

    q: np.ndarray
    gripper_mm: np.ndarray
    refused: str | None = None
    what: str = ""  # "x +5 mm", "elbow -2°": what the step is, for the user

    @property
    def ok(self) -> bool:
        return self.refused is None

    def goal_ticks(self, robot) -> np.ndarray:
        """The step as servo goals (N, 5) int64: the joints' ticks, then the gripper's."""
        path = np.empty((len(self.q), 5), dtype=np.int64)
        path[:, :4] = servo_map.joints_to_ticks_unchecked(robot.profile, self.q)
        path[:, 4] = servo_map.gripper_mm_to_ticks(robot.profile.gripper, self.gripper_mm)
        return path

    def goal_ticks_with_play(self, robot, q0_rad, side) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The step from the held link pose ``q0_rad`` as servo goals (M, 5) int64 whose motors
        lead their links by half the profile's play (``backlash.from_rest``: where a motor turns
        back it first crosses the play while the link stands), with the ``side`` (4,) they lead
        on now; returns the goals, the side after and the lead after (4,) float ticks. Without
        play in the profile, ``goal_ticks``."""
        q, lead, side_after, lead_after, before = backlash.from_rest(robot, q0_rad, side, self.q)
        opening = np.concatenate([np.full(before, self.gripper_mm[0]), self.gripper_mm,
                                  np.full(len(q) - before - len(self.q), self.gripper_mm[-1])])
        gain, zero = servo_map.tick_gain_and_zero(robot.profile)
        path = np.empty((len(q), 5), dtype=np.int64)
        path[:, :4] = np.rint(q * gain + zero + lead)
        path[:, 4] = servo_map.gripper_mm_to_ticks(robot.profile.gripper, opening)
        return path, side_after, lead_after


@dataclass(frozen=True)
class JogScene:
    """What a jog keeps clear of besides the arm itself: ``objects`` (``collisions.SceneObject``)
    in ``world``, ``margin_mm`` from each (None: the profile's collision margin). ``cube_size_mm``
    is the program's, for spots recorded from a grasp (None: the language's default)."""

    objects: tuple = ()
    world: JogWorld = JogWorld()
    margin_mm: float | None = None
    cube_size_mm: float | None = None


def scene_of(checked) -> JogScene:
    """A checked program's scene as it starts (its cubes, holder, plate and paper), with its
    ``collision margin`` setting."""
    scene = checked.scene
    stacks = dict(scene.initial_stacks)
    objects = collisions.scene_objects(scene, stacks, [0.0])
    paper = collisions.paper_object(checked)
    return JogScene(tuple(objects) + ((paper,) if paper is not None else ()), JogWorld(stacks=stacks),
                    scene.collision_margin_mm, scene.cube_size_mm)


def plan_jog(robot, q0_rad, gripper0_mm: float, kind: str, index: int, amount: float,
             scene: JogScene = JogScene()) -> JogStep:
    """A step from joints ``q0_rad`` (4,) and gripper opening ``gripper0_mm``: ``kind`` "tool"
    (``index`` into x, y, z, pitch; ``amount`` mm or deg), "joint" (``index`` 0-3, deg) or
    "gripper" (mm more open), keeping clear of ``scene``."""
    prof = robot.profile
    q0 = np.asarray(q0_rad, dtype=float)
    names = [j.name for j in prof.joints[:4]]
    if kind == "tool":
        unit = "°" if index == 3 else " mm"
        what = f"{TOOL_AXES[index]} {amount:+g}{unit}"
    elif kind == "joint":
        what = f"{names[index]} {amount:+g}°"
    else:
        what = f"gripper {amount:+g} mm"
    empty = np.zeros((0, 4)), np.zeros(0)

    def refuse(reason: str) -> JogStep:
        return JogStep(*empty, refused=reason, what=what)

    if not (np.all(np.isfinite(q0)) and math.isfinite(gripper0_mm) and math.isfinite(amount)):
        return refuse("the pose to start from is not known (not a finite number)")

    if kind == "gripper":
        lo, hi = prof.gripper.opening_mm
        target = gripper0_mm + amount
        if not lo - 1e-9 <= target <= hi + 1e-9:
            return refuse(f"the gripper opens {lo:g} to {hi:g} mm; it is at {gripper0_mm:.1f} mm")
        n = max(2, int(math.ceil(prof.gripper.move_time_s * abs(amount) / max(hi - lo, 1e-9) / prof.control_period_s)))
        s = _quintic(n)
        return JogStep(np.repeat(q0[None, :], n, axis=0), gripper0_mm + amount * s, what=what)

    path = _path(robot, q0, kind, index, amount)
    if isinstance(path, str):
        return refuse(path)
    q_of, tool_mm = path
    dense = q_of(np.linspace(0.0, 1.0, 65))
    if not np.all(np.isfinite(dense)):
        return refuse(_unreachable(robot, q0, kind, index, amount))
    # the duration: a quintic along the path, within the jog's joint speed, acceleration and tool speed
    slope = np.abs(np.diff(dense, axis=0)).max(axis=0) * 64  # |dq/ds| (4,) rad
    vmax = prof.limits.max_speed_rad_s * JOG_SPEED_SHARE
    amax = prof.limits.max_acceleration_rad_s2 * JOG_SPEED_SHARE
    duration = max(QUINTIC_PEAK_SPEED * float(slope.max()) / vmax,
                   math.sqrt(QUINTIC_PEAK_ACCEL * float(slope.max()) / amax),
                   QUINTIC_PEAK_SPEED * tool_mm / JOG_TOOL_SPEED_MM_S, 2 * prof.control_period_s)
    for _ in range(4):  # the path's curvature can add to the peaks: stretch until the samples keep the limits
        n = int(math.ceil(duration / prof.control_period_s))
        q = q_of(_quintic(n))
        if not np.all(np.isfinite(q)):
            return refuse(_unreachable(robot, q0, kind, index, amount))
        vel = np.diff(np.vstack([q0, q, q[-1:]]), axis=0) / prof.control_period_s
        acc = np.abs(np.diff(vel, axis=0)).max() / prof.control_period_s
        worst = max(np.abs(vel).max() / vmax, acc / amax)
        if worst <= 1.0 + 1e-9:
            break
        duration *= max(1.05, math.sqrt(worst))
    else:
        return refuse("too fast for the jog speed limits; take a smaller step")
    reason = check_poses(robot, q, np.full(len(q), gripper0_mm), scene)
    if reason:
        return refuse(reason)
    return JogStep(q, np.full(len(q), gripper0_mm), what=what)


def _quintic(n: int) -> np.ndarray:
    """(n,) the quintic's share of the way at n equal times after the start, ending at 1."""
    tau = np.arange(1, n + 1) / n
    return tau ** 3 * (10 + tau * (-15 + 6 * tau))


def _path(robot, q0, kind: str, index: int, amount: float):
    """(q_of(s) -> (M, 4) rad, the tool's travel mm), or the reason there is none."""
    if kind == "joint":
        delta = np.zeros(4)
        delta[index] = math.radians(amount)
        tool = robot.fk(np.vstack([q0, q0 + delta]))[0]
        return (lambda s: q0[None, :] + np.asarray(s)[:, None] * delta[None, :]), float(np.linalg.norm(tool[1] - tool[0]))
    tool, pitch = robot.fk(q0[None, :])
    start = np.array([tool[0, 0], tool[0, 1], tool[0, 2], pitch[0]])
    delta = np.zeros(4)
    delta[index] = amount
    elbow = robot.elbow_of(q0)

    def q_of(s):
        s = np.asarray(s, dtype=float)
        pose = start[None, :] + s[:, None] * delta[None, :]
        sol = robot.ik(pose[:, :3], pitch_deg=pose[:, 3], elbow=elbow, base_hint_rad=float(q0[0]))
        q = np.where(sol.reachable[:, None], sol.joints, np.nan)
        q[:, 0] = q0[0] + np.angle(np.exp(1j * (q[:, 0] - q0[0])))  # the base turns the short way
        return q

    return q_of, abs(amount) if index < 3 else 0.0


def _unreachable(robot, q0, kind: str, index: int, amount: float) -> str:
    """Why a tool step's end (or a point on the way) has no solution with the present elbow."""
    tool, pitch = robot.fk(q0[None, :])
    target = np.array([tool[0, 0], tool[0, 1], tool[0, 2], pitch[0]])
    elbow = robot.elbow_of(q0)
    shares = np.linspace(0.0, 1.0, 257)[1:]
    poses = np.repeat(target[None, :], len(shares), axis=0)
    poses[:, index] += shares * amount
    sol = robot.ik(poses[:, :3], pitch_deg=poses[:, 3], elbow=elbow)
    bad = np.flatnonzero(~sol.reachable)
    if bad.size == 0:
        return "out of reach on the way"
    k = int(bad[0])
    pose, at = poses[k], "its end" if k == len(shares) - 1 else f"{100 * shares[k]:.0f}% of the way"
    unit = "°" if index == 3 else " mm"
    most = abs(amount) * (shares[k - 1] if k else 0.0)
    room = f"; {most:.1f}{unit} is the most that way" if most >= 0.1 else "; nothing more that way with this elbow and pitch"
    return (f"out of reach at {at}, ({pose[0]:.1f}, {pose[1]:.1f}, {pose[2]:.1f}) mm pitch {pose[3]:.1f}° elbow "
            f"{elbow}: {sol.reason(k) or 'no solution'}{room}")


def check_poses(robot, q, gripper_mm, scene: JogScene = JogScene()) -> str | None:
    """The first problem with poses ``q`` (N, 4) rad, in words, or None: joint limits, servo
    range, the table (the elbow and wrist ``table_clearance_mm`` above it, the tool above z = 0),
    the arm itself and ``scene``."""
    prof = robot.profile
    lim = robot.joint_limits_rad
    over = (q < lim[:, 0] - 1e-9) | (q > lim[:, 1] + 1e-9)
    if over.any():
        row, j = map(int, np.argwhere(over)[0])
        return (f"the {prof.joints[j].name} would leave its limits ({math.degrees(q[row, j]):.1f}°; limits "
                f"{math.degrees(lim[j, 0]):.0f}° to {math.degrees(lim[j, 1]):.0f}°)")
    z = kin.frame_heights(robot.geometry, q, prof.joints[0].origin_mm[2])
    clearance = prof.limits.table_clearance_mm
    low = np.flatnonzero((z[:, 2:4] < clearance - 1e-6).any(axis=1) | (z[:, 4] < -1e-2))
    if low.size:
        row = int(low[0])
        if z[row, 4] < -1e-2:
            return f"the tool would go below the table (z {z[row, 4]:.1f} mm)"
        which = ["elbow", "wrist"][int(np.argmin(z[row, 2:4]))]
        return f"the {which} would come within {clearance:g} mm of the table (z {z[row, 2:4].min():.1f} mm)"
    margin = prof.collision.margin_for(scene.margin_mm) if prof.collision is not None else 0.0
    hits = collisions.find_hits(robot, list(scene.objects), [scene.world], np.zeros(len(q), dtype=int), q,
                                np.asarray(gripper_mm, dtype=float), margin)
    if hits:
        hit = min(hits.values(), key=lambda h: h.distance_mm)
        return collisions.describe(hit, margin)
    ticks = servo_map.joints_to_ticks_unchecked(prof, q)
    t_lo, t_hi = robot.joint_tick_limits
    if (ticks < t_lo).any() or (ticks > t_hi).any():  # rounding at a limit: never a goal outside it
        return "a goal would fall outside the servos' tick limits"
    return None
