"""The bus survives what real buses do: damaged and late packets cost a retry, not the run; a
silent servo is named exactly, with help that fits the pattern; only a vanished port is unplugged."""

import pytest

from armscript.robot import load_robot
from armscript.robot.bus import CHECK_HELP, no_answer_help

from conftest import assert_no_goal_outside_limits, run_on_emulator

ROBOT = load_robot()
IDS = list(ROBOT.profile.servo_ids)
SHORT = 'robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 60)\nmove to (180, 80, 80)\nhome\n'


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_five_percent_of_damaged_replies_are_survived(seed):
    report, chain, _ = run_on_emulator(SHORT, faults=f"corrupt=0.05,seed={seed}", speed=4)
    assert report.completed, report.stop_reason
    assert any(e.kind == "fault" or e.kind == "rx" for e in chain.trace)
    assert_no_goal_outside_limits(chain, ROBOT)


@pytest.mark.parametrize("sid", [11, 13, 15])
def test_one_silent_servo_is_named_exactly(sid):
    report, chain, _ = run_on_emulator(SHORT, faults=f"silence={sid}@2s", speed=4)  # while streaming
    assert not report.completed
    assert f"no answer from servo {sid} " in report.stop_reason
    others = [i for i in IDS if i != sid]
    assert not any(f"servo {o} " in report.stop_reason.split("help:")[0] for o in others)
    if sid == IDS[-1]:  # the last of the chain: the cable into it
        assert f"the cable from servo {IDS[-2]} to servo {sid}" in report.stop_reason
    else:
        assert "while the others do" in report.stop_reason
    assert_no_goal_outside_limits(chain, ROBOT)


@pytest.mark.parametrize("faults, sid", [("silence=13@2s,corrupt=0.1,seed=1", 13),
                                         ("silence=12@3s,late=0.05,seed=2", 12)])
def test_damaged_or_late_replies_while_the_silent_servo_is_sought_do_not_blame_another(faults, sid):
    # after a read fails each servo is pinged, and a ping whose reply is damaged, or that finds a
    # reply the bus gave up on before its own, is tried again: the servo named is the silent one
    report, chain, _ = run_on_emulator(SHORT, faults=faults, speed=4)
    assert not report.completed
    assert f"no answer from servo {sid} " in report.stop_reason, report.stop_reason
    assert f"servo {sid} does not answer while the others do" in report.stop_reason, report.stop_reason


def test_replies_that_come_after_the_bus_gave_up_cost_a_retry_not_the_run():
    # a reply held back until the next instruction (a stalled servo process, an adapter that held
    # the bytes) is found before the answer to that one: the SDK skips another servo's, and a
    # retry takes the held answer to the same question
    report, chain, _ = run_on_emulator(SHORT, faults="late=0.02,seed=3", speed=4)
    assert report.completed, report.stop_reason
    assert sum(e.kind == "late" for e in chain.trace) >= 3  # and replies did come late
    assert_no_goal_outside_limits(chain, ROBOT)


def test_the_help_fits_the_pattern_of_silent_servos():
    assert no_answer_help(IDS, IDS) == CHECK_HELP  # all silent: power, the U2D2, the baud rate
    assert "servo 11 does not answer while the others do" in no_answer_help([11], IDS)
    assert "the cable from servo 12 to servo 13" in no_answer_help([13, 14, 15], IDS)
    assert "servo 12 does not answer while the others do" in no_answer_help([12], IDS)
    assert "servos 12, 14 do not answer" in no_answer_help([12, 14], IDS)
    assert "those servos' power" in no_answer_help([12, 14], IDS)


def test_a_late_reply_is_a_retry_not_an_unplugged_port():
    # drop packets so that replies go missing now and then: every miss is retried, none is "gone".
    # (3 % each: three in a row, the bus's tries, is 3e-5 a read. At 8 %, 5e-4 a read, a loaded
    # host's late replies shifted the seeded draws onto three in a row at a setup read, once.)
    report, chain, _ = run_on_emulator(SHORT, faults="drop=0.03,seed=9", speed=4)
    assert report.completed, report.stop_reason
    assert "went away" not in report.stop_reason
    assert sum(e.kind == "drop" for e in chain.trace) >= 10  # and packets did go missing


def test_fault_times_take_seconds_or_milliseconds():
    from armscript.robot.emulator import parse_faults
    from armscript.robot.errors import UsageError

    spec = parse_faults("silence=13@1.5s,overload=11@300ms,overheat=12@0.5 s,unplug@2")
    assert spec.silence == ((13, 1.5),) and spec.overload == ((11, 0.3),) and spec.overheat == ((12, 0.5),)
    assert spec.unplug_at == 2.0
    with pytest.raises(UsageError):
        parse_faults("silence=13@1.5h")


@pytest.mark.parametrize("spec, told", [("drop=0.1,drop=0.2", "drop is given twice"),
                                         ("unplug@1s,unplug@2s", "unplug is given twice"),
                                         ("seed=1,seed=2", "seed is given twice"),
                                         ("silence=99@1s", "no servo 99 in the chain")])
