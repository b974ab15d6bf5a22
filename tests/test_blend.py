"""Blended corners (`blend R`): the tool keeps moving through the corners of a line, the path stays
within R of each corner, the speed is limited through it, R shrinks on short legs and says so,
and the dry run checks the blended samples like every other."""

import re

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from armscript.interpreter.language.checker import check
from armscript.interpreter.language.parser import parse
from armscript.interpreter.planning.dryrun import dry_run, explain
from armscript.interpreter.planning.planner.blend import blended_path

PERIOD = 0.01
ACCEL = 2500.0


def polyline_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance (N,) of each point to the polyline (K, 3)."""
    best = np.full(len(points), np.inf)
    for a, b in zip(poly[:-1], poly[1:]):
        ab = b - a
        t = np.clip(((points - a) @ ab) / max(ab @ ab, 1e-12), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a + t[:, None] * ab), axis=1))
    return best


def sampled(b):
    s = np.linspace(0.0, 1.0, int(round(b.duration_s / PERIOD)) + 1)
    return b.path(s)


def path_speed(b, steps: int = 16) -> np.ndarray:
    """The tool's mean speed (mm/s) along the blended path ``b`` in each period: the length of the
    way it goes, measured ``steps`` times a period."""
    n = int(round(b.duration_s / PERIOD))
    p = b.path(np.linspace(0.0, 1.0, n * steps + 1))
    return np.linalg.norm(np.diff(p, axis=0), axis=1).reshape(n, steps).sum(axis=1) / PERIOD


polylines = st.lists(st.tuples(*[st.floats(-80, 80, allow_nan=False)] * 2), min_size=3, max_size=7).map(
    lambda pts: np.array([[x, y, 0.0] for x, y in pts]))


@settings(max_examples=60, deadline=None)
@given(polylines, st.floats(0.2, 10.0), st.floats(5.0, 80.0))
def test_a_blended_path_stays_within_r_of_the_corners_and_within_its_limits(poly, blend, speed):
    legs = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    if (legs < 1.0).any():
        return  # a repeated point: nothing to blend there
    b = blended_path(poly, blend, speed, ACCEL, PERIOD)
    p = sampled(b)
    assert np.allclose(p[0], poly[0]) and np.allclose(p[-1], poly[-1])
    # every point is on a leg, or within the blend of a corner
    off = polyline_distance(p, poly)
    near_corner = np.min(np.linalg.norm(p[:, None, :] - poly[None, 1:-1, :], axis=2), axis=1)
    assert np.all((off < 1e-6) | (near_corner <= blend + 1e-6))
    v = path_speed(b)
    assert v.max() <= speed * 1.01 + 1e-6  # never faster than the line's speed
    # the speed along the path changes by at most the acceleration (period to period, with a
    # little for the grid; where a corner is not blended the tool turns on the spot). Along the
    # path, not by the chords between the periods' points: a chord across a hairpin corner is far
    # shorter than the way the tool goes round it
    if all(c.used_mm > 0 for c in b.corners):
        assert np.abs(np.diff(v)).max() / PERIOD <= ACCEL * 1.1 + speed / PERIOD * 0.02
    for c, vc in zip(b.corners, b.corner_speed_mm_s):
        assert c.used_mm <= min(blend, c.asked_mm) + 1e-9
        if c.used_mm > 0:
            assert vc > 0  # the tool keeps moving through a blended corner
            assert vc <= np.sqrt(ACCEL * c.radius_mm) * 1.001 + 1e-9  # v^2 / rho within the acceleration
            assert vc <= speed + 1e-9


def test_a_short_leg_shrinks_the_blend():
    poly = np.array([[0, 0, 0], [40, 0, 0], [40, 2, 0], [80, 2, 0]], dtype=float)
    b = blended_path(poly, 3.0, 30.0, ACCEL, PERIOD)
    assert [round(c.used_mm, 6) for c in b.corners] == [1.0, 1.0]  # half the 2 mm leg each


def program(strokes: str, settings_block: str = "") -> str:
    return ('robot "openmanipulator-x"\npen holder at (60, -160, 45)\npaper at z 15 mm\n'
            f"settings {{\n  speed 30 mm/s\n{settings_block}}}\npick pen\ndraw on paper {{\n{strokes}}}\nreturn pen\n")


def dry(src: str):
    checked = check(parse(src, "t.arm").program)
    assert checked.ok, checked.diagnostics
    return checked, dry_run(checked.program)


SQUARE = "  line (170, -30) -> (230, -30) -> (230, 30) -> (170, 30)\n"
CORNERS = np.array([[230, -30, 15], [230, 30, 15]], dtype=float)


def tool_and_speed(checked, d, label: str = "line", rows_too: bool = False):
    """The sampled tool (N, 3) mm and its speed (N-1,) mm/s over the samples of the segments with
    ``label`` (and, with ``rows_too``, the sample rows)."""
    segs = [i for i, s in enumerate(d.plan.segments) if s.label == label]
    rows = np.flatnonzero(np.isin(d.samples.segment, segs))
    tool = checked.program.robot.fk(d.samples.q[rows])[0]
    v = np.linalg.norm(np.diff(tool, axis=0), axis=1) / np.diff(d.samples.t_s[rows])
    return (tool, v, rows) if rows_too else (tool, v)


def test_a_pen_stroke_keeps_moving_through_its_corners_by_default():
    checked, d = dry(program(SQUARE))
    assert d.ok, d.diagnostics
    tool, v = tool_and_speed(checked, d)
    near = np.min(np.linalg.norm(tool[1:, None, :] - CORNERS[None], axis=2), axis=1) < 3.0
    assert v[near].min() > 20.0  # at 30 mm/s, the 2 mm default blend takes the corners at speed
    assert polyline_distance(tool, np.array([[170, -30, 15], [230, -30, 15], [230, 30, 15], [170, 30, 15]])).max() < 2.0
    assert any("corners blended 2 mm" in line for line in explain(checked.program))


def test_blend_0_stops_at_every_corner_and_a_larger_blend_cuts_further_in():
    checked0, d0 = dry(program(SQUARE.rstrip("\n") + " blend 0\n"))
    tool0, v0 = tool_and_speed(checked0, d0)
    near0 = np.min(np.linalg.norm(tool0[1:, None, :] - CORNERS[None], axis=2), axis=1) < 1.0
    assert v0[near0].min() < 3.0  # it stops there
    assert np.min(np.linalg.norm(tool0[:, None, :] - CORNERS[None], axis=2), axis=0).max() < 0.05  # through the corner
    checked5, d5 = dry(program(SQUARE.rstrip("\n") + " blend 5 mm\n"))
    tool5, _ = tool_and_speed(checked5, d5)
    closest = np.min(np.linalg.norm(tool5[:, None, :] - CORNERS[None], axis=2), axis=0)
    assert np.all(closest <= 5.0) and np.all(closest > 1.0)  # within R, but round (5 (sqrt 2 - 1) = 2.1 mm)
    # and blending saves time: no stop at each corner
    assert d5.samples.t_s[-1] < d0.samples.t_s[-1]


def test_the_setting_sets_every_lines_blend_and_explain_says_where_it_shrinks():
    src = program("  line (170, -30) -> (230, -30) -> (230, -28) -> (170, -28)\n", "  blend 4 mm\n")
    checked, d = dry(src)
    lines = explain(checked.program)
    assert any("corner 2 only 1 mm (a short leg)" in line and "corner 3 only 1 mm" in line for line in lines), lines


def test_blend_belongs_to_lines_only():
    for src, code in [('robot "openmanipulator-x"\narc center (200, 0, 120) radius 30 from 0 deg to 90 deg blend 3 mm\n',
                       "E0215"),
                      ('robot "openmanipulator-x"\nline (200, 0, 100) -> (220, 0, 100) -> (220, 20, 100) blend -1 mm\n',
                       "E0207")]:
        result = check(parse(src, "t.arm").program)
        assert [d.code for d in result.diagnostics if d.is_error] == [code]


def test_a_blended_line_is_checked_like_any_other():
    far = "  line (170, -30) -> (330, -30) -> (330, 30)\n"  # the far corner is out of reach
    checked = check(parse(program(far), "t.arm").program)
    d = dry_run(checked.program)
    assert any(x.code == "E0401" for x in d.diagnostics), d.diagnostics


STAR = "line (240, 0, 80) -> (168, 24, 80) -> (212, -38, 80) -> (212, 38, 80) -> (168, -24, 80) -> close blend 3 mm\n"


@pytest.mark.parametrize("pitch", ["-60 deg", "auto"])
def test_a_blended_line_is_timed_within_the_joints_acceleration(pitch):
    # a star whose first leg folds the arm: the tool's acceleration budget (joint acceleration times
    # a 120 mm lever) made joint 3 start at 1580°/s² (2640°/s² with `pitch auto`, whose pitch also
    # turned at full rate from a standstill); the planner now times it for the joints
    src = f'robot "openmanipulator-x"\nsettings {{ pitch {pitch} }}\nmove to (240, 0, 80)\n{STAR}'
    checked = check(parse(src, "t.arm").program)
    d = dry_run(checked.program)
    assert d.ok, d.diagnostics
    s = d.samples
    rows = np.flatnonzero(s.segment == len(d.plan.segments) - 1)
    q = s.q[rows[0] - 1:rows[-1] + 1]
    acc = np.diff(q, 2, axis=0) / PERIOD ** 2
    limit = checked.program.robot.profile.limits.max_acceleration_rad_s2
    assert np.abs(acc).max() <= limit
    # the pitch starts with the tool, at rest: its first step is no larger than its later ones
    _, pitch_deg = checked.program.robot.fk(q)
    steps = np.abs(np.diff(pitch_deg))
    assert steps[0] <= steps.max() / 4 + 1e-9


def test_a_blended_stroke_slows_where_the_joints_need_it_and_explain_says_so():
    # a square on paper whose far corner is near the reach: at 50 mm/s the elbow turned through
    # the 2 mm fillet at 1,525°/s² (limit 1,500), whatever the start and stop; the tool now slows there
    src = ('robot "openmanipulator-x"\npen holder at (60, -160, 45)\npaper at z 15 mm\npick pen\n'
           "draw on paper {\n  line (120, -100) -> (280, -100) -> (280, 100) -> (120, 100) -> close\n}\n"
           "return pen\n")
    checked = check(parse(src, "t.arm").program)
    d = dry_run(checked.program)
    assert d.ok, d.diagnostics
    text = "\n".join(explain(checked.program))
    slowed = re.search(r"slowed to (\d+) mm/s where they need it", text)
    assert slowed and 20 <= int(slowed.group(1)) < 50, text
    limit = checked.program.robot.profile.limits.max_acceleration_rad_s2
    stroke = [k for k, seg in enumerate(d.plan.segments) if seg.label == "line"]
    rows = np.flatnonzero(np.isin(d.samples.segment, stroke))
    q = d.samples.q[rows[0] - 1:rows[-1] + 2]
    assert np.abs(np.diff(q, 2, axis=0) / PERIOD ** 2).max() <= limit


@pytest.mark.parametrize("blend", ["", " blend 3 mm"])
def test_a_line_in_the_air_blends_only_when_asked(blend):
    src = ('robot "openmanipulator-x"\nsettings { pitch -30 deg }\nmove to (180, -30, 120)\n'
           f"line (180, -30, 120) -> (240, -30, 120) -> (240, 30, 120){blend}\n")
    checked = check(parse(src, "t.arm").program)
    d = dry_run(checked.program)
    assert d.ok, d.diagnostics
    tool, v = tool_and_speed(checked, d)
    corner = np.array([[240, -30, 120]], dtype=float)
    near = np.linalg.norm(tool[1:] - corner, axis=1) < 1.0
    if blend:
        assert not near.any() or v[near].min() > 10.0
    else:
        assert v[near].min() < 3.0


JOINED = ("  line (170, -30) -> (230, -30)\n"
          "  line (230, -30) -> (230, 30)\n"
          "  line (230, 30) -> (170, 30)\n")


def test_joined_lines_run_on_through_the_corner_where_they_meet():
    checked, d = dry(program(JOINED))
    assert d.ok, d.diagnostics
    segs = [s for s in d.plan.segments if s.label == "line"]
    assert [s.span.line for s in segs] == [9, 10, 11]  # one segment per line, each at its own line
    tool, v = tool_and_speed(checked, d)
    near = np.min(np.linalg.norm(tool[1:, None, :] - CORNERS[None], axis=2), axis=1) < 3.0
    assert v[near].min() > 20.0  # through both corners where the lines meet, at speed
    # the segments meet exactly: no step in the tool's path between them
    assert np.linalg.norm(np.diff(tool, axis=0), axis=1).max() < 30.0 * 0.01 * 1.05
    assert any("through 3 joined lines" in line for line in explain(checked.program))
    # drawn apart (`blend 0` on the middle line), the tool stops where they meet
    checked0, d0 = dry(program(JOINED.replace("(230, 30)\n", "(230, 30) blend 0\n", 1)))
    _, v0 = tool_and_speed(checked0, d0)
    assert v0.min() < 3.0 and d0.samples.t_s[-1] > d.samples.t_s[-1]


def test_a_joined_line_out_of_reach_is_reported_at_its_own_line():
    far = "  line (170, -30) -> (230, -30)\n  line (230, -30) -> (330, -30)\n"
    checked = check(parse(program(far), "t.arm").program)
    d = dry_run(checked.program)
    errors = [x for x in d.diagnostics if x.is_error]
    assert errors and errors[0].code == "E0401" and errors[0].span.line == 10


D_SHAPE = ("  line (200, -20) -> (200, 20)\n"
           "  arc center (200, 0) radius 20 from 90 deg to -90 deg\n"
           "  line (200, -20) -> (180, -20)\n")


def test_a_line_runs_on_into_an_arc_and_out_of_it():
    checked, d = dry(program(D_SHAPE))
    assert d.ok, d.diagnostics
    segs = [(i, s) for i, s in enumerate(d.plan.segments) if s.label == "line"]
    assert [s.span.line for _, s in segs] == [9, 10, 11]  # one segment per stroke, at its own line
    tool, v, rows = tool_and_speed(checked, d, rows_too=True)
    joins = np.array([[200, 20, 15], [200, -20, 15]], dtype=float)  # (200, -20) is also where it starts
    near = np.min(np.linalg.norm(tool[1:, None, :] - joins[None], axis=2), axis=1) < 3.0
    inside = (np.arange(len(v)) > len(v) * 0.1) & (np.arange(len(v)) < len(v) * 0.9)
    assert v[near & inside].min() > 20.0  # no stop where the line meets the arc, nor where the arc meets the line
    # the arc is drawn as the arc: its samples stay on the circle (its base-play push is 3 % of 20 mm)
    arc_rows = np.flatnonzero(d.samples.segment[rows] == segs[1][0])
    r = np.hypot(tool[arc_rows, 0] - 200, tool[arc_rows, 1])
    mid = np.abs(np.arctan2(tool[arc_rows, 1], tool[arc_rows, 0] - 200)) < np.radians(60)
    assert np.abs(r[mid] - 20).max() < 0.7
    assert any("through 3 joined strokes" in line for line in explain(checked.program))


MOVES = ('robot "openmanipulator-x"\nsettings {\n  pitch -60 deg\n  speed 40 mm/s\n}\n'
         "move to (180, -40, 80)\n"
         "move to (240, -40, 80) straight blend 10 mm\n"
         "move to (240, 40, 80) straight blend 10 mm\n"
         "move to (180, 40, 80) straight\n"
         "home\n")
WAYPOINTS = np.array([[240, -40, 80], [240, 40, 80]], dtype=float)


def test_straight_moves_blend_into_each_other():
    checked = check(parse(MOVES, "m.arm").program)
    d = dry_run(checked.program)
    assert d.ok, d.diagnostics
    segs = [(i, s) for i, s in enumerate(d.plan.segments) if s.label == "straight move"]
    assert [s.span.line for _, s in segs] == [7, 8, 9]  # one segment per move, at its own line
    assert [s.settle for _, s in segs] == [False, False, True]  # it stops (and settles) at the end only
    tool, v = tool_and_speed(checked, d, "straight move")
    closest = np.min(np.linalg.norm(tool[:, None, :] - WAYPOINTS[None], axis=2), axis=0)
    assert np.all(closest <= 10.0) and np.all(closest > 2.0)  # within the blend of each waypoint, round
    near = np.min(np.linalg.norm(tool[1:, None, :] - WAYPOINTS[None], axis=2), axis=1) < 8.0
    assert v[near].min() > 30.0  # through the waypoints at speed
    lines = explain(checked.program)
    assert any("blended 10 mm into the next at 40 mm/s" in line for line in lines), lines
    # without the blends, the same moves stop at each waypoint and take longer
    plain = dry_run(check(parse(MOVES.replace(" blend 10 mm", ""), "m.arm").program).program)
    assert plain.samples.t_s[-1] > d.samples.t_s[-1]


def test_a_blended_move_that_cannot_be_reached_is_reported_at_its_own_line():
    far = MOVES.replace("move to (240, 40, 80) straight blend 10 mm", "move to (420, 40, 80) straight blend 10 mm")
    d = dry_run(check(parse(far, "m.arm").program).program)
    errors = [x for x in d.diagnostics if x.is_error]
    assert errors and errors[0].code == "E0401" and errors[0].span.line == 8


def test_blended_moves_run_on_the_emulated_arm():
    from conftest import run_on_emulator

    report, chain, t = run_on_emulator(MOVES, speed=8)
    assert report.completed, report.stop_reason
    assert report.max_deviation_mm < 5.0


def test_explain_names_a_stop_and_a_short_leg_by_the_program_s_points_not_the_chain_s():
    # a full turn that ends where the next arc sets off back along it (a stop), and a line whose
    # second leg is 0.5 mm (its corners shrink): --explain names them as the program wrote them
    strokes = ("  arc center (200, 0) radius 10 from 0 deg to 360 deg\n"
               "  arc center (200, 0) radius 10 from 0 deg to -90 deg\n"
               "  line (200, -10) -> (180, -10) -> (180, -10.5) -> (170, -10.5)\n")
    checked, d = dry(program(strokes))
    assert d.ok, d.diagnostics
    note = next(line for line in explain(checked.program) if "joined strokes" in line)
    assert "stops at the end of the arc on line 9 (it turns 180°)" in note
    assert "point 3 of the line on line 11 only 0.25 mm (a short leg)" in note
    assert not re.search(r"point \d{2,}", note)  # no sample or chain index


def test_a_point_on_a_straight_stretch_is_no_corner_and_no_stop():
    # a corner that does not turn was made a stop: the tool halted mid-line, and --explain called
    # it "turns back on itself"
    pts = np.array([[150.0, -40, 80], [150.0, 0, 80], [150.0, 40, 80], [190.0, 40, 80]])
    b = blended_path(pts, 2.0, 40.0, 2000.0, 0.01)
    assert b.corners[0].turn_deg < 1e-3 and b.corner_speed_mm_s[0] == pytest.approx(40.0, rel=0.01)
    s = np.linspace(0, 1, 2001)
    p = b.path(s)
    v = np.linalg.norm(np.diff(p, axis=0), axis=1) / (np.diff(s) * b.duration_s)
    middle = np.argmin(np.linalg.norm(p - pts[1], axis=1))
    assert v[middle - 5:middle + 5].min() > 35.0
    assert b.corner_speed_mm_s[1] > 0  # the real corner is blended, not stopped at
