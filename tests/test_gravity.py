"""The correction matters: the emulated arm's weight leaves a loaded joint short of its goal under
the XM430's position loop (P gain 800, no integral), the runtime's end-of-move correction takes the
error out, and an integral gain takes it out by itself, slowly."""

import numpy as np

from armscript.robot import load_robot
from armscript.robot.emulator.gravity import GravityLoad

from conftest import run_on_emulator

ROBOT = load_robot()
SHOULDER = 1  # joint index
#: The arm reaching out low: the shoulder carries the whole arm's weight at a long lever.
LOADED = 'robot "openmanipulator-x"\nmove to (300, 0, 60) pitch -30 deg\nwait 1 s\n'


def _final_error_ticks(report, timeline):
    """The settle's error at the loaded pose (ticks per joint), and where the arm ends."""
    (settle,) = [s for s in report.settles if s.line.endswith(":2")]
    end = report.read[-1][:4].astype(int) - timeline.ticks[-1][:4]
    return np.abs(settle.error_ticks), np.abs(end)


def test_the_pose_loads_the_shoulder():
    q = ROBOT.ik(np.array([[300.0, 0.0, 60.0]]), pitch_deg=-30.0).joints[0]
    sag = GravityLoad().pwm(q) / (800 / 128)
    assert abs(sag[SHOULDER]) > 5  # ticks the position loop leaves under this load


def test_without_the_correction_a_loaded_joint_stays_short():
    report, _, t = run_on_emulator(LOADED, speed=4, settle_timeout_s=0.0, follow=False)
    assert report.completed, report.stop_reason
    settle, end = _final_error_ticks(report, t)
    q = ROBOT.ticks_to_joints(t.ticks[-1:, :4])[0]
    sag = abs(GravityLoad().pwm(q)[SHOULDER]) / (800 / 128)
    assert settle[SHOULDER] > 2 and end[SHOULDER] > 2
    assert end[SHOULDER] >= sag - 3  # the weight's share of it (3: the time-based profile's shortfall)


def test_with_the_correction_it_is_within_a_tick_and_stays_so_through_the_hold():
    report, _, t = run_on_emulator(LOADED, speed=4, settle_tolerance_ticks=1)
    assert report.completed, report.stop_reason
    settle, end = _final_error_ticks(report, t)
    assert settle.max() <= 1
    assert end[SHOULDER] <= 1  # the corrected aim is kept while the plan holds the pose


def test_an_integral_gain_takes_the_error_out_by_itself():
    def integral(chain):
        for sid in ROBOT.profile.servo_ids[:4]:
            servo = chain.servo(sid)
            servo._set("Position_I_Gain", 2000)  # K_P / K_I = 6.25 / 30.5 per s: about 0.2 s

    report, chain, t = run_on_emulator(LOADED, speed=4, settle_timeout_s=0.0, on_chain=integral, follow=False)
    assert report.completed, report.stop_reason
    _, end = _final_error_ticks(report, t)
    assert end[SHOULDER] <= 1


def test_the_running_correction_alone_takes_the_error_out_during_the_hold():
    """No end-of-move correction and no load model: the running one (Runtime._follow) learns what
    the weight leaves while the plan moves slowly or holds, and the arm ends within a tick of its pose."""
    report, _, t = run_on_emulator(LOADED, speed=4, settle_timeout_s=0.0, load_model=False)
    assert report.completed, report.stop_reason
    _, end = _final_error_ticks(report, t)
    assert end[SHOULDER] <= 1
