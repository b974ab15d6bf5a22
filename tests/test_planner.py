"""The planner and the dry run: strategies, heights, strokes, timing, and what they report."""

import math
import re

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from armscript.interpreter.language.checker import check
from armscript.interpreter.planning.dryrun import dry_run, explain
from armscript.interpreter.language.parser import parse
from armscript.interpreter.planning.planner import object_alignment
from armscript.interpreter.planning.planner.plate import face_turn
from armscript.interpreter.planning.trajectory import accel_factor, peak_factor, time_scaling
from armscript.robot import load_robot

HEAD = 'robot "openmanipulator-x"\n'


def planned(src):
    checked = check(parse(HEAD + src, "t.arm").program)
    assert checked.ok, checked.diagnostics
    d = dry_run(checked.program)
    return checked.program, d


def test_flip_strategies_are_chosen_from_reachable_grasps():
    # C far enough out that a quarter turn on the way needs no grasp that folds the arm into itself
    prog, d = planned("spot A at (150, -100)\nspot C at (170, 120)\nspot F at (260, 0)\nplace 2 cubes at A\n"
                      "move cube A -> C flip toward\nflip cube at C by 180 deg\nmove cube A -> F\n")
    assert d.ok, d.diagnostics
    text = "\n".join(explain(prog))
    assert "flip while moving" in text
    assert "flip on the spot" in text or "detour" in text
    assert "no flip" in text


def test_cubes_are_placed_at_the_height_of_their_stack():
    prog, d = planned("cube size 30 mm\nspot A at (200, -80)\nspot B at (200, 80)\nplace 3 cubes at A\nstack A onto B\n")
    assert d.ok, d.diagnostics
    # the tool's lowest point at each 'place' segment is the cube's centre at its level on B
    places = [i for i, s in enumerate(d.plan.segments) if s.label == "place"]
    assert len(places) == 3
    frames_z = []
    for i in places:
        rows = np.flatnonzero(d.samples.segment == i)
        frames_z.append(prog.robot.fk(d.samples.q[rows[-1:]])[0][0, 2])
    assert frames_z == pytest.approx([15, 45, 75], abs=0.5)


def test_pen_lifts_only_between_strokes_that_do_not_join():
    _, d = planned("pen holder at (60, -160, 45)\npaper at z 15 mm\npick pen\ndraw on paper {\n"
                   "  line (180, -30) -> (220, -30)\n  line (220, -30) -> (220, 30)\n  line (180, 40) -> (150, 40)\n}\n"
                   "return pen\n")
    assert d.ok, d.diagnostics
    labels = [s.label for s in d.plan.segments]
    draw = labels[labels.index("pen down"):len(labels) - labels[::-1].index("pen up")]
    assert draw.count("pen down") == 2 and draw.count("pen up") == 2  # joined strokes keep the pen down


def test_pen_down_is_slow():
    _, d = planned("pen holder at (60, -160, 45)\npaper at z 15 mm\nsettings { pen speed 5 mm/s; pen lift 10 mm }\n"
                   "pick pen\ndraw on paper {\n  line (180, -30) -> (220, -30)\n}\nreturn pen\n")
    seg = next(s for s in d.plan.segments if s.label == "pen down")
    assert seg.duration_s == pytest.approx(1.875 * 10 / 5, abs=0.011)


def _peak_tool_speed(d, line):
    """The largest planned tool speed (mm/s) of the strokes written on ``line`` of t.arm."""
    s = d.samples
    segs = [i for i, seg in enumerate(d.plan.segments) if seg.span.line == line and seg.label in ("line", "arc")]
    rows = np.flatnonzero(np.isin(s.segment, segs))
    rows = rows[rows > 0]
    step = np.linalg.norm(s.target_mm[rows] - s.target_mm[rows - 1], axis=1) / np.diff(s.t_s)[rows - 1]
    return float(np.nanmax(step))


def test_a_stroke_in_a_drawing_takes_its_own_speed_and_profile():
    src = ("pen holder at (60, -160, 45)\npaper at z 15 mm\nsettings { speed 30 mm/s }\npick pen\n"
           "draw on paper {\n  line (160, -40) -> (240, -40) at 5 mm/s\n  line (240, -40) -> (240, 40)\n"
           "  line (240, 40) -> (160, 40) at 12 mm/s profile linear\n}\nreturn pen\n")
    _, d = planned(src)
    assert d.ok, d.diagnostics
    assert _peak_tool_speed(d, 7) == pytest.approx(5.0, rel=0.03)
    assert _peak_tool_speed(d, 8) == pytest.approx(30.0, rel=0.03)  # the speed setting
    linear = next(seg for seg in d.plan.segments if seg.span.line == 9 and seg.label == "line")
    assert linear.profile == "linear" and linear.duration_s == pytest.approx(80 / 12, abs=0.011)
    # joined strokes at different speeds are drawn one by one, each at its own speed
    ours = [seg for seg in d.plan.segments if seg.span.line in (7, 8)]
    assert len({seg.span.line for seg in ours}) == 2


