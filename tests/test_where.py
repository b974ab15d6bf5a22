"""`arm where` on the emulator through the SDK: the pose it reads, and a `move to` line that
reproduces it."""

import json
import subprocess
import sys

import numpy as np
import pytest

from armscript.interpreter.language.checker import check
from armscript.interpreter.language.parser import parse
from armscript.interpreter.planning.dryrun import dry_run
from armscript.robot import load_robot
from armscript.robot.emulator import ServoChain

ROBOT = load_robot()


def arm(*args):
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", *args], capture_output=True, text=True,
                          timeout=120)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


@pytest.mark.parametrize("joints_deg", [(20.0, 15.0, -30.0, 40.0), (-60.0, -20.0, 35.0, 60.0),
                                        (0.0, 40.0, 10.0, -30.0)])
def test_where_reads_the_pose_and_its_line_reproduces_it(joints_deg):
    q = np.radians(joints_deg)
    ticks = list(ROBOT.joints_to_ticks([q])[0]) + [ROBOT.profile.gripper.open_tick]
    chain = ServoChain(ROBOT.profile.servo_ids, ideal=True,
                       initial_ticks={sid: float(t) for sid, t in zip(ROBOT.profile.servo_ids, ticks)})
    port = chain.start()
    try:
        proc = arm("where", "--port", port, "--json")
        text = arm("where", "--port", port)
    finally:
        chain.stop()
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["ticks"] == [int(t) for t in ticks]
    assert np.allclose(report["joints_deg"], np.degrees(ROBOT.ticks_to_joints([ticks[:4]])[0]), atol=0.01)
    assert text.returncode == 0 and report["line"] in text.stdout
    # the line, as a program, ends at the same joints (to the rounding of 0.1 mm and 0.1 deg)
    checked = check(parse(f'robot "openmanipulator-x"\n{report["line"]}\n', "w.arm").program)
    assert checked.ok, checked.diagnostics
    dry = dry_run(checked.program)
    assert dry.ok, dry.diagnostics
    assert np.allclose(np.degrees(dry.samples.q[-1]), report["joints_deg"], atol=0.3)


def test_where_without_a_port_reads_the_built_in_emulator_and_bad_input_is_an_error():
    proc = arm("where", "--json")
    assert proc.returncode == 0 and "built-in emulator" in proc.stderr
    home = json.loads(proc.stdout)
    assert np.allclose(home["joints_deg"], np.degrees(ROBOT.profile.home_rad), atol=0.1)
    assert arm("where", "--port", "/dev/no-such-port").returncode == 1
    # a device that is not a serial port is named as such, not "is another program using the port?"
    not_serial = arm("where", "--port", "/dev/null")
    assert not_serial.returncode == 1 and "not a serial port" in not_serial.stderr and "arm ports" in not_serial.stderr
    assert arm("where", "--baud", "12").returncode == 2


def test_port_auto_takes_the_one_u2d2_and_otherwise_lists_what_it_found():
    from armscript.robot.bus import auto_port
    from armscript.robot.errors import UsageError

    u2d2 = {"device": "/dev/ttyUSB0", "description": "USB <-> Serial Converter", "likely_u2d2": True}
    other = {"device": "/dev/ttyACM0", "description": "Arduino Uno", "likely_u2d2": False}
    assert auto_port([other, u2d2]) == "/dev/ttyUSB0"
    with pytest.raises(UsageError) as none:
        auto_port([other])
    assert "no U2D2" in none.value.message and "/dev/ttyACM0 (Arduino Uno)" in none.value.message
    with pytest.raises(UsageError) as two:
        auto_port([u2d2, dict(u2d2, device="/dev/ttyUSB1")])
    assert "2 U2D2" in two.value.message and "/dev/ttyUSB1" in two.value.message
    # on this machine (no U2D2): bad usage, exit 2, with what was found
    proc = arm("where", "--port", "auto")
    assert proc.returncode == 2 and "--port auto" in proc.stderr


def test_where_with_play_in_the_profile_says_the_links_may_be_off_by_half_of_it(tmp_path):
    from test_backlash import EMULATED_PLAY_DEG, profile_with_play

    with_play = arm("where", "--robot", profile_with_play(tmp_path, EMULATED_PLAY_DEG))
    assert with_play.returncode == 0 and "each link may be up to half its play off" in with_play.stdout
    assert f"base {EMULATED_PLAY_DEG[0] / 2:.2f}°" in with_play.stdout
    assert "play" not in arm("where").stdout  # the shipped profile has none
