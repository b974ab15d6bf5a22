"""A run you can trust on a busy computer: when the host stalls, the arm waits and goes on as
planned (the timeline's clock slips), it never jumps to catch up; grips on nothing are caught.

The stream's clock is stalled on purpose (its ``sleep_until`` oversleeps) while the emulated servos
keep time on their own clock, as real servos do; the judge is the emulator's trace of every Goal
Position write that reached a servo."""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from armscript.robot import load_robot
from armscript.robot.runtime import MAX_ADVANCE_ROWS, HostClock

from conftest import assert_no_goal_outside_limits, run_on_emulator

ROOT = Path(__file__).parent.parent

ROBOT = load_robot()
SPEED = 2.0  # the emulator and the stream at twice real time: a period is 5 ms of wall time
PROGRAM = """robot "openmanipulator-x"
settings {
  pitch -60 deg
  joint speed 60 deg/s
}
move to (200, -80, 60)
move to (180, 90, 90) straight
move to (230, 0, 40)
home
"""


class StallingClock(HostClock):
    """The host's clock, but the stream oversleeps ``stall_s`` at the given sleep calls."""

    def __init__(self, stall_at, stall_s):
        self.stall_at, self.stall_s, self.calls = set(stall_at), stall_s, 0

    def sleep_until(self, deadline):
        self.calls += 1
        if self.calls in self.stall_at:
            time.sleep(self.stall_s)
        super().sleep_until(deadline)


class ReadStallingClock(HostClock):
    """The host's clock, but the stream stalls ``stall_s`` inside the given reads of the program's
    own stream (counted from 1; a settle's tries, whose number the host's timing changes, are not
    counted): just after the read's own first look at the clock. ``stalled`` lists the stalled
    reads' places among all the run's reads (counted from 1)."""

    def __init__(self, stall_at, stall_s):
        self.stall_at, self.stall_s, self._in_read = set(stall_at), stall_s, False
        self.reads = self.stream_reads = 0
        self.stalled: list[int] = []

    def now(self):
        t = super().now()
        frame = sys._getframe(1)
        if frame.f_code.co_name == "_read_state":
            self._in_read = not self._in_read
            if self._in_read:  # the look before the read
                self.reads += 1
                if frame.f_locals.get("since") is not None:
                    self.stream_reads += 1
                    if self.stream_reads in self.stall_at:
                        self.stalled.append(self.reads)
                        time.sleep(self.stall_s)
        return t


def largest_goal_change_per_period(chain, report, sid, column, period_s):
    """The largest change of servo ``sid``'s goal over any window of one control period.

    The values are the emulator's trace of the Goal Position writes that reached the servo (checked
    to be exactly what the runtime sent, in order); the times are the runtime's own send times,
    since the emulator, a thread of this test process, may handle writes late and bunched."""
    values = np.array([v for _, v, ok in chain.goals(sid) if ok], dtype=np.int64)
    assert np.array_equal(values, report.sent[:, column])
    t = report.sent_t
    before = np.clip(np.searchsorted(t, t - period_s, side="right") - 1, 0, None)  # the goal one period earlier
    return int(np.abs(values - values[before]).max())


def plan_step(timeline, joint):
    return int(np.abs(np.diff(timeline.ticks[:, joint].astype(np.int64))).max())


@pytest.fixture(scope="module")
def stalled_run():
    stall_s = 0.25  # 50 periods of wall time at twice real time
    clock = StallingClock(stall_at=(260, 261, 380, 600), stall_s=stall_s)  # after the approach
    report, chain, timeline = run_on_emulator(PROGRAM, speed=SPEED, clock=clock)
    return report, chain, timeline, stall_s


