"""``Robot``: a loaded profile with its kinematics and servo mapping. The public entry point.

    >>> from armscript.robot import load_robot
    >>> robot = load_robot("openmanipulator-x")
    >>> res = robot.ik([[200, 0, 100]], pitch_deg=-60, elbow="up")
    >>> res.reachable.tolist(), res.ticks.shape
    ([True], (1, 4))
"""

from __future__ import annotations

import dataclasses

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from . import kinematics as kin
from . import servo_map
from .errors import UsageError
from .profile import RobotProfile, load_profile


def load_robot(name_or_path: str | Path = "openmanipulator-x") -> "Robot":
    """Load a robot by built-in profile name or by path to a ``.toml`` profile."""
    return Robot(load_profile(name_or_path))


_LOADED: dict = {}  # (name or path, its file's mtime_ns and size) -> Robot
_LOADED_MAX = 8


def load_robot_shared(name_or_path: str | Path = "openmanipulator-x") -> "Robot":
    """``load_robot``, but the same ``Robot`` again while its profile file's bytes are unchanged:
    what a long-lived process (the language server) checks many programs with, so that caches
    kept per robot (the planner's) last from one check to the next. A Robot is never changed
    after it is made."""
    import hashlib
    import os

    key: tuple = (str(name_or_path),)
    if os.path.isfile(name_or_path):
        try:
            with open(name_or_path, "rb") as f:
                key = (os.path.realpath(name_or_path), hashlib.sha256(f.read(1 << 20)).hexdigest())
        except OSError:
            return load_robot(name_or_path)  # it says what is wrong with the file
    robot = _LOADED.get(key)
    if robot is None:
        robot = load_robot(name_or_path)
        if len(_LOADED) >= _LOADED_MAX:
            _LOADED.pop(next(iter(_LOADED)))
        _LOADED[key] = robot
    return robot


def _elbow_up(elbow) -> np.ndarray | bool:
    """'up'/'down' (or True/False), scalar or array, as bool (True = elbow up); vectorized."""
    values = np.asarray(elbow)
    if values.dtype == bool:
        return values if values.ndim else bool(values)
    if values.dtype.kind in "US":
        up = _equals(values, "up")
        n_up = np.count_nonzero(up)
        if n_up < up.size and n_up + np.count_nonzero(_equals(values, "down")) < up.size:
            bad = values[~(up | _equals(values, "down"))].ravel()[0]
            raise UsageError(f"elbow must be 'up' or 'down', not {str(bad)!r}")
        return up if up.ndim else bool(up)
    raise UsageError(f"elbow must be 'up' or 'down', not {elbow!r}")


def _equals(values: np.ndarray, word: str) -> np.ndarray:
    """``values == word`` for a str or bytes array, several times faster than numpy's string
    ``==``: each string's bytes are compared as a few wide integers."""
    dtype = values.dtype.newbyteorder("<")
    if len(word) > dtype.itemsize // (4 if dtype.kind == "U" else 1):
        return np.zeros(values.shape, dtype=bool)
    unit = np.dtype(f"<u{next(u for u in (8, 4, 2, 1) if dtype.itemsize % u == 0)}")
    words = np.ascontiguousarray(values, dtype=dtype).view(unit).reshape(values.shape + (-1,))
    pattern = np.array([word], dtype=dtype).view(unit).tolist()
    same = words[..., 0] == pattern[0]
    for k in range(1, len(pattern)):
        same &= words[..., k] == pattern[k]
    return same