@pytest.mark.parametrize("cmd, speed_deg_s, end", [
    ("line (180, -30, 120) -> (240, -30, 120) at 30 deg/s", 30, (240, -30, 120)),
    ("move to (240, -30, 120) straight at 30 deg/s", 30, (240, -30, 120)),
    ("up 20 mm at 10 deg/s", 10, (180, -30, 140)),
    ("arc center (200, -30, 120) radius 20 from 180 deg to 360 deg at 20 deg/s", 20, (220, -30, 120))])
def test_a_cartesian_motion_at_a_joint_speed_is_timed_by_its_fastest_joint(cmd, speed_deg_s, end):
    """`at S deg/s` on a line, a straight move or an arc: no joint turns faster than S, the
    fastest nearly at S; the motion takes its time and gets where it goes (it was planned in
    no time at all, a jump, and when last, never made)."""
    prog, d = planned(f"settings {{ pitch -30 deg }}\nmove to (180, -30, 120)\n{cmd}\n")
    assert d.ok, d.diagnostics
    s = d.samples
    ours = [i for i, seg in enumerate(d.plan.segments) if seg.span.line == 4 and seg.space == "cartesian"]
    assert ours and all(d.plan.segments[i].duration_s > 0.2 for i in ours)
    rows = np.flatnonzero(np.isin(s.segment, ours))
    peak = np.degrees(np.abs(np.diff(s.q[rows[0] - 1:rows[-1] + 1], axis=0)).max()) / prog.robot.profile.control_period_s
    assert 0.8 * speed_deg_s <= peak <= speed_deg_s * 1.02
    assert np.linalg.norm(prog.robot.fk(s.q[-1:])[0][0] - np.array(end, dtype=float)) < 0.5


def test_a_blend_at_a_joint_speed_is_a_warning_and_a_stop():
    _, d = planned("settings { pitch -30 deg }\nline (180, -30, 120) -> (240, -30, 120) -> (240, 30, 120) at 30 deg/s "
                   "blend 5 mm\nmove to (200, 0, 100) straight at 20 deg/s blend 5 mm\nmove to (220, 0, 100) straight "
                   "at 20 deg/s\n")
    assert d.ok, d.diagnostics
    codes = sorted((x.code, x.span.line) for x in d.diagnostics if not x.is_error)
    assert codes == [("W0014", 4), ("W0016", 3)]
    assert [seg.settle for seg in d.plan.segments if seg.span.line == 4] == [True]


def test_a_drawing_draws_the_strokes_of_the_tasks_it_calls_and_of_its_repeats():
    src = ("pen holder at (60, -160, 45)\npaper at z 15 mm\ntask square(c, s) {\n"
           "  line c + (-s, -s) -> c + (s, -s) -> c + (s, s) -> c + (-s, s) -> close\n}\npick pen\n"
           "draw on paper {\n  square((190, 0), 30 mm)\n  repeat 2 { arc center (190, 0) radius 12 from 0 deg to 360 deg }\n"
           "}\nreturn pen\n")
    _, d = planned(src)
    assert d.ok, d.diagnostics
    (draw,) = [op for op in d.plan.ops if type(op).__name__ == "DrawOp"]
    assert [type(st).__name__ for st in draw.strokes] == ["LineOp", "ArcOp", "ArcOp"]
    assert draw.strokes[0].span.line == 5 and [c.line for c in draw.strokes[0].call_stack] == [9]
    strokes = [i for i, seg in enumerate(d.plan.segments) if seg.label in ("line", "arc")]
    rows = np.isin(d.samples.segment, strokes)
    assert np.allclose(d.samples.target_mm[rows, 2], 15.0)  # on the paper
    square = np.isin(d.samples.segment, [i for i in strokes if d.plan.segments[i].span.line == 5])
    xy = d.samples.target_mm[square, :2]
    assert xy[:, 0].min() == pytest.approx(160, abs=2.5) and xy[:, 1].max() == pytest.approx(30, abs=2.5)


def test_the_pen_is_taken_with_the_grip_force_and_at_the_pen_pitch_without_a_drawing():
    """The `grip force` setting grips the pen too (it took the profile's default), and a program
    that takes and returns the pen without drawing does so at `pen pitch` (it took 0°, out of reach)."""
    _, d = planned("pen holder at (60, -160, 45)\npaper at z 15 mm\nsettings { grip force 80 %; pen pitch -60 deg }\n"
                   "pick pen\nreturn pen\n")
    assert d.ok, d.diagnostics
    grip = next(seg for seg in d.plan.segments if seg.label == "grip the pen")
    assert grip.force_percent == 80.0
    ends = [seg.q_end for seg in d.plan.segments if seg.label in ("down to the pen", "pen into the holder")]
    prog = planned("move to (200, 0, 100) pitch -45 deg\n")[0]
    pitches = prog.robot.fk(np.array(ends))[1]
    assert np.allclose(pitches, -60.0, atol=0.01)


