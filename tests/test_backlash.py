"""Backlash compensation (robot/backlash.py): with the profile's play, the compiled motor ticks
lead the links by half of it in their direction of motion, so the links (what the pen draws) are
where the plan puts them. Checked on the offsets themselves, on every shipped program's timeline,
and on the emulated links while the real SDK streams a drawing."""

from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from armscript.robot import backlash, load_robot, servo_map
from armscript.robot.emulator import Realism

from conftest import run_on_emulator

ROOT = Path(__file__).parent.parent
BUILTIN = (resources.files("armscript.robot.profiles") / "openmanipulator-x.toml").read_text()
EMULATED_PLAY_DEG = [Realism.typical(sid).backlash_ticks * 360 / 4096 for sid in (11, 12, 13, 14)]


def profile_with_play(tmp_path, play_deg, base_play_gain=0.0) -> str:
    """The shipped profile with ``play_deg`` (4,) of backlash and the report's base-play gain."""
    text = BUILTIN.replace("backlash_deg = [0.0, 0.0, 0.0, 0.0]",
                           "backlash_deg = [" + ", ".join(map(repr, play_deg)) + "]")
    text = text.replace("base_play_gain = 0.03", f"base_play_gain = {base_play_gain}")
    assert text.count("backlash_deg = [") == 1 and (not any(play_deg) or text != BUILTIN)
    path = tmp_path / "play.toml"
    path.write_text(text)
    return str(path)


@pytest.fixture(scope="module")
def play_robot(tmp_path_factory):
    return load_robot(profile_with_play(tmp_path_factory.mktemp("p"), EMULATED_PLAY_DEG))


def test_explain_says_the_motors_lead_by_the_play(tmp_path):
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning.dryrun import explain

    profile = profile_with_play(tmp_path, EMULATED_PLAY_DEG)
    for path, said in ((profile, True), ("openmanipulator-x", False)):
        checked = check(parse(f'robot "{path}"\nmove to (200, 0, 80)\n', "e.arm").program)
        lines = explain(checked.program)
        assert any("backlash" in x and "4.0" in x and "15/" in x for x in lines) == said, lines


def test_a_profile_without_play_compiles_as_before():
    robot = load_robot()
    assert not any(robot.profile.servo.backlash_rad)
    q = np.tile(robot.profile.home_rad, (50, 1)) + np.linspace(0, 0.3, 50)[:, None]
    assert not backlash.offsets_ticks(robot, q).any()


@settings(max_examples=200, deadline=None)
@given(steps=st.lists(st.sampled_from([-3.0, -1.0, -0.2, 0.0, 0.0, 0.2, 1.0, 3.0]), min_size=2, max_size=120),
       hold_at=st.integers(0, 119))
def test_the_offset_is_half_the_play_on_the_side_of_the_last_motion(play_robot, steps, hold_at):
    period = play_robot.profile.control_period_s
    ticks = 2048 + np.cumsum([0.0] + steps)  # the base's ticks; the other joints stand
    t = np.arange(len(ticks)) * period
    # a held pose: the same ticks again, later than a period
    k = min(hold_at, len(ticks) - 1)
    ticks = np.insert(ticks, k + 1, ticks[k])
    t = np.insert(t + np.where(np.arange(len(t)) > k, 0.5, 0.0), k + 1, t[k] + 0.5)
    q = np.tile(play_robot.profile.home_rad, (len(ticks), 1))
    q[:, 0] = play_robot.ticks_to_joints(np.column_stack([ticks] + [np.full(len(ticks), 2048)] * 3))[:, 0]
    off = backlash.offsets_ticks(play_robot, q, t)[:, 0]
    half = backlash.play_ticks(play_robot.profile)[0] / 2
    assert np.all(np.abs(off) <= half + 1e-9)
    assert off[k + 1] == off[k]  # a held pose stays one pose (the timeline's compact holds)
    # where the base moves one way for a whole take-up around a sample, the motor is half the
    # play ahead of it there
    n = int(backlash.take_up_samples(play_robot.profile)[0])
    m = (n - 1) // 2
    d = np.sign(np.diff(ticks))
    for i in range(m + 1, len(ticks) - m):
        window = d[i - m - 1:i + m]  # the steps into the samples the curve at i weighs
        if np.all(window == window[0]) and window[0] != 0:  # n steps the same way, none still or held
            assert off[i] == pytest.approx(half * window[0])
    # the offset changes smoothly: never more than the S-curve's steepest step in a period
    assert np.abs(np.diff(off)).max() <= 2 * half * 4 / n + 1e-9


