"""The executed path matches the plan in time: goals sent early by the servos' streaming lag (the
documented time-based profile), the arm's weight fed forward from the profile's [load], and what
is left learned while it runs. Checked on the profile's arithmetic, on the physics, and on the
emulated arm through the real SDK against the same program run without them."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from armscript.robot import load, load_robot
from armscript.robot.emulator.servo import _Profile
from armscript.robot.runtime import _lead, _present_estimate
from armscript.robot.servo_profile import share_done, streaming_lag_periods

from conftest import run_on_emulator

ROBOT = load_robot()


def test_robotis_streaming_profile_trails_two_periods():
    # ROBOTIS's own 20 ms / 10 ms time-based profile, a goal every 10 ms
    assert streaming_lag_periods(20, 10, 10) == 2.0
    assert streaming_lag_periods(20, 0, 10) == 2.0  # a rectangle covers half too
    assert streaming_lag_periods(10, 5, 10) == 1.0  # a profile as long as the period: one period


@settings(max_examples=40, deadline=None)
@given(total_ms=st.floats(10, 80), accel_share=st.floats(0, 0.5), speed=st.floats(0.5, 30))
def test_a_servo_replanned_every_period_trails_by_the_lag_the_profile_predicts(total_ms, accel_share, speed):
    """The emulator's own profile (a move from rest, re-planned at each goal) fed a ramp of goals
    settles that many periods behind."""
    period_s, accel_ms = 0.010, total_ms * accel_share
    x = 0.0
    for k in range(400):
        move = _Profile(0.0, x, speed * k, accel_ms / 1000, total_ms / 1000, 3)
        x = move.at(period_s)[0]
    lag = (speed * 399 - x) / speed  # periods behind the last goal, one period after it was sent
    assert math.isclose(lag + 1, streaming_lag_periods(total_ms, accel_ms, 10.0), rel_tol=1e-3)


def test_share_done_is_a_smooth_monotone_profile():
    t = np.linspace(-0.005, 0.025, 301)
    s = np.array([share_done(v, 0.008, 0.020) for v in t])
    assert s[0] == 0 and s[-1] == 1 and np.all(np.diff(s) >= 0)
    assert math.isclose(share_done(0.010, 0.008, 0.020), 0.5)  # symmetric about the middle


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=3, max_size=60), st.floats(1.0, 4.0))
def test_the_lead_is_the_exact_inverse_of_the_profile(accelerations, lag):
    """Whatever the plan does (accelerating, turning back), a servo that covers 1/lag of the way
    to its goal each period is on the plan at every period when the goals come from ``_lead``."""
    plan = np.cumsum(np.cumsum(accelerations))  # from rest, ticks
    plan = np.concatenate([[0.0], plan])
    x = plan[0]
    for k in range(len(plan) - 1):
        goal = _lead(plan[k], plan[k + 1], lag)
        x = x + (goal - x) / lag
        assert math.isclose(x, plan[k + 1], abs_tol=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=3, max_size=60))
def test_the_lead_from_the_read_makes_up_what_the_servo_did_not_do(steps):
    """A servo that stops short of (or past) each goal by its own amount, unknown to the runtime:
    with the lead taken from where it was read as it took up the last goal (``_present_estimate``),
    each cycle it is off the plan by the share s of this cycle's miss and s (1 - s) of the last
    one's, never by what earlier cycles missed; with the lead taken from the plan, a steady miss is
    carried in full. The servo is the emulator's own profile (from rest, ROBOTIS's 20 ms / 10 ms),
    re-planned every 10 ms."""
    accelerations, misses = zip(*steps)
    plan = np.concatenate([[0.0], np.cumsum(np.cumsum(accelerations))])
    period, lag = 0.010, streaming_lag_periods(20, 10, 10)
    s = share_done(period, 0.010, 0.020)
    x = plan[0]
    read = aim = None  # the last read, just as the servo took up the last goal ``aim``
    for k in range(len(plan) - 1):
        start = plan[k] if read is None else _present_estimate(read, aim, s)
        read, aim = x, _lead(start, plan[k + 1], lag)
        x = _Profile(0.0, x, aim + misses[k], 0.010, 0.020, 3).at(period)[0]
        earlier = misses[k - 1] if k else 0.0
        assert abs(x - plan[k + 1]) <= s * abs(misses[k]) + s * (1 - s) * abs(earlier) + 1e-6
    x = 0.0  # a steady miss of one tick, the lead from the plan: the servo settles a tick off
    for k in range(200):
        x = _Profile(0.0, x, _lead(float(k), k + 1.0, lag) - 1.0, 0.010, 0.020, 3).at(period)[0]
    assert math.isclose(200.0 - x, 1.0, abs_tol=1e-3)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1.2, 1.2), min_size=4, max_size=4))
def test_the_weights_torque_is_each_mass_times_its_lever(q):
    """The energy derivative (robot.load) against statics: joints 2-4 turn about their y axes,
    positive down, so a link's weight pulls a joint with m g times its centre's horizontal
    distance ahead of the joint, along the arm."""
    q = np.array(q)
    tau = load.torques_nm(ROBOT, ROBOT.profile.load.links, q[None])[0]
    frames = ROBOT.frames(q[None])[0]
    forward = np.array([math.cos(q[0]), math.sin(q[0])])
    expected = np.zeros(4)
    for link in ROBOT.profile.load.links:
        a, b = frames[link.from_frame, :3, 3], frames[link.to_frame, :3, 3]
        centre = (a + link.com_share * (b - a)) / 1000.0
        for j in range(1, 4):
            if link.to_frame > j:  # the link moves with joint j
                lever = float(np.dot(centre[:2] - frames[j, :2, 3] / 1000.0, forward))
                expected[j] += link.mass_kg * load.G_M_S2 * lever
    assert abs(tau[0]) < 1e-6
    assert np.allclose(tau, expected, atol=2e-4)


def test_an_outstretched_arm_sags_the_shoulder_and_a_raised_one_does_not():
    out = ROBOT.ik(np.array([[300.0, 0.0, 60.0]]), pitch_deg=-30.0).joints
    sag = load.sag_ticks(ROBOT, out, 800)[0]
    assert abs(sag[1]) > 5 and sag[0] == 0
    # the servo reads beyond its goal in the direction the weight pulls: the arm down (+q), +ticks
    assert np.sign(sag[1]) == np.sign(load.torques_nm(ROBOT, ROBOT.profile.load.links, out)[0, 1])
    up = np.array([[0.0, -1.4, 1.4, 0.0]])  # upper arm nearly upright, forearm level and short
    assert np.all(np.abs(load.sag_ticks(ROBOT, up, 800)) < np.abs(sag).max())
    assert np.all(load.sag_ticks(ROBOT, out, 0) == 0)  # no position loop: no meaning


SQUARE = """robot "openmanipulator-x"
settings { pitch -60 deg }
move to (150, -40, 50)
move to (230, -40, 50) straight at 40 mm/s
move to (230, 40, 50) straight at 40 mm/s
move to (150, 40, 50) straight at 40 mm/s
move to (150, -40, 50) straight at 40 mm/s
move to (200, 0, 120)
"""


def _legs(report, timeline, lines=(4, 5, 6, 7)):
    """The reads (mask) taken on the square's straight legs, apart from those just after a stall."""
    seg = np.where(report.read_row >= 0, timeline.segment[np.maximum(report.read_row, 0)], -1)
    on_leg = np.array([s >= 0 and int(timeline.segments[s]["line"]) in lines for s in seg])
    return on_leg & ~report.read_after_stall