def test_settings_that_nothing_uses_are_warned_of():
    checked = check(parse(HEAD + "settings { blend 5 mm; grip force 60 % }\nmove to (200, 0, 100) pitch -45 deg\n",
                          "t.arm").program)
    warned = sorted(d.label for d in checked.diagnostics if d.code == "W0004")
    assert warned == ["this program draws no line", "this program grips nothing with it"]
    used = check(parse(HEAD + "settings { blend 5 mm; grip force 60 % }\nline (180, 0, 100) -> (220, 0, 100) -> "
                       "(220, 40, 100) pitch -45 deg\ngrip close\n", "t.arm").program)
    assert not [d for d in used.diagnostics if d.code == "W0004"]


def test_time_and_speed_based_durations():
    _, d = planned("settings { pitch -60 deg }\nmove to (200, 0, 60) in 2.5 s\nmove to (200, 50, 60) straight at 25 mm/s "
                   "profile linear\n")
    segs = [s for s in d.plan.segments]
    assert segs[0].duration_s == pytest.approx(2.5)
    assert segs[1].duration_s == pytest.approx(50 / 25, abs=0.011)
    # a straight move stays on its line: every sample is on the segment from start to end
    rows = np.flatnonzero(d.samples.segment == 1)
    assert np.allclose(d.samples.target_mm[rows, 0], 200) and np.allclose(d.samples.target_mm[rows, 2], 60)


def test_pitch_auto_takes_the_reachable_pitch_nearest_the_preferred_one():
    prog, d = planned("settings { pitch auto }\nmove to (330, 0, 40)\n")
    assert d.ok
    _, pitch = prog.robot.fk(d.samples.q[-1:])
    assert -90 < pitch[0] < -10  # -90 is the preference, beyond reach at 330 mm


@pytest.mark.parametrize("command", ["move to (200, 40, 130) pitch auto",
                                     "move to (200, 40, 130)\nmove by (0, 0, 10) pitch auto",
                                     "line (200, 40, 130) -> (220, 40, 130) pitch auto",
                                     "arc center (200, 0, 130) radius 20 from 0 deg to 90 deg pitch auto"])
def test_pitch_auto_on_a_command_prefers_the_pitch_setting(command):
    """`pitch auto` on a command takes the reachable pitch nearest the `pitch` setting (docs/planning.md),
    not −90°: at −60° every point here is reachable, and −90° is not the nearest reachable to it."""
    prog, d = planned("settings { pitch -60 deg }\n" + command + "\n")
    assert d.ok, d.diagnostics
    _, pitch = prog.robot.fk(d.samples.q[-1:])
    assert pitch[0] == pytest.approx(-60, abs=0.01)


def test_arc_points_with_base_play_compensation_move_away_from_the_centre_line():
    prog, d = planned("pen holder at (60, -160, 45)\npaper at z 15 mm\npick pen\ndraw on paper {\n"
                      "  arc center (200, 0) radius 30 from 0 deg to 360 deg\n}\nreturn pen\n")
    arc = next(i for i, s in enumerate(d.plan.segments) if s.label == "arc")
    rows = np.flatnonzero(d.samples.segment == arc)
    pts = d.samples.target_mm[rows]
    gain = prog.robot.profile.base_play_gain
    assert gain > 0
    # the centre lies on the x axis: y (distance from the base-centre line) grows by the gain
    assert np.max(np.abs(pts[:, 1])) == pytest.approx(30 * (1 + gain), rel=1e-3)
    assert np.max(pts[:, 0]) == pytest.approx(230, abs=1e-6)


def test_object_alignment_is_the_reports_formula():
    theta, p_new = object_alignment(np.array([30.0, 40.0]), 200.0)
    assert theta == pytest.approx(math.atan(50 / 200))
    assert np.linalg.norm(p_new) == pytest.approx(50)
    theta_neg, _ = object_alignment(np.array([30.0, -40.0]), 200.0)
    assert theta_neg == pytest.approx(-theta)


@settings(max_examples=200, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(120.0, 300.0), st.floats(0.0, 2 * math.pi), st.floats(1.0, 60.0))
def test_a_plate_beside_the_robots_x_axis_turns_as_the_same_plate_on_it_would(phi, d, bearing, r):
    # the report's formula holds for a plate on the x axis; the whole scene turned about the base
    # by phi is the same task, so the same turn, and the object ends turned with the scene
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    p = r * np.array([math.cos(bearing), math.sin(bearing)])
    # the formula turns by atan(|p| / d) towards the side of the line the object is on, and not at
    # all on the line: a side closer to it than the frame's rounding is no side
    assume(abs(p[1]) > 1e-6 or p[1] == 0.0)
    theta, p_new = object_alignment(p, d)
    turned, end = face_turn(rot @ (np.array([d, 0.0]) + p), rot @ np.array([d, 0.0]))
    assert turned == pytest.approx(theta, abs=1e-9)
    assert end == pytest.approx(rot @ (np.array([d, 0.0]) + p_new), abs=1e-9)