def test_the_take_up_adds_a_tenth_of_the_acceleration_limit_at_most(play_robot):
    prof = play_robot.profile
    n = backlash.take_up_samples(prof)
    period = prof.control_period_s
    q = np.tile(prof.home_rad, (400, 1))
    q[:, 0] += np.radians(10) * np.sin(np.linspace(0, 4 * np.pi, 400))  # the base turns back four times
    off = backlash.offsets_ticks(play_robot, q, np.arange(400) * period)
    accel = np.abs(np.diff(off[:, 0], 2)).max() / period ** 2 * 2 * np.pi / 4096  # rad/s^2
    assert accel <= backlash.TAKE_UP_ACCEL_SHARE * prof.limits.max_acceleration_rad_s2 * 1.25
    assert n[0] % 2 == 1 and n[0] >= 3


@pytest.mark.parametrize("program", sorted((ROOT / "programs").glob("*.arm")), ids=lambda p: p.stem)
def test_every_shipped_program_compiles_with_play_to_a_valid_timeline(tmp_path, program):
    from armscript.interpreter import pipeline
    from armscript.interpreter.planning import timeline as tl

    timelines = []
    for name, play in (("play", EMULATED_PLAY_DEG), ("none", [0.0] * 4)):
        (tmp_path / name).mkdir()
        profile = profile_with_play(tmp_path / name, play)
        source = tmp_path / name / program.name
        source.write_text(program.read_text().replace('robot "openmanipulator-x"', f'robot "{profile}"'))
        _, checked, _, dry = pipeline.check_file(str(source))
        assert dry.ok, dry.diagnostics
        t = tl.compile_timeline(checked.program, dry)
        robot = checked.program.robot
        tl.validate(t, robot, str(source))  # limits, speeds, and a held pose stays one
        timelines.append(t)
    # the motors are off the plan without play by half the play at most (and a tick of rounding),
    # and by about that on the base somewhere (every program turns the base)
    half = np.array(EMULATED_PLAY_DEG) * 4096 / 360 / 2
    apart = np.abs(timelines[0].ticks[:, :4] - timelines[1].ticks[:, :4])
    assert np.all(apart <= np.ceil(half) + 1)
    assert apart[:, 0].max() >= half[0] - 1


def drawn_off_circle_mm(profile_path):
    """How far from the circle (mm) the emulated links drew while the pen was on the paper
    (``test_base_play.drawn_on_paper``, the arm's weight left out): (95th percentile, largest)."""
    from test_base_play import drawn_on_paper

    pts = drawn_on_paper(profile_path, speed=8)
    off = np.abs(np.hypot(pts[:, 0] - 200, pts[:, 1]) - 25)
    return float(np.percentile(off, 95)), float(off.max())


def test_with_the_arms_play_in_its_profile_the_pen_draws_on_the_circle(tmp_path):
    # The emulated arm's own play (8 ticks at the base, a tick elsewhere), known to the profile.
    # Without it the links are off the circle by most of the base's half play, 1.23 mm (95 %) at
    # 8x, and with the report's shape correction by 1.55 mm (docs/planning.md).
    half_play_mm = np.radians(EMULATED_PLAY_DEG[0]) / 2 * 200
    known = drawn_off_circle_mm(profile_with_play(tmp_path, EMULATED_PLAY_DEG))
    assert known[0] < min(0.5, 0.4 * half_play_mm) and known[1] < 0.6