@dataclass
class IKResult:
    """Inverse kinematics for N targets. Rows of ``joints``/``ticks`` are NaN / -1 where unreachable.

    - ``joints``: (N, 4) rad; ``ticks``: (N, 4) int64; ``reachable``: (N,) bool;
    - ``status``: (N,) ``IKStatus``; ``excess``: mm for reach, radians for joint limits (the
      effective limits: the profile's within the servo's tick range); ``limit_joint``: 0-3 or -1;
    - ``reasons``: a sentence per target (None where reachable);
    - ``pitch_intervals_deg``: per target, the pitch intervals at which the same elbow reaches it.
    """

    robot: "Robot"
    targets_mm: np.ndarray
    pitch_deg: np.ndarray
    elbow_up: np.ndarray
    joints: np.ndarray
    status: np.ndarray
    excess: np.ndarray
    limit_joint: np.ndarray
    _intervals: list | None = field(default=None, repr=False)
    _ticks: np.ndarray | None = field(default=None, repr=False)

    @property
    def ticks(self) -> np.ndarray:
        """(N, 4) int64 goal ticks, -1 where unreachable; mapped from ``joints`` on first use."""
        if self._ticks is None:
            ticks = servo_map.joints_to_ticks_unchecked(self.robot.profile, self.joints)
            bad = np.flatnonzero(self.status.reshape(-1) != kin.IKStatus.OK)
            if bad.size:
                ticks.reshape(-1, 4)[bad] = -1
            self._ticks = ticks
        return self._ticks

    @property
    def reachable(self) -> np.ndarray:
        return self.status == kin.IKStatus.OK

    @property
    def pitch_intervals_deg(self) -> list[list[tuple[float, float]]]:
        if self._intervals is None:
            self._intervals = self.robot.pitch_intervals(self.targets_mm, self.elbow_up)
        return self._intervals

    def reason(self, i: int) -> str | None:
        """Why target i has no solution, in words; None if it has one."""
        return describe_status(self.robot.profile, int(self.status[i]), float(self.excess[i]),
                               int(self.limit_joint[i]), float(self.pitch_deg[i]))

    @property
    def reasons(self) -> list[str | None]:
        return [self.reason(i) for i in range(len(self.status))]


def _mm(v: float) -> str:
    """A length in mm with one decimal, or three significant digits when it is huge (1e+308)."""
    return f"{v:.1f}" if abs(v) < 1e6 else f"{v:.3g}"


def describe_status(profile: RobotProfile, status: int, excess: float, joint: int, pitch_deg: float) -> str | None:
    """One sentence for an IK status, with the amount and its unit."""
    s = kin.IKStatus(status)
    if s is kin.IKStatus.OK:
        return None
    if s is kin.IKStatus.BEYOND_REACH:
        return f"{_mm(excess)} mm beyond reach at pitch {fmt_deg(pitch_deg, 1).replace('.0°', '°')}"
    if s is kin.IKStatus.TOO_CLOSE:
        return f"{_mm(excess)} mm too close to the shoulder at pitch {fmt_deg(pitch_deg, 1).replace('.0°', '°')}"
    if s is kin.IKStatus.JOINT_LIMIT:
        name = profile.joints[joint].name
        past = np.degrees(excess)
        amount = f"{past:.1f}°" if past >= 0.05 else "just"
        return f"joint {joint + 1} ({name}) {amount} past its limit at pitch {fmt_deg(pitch_deg, 1).replace('.0°', '°')}"
    return "the target or pitch is not a finite number"


def fmt_deg(value_deg: float, decimals: int = 0) -> str:
    """'−45°'-style text for an angle in degrees, rounded; never '-0°'."""
    v = round(float(value_deg), decimals)
    return f"{(v if v != 0 else 0.0):.{decimals}f}°"


def base_can_face(robot, point_mm, room_rad: float = 0.0) -> bool:
    """Whether the base can turn to face ``point_mm`` with ``room_rad`` to spare inside its range
    (either way round); a point on the base axis faces every way."""
    x, y = float(point_mm[0]), float(point_mm[1])
    if math.hypot(x, y) < 1e-9:
        return True
    lo, hi = robot.joint_limits_rad[0]
    angle = math.atan2(y, x)
    return any(lo + room_rad - 1e-9 <= a <= hi - room_rad + 1e-9
               for a in (angle, angle - 2 * math.pi, angle + 2 * math.pi))


def base_direction_help(robot, point_mm) -> str | None:
    """When the base cannot turn to face ``point_mm`` at all (its direction is outside the base
    joint's range, both ways round), the help that says so and names the angles; else None."""
    if base_can_face(robot, point_mm):
        return None
    lo, hi = robot.joint_limits_rad[0]
    angle = math.atan2(float(point_mm[1]), float(point_mm[0]))
    return (f"the base turns from {math.degrees(lo):.2f}° to {math.degrees(hi):.2f}°, and this target is at "
            f"{math.degrees(angle):.3f}° (behind the robot, past the base's range): move it a little to the side")


def format_intervals_deg(intervals: list[tuple[float, float]]) -> str:
    """'-35°…10°' style text for pitch intervals (deg), or 'no pitch' when empty.

    Rounded inward, so every pitch printed works: -35.6…10.4 is '-35°…10°'. An interval narrower
    than that is its middle to 0.1°; zero is never '-0°'."""
    if not intervals:
        return "no pitch"
    parts = []
    for lo, hi in intervals:
        low, high = math.ceil(lo - 1e-6), math.floor(hi + 1e-6)
        if low < high:
            parts.append(f"{low + 0}°…{high + 0}°")
        elif low == high:
            parts.append(f"{low + 0}°")
        else:
            parts.append(f"{round((lo + hi) / 2, 1) + 0.0:g}°")
    return ", ".join(parts)