def test_facing_a_point_off_the_plate_is_an_error_at_the_point():
    checked = check(parse(HEAD + "plate center (220, 40, 30) radius 70 knob height 25\n"
                          "rotate_plate to face (220, 40)\nrotate_plate to face (300, 80)\n", "t.arm").program)
    errors = [d for d in checked.diagnostics if d.severity == "error"]
    assert [d.code for d in errors] == ["E0315"]  # the centre is on the plate: it faces the robot already
    assert errors[0].span.line == 4 and "89 mm from the plate's centre" in errors[0].label


def test_plate_turns_are_tracked():
    prog, d = planned("plate center (220, 0, 30) radius 60 knob height 20\nrotate_plate by 90 deg\n"
                      "rotate_plate to 0 deg\nrotate_plate to 0 deg\n")
    text = "\n".join(explain(prog))
    assert "now at 90.0°" in text and "now at 0.0°" in text and "already there" in text


def test_dry_run_reports_where_along_the_motion():
    checked = check(parse(HEAD + "settings { pitch 0 deg }\nmove to (150, 40, 100)\nline (150, 40, 100) -> "
                          "(-150, 40, 100)\n", "t.arm").program)
    d = dry_run(checked.program)
    (diag,) = [x for x in d.diagnostics if x.code == "E0401"]
    assert diag.span.line == 4 and "% (" in diag.label and "every point of this motion" in diag.help


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(["linear", "cubic", "quintic", "trapezoid"]), st.floats(0.05, 0.5))
def test_time_scalings_go_from_0_to_1_monotonically_with_their_peak_speed(profile, ramp):
    tau = np.linspace(0, 1, 20001)
    s = time_scaling(profile, tau, ramp)
    assert s[0] == pytest.approx(0) and s[-1] == pytest.approx(1)
    assert np.all(np.diff(s) >= -1e-12)
    speed = np.diff(s) / np.diff(tau)
    assert speed.max() == pytest.approx(peak_factor(profile, ramp), rel=2e-3)
    factor = accel_factor(profile, ramp)
    if factor:
        acc = np.diff(speed) / np.diff(tau)[1:]
        assert np.abs(acc).max() <= factor * 1.01