def test_a_stalled_stream_never_sends_a_goal_step_larger_than_the_plan(stalled_run):
    report, chain, timeline, _ = stalled_run
    assert report.completed, report.stop_reason
    period = ROBOT.profile.control_period_s / SPEED  # wall time
    for j, sid in enumerate(ROBOT.profile.servo_ids[:4]):
        step = plan_step(timeline, j)
        values = np.array([v for _, v, ok in chain.goals(sid) if ok], dtype=np.int64)
        # per cycle: at most MAX_ADVANCE_ROWS of the plan's steps (+1 tick of rounding), whatever the stall
        assert np.abs(np.diff(values)).max() <= MAX_ADVANCE_ROWS * step + 1, sid
        # no catch-up burst: one period of wall time holds one period of the plan plus the capped
        # advances of the cycles at its two edges, and one more cycle the OS ran late and then
        # sent close to the next (31 ticks against 30 on a loaded CI); the old catch-up sent dozens
        # of rows in one period
        bound = (2 + 2 * MAX_ADVANCE_ROWS) * step + 2
        assert largest_goal_change_per_period(chain, report, sid, j, period) <= bound, sid
    assert_no_goal_outside_limits(chain, ROBOT)


def test_the_program_still_ends_at_its_last_pose_and_the_slip_is_reported(stalled_run):
    report, chain, timeline, stall_s = stalled_run
    final = np.array([chain.positions()[sid] for sid in ROBOT.profile.servo_ids[:4]])
    assert np.abs(final - timeline.ticks[-1, :4]).max() <= 3
    assert report.stalls >= 3
    assert report.longest_stall_s >= stall_s
    # every stall became slip: the program ran later by (nearly) the time the stream was stopped
    assert report.slip_s >= 3 * stall_s * 0.9
    # it names where: a program line (the approach is not timed against the plan: its stalls are
    # not the program's, nor its slip)
    assert report.longest_stall_at.split(",")[0].split(":")[-1].isdigit()
    assert report.stalls <= report.cycles


def test_a_grip_on_nothing_stops_the_run_at_the_grip_line():
    program = ('robot "openmanipulator-x"\ncube size 25 mm\nspot A at (200, -60)\nspot B at (200, 60)\n'
               'place cube at A\nmove cube A -> B\nhome\n')
    report, chain, _ = run_on_emulator(program, speed=8, objects=False)
    assert not report.completed
    assert "closed on nothing" in report.stop_reason and "25 mm" in report.stop_reason
    assert report.stopped_at.endswith(":6")  # the `move cube` line
    assert_no_goal_outside_limits(chain, ROBOT)


def test_the_same_grip_with_the_cube_there_passes():
    program = ('robot "openmanipulator-x"\ncube size 25 mm\nspot A at (200, -60)\nspot B at (200, 60)\n'
               'place cube at A\nmove cube A -> B\nhome\n')
    report, _, _ = run_on_emulator(program, speed=8, objects=True)
    assert report.completed, report.stop_reason


def test_a_joint_outside_its_limits_at_start_is_brought_in_at_the_approach_speed():
    import threading

    # the shoulder moved by hand 25 degrees past its limit while the arm was off
    lo, hi = ROBOT.joint_tick_limits
    start = np.array(ROBOT.profile.home_rad, dtype=float)
    shoulder_lo = ROBOT.ticks_to_joints(np.array([[lo[0], lo[1], lo[2], lo[3]]]), check=False)[0, 1]
    start[1] = shoulder_lo - np.radians(25) * np.sign(start[1] - shoulder_lo)
    samples, stop = [], threading.Event()

    def watch(chain):  # the emulated shoulder's own position on its own clock, every few ms
        def loop():
            while not stop.is_set():
                with chain.lock:  # the time and the position of one instant
                    samples.append((chain.now(), chain.positions()[12]))
                time.sleep(0.003)
        threading.Thread(target=loop, daemon=True).start()

    try:
        report, chain, timeline = run_on_emulator(PROGRAM, speed=2.0, initial_joints_rad=start, on_chain=watch)
    finally:
        stop.set()
    assert report.completed, report.stop_reason
    assert_no_goal_outside_limits(chain, ROBOT)  # never a goal outside, not even to hold
    per_rad = ROBOT.profile.servo.ticks_per_rev / (2 * np.pi)
    approach = ROBOT.profile.limits.max_speed_rad_s * 0.25 * per_rad  # ticks/s of servo time
    t = np.array([s[0] for s in samples])
    pos = np.array([s[1] for s in samples])
    assert pos[0] < lo[1] - 200  # it really started far outside
    later = np.searchsorted(t, t + 0.1)  # speeds over 100 ms of servo time
    ok = later < len(t)
    fastest = np.max(np.abs(pos[later[ok]] - pos[ok]) / (t[later[ok]] - t[ok]))
    assert fastest <= approach * 1.1, (fastest, approach)