def _lines_out_mm(program_text, robot):
    """Where (y mm) each of play.arm's two lines out crosses x = 200 mm, as the emulated links drew
    them and as the motors went (the emulator's exact reads, matched to the run's reads):
    ((links' first, second), (motors' first, second))."""
    from armscript.robot.emulator import exact_reads

    report, chain, _ = run_on_emulator(program_text[program_text.index("\nrobot \"") + 1:], speed=8,
                                       on_chain=lambda c: c.keep_exact_reads())
    assert report.completed, report.stop_reason
    table = chain.exact_read_table()
    link, present = table.link, table.present
    at = exact_reads.match(report.read, present)
    assert at is not None
    tool = robot.fk(robot.ticks_to_joints(link[at][:, :4], check=False))[0]
    motor = robot.fk(robot.ticks_to_joints(present[at][:, :4], check=False))[0]
    on = np.flatnonzero((np.abs(tool[:, 2] - 15) < 0.7) & (np.abs(tool[:, 0] - 200) < 0.5) & (np.abs(tool[:, 1]) < 5))
    strokes = np.split(on, np.flatnonzero(np.diff(on) > 50) + 1)
    assert len(strokes) == 2
    return [float(tool[k, 1].mean()) for k in strokes], [float(motor[k, 1].mean()) for k in strokes]


def test_play_arm_measures_the_play_and_with_it_in_the_profile_the_marks_meet(tmp_path):
    # The marks' distance is the play, less where a motor's last move backed off within it (the
    # link then stays off its side: 2.21 mm once, against 2.45), so a measurement is good to a
    # few tenths of a millimetre.
    text = (ROOT / "programs" / "play.arm").read_text()
    robot = load_robot()
    play_mm = np.radians(EMULATED_PLAY_DEG[0]) * 200  # the emulated base's 8 ticks: 2.45 mm at 200 mm
    (right, left), (motor_right, motor_left) = _lines_out_mm(text, robot)
    assert left - right == pytest.approx(play_mm, abs=0.7)
    assert abs(motor_left - motor_right) < 0.4  # the motors drew both on y = 0: the gap is the play's
    profile = profile_with_play(tmp_path, EMULATED_PLAY_DEG)
    (right, left), (motor_right, motor_left) = _lines_out_mm(
        text.replace('robot "openmanipulator-x"', f'robot "{profile}"'), robot)
    assert abs(left - right) < 0.4  # the marks meet: the motors lead by the play, the other way
    assert motor_left - motor_right == pytest.approx(-play_mm, abs=0.4)