def test_arcs_are_split_at_constant_spacing():
    _, d = planned("pen holder at (60, -160, 45)\npaper at z 15 mm\npick pen\ndraw on paper {\n"
                   "  arc center (200, 0) radius 40 from 0 deg to 270 deg\n}\nreturn pen\n")
    arc = next(i for i, s in enumerate(d.plan.segments) if s.label == "arc")
    pts = d.samples.target_mm[d.samples.segment == arc]
    spacing = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    middle = spacing[len(spacing) // 10: -len(spacing) // 10]
    # constant speed round the curve (report §3.3); the base-play compensation stretches it by its gain
    assert middle.max() / middle.min() < 1 + 2 * load_robot().profile.base_play_gain + 0.005
    assert abs(np.sum(spacing) - 40 * 1.5 * np.pi * (1 + 0.02)) < 40 * 1.5 * np.pi * 0.05


def _op_time(d, line):
    return sum(s.duration_s for s in d.plan.segments if s.span.line == line)


CUBE_SCENE = "cube size 25 mm\nspot A at (150, -100)\nspot B at (225, 0)\nplace cube at A\n"


def test_in_t_is_the_whole_cube_move_and_keeps_the_speeds_in_ratio():
    _, plain = planned(CUBE_SCENE + "move cube A -> B\n")
    prog, slow = planned(CUBE_SCENE + "move cube A -> B in 30 s\n")
    line = 6  # the move, after the robot line and the scene
    assert _op_time(slow, line) == pytest.approx(30.0, abs=1e-9)
    # the grips keep their time; the motions keep their proportions (to a control period)
    a = [s for s in plain.plan.segments if s.space != "hold"]
    b = [s for s in slow.plan.segments if s.space != "hold"]
    assert [s.label for s in a] == [s.label for s in b]
    ratio = sum(s.duration_s for s in b) / sum(s.duration_s for s in a)
    for x, y in zip(a, b):
        assert y.duration_s == pytest.approx(x.duration_s * ratio, abs=0.011)
    assert [s.duration_s for s in plain.plan.segments if s.space == "hold"] == \
           [s.duration_s for s in slow.plan.segments if s.space == "hold"]
    assert "`in 30 s` is the whole cube move" in "\n".join(explain(prog))


def test_in_t_is_the_whole_line_over_all_its_legs_and_the_whole_plate_turn():
    _, d = planned("settings { pitch -60 deg }\nline (200, -40, 60) -> (240, -40, 60) -> (240, 40, 60) in 2 s\n")
    legs = [s for s in d.plan.segments if s.label == "line"]
    assert len(legs) == 2 and sum(s.duration_s for s in legs) == pytest.approx(2.0, abs=1e-9)
    assert legs[1].duration_s == pytest.approx(2 * legs[0].duration_s, abs=0.011)  # 80 mm against 40 mm
    _, p = planned("plate center (220, 0, 30) radius 60 knob height 20\nrotate_plate by 90 deg in 12 s\n")
    assert _op_time(p, 3) == pytest.approx(12.0, abs=1e-9)


def test_a_whole_command_time_too_short_for_its_grips_is_refused():
    checked = check(parse(HEAD + CUBE_SCENE + "move cube A -> B in 1 s\n", "t.arm").program)
    d = dry_run(checked.program)
    (err,) = [x for x in d.diagnostics if x.is_error]
    assert err.code == "E0314" and err.span.line == 6 and "grips and holds" in err.help


def test_up_and_down_keep_the_pitch_the_tool_has():
    prog, d = planned("settings { pitch -90 deg }\nmove to (200, 0, 60) pitch -45 deg\nup 30 mm\ndown 10 mm\n"
                      "up 5 mm pitch -60 deg\n")
    _, pitch = prog.robot.fk(d.samples.q)
    ends = [np.flatnonzero(d.samples.segment == i)[-1] for i in range(len(d.plan.segments))]
    assert np.allclose(pitch[ends[:3]], -45.0, atol=1e-6)  # the move, then up and down at its pitch
    assert pitch[ends[3]] == pytest.approx(-60.0, abs=1e-6)  # unless the command says otherwise


def test_a_stacks_in_t_is_the_whole_stack():
    head = "cube size 25 mm\nspot A at (150, -100)\nspot B at (225, 0)\nplace 3 cubes at A\n"
    _, d = planned(head + "stack A onto B in 45 s\n")
    assert d.samples.t_s[-1] == pytest.approx(45.0, abs=0.011)
    _, slow = planned(head + "stack A onto B at 20 mm/s\n")
    _, plain = planned(head + "stack A onto B\n")
    assert slow.samples.t_s[-1] > plain.samples.t_s[-1] + 1.0


def test_settings_in_a_task_stay_in_force_after_its_call():
    prog, d = planned("task slow() {\n  settings { speed 10 mm/s }\n  line (200, 0, 100) -> (200, 40, 100)\n}\n"
                      "settings { pitch -60 deg }\nmove to (200, 0, 100)\nslow()\n"
                      "line (200, 40, 100) -> (200, 0, 100)\n")
    inside, after = d.plan.segments[-2].duration_s, d.plan.segments[-1].duration_s
    assert inside == pytest.approx(after) and inside > 40 / 10  # both at 10 mm/s (a quintic's peak is 1.875x)


def test_a_flip_in_place_takes_the_options_a_cube_move_takes():
    head = "cube size 25 mm\nspot A at (150, -100)\nplace cube at A\n"
    _, plain = planned(head + "flip cube at A by 90 deg\n")
    _, timed = planned(head + "flip cube at A by 90 deg in 20 s\n")
    _, slow = planned(head + "flip cube at A by 90 deg at 20 mm/s\n")
    assert plain.samples.t_s[-1] > 25.0 and timed.samples.t_s[-1] == pytest.approx(20.0, abs=0.011)
    assert slow.samples.t_s[-1] > plain.samples.t_s[-1] + 1.0


def test_move_by_keeps_the_pitch_the_tool_has_like_up_and_down():
    # at the settings' -90° the second target is out of reach; at the tool's own 0° it is not
    prog, d = planned("settings { pitch -90 deg }\nmove to (250, 0, 150) pitch 0 deg\nmove by (0, 20, 0)\n"
                      "move by (0, -20, -20) straight\nmove by (0, 0, 10) pitch -30 deg\n")
    tool, pitch = prog.robot.fk(d.samples.q)
    ends = [np.flatnonzero(d.samples.segment == i)[-1] for i in range(len(d.plan.segments))]
    assert np.allclose(pitch[ends[:3]], 0.0, atol=1e-6)
    assert np.allclose(tool[ends[1]], (250, 20, 150), atol=1e-6)  # where the tool was, plus the delta
    assert pitch[ends[3]] == pytest.approx(-30.0, abs=1e-6)  # unless the command says otherwise


def test_a_flip_short_of_a_quarter_turn_is_let_go_above_its_tilted_edge():
    from armscript.interpreter.planning.planner.cubes import release_lift_mm

    assert release_lift_mm(25.0, -90.0, 0.0) == 0.0 and release_lift_mm(25.0, -90.0, -90.0) == 0.0
    # tilted 10°, the lowest edge of a 25 mm cube is 12.5 (cos 10° + sin 10°) below its centre
    assert release_lift_mm(25.0, -105.0, -25.0) == pytest.approx(12.5 * (math.cos(math.radians(10))
                                                                          + math.sin(math.radians(10)) - 1))
    prog, d = planned("cube size 25 mm\nspot A at (150, -100)\nspot C at (150, 100)\nplace cube at A\n"
                      "move cube A -> C flip toward\n")
    assert d.ok
    text = "\n".join(explain(prog))
    turn = re.search(r"A at (-?\d+)° -> [a-zC ]+ at (-?\d+)°", text)  # the first transfer, wherever it goes
    lift = release_lift_mm(25.0, float(turn.group(1)), float(turn.group(2)))
    place = next(s for s in d.plan.segments if s.label == "place")
    end = prog.robot.fk(place.q_end[None, :])[0][0]
    assert end[2] == pytest.approx(12.5 + lift, abs=1e-6)  # the cube's centre at release
    if lift > 0.05:
        assert "mm higher" in text


def _end_pitches(prog, d, label):
    return [float(prog.robot.fk(s.q_end[None, :])[1][0]) for s in d.plan.segments if s.label == label]


def test_pitch_auto_on_a_line_finds_one_pitch_for_all_of_it_or_varies_it():
    prog, d = planned("line (250, -80, 20) -> (250, 80, 20) pitch auto\n")
    assert d.ok  # -90° (the preference) does not reach the whole line; the pitch chosen does
    (end,) = _end_pitches(prog, d, "line")
    assert -88 < end < -10
    assert "reaches every point" in "\n".join(explain(prog))
    prog, d = planned("line (120, 0, 20) -> (360, 0, 120) pitch auto\n")
    assert d.ok  # near and low to far and high: no single pitch, so it blends between the ends
    _, start = prog.robot.fk(d.samples.q[np.flatnonzero(d.samples.segment == 1)[:1]])
    (end,) = _end_pitches(prog, d, "line")
    assert end - start[0] > 30
    assert "varies corner to corner" in "\n".join(explain(prog))


def test_pitch_auto_on_an_arc_is_honoured():
    prog, d = planned("arc center (300, 0, 40) radius 40 from 0 deg to 360 deg pitch auto\n")
    assert d.ok  # at -90° (what the arc used to get) it is out of reach
    pitches = prog.robot.fk(d.samples.q[np.flatnonzero(d.samples.segment == 1)])[1]
    assert np.ptp(pitches) < 1e-6 and -80 < pitches[0] < 0
    assert "pitch auto" in "\n".join(explain(prog))
    checked = check(parse(HEAD + "arc center (300, 0, 40) radius 40 from 0 deg to 360 deg pitch -90 deg\n",
                          "t.arm").program)
    assert not dry_run(checked.program).ok


def test_a_planner_warning_is_given_once_per_command_and_message_in_a_loop():
    """Two spots on the plate are two warnings; a loop turning it twice gives them once each."""
    _, d = planned("plate center (200, 0, 20) radius 80 knob height 30 mm\nspot A at (200, -40)\nspot B at (200, 40)\n"
                   "place 1 cube at A\nplace 1 cube at B\nrepeat 2 {\n  rotate_plate by 90 deg\n}\n")
    warned = sorted(x.message for x in d.diagnostics if x.code == "W0011")
    assert warned == ["cubes on spot `A` turn with the plate", "cubes on spot `B` turn with the plate"]


def test_a_stroke_out_of_reach_in_a_task_is_reported_at_the_stroke_and_its_call():
    from pathlib import Path

    path = Path(__file__).parent / "programs" / "invalid" / "E0401_stroke_out_of_reach_in_a_task.arm"
    checked = check(parse(path.read_text(), str(path)).program)
    errors = [d for d in dry_run(checked.program).diagnostics if d.severity == "error"]
    assert [(d.code, d.span.line) for d in errors] == [("E0401", 6)]  # the stroke, not `draw on paper {`
    assert any("called at" in n and ":12:" in n for n in errors[0].notes)


def test_repeat_zero_is_checked_for_names_and_units_and_changes_nothing():
    # its cube moves would empty A; its stroke would be drawn; its settings would apply: none is kept
    text = (HEAD + "spot A at (150, -100)\nspot B at (225, 0)\nplace cube at A\npen holder at (60, -160, 45)\n"
            "paper at z 15 mm\nrepeat 0 {\n  move cube A -> B\n  move cube A -> B\n  settings { speed 5 mm/s }\n}\n"
            "move cube A -> B\npick pen\ndraw on paper {\n  repeat 0 { line (180, 0) -> (200, 0) }\n"
            "  line (180, 10) -> (200, 10)\n}\nreturn pen\n")
    checked = check(parse(text, "t.arm").program)
    assert [d.code for d in checked.diagnostics] == ["W0017", "W0017"] and checked.ok
    draws = [op for op in checked.program.ops if type(op).__name__ == "DrawOp"]
    assert len(draws) == 1 and len(draws[0].strokes) == 1
    moves = [op for op in checked.program.ops if type(op).__name__ == "MoveCubeOp"]
    assert len(moves) == 1  # the cube on A was still there for the move after the repeat


def test_the_arm_into_the_paper_after_drawing_names_the_pens_lift_not_the_clearance():
    from pathlib import Path

    path = Path(__file__).parent / "programs" / "invalid" / "E0408_pen_lift_too_low.arm"
    checked = check(parse(path.read_text(), str(path)).program)
    hits = [d for d in dry_run(checked.program).diagnostics if d.code == "E0408"]
    assert sorted(h.span.line for h in hits) == [9, 12]  # the way to the first stroke, and the way back to the holder
    for hit in hits:
        assert "the paper" in hit.message and "`pen lift`" in hit.help and "`clearance`" not in hit.help


def test_explain_tells_apart_the_cube_moves_of_a_stack_and_the_calls_of_a_task():
    # the same source line planned several times: --explain says which time each block is
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot A at (150, -100)\nspot B at (225, 0)\n'
           'place 2 cubes at A\nsettings { pitch -60 deg }\ntask go(p) {\n  move to p\n}\n'
           'stack A onto B\ngo((200, 0, 120))\ngo((180, 40, 120))\n')
    checked = check(parse(src, "t.arm").program)
    assert checked.ok, checked.diagnostics
    heads = [line.split("   [")[0] for line in explain(checked.program) if " | " in line]
    assert heads == ["  10 | stack A onto B (cube 1 of 2)", "  10 | stack A onto B (cube 2 of 2)",
                     "   8 | move to p (called at line 11)", "   8 | move to p (called at line 12)"]