def test_settle_corrections_never_push_more_than_the_cap():
    from armscript.robot.runtime import FOLLOW_STEP_TICKS, SETTLE_MAX_CORRECTION_TICKS, SETTLE_MAX_TOTAL_TICKS

    report, chain, timeline = run_on_emulator(PROGRAM, speed=8)
    assert report.completed
    for j in range(4):
        sent = report.sent[report.sent_row >= 0, j].astype(np.int64)
        rows = report.sent_row[report.sent_row >= 0]
        # a correction (the settle's and the running one together) is a goal beyond the row's own
        # target: never by more than the total cap (plus the step to the next row, interpolated)
        assert np.abs(sent - timeline.ticks[rows, j]).max() <= SETTLE_MAX_TOTAL_TICKS + MAX_ADVANCE_ROWS * \
            plan_step(timeline, j) + 1
        # and it grows by a settle's try at a time, or the running correction's step a cycle
        extra = sent - timeline.ticks[rows, j]
        assert np.abs(np.diff(extra)).max() <= SETTLE_MAX_CORRECTION_TICKS + MAX_ADVANCE_ROWS * \
            plan_step(timeline, j) + 1 + FOLLOW_STEP_TICKS


def test_a_stall_inside_a_read_counts_the_read_where_the_timeline_stood():
    """The host stalls for 20 periods between a read's request and its answer: the timeline stood
    still meanwhile, and so did the arm, so the read is counted against the plan at most a cycle's
    advance on (not 20 periods on, where the run never got to), and apart, as a read after a stall."""
    clock = ReadStallingClock(stall_at=(300, 500), stall_s=0.1)
    report, _, timeline = run_on_emulator(PROGRAM, speed=SPEED, clock=clock)
    assert report.completed, report.stop_reason
    program = ~np.isnan(report.read_deviation_mm)
    assert report.read_deviation_mm[program].max() < 5.0
    assert len(clock.stalled) == 2
    assert report.read_after_stall[np.array(clock.stalled) - 1].all()  # the stalled reads themselves
    moments = report.read_pos[program]
    assert np.diff(moments).max() <= 2 * MAX_ADVANCE_ROWS + 1e-9


def test_a_run_whose_every_read_came_after_a_stall_says_its_deviation_was_not_measured(capsys, tmp_path):
    # at --emulator-speed 20 the host kept up with no period: "0.00 mm" read as a perfect run
    import argparse
    import json

    from armscript.interpreter.cli.run import _print_summary
    from armscript.interpreter.planning import timeline as tl
    from armscript.robot.runtime import RunReport

    out = tmp_path / "w.npz"
    assert subprocess.run([sys.executable, "-m", "armscript.interpreter", "compile", "programs/cubes.arm", "-o",
                           str(out)], capture_output=True, cwd=ROOT).returncode == 0
    timeline = tl.load(str(out))
    reads = 40
    report = RunReport(completed=True, duration_s=3.0, cycles=reads, read_pos=np.arange(reads, dtype=float),
                       read_after_stall=np.ones(reads, dtype=bool), read_deviation_mm=np.full(reads, 2.8),
                       deviation_after_stalls_mm=2.8, deviation_reads=0, stalls=reads,
                       slip_s=1.5, longest_stall_s=0.03, lateness_s=np.full(reads, 0.001))
    for as_json in (False, True):
        args = argparse.Namespace(json=as_json, port=None, time_scale=20.0, speed_share=1.0, start_row=0,
                                  no_follow=False, no_lead=False, no_load_model=False, no_feedback=False)
        _print_summary(args, timeline, report)
        said = capsys.readouterr().out
        if as_json:
            assert json.loads(said)["deviation_reads"] == 0
        else:
            assert "not measured, every read came just after the host stalled (2.8 mm at most)" in said
            assert "a slower --emulator-speed" in said and "0.00 mm" not in said