@pytest.fixture(scope="module")
def square_runs():
    """The square on the emulated arm: with every compensation, without any, and without the load
    model (the lead and the running correction only); and the timeline."""
    on, _, t = run_on_emulator(SQUARE, speed=2)
    off, _, _ = run_on_emulator(SQUARE, speed=2, lead=False, load_model=False, follow=False)
    no_model, _, _ = run_on_emulator(SQUARE, speed=2, load_model=False)
    assert on.completed and off.completed and no_model.completed
    return on, off, no_model, t


def test_the_compensated_run_is_where_the_plan_is_at_each_moment(square_runs):
    """The same program with and without the compensation, on the emulated arm (its weight, the
    time-based profile ending short): the run deviates a fraction of what it does without, and
    on the slow straight legs it is within half a millimetre of the plan at 95 % of its moments."""
    on, off, _, t = square_runs
    assert np.all(~np.isnan(on.read_pos[on.read_row >= 0]))  # every program read has its moment
    def percentile(report, q):  # over the program's reads, those just after a stall apart
        keep = ~np.isnan(report.read_deviation_mm) & ~report.read_after_stall
        return np.percentile(report.read_deviation_mm[keep], q)

    assert percentile(off, 99) > 2.0  # without: the servos trail their goals by two periods and sag
    # the typical read, not the worst: a read the loaded host delays finds the servos mid-catch-up
    # (measured beside two CPU-bound processes: the median 0.05-0.18 of the uncompensated one,
    # the p99 0.16-0.5 of it)
    assert percentile(on, 50) < 0.4 * percentile(off, 50)
    legs_on, legs_off = on.read_deviation_mm[_legs(on, t)], off.read_deviation_mm[_legs(off, t)]
    assert legs_off.max() > 1.5
    # p99, not the largest: the emulator here is a thread of this process, and a read the host
    # delays past the stall detection now and then finds the servos mid-catch-up
    assert np.percentile(legs_on, 99) < 1.0 and np.percentile(legs_on, 95) < 0.5