@pytest.mark.parametrize("pitch, code", [("", "E0401"), (" pitch -30 deg", "E0407")])
def test_a_straight_path_over_the_base_axis_is_told_so_not_given_a_pitch_that_cannot_help(pitch, code):
    # from (100, 0) to (-150, 0) straight: at the axis the base must turn half a turn at once; the
    # E0401 help gave a pitch, which then failed as E0407
    src = (f'robot "openmanipulator-x"\nsettings {{ pitch auto }}\nmove to (100, 0, 250){pitch}\n'
           f"move to (-150, 0, 50) straight{pitch}\n")
    checked = check(parse(src, "t.arm").program)
    errors = [d for d in dry_run(checked.program).diagnostics if d.is_error]
    assert errors and errors[0].code == code and errors[0].span.line == 4
    assert "right over the base's axis" in errors[0].help and "set `pitch`" not in errors[0].help


def test_a_knob_circle_out_of_reach_on_the_robots_side_says_further_not_nearer():
    src = 'robot "openmanipulator-x"\nplate center (60, 0, 30) radius 70 knob height 25\nrotate_plate by 90 deg\n'
    checked = check(parse(src, "t.arm").program)
    knob = [d for d in dry_run(checked.program).diagnostics if d.code == "E0401"]
    assert knob and "further from the robot" in knob[0].help


