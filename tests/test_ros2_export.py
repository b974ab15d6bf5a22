"""`arm compile PROG.arm -o traj.ros2.yaml`: a trajectory_msgs/msg/JointTrajectory that ROS 2 can
read (checked field by field against the message's definition, read with a YAML parser as
`ros2 topic pub` does), whose positions give back the timeline's ticks."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

from armscript.interpreter.planning import timeline as tl
from armscript.robot import load_robot

ROBOT = load_robot()
PROGRAM = Path(__file__).resolve().parent.parent / "programs" / "cubes.arm"
# trajectory_msgs/msg/JointTrajectory and what it holds, field: type (ROS 2 interface definitions)
TIME = {"sec": int, "nanosec": int}
HEADER = {"stamp": TIME, "frame_id": str}
POINT = {"positions": [float], "velocities": [float], "accelerations": [float], "effort": [float],
         "time_from_start": TIME}
MESSAGE = {"header": HEADER, "joint_names": [str], "points": [POINT]}


def _conforms(value, spec, where="msg"):
    if isinstance(spec, dict):
        assert isinstance(value, dict) and set(value) == set(spec), f"{where}: fields {sorted(value)}"
        for key, sub in spec.items():
            _conforms(value[key], sub, f"{where}.{key}")
    elif isinstance(spec, list):
        assert isinstance(value, list), where
        for k, item in enumerate(value[:50] + value[-50:]):
            _conforms(item, spec[0], f"{where}[{k}]")
    elif spec is float:
        assert isinstance(value, (int, float)) and not isinstance(value, bool), where
    else:
        assert isinstance(value, spec) and not isinstance(value, bool), where


def test_the_trajectory_is_a_joint_trajectory_whose_positions_give_back_the_ticks(tmp_path):
    out = tmp_path / "cubes.ros2.yaml"
    npz = tmp_path / "cubes.npz"
    for target in (out, npz):
        proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "compile", str(PROGRAM), "-o", str(target)],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
    msg = yaml.safe_load(out.read_text())
    _conforms(msg, MESSAGE)
    assert msg["joint_names"] == ["joint1", "joint2", "joint3", "joint4"]
    t = tl.load(str(npz))
    points = msg["points"]
    assert len(points) == len(t)
    times = np.array([p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in points])
    assert np.allclose(times, t.t_s, atol=1e-9) and np.all(np.diff(times) > 0)
    assert all(0 <= p["time_from_start"]["nanosec"] < 1_000_000_000 for p in points)
    q = np.array([p["positions"] for p in points])
    assert np.array_equal(ROBOT.joints_to_ticks(q), t.ticks[:, :4])  # the round trip, to the tick
    vel = np.array([p["velocities"] for p in points])
    assert np.all(vel[0] == 0) and np.all(vel[-1] == 0)
    # the timeline's velocities: central differences, and at rest where a row repeats the one before
    same = np.all(t.ticks[1:, :4] == t.ticks[:-1, :4], axis=1)
    assert np.all(vel[1:][same] == 0)
    moving = np.flatnonzero(~same)[1:-1] + 1
    moving = moving[moving < len(q) - 1]
    expect = (q[moving + 1] - q[moving - 1]) / (times[moving + 1] - times[moving - 1])[:, None]
    assert np.allclose(vel[moving], expect, atol=1e-5)
    assert np.abs(vel).max() <= ROBOT.profile.limits.max_speed_rad_s * 1.01
    # the gripper: its commands in time order, inside the finger's travel, opening and closing
    grip = yaml.safe_load((tmp_path / "cubes.gripper.yaml").read_text())
    assert grip and all(set(g) == {"time_from_start", "joint", "position"} for g in grip)
    pos = np.array([g["position"] for g in grip])
    assert pos.dtype.kind == "f"  # numbers, not strings: YAML 1.1 reads 1e-05 as a string, so none is written so
    assert pos.min() >= -0.011 - 1e-9 and pos.max() <= 0.020 + 1e-9 and np.ptp(pos) > 0.005
    gt = [g["time_from_start"]["sec"] + g["time_from_start"]["nanosec"] * 1e-9 for g in grip]
    assert gt == sorted(gt)
