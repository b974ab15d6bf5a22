"""`arm calibrate` against an emulated arm whose servos are mounted off the profile's zero by known
ticks (the emulator's --offsets): it recovers them to within a tick, checks each direction with a
small move the servos really make, and writes a profile copy that programs can use."""

import math
import subprocess
import sys

import numpy as np
from conftest import Terminal

from armscript.robot import calibration as cal
from armscript.robot import load_robot
from armscript.robot.emulator import ServoChain
from armscript.robot.profile import read_profile_bytes
from armscript.robot.runtime import SETTLE_MAX_TOTAL_TICKS

ROBOT = load_robot()
IDS = ROBOT.profile.servo_ids
OFFSETS = {11: 12, 12: -30, 13: 25, 14: -7}  # ticks


def test_calibration_recovers_known_offsets_and_a_reversed_direction(tmp_path):
    out = tmp_path / "my-arm.toml"
    chain = ServoChain(IDS, mount_offsets_ticks=OFFSETS)
    port = chain.start()
    term = Terminal("calibrate", "-o", str(out), "--port", port)
    try:
        term.expect("zero pose (Ctrl-C to stop): ")
        assert [chain.servo(sid).torque_on for sid in IDS[:4]] == [False] * 4  # limp, to be put in place by hand
        term.type("\r")
        for joint, answer in (("base", "y"), ("shoulder", "y"), ("elbow", "n"), ("elbow", "y"), ("wrist", "y")):
            term.expect(f"Did the {joint} turn")
            term.expect("[y/n] ")
            term.type(answer + "\r")
        term.expect("wrote ")
        assert term.wait() == 0
    finally:
        chain.stop()
    assert "the elbow's direction is reversed" in term.seen
    # the direction checks were real moves: each joint went 10 degrees (114 ticks) one way and came back
    per_deg = ROBOT.profile.servo.ticks_per_rev / 360
    for sid in IDS[:4]:
        goals = np.array([v for _, v, _ in chain.goals(sid)])
        start = 2048 + OFFSETS[sid]
        assert abs(np.abs(goals - start).max() - 10 * per_deg) <= 3, sid
        assert abs(goals[-1] - start) <= SETTLE_MAX_TOTAL_TICKS, sid  # back (the weight's correction aside)
    elbow = np.array([v for _, v, _ in chain.goals(13)])
    assert elbow.max() > 2048 + 25 + 100 and elbow.min() < 2048 + 25 - 100  # tried one way, then the other
    calibrated = load_robot(str(out))
    assert calibrated.name == "my-arm" and calibrated.profile.servo.direction == (1, 1, -1, 1)
    zero = np.array([[2048 + OFFSETS[sid] for sid in IDS[:4]]])
    assert np.abs(np.degrees(calibrated.ticks_to_joints(zero)[0])).max() < 360 / 4096  # within a tick
    # the packaged profile is untouched, and a program can name the copy
    assert load_robot().profile.servo.offset_rad == (0.0, 0.0, 0.0, 0.0)
    prog = tmp_path / "p.arm"
    prog.write_text('robot "my-arm.toml"\nmove to (200, 0, 100) pitch -60 deg\n')  # beside the program
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "compile", str(prog), "-o",
                           str(tmp_path / "p.npz")], capture_output=True, text=True, timeout=120, cwd="/")
    assert proc.returncode == 0, proc.stderr


def test_an_arm_not_in_the_zero_pose_writes_nothing_and_says_which_joint(tmp_path):
    out = tmp_path / "my-arm.toml"
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "calibrate", "-o", str(out),
                           "--emulator-offsets", "12:400"], input="\n", capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "the shoulder (servo 12) reads +35.2°" in proc.stderr and "nothing was written" in proc.stderr
    assert not out.exists()
    bad = subprocess.run([sys.executable, "-m", "armscript.interpreter", "calibrate", "-o", str(tmp_path / "x.txt")],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and ".toml" in bad.stderr


def test_the_calibrated_text_keeps_the_profile_and_changes_only_what_was_measured():
    data, source = read_profile_bytes("openmanipulator-x")
    text = cal.calibrated_text(data, source, "bench-arm", [1.5, -2.25, 0.0, 3.125], [1, -1, 1, 1], "measured")
    before, after = data.decode().splitlines(), text.splitlines()
    changed = [(a, b) for a, b in zip(before, after[1:]) if a != b]
    assert after[0] == "# measured" and len(after) == len(before) + 1
    assert [b for _, b in changed] == ['name = "bench-arm"', "offset_deg = [1.500, -2.250, 0.000, 3.125]",
                                       "direction = [1, -1, 1, 1]"]
    off = cal.offsets_deg(ROBOT.profile, [2048 + 12, 2048, 2048 - 12, 2048], [1, 1, -1, 1])
    assert np.allclose(off, [12 * 360 / 4096, 0, 12 * 360 / 4096, 0])
    assert cal.offset_problems(ROBOT.profile, [0, 25.0, 0, math.nan])[0].startswith("the shoulder (servo 12)")
    assert len(cal.offset_problems(ROBOT.profile, [0, 25.0, 0, math.nan])) == 2