def test_a_stack_squeezed_into_too_little_time_gets_one_error_and_a_time_that_works_near_the_least():
    # every cube move of the stack was judged with the others' errors (they share its span), so
    # each tried time failed and the help said `in 259.8 s`; `in 20 s` does
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot A at (150, -100)\nspot B at (225, 0)\n'
           'place 3 cubes at A\nstack A onto B in {} s\n')

    def errors(t):
        checked = check(parse(src.format(t), "t.arm").program)
        return [d for d in dry_run(checked.program).diagnostics if d.is_error]

    found = errors(3.9)
    assert len(found) == 1 and found[0].code in ("E0405", "E0406"), found  # one statement, one error
    told = float(re.search(r"`in ([\d.]+) s` or more", found[0].help).group(1))
    assert not errors(told) and told < 2 * 20.0
    found = errors(3)
    assert len(found) == 1 and found[0].code == "E0314" and "the whole stack" in found[0].label
    assert "at least 3.9 s" in found[0].help  # the stack's, not one share's 1.3 s
    assert all(d.code != "E0314" for d in errors(3.9))


def test_a_cube_spot_right_behind_the_robot_is_told_so_not_sent_200_mm_out():
    # (-200, 0) is 200 mm out, where the usual help sends it: the base's range is what it misses
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot A at (200, -100)\nspot B at (-200, {})\n'
           'place cube at A\nmove cube A -> B\n')
    checked = check(parse(src.format(0), "t.arm").program)
    (d,) = [d for d in dry_run(checked.program).diagnostics if d.is_error]
    assert d.code == "E0402" and "`B` is behind the robot" in d.help and "200-260 mm" not in d.help
    checked = check(parse(src.format(8), "t.arm").program)
    assert dry_run(checked.program).ok  # a little to one side


def test_a_command_failing_in_a_repeat_is_one_error_that_names_the_repetition():
    src = ('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 80)\nrepeat 10 {\n'
           '  move by (20, 0, 0)\n}\n')
    checked = check(parse(src, "t.arm").program)
    errors = [d for d in dry_run(checked.program).diagnostics if d.is_error]
    assert len(errors) == 1 and errors[0].code == "E0401"  # not one per later repetition
    assert "in repetition 5 of 10 of the repeat at line 4" in errors[0].notes  # (200 + 5 × 20) mm is too far
    heads = [line.split("   [")[0] for line in explain(checked.program) if " | " in line]
    assert "   5 | move by (20, 0, 0) (repetition 4 of 10)" in heads