def test_the_load_model_takes_out_what_the_running_correction_follows_late(square_runs):
    """On the slow legs the weight's share changes along the line: fed forward from the profile's
    [load] it is taken out at once; the running correction alone follows it a fifth of a second late."""
    with_model, _, without, t = square_runs

    def legs_p95(report):
        return np.percentile(report.read_deviation_mm[_legs(report, t)], 95)

    # measured: 0.32-0.41 mm against 0.58-0.68, and once, beside two CPU-bound processes, 0.36
    # against 0.42 (the loaded host's late reads are in both)
    assert legs_p95(with_model) < 0.5 and legs_p95(with_model) < 0.9 * legs_p95(without)


def test_an_arm_whose_friction_differs_from_the_profiles_estimate_is_still_followed():
    """The load model is an estimate (the profile's static friction is a guess): an emulated
    gearbox that holds half as much leaves more to the running correction, which takes it."""
    def less_friction(chain):
        chain.gravity.friction_nm = 0.15

    report, _, t = run_on_emulator(SQUARE, speed=2, on_chain=less_friction)
    legs = _legs(report, t)
    shoulder = np.abs(report.read[legs, 1].astype(float) - t.ticks[report.read_row[legs], 1])
    assert report.completed and shoulder.mean() < 1.0
    # p99, not the largest: one read the host delays (its moment uncertain by a fraction of a period)
    # reached 0.94-1.52 mm in runs with and without the feedback alike; the p99 was 0.60-0.75 mm
    assert np.percentile(report.read_deviation_mm[legs], 99) < 1.0


@pytest.mark.parametrize("flags, off", [
    ([], set()),
    (["--no-feedback"], {"feedback"}),
    (["--no-lead"], {"lead", "feedback"}),  # the feedback is the lead's starting point
    (["--no-follow"], {"follow", "load_model", "feedback"}),  # the feedback corrects what the load leaves too
])
def test_the_summary_says_which_compensation_was_on(tmp_path, flags, off):
    import json
    import subprocess
    import sys

    prog = tmp_path / "short.arm"
    prog.write_text('robot "openmanipulator-x"\nsettings { pitch -45 deg }\nmove to (180, -30, 80)\n'
                    "line (180, -30, 80) -> (220, -30, 80)\n")
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "run", str(prog), "--quiet", "--json",
                           "--emulator-speed", "4", *flags], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    compensation = json.loads(proc.stdout)["compensation"]
    assert {name for name, on in compensation.items() if not on} == off
    assert set(compensation) == {"lead", "feedback", "follow", "load_model"}


def test_a_joint_held_back_is_not_chased_past_the_plan():
    """The feedback leads from where the servos are: a base far slower than the plan (here a
    motor with a sixth of its speed) would have goals run ahead of the plan by what it is behind,
    and dash past the planned pose when it catches up. The goals stay within the plan's own lead
    and the runtime's bounded offsets, whatever the servo does."""
    from dataclasses import replace

    from armscript.robot import runtime
    from armscript.robot.emulator.servo import Realism

    def slow_base(chain):
        base = min(chain.servos)
        chain.servos[base].realism = replace(Realism.typical(base), max_speed_rpm=8.0)

    program = 'robot "openmanipulator-x"\nsettings { pitch -45 deg }\nmove to (0, 200, 120)\nmove to (0, -200, 120)\n'
    report, _, t = run_on_emulator(program, speed=2, on_chain=slow_base)
    own = report.sent_row >= 0
    sent, rows = report.sent[own, 0].astype(float), report.sent_row[own]
    assert np.abs(report.read[report.read_row >= 0, 0] - t.ticks[report.read_row[report.read_row >= 0], 0]).max() > 100
    assert runtime.FEEDBACK_MAX_TICKS <= 10  # under a degree (unbounded, it sent goals 200-300 ticks off here)
    bound = runtime.FEEDBACK_MAX_TICKS + runtime.FOLLOW_MAX_TICKS + runtime.FOLLOW_MOTION_MAX_TICKS + 1
    lo, hi = t.ticks[:, 0].min(), t.ticks[:, 0].max()
    assert sent.min() >= lo - bound and sent.max() <= hi + bound
    # and near every moment: no goal further from the plan there than its two periods' lead and those offsets
    step = np.abs(np.diff(t.ticks[:, 0].astype(float), append=t.ticks[-1, 0]))
    reach = 2 * runtime.MAX_ADVANCE_ROWS * np.maximum.accumulate(step)[rows] + bound
    assert np.all(np.abs(sent - t.ticks[rows, 0]) <= reach)