def test_a_fault_that_would_be_ignored_is_bad_usage(spec, told):
    # the last drop won silently, and a servo not in the chain was never silenced
    from armscript.robot.emulator import parse_faults
    from armscript.robot.errors import UsageError

    with pytest.raises(UsageError, match=told):
        parse_faults(spec, [11, 12, 13, 14, 15])
    assert parse_faults("silence=12@1s,silence=12@2s", [11, 12]).silence == ((12, 1.0), (12, 2.0))  # many are many


def test_a_pseudo_terminal_port_gets_the_room_a_process_needs_and_a_device_does_not(tmp_path):
    import os

    from armscript.interpreter.cli.run import open_bus
    from armscript.robot.bus import EMULATOR_REPLY_MARGIN_MS, is_pseudo_terminal

    master, slave = os.openpty()
    try:
        pts = os.ttyname(slave)
        assert is_pseudo_terminal(pts)
        assert not is_pseudo_terminal("/dev/null") and not is_pseudo_terminal(str(tmp_path / "ttyUSB0"))
        # `arm run --port /dev/pts/N` (arm emulator in another terminal): answers may come late
        bus, chain = open_bus(ROBOT, pts, None, "")
        assert chain is None and bus.reply_margin_ms == EMULATOR_REPLY_MARGIN_MS
        # a character device that is not a pty (a stand-in for a U2D2's ttyUSB) keeps the SDK's timeouts
        bus, chain = open_bus(ROBOT, "/dev/null", None, "")
        assert bus.reply_margin_ms == 0.0
    finally:
        os.close(master)
        os.close(slave)


@pytest.mark.parametrize("fast_read, late", [(True, 0.2), (False, 0.04)])
def test_an_answer_that_came_after_the_bus_gave_up_is_never_taken_for_a_later_read(fast_read, late):
    # A held answer is found as the answer to the retry (the SDK checks the ID and the length, not
    # when it was asked): it said where the servos were a timeout before, while the arm moved 600
    # ticks. Every read a late answer was held in must say where the servos are when it returns:
    # where they were between the asking and the checking, whatever the OS does to the emulator's
    # timing (a bound of 10 ticks from where they are after the read was crossed on a loaded host:
    # 11.6 ticks moved toward the next goal before the check; a stale answer is hundreds off).
    import numpy as np

    from armscript.robot.bus import DynamixelBus
    from armscript.robot.emulator import ServoChain, parse_faults

    chain = ServoChain(IDS, ideal=True, faults=parse_faults(f"late={late},seed=4"))
    try:  # six tries, not three: a sync read of five answers, each of which can be held, misses often
        bus = DynamixelBus(chain.start(), ROBOT.profile, reply_margin_ms=500.0, retries=6)
        bus.open()
        bus.ping_all()
        bus.setup(ROBOT.profile.control_period_s)
        bus.fast_read = fast_read  # one packet for all, or one a servo (each of which can come late)
        bus.torque(True)
        bus.set_profile_ms(40, 10)
        goal = np.array([2048, 2048, 2048, 2048, ROBOT.profile.gripper.open_tick])
        checked = 0
        for k in range(40):
            goal[:4] = 2048 + (300 if k % 2 == 0 else -300)
            bus.write_goals(goal)
            held = sum(e.kind == "late" for e in chain.trace)
            before = np.array([chain.positions()[sid] for sid in IDS[:4]])
            state = bus.read_state()
            if sum(e.kind == "late" for e in chain.trace) > held:
                checked += 1
                now = np.array([chain.positions()[sid] for sid in IDS[:4]])
                # between where the servos were when it was asked and where they are now (they move
                # one way, to the goal just sent), to the tick; a stale answer is hundreds off
                lo, hi = np.minimum(before, now) - 1, np.maximum(before, now) + 1
                assert np.all((state.position[:4] >= lo) & (state.position[:4] <= hi)), \
                    (k, state.position[:4], before, now)
        assert checked >= 4 and bus.asked_again >= checked
        bus.close()
    finally:
        chain.stop()


def test_a_wait_for_answers_that_went_missing_is_the_buss_not_a_stall_of_the_host():
    # a run that waits for lost answers was summed up as "the host stalled", and on a real arm told
    # to close other programs, where a cable or the power is what to check
    import argparse
    import contextlib
    import io

    from armscript.interpreter.cli.run import _print_summary

    report, chain, timeline = run_on_emulator(SHORT, faults="drop=0.05,seed=9", speed=4)
    assert report.completed, report.stop_reason
    assert sum(e.kind == "drop" for e in chain.trace) >= 5
    assert report.bus_waits >= 1 and report.longest_bus_wait_s > 0 and report.longest_bus_wait_at
    out = io.StringIO()
    args = argparse.Namespace(json=False, quiet=False, time_scale=1.0, speed_share=1.0, no_lead=False,
                              no_feedback=False, no_follow=False, no_load_model=False)
    with contextlib.redirect_stdout(out):
        _print_summary(args, timeline, report)
    assert f"the bus waited for answers that did not come in time {report.bus_waits} time" in out.getvalue()
    # without a lost answer no wait is the bus's (a stall of a loaded host stays the host's)
    clean, _, _ = run_on_emulator(SHORT, speed=4)
    assert clean.completed and clean.bus_waits == 0