def test_the_dry_runs_own_errors_in_a_repeat_name_the_repetition_too():
    src = ('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nrepeat 5 {\n'
           '  move to (200, -80, 80) in 0.1 s\n  move to (200, 80, 80) in 0.1 s\n}\n')
    checked = check(parse(src, "t.arm").program)
    errors = [d for d in dry_run(checked.program).diagnostics if d.is_error]
    assert [d.span.line for d in errors] == [4, 5]  # one per statement, not per run
    assert all("in repetition 1 of 5 of the repeat at line 3" in d.notes for d in errors)


def test_a_flip_s_detour_keeps_away_from_the_pen_holder():
    # with the spots near the robot's x axis taken, the detour point fell beside the pen holder
    # and the fingers backing out of the flipped cube went into it (E0408)
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot a at (150, -100)\nspot b at (225, 0)\n'
           'spot c at (150, 100)\nplace 2 cubes at a\npen holder at (60, -160, 45)\nflip cube at a by 180 deg\n'
           'move cube a -> b\nmove cube a -> c\n')
    checked = check(parse(src, "t.arm").program)
    dry = dry_run(checked.program)
    assert dry.ok, [d.message for d in dry.diagnostics if d.is_error]
    via = re.search(r"detour via \((-?\d+), (-?\d+), \d+\)", " ".join(dry.plan.explain[0]))
    assert via and math.dist((float(via[1]), float(via[2])), (60, -160)) > 2.5 * 25 + 30


def test_a_line_corner_reached_in_a_sliver_of_pitch_is_planned_or_refused_not_a_crash():
    # elbow down reaches (241, 19, 163) only at -54.9°…-54.4°, no whole degree: the corner's pitch
    # was None and planning the line raised a TypeError; now it takes -54.4° and the line is
    # judged like any other
    src = ('robot "openmanipulator-x"\nsettings { pitch auto }\n'
           "line (241, 19, 163) -> (258, -146, 27) elbow down\n")
    checked = check(parse(src, "t.arm").program)
    d = dry_run(checked.program)
    assert [x.code for x in d.diagnostics if x.is_error] == ["E0401"], d.diagnostics
    assert any(x.message == "the line is out of reach" for x in d.diagnostics), d.diagnostics


@pytest.mark.parametrize("speed", [50, 120])
def test_a_cube_moves_own_straight_parts_are_timed_for_the_joints_acceleration(speed):
    """Placing the second 20 mm cube on B, the arm is folded low and far: the retreat's 6 mm
    upward, timed by the tool's speed and budget (0.24 s), turned the elbow at 1,691°/s² (limit
    1,500) at any speed, an E0406 the user could only answer with an `in` for the whole command.
    The planner times its own motions: the retreat takes 0.29 s, and `--explain` says so."""
    src = ("cube size 20 mm\nspot A at (150, -120)\nspot B at (230, 0)\nplace 2 cubes at A\n"
           f"settings {{ clearance 20 mm; speed {speed} mm/s }}\nmove cube A -> B\nmove cube A -> B\n")
    program, d = planned(src)
    assert [x.code for x in d.diagnostics if x.is_error] == []
    told = [line for line in explain(program) if "`retreat` timed for the joints' speed and acceleration" in line]
    assert told and re.search(r"timed for the joints' speed and acceleration: 0\.\d+ s, not 0\.\d+ s", told[0])


@pytest.mark.parametrize("option, ok", [("", True), (" at 300 mm/s", True), (" in 0.2 s", False)])
def test_a_straight_move_at_a_speed_is_timed_for_the_joints_but_one_in_a_time_keeps_it(option, ok):
    """A speed is the most the tool goes at: a lift from low and far, where the elbow turns fast
    for each mm, is slowed for it. `in T` is the time asked for: too short, it stays E0406, with
    the time that works."""
    program, d = planned(f"move to (230, 0, 30) pitch -90 deg\nup 25 mm{option}\n")
    errors = [x for x in d.diagnostics if x.is_error]
    if ok:
        assert errors == []
    else:
        assert [x.code for x in errors] == ["E0406"] and "`in 0." in errors[0].help
    lines = " ".join(explain(program))
    assert ("timed for the joints' speed and acceleration" in lines) == (option == " at 300 mm/s")


def test_a_joint_move_at_a_tool_speed_that_turns_the_joints_far_about_one_point_is_timed_for_the_joints():
    """`move to P at 50 mm/s` is a joint move timed by the tool's straight distance: 2 mm here,
    while the wrist turns 90° (the pitch from -90° to 0°). It was 0.1 s, 3,289°/s on the wrist
    (E0405); now never faster than the joints' own speed and acceleration, and `--explain` says so."""
    program, d = planned("move to (200, 0, 60) pitch -90 deg\nmove to (200, 0, 62) pitch 0 deg at 50 mm/s\n")
    assert [x.code for x in d.diagnostics if x.is_error] == []
    lines = " ".join(explain(program))
    assert re.search(r"`joint move` timed for the joints' speed and acceleration: \d+\.\d+ s, not 0\.10 s", lines)
    wrist = np.degrees(np.abs(np.diff(d.samples.q[:, 3])) / np.diff(d.samples.t_s)).max()
    assert wrist <= math.degrees(load_robot().profile.limits.max_speed_rad_s)
