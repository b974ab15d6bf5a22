"""A timeline for ROS 2: ``arm compile PROG.arm -o traj.ros2.yaml``.

Two files, both YAML (written as JSON, which is YAML too, one point a line):

- ``traj.ros2.yaml``: a ``trajectory_msgs/msg/JointTrajectory`` for the open_manipulator ROS 2
  stack's arm controller: ``joint_names`` ``joint1`` … ``joint4``; one point per timeline row with
  ``positions`` in rad (the ticks through the profile's offsets and directions: ROBOTIS's own
  joint convention, 0 rad at the zero pose), ``velocities`` in rad/s (the timeline's own, by
  central differences; 0 at the ends and through holds), and ``time_from_start``. The first point
  is the pose the program starts from (time 0): bring the arm there first.
- ``traj.gripper.yaml``: the gripper's commands, a list of ``{time_from_start, position}`` with the
  position of ``gripper_left_joint`` in m (the finger's travel from the ROS 2 URDF's limits, -0.011
  closed to 0.020 open, linear in the opening), one entry each time the planned opening changes.

Send them with ``ros2 topic pub --once /arm_controller/joint_trajectory
trajectory_msgs/msg/JointTrajectory "$(cat traj.ros2.yaml)"`` (or as the goal of the
``/arm_controller/follow_joint_trajectory`` action); docs/timeline.md says more.
"""

from __future__ import annotations

import json
import re
import numpy as np

from armscript.robot import servo_map
from armscript.robot.files import atomic_output

SUFFIX = ".ros2.yaml"
JOINT_NAMES = ("joint1", "joint2", "joint3", "joint4")
GRIPPER_JOINT = "gripper_left_joint"
FINGER_M = (-0.011, 0.020)  # gripper_left_joint's travel, closed to open (the ROS 2 URDF's limits)


def is_ros2_path(path: str) -> bool:
    return str(path).lower().endswith(SUFFIX)


def gripper_path(path: str) -> str:
    return str(path)[: -len(SUFFIX)] + ".gripper.yaml"


def _duration(t_s: float) -> dict:
    ns = int(round(t_s * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def joint_trajectory(timeline, robot) -> dict:
    """The JointTrajectory message (as plain data) of a timeline."""
    q = servo_map.ticks_to_joints(robot.profile, timeline.ticks[:, :4], check=False)
    t = np.asarray(timeline.t_s, dtype=float)
    vel = np.zeros_like(q)
    if len(t) > 2:
        vel[1:-1] = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]
    still = np.zeros(len(t), dtype=bool)
    still[1:] |= np.all(timeline.ticks[1:, :4] == timeline.ticks[:-1, :4], axis=1)
    vel[still] = 0.0  # a hold's rows (and a compact hold's far end) are at rest
    points = [{"positions": [round(float(v), 9) for v in q[k]], "velocities": [round(float(v), 9) for v in vel[k]],
               "accelerations": [], "effort": [], "time_from_start": _duration(t[k])} for k in range(len(t))]
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}, "joint_names": list(JOINT_NAMES),
            "points": points}


def gripper_commands(timeline, robot) -> list[dict]:
    """(time, position m) each time the gripper's planned opening changes, and at the start."""
    g = robot.profile.gripper
    mm = servo_map.gripper_ticks_to_mm(g, timeline.ticks[:, 4])
    lo, hi = g.opening_mm
    pos = FINGER_M[0] + (FINGER_M[1] - FINGER_M[0]) * (np.asarray(mm, dtype=float) - lo) / (hi - lo)
    change = np.ones(len(pos), dtype=bool)
    change[1:] = timeline.ticks[1:, 4] != timeline.ticks[:-1, 4]
    return [{"time_from_start": _duration(float(timeline.t_s[k])), "joint": GRIPPER_JOINT,
             "position": round(float(pos[k]), 6)} for k in np.flatnonzero(change)]


_EXPONENT = re.compile(r"(?<![\w.\"])(-?\d+(?:\.\d+)?[eE][-+]?\d+)")


def _dumps(value) -> str:
    """JSON, with every number in plain decimals: YAML 1.1 (PyYAML, which ``ros2 topic pub``
    uses) reads ``1e-05`` as a string, ``0.00001`` as a number."""
    def plain(m):
        text = f"{float(m.group(1)):.12f}".rstrip("0")
        return text + "0" if text.endswith(".") else text

    return _EXPONENT.sub(plain, json.dumps(value))


def _write(path: str, header: str, data, rows_key: str | None) -> None:
    with atomic_output(path, "ROS 2 trajectory") as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write(header)
        if rows_key is None:  # a list, an entry a line
            f.write("[\n" + ",\n".join(_dumps(e) for e in data) + "\n]\n")
            return
        head = {k: v for k, v in data.items() if k != rows_key}
        f.write(_dumps(head)[:-1] + f', "{rows_key}": [\n')
        f.write(",\n".join(_dumps(p) for p in data[rows_key]))
        f.write("\n]}\n")


def save(timeline, robot, path: str) -> list[str]:
    """Write ``path`` (``….ros2.yaml``) and its gripper file; returns both paths."""
    source = f"{timeline.meta.get('source', '')} (timeline {timeline.digest[:12]}, robot {robot.profile.name})"
    header = (f"# trajectory_msgs/msg/JointTrajectory from armscript: {source}\n"
              "# positions rad, velocities rad/s (ROBOTIS joint convention); see docs/timeline.md\n")
    _write(path, header, joint_trajectory(timeline, robot), "points")
    grip = gripper_path(path)
    _write(grip, f"# {GRIPPER_JOINT} position commands (m) from armscript: {source}\n",
           gripper_commands(timeline, robot), None)
    return [path, grip]

