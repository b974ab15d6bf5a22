"""The executed path matches the plan in time: goals sent early by the servos' streaming lag (the
documented time-based profile), the arm's weight fed forward from the profile's [load], and what
is left learned while it runs. Checked on the profile's arithmetic, on the physics, and on the
emulated arm through the real SDK against the same program run without them."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from armscript.robot import load, load_robot
from armscript.robot.emulator.servo import _Profile
from armscript.robot.runtime import _lead, _made_up, _plan_smoothed, _present_estimate
from armscript.robot.servo_profile import carried_rate, carried_s, share_done, streaming_lag_periods

from conftest import run_on_emulator

ROBOT = load_robot()


PERIOD_S = 0.010
S = share_done(PERIOD_S, 0.010, 0.020)  # ROBOTIS's 20 ms / 10 ms profile: half a goal's way a period
C = carried_s(PERIOD_S, 0.010, 0.020)  # and a quarter period of the speed it took the goal up at


def test_robotis_streaming_profile_leads_by_one_and_a_half_periods():
    # ROBOTIS's own 20 ms / 10 ms time-based profile, a goal every 10 ms: a moving servo keeps its
    # speed into each new goal (Velocity Override), so it trails by less than from rest (2 periods)
    assert streaming_lag_periods(20, 10, 10) == 1.5
    assert streaming_lag_periods(20, 0, 10) == 2.0  # a rectangle has no ramp to carry a speed into
    assert streaming_lag_periods(10, 5, 10) == 1.0  # a profile as long as the period: one period


def _stream(plan, misses=None, feedback=True, start_speed=None, path=None):
    """ROBOTIS's 20 ms / 10 ms profile of the emulator (``_Profile``, each goal taken up at the
    speed the servo has) fed a goal every period by the runtime's lead, from the plan (a period
    either side too, ``_plan_smoothed``) or (with ``feedback``) from the last read
    (``_present_estimate``, ``_made_up``); each goal's profile stops ``misses[k]`` past it.
    Returns (K, 4) the servo less ``path`` (default: the plan) a quarter, half, three quarters
    and all of each period after its goal, ticks."""
    lag = streaming_lag_periods(20, 10, 10)
    misses = np.zeros(len(plan) - 1) if misses is None else misses
    path = plan if path is None else path
    # the plan goes on beyond the periods looked at, at its speed there (a timeline's own ends are at rest)
    plan = np.asarray(plan, dtype=float)
    rows = np.concatenate([[2 * plan[0] - plan[1]], plan, [2 * plan[-1] - plan[-2]]])[:, None]
    times, end = np.arange(-1.0, len(plan) + 1.0), float(len(plan))
    x = plan[0]
    v = (plan[1] - plan[0]) / PERIOD_S if start_speed is None else start_speed
    read = aim = None
    speed = 0.0
    errors = []
    for k in range(len(plan) - 1):
        taken, ahead = (_plan_smoothed(rows, times, float(p), -1.0, end)[0] for p in (k, k + 1))
        start = taken if read is None or not feedback else _present_estimate(read, aim, S, C * speed)
        read, speed = x, (ahead - taken) / PERIOD_S
        aim = _lead(taken, ahead, lag) + _made_up(taken, start, S)
        move = _Profile(0.0, x, aim + misses[k], 0.010, 0.020, 3, v)
        errors.append([move.at(f * PERIOD_S)[0] - (path[k] + f * (path[k + 1] - path[k]))
                       for f in (0.25, 0.5, 0.75, 1)])
        x, v = move.at(PERIOD_S)[0], move.velocity(PERIOD_S)
    return np.array(errors)


@settings(max_examples=40, deadline=None)
@given(total_ms=st.floats(10, 80), accel_share=st.floats(0, 0.5), speed=st.floats(0.5, 30))
def test_a_servo_replanned_every_period_trails_by_the_lag_the_profile_predicts(total_ms, accel_share, speed):
    """The emulator's own profile, re-planned at each goal from where the servo is and at the
    speed it has, fed a ramp of goals settles that many periods behind."""
    accel_ms = total_ms * accel_share
    x = v = 0.0
    for k in range(600):
        move = _Profile(0.0, x, speed * k, accel_ms / 1000, total_ms / 1000, 3, v)
        x, v = move.at(PERIOD_S)[0], move.velocity(PERIOD_S)
    lag = (speed * 599 - x) / speed  # periods behind the last goal, one period after it was sent
    assert math.isclose(lag + 1, streaming_lag_periods(total_ms, accel_ms, 10.0), rel_tol=1e-3)


def test_share_done_is_a_smooth_monotone_profile():
    t = np.linspace(-0.005, 0.025, 301)
    s = np.array([share_done(v, 0.008, 0.020) for v in t])
    assert s[0] == 0 and s[-1] == 1 and np.all(np.diff(s) >= 0)
    assert math.isclose(share_done(0.010, 0.008, 0.020), 0.5)  # symmetric about the middle


@settings(max_examples=60, deadline=None)
@given(ramp=st.floats(0.0001, 0.5), total=st.floats(0.001, 0.1), elapsed=st.floats(0, 0.12),
       start=st.floats(-50, 50), goal=st.floats(-50, 50), speed=st.floats(-3000, 3000))
def test_a_goal_taken_up_while_moving_keeps_the_speed_and_ends_on_the_goal(ramp, total, elapsed, start, goal, speed):
    """Velocity Override (e-Manual, Profile Velocity): the profile starts at the speed the servo
    has, its speed is the derivative of its position, and it still ends at the goal on time."""
    ta = ramp * total
    move = _Profile(0.0, start, goal, ta, total, 3, speed)
    assert math.isclose(move.velocity(0.0), speed)
    assert move.at(total)[0] == goal and move.velocity(total) == 0.0
    h = 1e-7
    if h < elapsed < total - h and all(abs(elapsed - k) > 2 * h for k in (ta, total - ta)):
        slope = (move.at(elapsed + h)[0] - move.at(elapsed - h)[0]) / (2 * h)
        assert math.isclose(slope, move.velocity(elapsed), rel_tol=1e-4, abs_tol=1e-3 * (1 + abs(speed)))
    assert math.isclose(carried_rate(0.0, ta, total), 1.0) and carried_s(total, ta, total) == 0.0


@settings(max_examples=40, deadline=None)
@given(st.floats(-25, 25), st.lists(st.floats(-1.5, 1.5), min_size=3, max_size=60))
def test_the_lead_keeps_a_servo_on_the_plan_all_through_each_period(speed, accelerations):
    """At a constant speed the servo fed the plan's own lead is on the plan at every moment of
    every period, not only where the goals are; while the plan accelerates (up to the base's
    1.7 ticks a period squared at 1500 deg/s^2 and beyond) it is off by at most half of the
    largest acceleration of the last five periods and the next (the lead averages the plan a
    period either side: ``_plan_smoothed``), and what an acceleration leaves dies out (by 0.6 a
    period after those five)."""
    plan = np.arange(40) * speed
    assert np.abs(_stream(plan, feedback=False)).max() < 1e-6
    assert np.abs(_stream(plan)).max() < 1e-6
    plan = np.concatenate([[0.0], np.cumsum(np.cumsum(accelerations) + speed)])
    a = np.abs(np.asarray(accelerations))
    ages = np.arange(len(a))[:, None] - np.arange(len(a))[None, :]  # periods since each acceleration
    fade = np.where(ages < -1, 0.0, 0.6 ** np.maximum(ages - 4, 0))
    worst = (fade * a[None, :]).max(axis=1)
    for feedback in (False, True):
        assert np.all(np.abs(_stream(plan, feedback=feedback)).max(axis=1) <= 0.55 * worst + 1e-6)


NEAR_WHOLE_TICK = 0.1  # a path this near a whole tick is rounded to it (the other side is 0.9 ticks off)


@settings(max_examples=60, deadline=None)
@example(1.001953125, 521)
@example(1.9921875, 9101574)
@given(st.floats(0.3, 4.0), st.integers(0, 2**32 - 1))
def test_the_lead_follows_the_path_the_ticks_were_rounded_from_not_their_steps(speed, seed):
    """The rounded plan takes, per sample, the tick below or above the path (``rounding``: for the
    tool, so a joint steps 1, 3, 1, 3 where its path moves 2 a period). Averaged a period either
    side (``_plan_smoothed``), the lead brings the servo closer to the path than the ticks
    themselves are (a lead from the ticks alone passes their steps on: as far off as they are,
    and up to 1.15 times, in 300 random plans); and never more than 1.25 ticks off it."""
    rng = np.random.default_rng(seed)
    # long enough that a tenth closer is not a matter of luck: over 60 periods a run of coin tosses
    # left 0.91 of the ticks' error (hypothesis found speed 1.99219, seed 9101574)
    n = 400
    path = 1000 + np.arange(n) * speed
    # as the rounding does: a sample at (or within a tenth of) a whole tick takes that
    # tick; between, the tick below or the one above, for the tool (here at random). (A coin toss
    # there too put the plan a whole tick off a path 0.002 ticks above its tick, which the
    # rounding, scoring the tool's error, does not do: hypothesis found speed 1.00195, seed 521.)
    near = np.abs(path - np.rint(path)) < NEAR_WHOLE_TICK
    plan = np.where(near, np.rint(path), np.floor(path) + (rng.random(n) < 0.5))
    err = _stream(plan, path=path)[5:]  # once past its first periods
    rms = lambda e: float(np.sqrt(np.mean(np.square(e))))  # noqa: E731
    ticks_off = rms((plan - path)[5:])
    assert rms(err) <= ticks_off + 0.01  # never further than the ticks (a plan on its path has nothing to better)
    if (~near[5:]).mean() >= 0.5:  # and where most ticks are a coin toss either side, closer by a tenth
        assert rms(err) <= 0.9 * ticks_off
    assert np.abs(err).max() <= 1.25


@settings(max_examples=40, deadline=None)
@given(st.floats(-25, 25), st.floats(-3, 3), st.integers(2, 20))
def test_the_lead_from_the_read_makes_up_a_miss_instead_of_carrying_it(speed, miss, when):
    """A servo that stops short of (or past) one goal by ``miss``, unknown to the runtime: with the
    lead taken from where it was read (``_present_estimate``), it is off by at most s (2 - s) of
    the miss (0.75) for the next two periods (the miss changed its speed too, which it carries into
    the next goal), by under 0.3 of it after, and by under 5 % of it eight periods on. The effect is
    linear in the misses, so a run of misses is this summed."""
    plan = np.arange(when + 30) * speed
    misses = np.zeros(len(plan) - 1)
    misses[when] = miss
    err = np.abs(_stream(plan, misses)).max(axis=1)
    assert np.all(err[:when] < 1e-6)
    assert np.all(err[when:when + 2] <= S * (2 - S) * abs(miss) + 1e-6)
    assert np.all(err[when + 2:] <= 0.3 * abs(miss) + 1e-6)
    assert np.all(err[when + 8:] <= 0.05 * abs(miss) + 1e-6)


def test_a_steady_miss_is_carried_in_full_from_the_plan_and_in_part_from_the_read():
    """Goals each missed by a tick: the lead from the plan leaves the servo the whole tick off;
    from the read, s (2 - s) of it (the next goal makes up what the last read showed)."""
    plan = np.arange(300) * 6.0
    misses = np.ones(len(plan) - 1)
    assert math.isclose(_stream(plan, misses, feedback=False)[-1, -1], 1.0, abs_tol=1e-3)
    assert math.isclose(_stream(plan, misses)[-1, -1], S * (2 - S), abs_tol=1e-3)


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


def _legs(report, timeline, lines=(4, 5, 6, 7), stalled=False):
    """The reads (mask) taken on the square's straight legs, apart from those just after a stall
    (only those with ``stalled``)."""
    seg = np.where(report.read_row >= 0, timeline.segment[np.maximum(report.read_row, 0)], -1)
    on_leg = np.array([s >= 0 and int(timeline.segments[s]["line"]) in lines for s in seg])
    return on_leg & (report.read_after_stall if stalled else ~report.read_after_stall)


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

    def legs_p95(report, after_stalls=False):
        legs = _legs(report, t) | (_legs(report, t, stalled=True) if after_stalls else False)
        return np.percentile(report.read_deviation_mm[legs], 95)

    # measured: 0.34-0.41 mm against 0.58-0.68. Beside three CPU-bound processes the host stalls
    # in a quarter of the cycles and the reads just after them are 95 % of the legs': over the
    # few left the model's run gave 0.35-0.48 mm, and the two runs' ratio 0.49-0.92; over every
    # read of the legs (both runs catch up the same stalls) the ratio is 0.67-0.79 there and
    # 0.56-0.60 on a quiet host
    assert legs_p95(with_model) < 0.5
    assert legs_p95(with_model, after_stalls=True) < 0.9 * legs_p95(without, after_stalls=True)


def test_an_arm_whose_friction_differs_from_the_profiles_estimate_is_still_followed():
    """The load model is an estimate (the profile's static friction is a guess): an emulated
    gearbox that holds half as much leaves more to the running correction, which takes it."""
    def less_friction(chain):
        chain.gravity.friction_nm = 0.15

    report, _, t = run_on_emulator(SQUARE, speed=2, on_chain=less_friction)
    legs = _legs(report, t)
    shoulder = np.abs(report.read[legs, 1].astype(float) - t.ticks[report.read_row[legs], 1])
    assert report.completed and shoulder.mean() < 1.0
    # p95, not the largest nor the p99: a host kept busy (make test-loaded runs two test files at
    # once beside two CPU-bound processes) leaves runs of a few reads a millimetre or two off, where
    # the servos took their goals up late, and they are 1-2 % of the legs' reads. Measured: p95
    # 0.37-0.39 mm (p99 0.51-0.58) on a quiet host; beside four CPU-bound processes p95 0.56-0.77 mm
    # (p99 0.69-1.30)
    assert np.percentile(report.read_deviation_mm[legs], 95) < 0.9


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