def common_intervals(per_point: list[list[tuple[float, float]]]) -> list[tuple[float, float]]:
    """The pitches (deg) in every one of ``per_point``'s interval lists (what reaches all the points)."""
    if not per_point:
        return []
    common = per_point[0]
    for intervals in per_point[1:]:
        common = intersect_intervals(common, intervals)
    return common


#: an interval of pitches narrower than this (deg) is the very edge of the reach: no pitch is chosen in it
NARROWEST_INTERVAL_DEG = 0.5


def inner_intervals(intervals: list[tuple[float, float]], room_deg: float) -> list[tuple[float, float]]:
    """``intervals`` shrunk by ``room_deg`` at both ends (an edge is where a joint meets its limit
    or the reach ends); where none has that much room, their middle halves, of those at least
    NARROWEST_INTERVAL_DEG wide (a pitch on an edge reaches the point exactly, and a hair off it
    does not: a help that named 127° where 126.99°…127.01° reached did not cure)."""
    inner = [(lo + room_deg, hi - room_deg) for lo, hi in intervals if hi - lo > 2 * room_deg]
    return inner or [(lo + (hi - lo) / 4, hi - (hi - lo) / 4) for lo, hi in intervals
                     if hi - lo >= NARROWEST_INTERVAL_DEG]