def test_the_views_draw_where_the_links_were_not_where_the_motors_led(tmp_path):
    from armscript.interpreter import pipeline
    from armscript.interpreter.views import plotting
    from armscript.robot.emulator import exact_reads

    profile = profile_with_play(tmp_path, EMULATED_PLAY_DEG)
    program = tmp_path / "stroke.arm"
    program.write_text(f'robot "{profile}"\npen holder at (60, -160, 45)\npaper at z 15 mm\npick pen\n'
                       "draw on paper {\n  line (200, -30) -> (200, 30)\n}\nreturn pen\n")
    report, chain, _ = run_on_emulator(str(program), speed=8, on_chain=lambda c: c.keep_exact_reads())
    assert report.completed, report.stop_reason
    log = tmp_path / "run.npz"
    report.save_log(str(log), {})
    _, checked, _, dry = pipeline.check_file(str(program))
    robot = checked.program.robot
    links, read, rows, pos = plotting.executed_tool_path(robot, str(log), dry)
    motors = plotting.executed_tool_path(robot, str(log))[0]
    # the emulator's own links at the same reads
    table = chain.exact_read_table()
    exact, present = table.link, table.present
    at = exact_reads.match(report.read, present)[report.read_row != -1]
    truth = robot.fk(robot.ticks_to_joints(exact[at][:, :4], check=False))[0]
    stroke = np.abs(truth[:, 2] - 15) < 0.7
    assert stroke.sum() > 100
    off_links = np.linalg.norm(links - truth, axis=1)[stroke]
    off_motors = np.linalg.norm(motors - truth, axis=1)[stroke]
    # the links as the views draw them are off the emulator's by the reads' whole ticks (up to half
    # a tick a joint, 0.4 mm here), no more; the motors lead by half the play, 1.2 mm at 200 mm
    assert np.median(off_links) < 0.3 and np.median(off_motors) > 1.0
    assert np.median(off_links) < np.median(off_motors) / 4
    # so at nearly every read, away from the host's stalls: after one the servos catch up with the
    # goals' step and may stand or turn back inside the play (on a busy host at 8 times real time most
    # reads are after one: beside two CPU-bound processes the p95 over every read was 0.83 mm, over
    # the 12 to 110 reads away from stalls 0.16-0.28 mm)
    calm = ~report.read_after_stall[report.read_row != -1][stroke]
    if calm.sum() >= 20:
        assert np.percentile(off_links[calm], 95) < 0.6 and np.percentile(off_motors[calm], 95) > 1.0


@settings(max_examples=150, deadline=None)
@given(side=st.lists(st.sampled_from([-1, 0, 1]), min_size=4, max_size=4),
       move_deg=st.lists(st.floats(-4.0, 4.0), min_size=4, max_size=4), periods=st.integers(1, 60))
def test_a_move_from_rest_leads_by_the_play_without_a_jump_and_ends_with_a_whole_lead(play_robot, side, move_deg,
                                                                                      periods):
    # arm jog's steps: they start from rest with the motors leading on the side they last moved
    prof = play_robot.profile
    q0 = np.array(prof.home_rad, dtype=float)
    s = np.arange(1, periods + 1) / periods
    goals = q0 + np.radians(move_deg)[None, :] * (s ** 3 * (10 - 15 * s + 6 * s ** 2))[:, None]
    q, lead, side_after, lead_after, before = backlash.from_rest(play_robot, q0, side, goals)
    half = backlash.play_ticks(prof) / 2
    held = half * np.sign(side)
    # no jump: from the lead held now, each period's change of lead at most what a take-up makes
    steps = np.abs(np.diff(np.vstack([held, lead]), axis=0))
    assert np.all(steps <= 2 * half / ((backlash.take_up_samples(prof) + 1) // 2) + 1e-9)
    # the link stands while a turning motor crosses its play, then goes through every goal
    assert np.allclose(q[:before], q0) and np.allclose(q[before:before + periods], goals)
    assert np.allclose(q[before + periods:], goals[-1])
    # at the end the motors lead by half the play on the side they moved last
    # (a joint whose every step is below MOVING_TICKS keeps its side, as in a program's timeline)
    step_ticks = np.diff(np.vstack([q0, goals]) * servo_map.tick_gain_and_zero(prof)[0], axis=0)
    moved = (np.abs(step_ticks) > backlash.MOVING_TICKS).any(axis=0)
    expect = np.where(moved, np.sign(move_deg), np.sign(side))
    assert np.array_equal(side_after, expect) and np.allclose(lead[-1], lead_after)
    assert np.allclose(lead_after, half * expect)


def test_without_play_a_move_from_rest_is_its_goals():
    robot = load_robot()
    goals = np.tile(robot.profile.home_rad, (5, 1)) + np.linspace(0, 0.1, 5)[:, None]
    q, lead, side, lead_after, before = backlash.from_rest(robot, robot.profile.home_rad, [1, -1, 0, 1], goals)
    assert np.array_equal(q, goals) and not lead.any() and not lead_after.any() and before == 0
