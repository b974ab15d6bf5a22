"""A wait costs two samples whatever its length: sampled, checked, compiled and run as a hold that
skips periods on the timeline, while the runtime keeps sending its pose every period."""

import numpy as np

from armscript.interpreter.language.checker import check
from armscript.interpreter.language.parser import parse
from armscript.interpreter.planning import timeline as tl
from armscript.interpreter.planning.dryrun import dry_run
from armscript.robot import load_robot
from armscript.robot.runtime import MAX_ADVANCE_ROWS, SETTLE_MAX_TOTAL_TICKS

from conftest import assert_no_goal_outside_limits, run_on_emulator

ROBOT = load_robot()
HEAD = 'robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 60)\n'


def compiled(text):
    checked = check(parse(text, "waits.arm").program)
    assert checked.ok, checked.diagnostics
    dry = dry_run(checked.program)
    assert dry.ok, dry.diagnostics
    return dry, tl.compile_timeline(checked.program, dry)


def test_a_long_wait_is_two_samples_and_keeps_its_length():
    short_dry, _ = compiled(HEAD + "home\n")
    dry, t = compiled(HEAD + "repeat 100 {\n  wait 3000 s\n}\nhome\n")
    assert len(dry.samples) == len(short_dry.samples) + 2 * 100
    assert abs(t.duration_s - (short_dry.samples.t_s[-1] + 300_000)) < 1e-6
    tl.validate(t, ROBOT)  # the gaps are whole periods between equal rows


def test_the_hold_rows_are_the_pose_the_arm_waits_in():
    dry, t = compiled(HEAD + "wait 2 s\nmove to (200, 40, 60)\n")
    gaps = np.flatnonzero(np.diff(t.t_s) > ROBOT.profile.control_period_s * 1.5)
    assert gaps.size == 1
    g = int(gaps[0])
    assert np.array_equal(t.ticks[g], t.ticks[g + 1]) and np.array_equal(t.ticks[g - 1], t.ticks[g])
    assert abs(t.t_s[g + 1] - t.t_s[g] - (2.0 - ROBOT.profile.control_period_s)) < 1e-9
    # short holds and gripper moves keep a sample every period
    _, t2 = compiled(HEAD + "wait 0.02 s\ngrip 20 mm\n")
    assert np.diff(t2.t_s).max() < ROBOT.profile.control_period_s * 1.5


def test_a_compact_hold_survives_every_file_format(tmp_path):
    _, t = compiled(HEAD + "wait 5 s\nhome\n")
    for ext in ("npz", "json", "csv"):
        path = str(tmp_path / f"w.{ext}")
        tl.save(t, path)
        back = tl.load(path)
        tl.validate(back, ROBOT)
        assert back.digest == t.digest and np.array_equal(back.t_s, t.t_s)


def test_the_runtime_holds_the_pose_for_the_whole_wait():
    program = HEAD + "wait 3 s\nmove to (200, 40, 60)\n"
    report, chain, t = run_on_emulator(program, speed=8)
    assert report.completed, report.stop_reason
    period = ROBOT.profile.control_period_s
    hold = int(np.flatnonzero(np.diff(t.t_s) > 1.5 * period)[0])
    hold_s = t.t_s[hold + 1] - t.t_s[hold]
    during = report.sent_row == hold
    # a goal every period through the hold: a late cycle may take 1.5 periods, never more (the run
    # slips instead), so however the host stalls the hold takes that many cycles, less the two that
    # enter and leave it with part of their advance outside it (199 of 199.3 on a loaded CI) ...
    assert during.sum() >= hold_s / period / MAX_ADVANCE_ROWS - 2
    # the plan's pose all along, with the correction of what the load leaves: it changes by at
    # most a tick a cycle, stays within its bound, and settles to one goal (no hunting), until
    # the lead takes the servos into the motion after the wait (it looks 1.5 periods ahead, from
    # the plan averaged a period either side: the hold's last three goals)
    sent = report.sent[during]
    assert np.all(sent[:, 4] == t.ticks[hold][4])
    assert np.abs(sent[:, :4] - t.ticks[hold][:4]).max() <= SETTLE_MAX_TOTAL_TICKS
    assert np.abs(np.diff(sent[:, :4], axis=0)).max(initial=0) <= 1
    assert np.all(sent[len(sent) // 2:-3] == sent[-4])
    # ... and the hold lasted its time: the next row went out no sooner than the wait allows
    first, after = np.flatnonzero(during)[0], np.flatnonzero(report.sent_row > hold)[0]
    assert report.sent_t[after] - report.sent_t[first] >= 0.99 * hold_s / 8
    assert_no_goal_outside_limits(chain, ROBOT)