def intersect_intervals(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The pitches (deg) in both interval lists."""
    out = []
    for lo1, hi1 in a:
        for lo2, hi2 in b:
            lo, hi = max(lo1, lo2), min(hi1, hi2)
            if lo <= hi:
                out.append((lo, hi))
    return sorted(out)


def nearest_pitch_deg(intervals: list[tuple[float, float]], preferred_deg: float) -> float | None:
    """The whole-degree pitch inside ``intervals`` nearest ``preferred_deg`` (None if there is none)."""
    best = None
    for lo, hi in intervals:
        low, high = math.ceil(lo - 1e-6), math.floor(hi + 1e-6)
        if low > high:
            continue
        cand = float(min(max(round(preferred_deg), low), high))
        if best is None or abs(cand - preferred_deg) < abs(best - preferred_deg):
            best = cand
    return None if best is None else best + 0.0


class Robot:
    """A robot profile with forward/inverse kinematics and the tick mapping (thin over numpy)."""

    def __init__(self, profile: RobotProfile):
        self.profile = profile
        self.geometry = kin.ArmGeometry.from_profile(profile, limits_rad=self.joint_limits_rad)

    @property
    def name(self) -> str:
        return self.profile.name

    @cached_property
    def pen_robot(self) -> "Robot":
        """This robot with its tool point at the pen's tip, ``profile.pen_tip_mm`` beyond the tool
        point along the tool's x axis (itself when the tip is at the tool point): the kinematics a
        drawing's points are solved and reached with. Its joints for a tip point are the ones that
        put the tool point where the pen's tip needs it. For kinematics only: its frames put the
        tool frame at the tip, so the collision check keeps the robot's own."""
        tip = self.profile.pen_tip_mm
        if tip <= 0:
            return self
        x, y, z = self.profile.tool_mm
        return Robot(dataclasses.replace(self.profile, tool_mm=(x + tip, y, z), pen_tip_mm=0.0))

    @cached_property
    def joint_limits_rad(self) -> np.ndarray:
        """(4, 2) effective limits, rad: the profile's joint limits within the servo's tick range.

        The tick range is widened by just under half a tick, the rounding a goal goes through.
        """
        lo_t, hi_t = self.profile.servo.tick_range
        ends = servo_map.ticks_to_joints(self.profile, np.array([[lo_t - 0.499] * 4, [hi_t + 0.499] * 4]),
                                         check=False)
        tick_lo, tick_hi = ends.min(axis=0), ends.max(axis=0)
        lim = self.profile.joint_limits_rad
        return np.stack([np.maximum(lim[:, 0], tick_lo), np.minimum(lim[:, 1], tick_hi)], axis=1)

    @cached_property
    def joint_tick_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) int64 (4,): the ticks a goal inside the joint limits can take, once rounded."""
        ends = servo_map.joints_to_ticks_float(self.profile, self.joint_limits_rad.T)  # (2, 4)
        return np.rint(ends.min(axis=0)).astype(np.int64), np.rint(ends.max(axis=0)).astype(np.int64)

    @property
    def gripper_tick_limits(self) -> tuple[int, int]:
        """(low, high): the gripper's stroke in ticks."""
        g = self.profile.gripper
        return min(g.closed_tick, g.open_tick), max(g.closed_tick, g.open_tick)

    # -- forward ---------------------------------------------------------------------------------
    def fk(self, joints_rad=None, *, ticks=None) -> tuple[np.ndarray, np.ndarray]:
        """Tool point (N, 3) mm and pitch (N,) deg, from joints (N, 4) rad or ``ticks=`` (N, 4)."""
        q = self._joints_from(joints_rad, ticks)
        pos, pitch = kin.forward(self.geometry, q)
        return pos, np.degrees(pitch)

    def frames(self, joints_rad=None, *, ticks=None) -> np.ndarray:
        """Every frame (N, 5, 4, 4), mm: base, shoulder, elbow, wrist, tool (kinematics.FRAME_NAMES)."""
        q = self._joints_from(joints_rad, ticks)
        return kin.forward_frames(self.geometry, q, base_z_mm=self.profile.joints[0].origin_mm[2])

    def _joints_from(self, joints_rad, ticks) -> np.ndarray:
        if (joints_rad is None) == (ticks is None):
            raise UsageError("give either joint angles or ticks")
        if ticks is not None:
            return servo_map.ticks_to_joints(self.profile, ticks)
        return np.atleast_2d(np.asarray(joints_rad, dtype=float))

    # -- inverse ---------------------------------------------------------------------------------
    def ik(self, targets_mm, pitch_deg=0.0, elbow="up", base_hint_rad=0.0) -> IKResult:
        """Solve targets (N, 3) mm at pitch (scalar or (N,)) deg with elbow "up"/"down" (or (N,))."""
        t = np.atleast_2d(np.asarray(targets_mm, dtype=float))
        if t.ndim != 2 or t.shape[1] != 3:
            raise UsageError(f"targets must be (N, 3) millimetres, got shape {t.shape}")
        n = t.shape[0]
        pitch = np.asarray(pitch_deg, dtype=float)
        up = _elbow_up(elbow)
        for name, value in (("pitch_deg", pitch), ("elbow", up)):
            if np.ndim(value) and np.shape(value) != (n,):
                raise UsageError(f"{name} must be one value or one per target ({n}), got shape {np.shape(value)}")
        # The geometry's limits are the effective ones, so every solution maps inside the tick range.
        # A scalar pitch or elbow stays scalar: the solver then does its work once for all targets.
        raw = kin.inverse(self.geometry, t, pitch, up, base_hint_rad, pitch_unit_rad=math.pi / 180)
        return IKResult(self, t, np.broadcast_to(pitch, (n,)), np.broadcast_to(up, (n,)), raw.q, raw.status,
                        raw.excess, raw.limit_joint)

    def feasible(self, targets_mm, pitch_rad, elbow_up) -> np.ndarray:
        """Bool array: the target is reachable at that pitch, within joint limits and servo range."""
        return kin.inverse(self.geometry, targets_mm, pitch_rad, elbow_up).status == kin.IKStatus.OK

    def pitch_intervals(self, targets_mm, elbow="up") -> list[list[tuple[float, float]]]:
        """Per target (N, 3) mm, the pitch intervals [(low_deg, high_deg)] that reach it."""
        t = np.atleast_2d(np.asarray(targets_mm, dtype=float))
        up = np.broadcast_to(_elbow_up(elbow), (t.shape[0],))
        return kin.reachable_pitch_intervals(self.geometry, t, up, feasible=self.feasible)

    def elbow_of(self, q_rad) -> str:
        """"up" or "down": the IK branch joints ``q_rad`` (4,) rad are on (the one whose solution
        for their own tool point and pitch they are)."""
        q = np.asarray(q_rad, dtype=float)
        tool, pitch = self.fk(q[None, :])
        up = self.ik(tool, pitch_deg=float(pitch[0]), elbow="up")
        return "up" if up.reachable[0] and np.allclose(up.joints[0], q, atol=1e-3) else "down"

    # -- servo mapping ---------------------------------------------------------------------------
    def joints_to_ticks(self, joints_rad, check: bool = True) -> np.ndarray:
        return servo_map.joints_to_ticks(self.profile, joints_rad, check)

    def ticks_to_joints(self, ticks, check: bool = True) -> np.ndarray:
        return servo_map.ticks_to_joints(self.profile, ticks, check)
