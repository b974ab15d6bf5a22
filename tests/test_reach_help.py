"""E0401's help is tried before it is said: the pitch and elbow it names reach every point of
the motion, and the distance it names brings a point out of every pitch's reach into it."""

import math
import re

import numpy as np
import pytest

from armscript.interpreter.language.checker import check
from armscript.interpreter.language.parser import parse
from armscript.interpreter.planning.dryrun import dry_run
from armscript.interpreter.planning.reach_help import move_into_reach_words
from armscript.robot import load_robot

ROBOT = load_robot()
HEAD = 'robot "openmanipulator-x"\n'


def errors(body):
    checked = check(parse(HEAD + body, "r.arm").program)
    assert checked.ok, checked.diagnostics
    return [d for d in dry_run(checked.program).diagnostics if d.is_error]


@pytest.mark.parametrize("command", [
    "line (173, 149, 155) -> (187, -157, 130) elbow down",  # only elbow up has one pitch for all of it
    "arc center (236, -154, 89) radius 48 from 0 deg to -333 deg elbow down",
    "line (275, -193, 109) -> (298, -44, 242) elbow down",
])
def test_a_line_or_arc_out_of_reach_is_told_the_elbow_and_pitch_that_reach_all_of_it(command):
    found = errors(command + "\n")
    assert found and found[0].code == "E0401"
    m = re.search(r"use `elbow (up|down)` and set `pitch` \(on the command or in `settings`\) to (-?\d+)°: it "
                  r"reaches every point of the (line|arc)", found[0].help)
    assert m, found[0].help  # before: the start's own pitches, which then failed along the line
    fixed = command.replace("elbow down", f"elbow {m.group(1)} pitch {m.group(2)} deg")
    assert [d.code for d in errors(fixed + "\n")] == []


def test_a_target_only_the_other_elbow_reaches_is_told_a_pitch_to_write_that_keeps_clear_and_it_cures():
    """No elbow-down pitch reaches the target; elbow up does from -84° to 17°. The help names the
    other elbow with one pitch, tried on the program (the middle of the interval, -34°, would put
    the gripper into the stack at a), so the editor's fix and `arm check --fix` can write it."""
    move = "move to (207, -120, 63) elbow down\n"
    (found,) = errors(SCENE + move)
    assert found.code == "E0401"
    m = re.search(r"^use `elbow (up)` and set `pitch` \(on the command or in `settings`\) to (-?\d+)°: it reaches "
                  r"there \(-84°…17° do\)", found.help)
    assert m, found.help  # before: "reachable with elbow up and pitch -84°…17°", to pick from
    assert [d.code for d in errors(SCENE + "move to (207, -120, 63) elbow up pitch -34 deg\n")] == ["E0408"]
    assert errors(SCENE + move.replace("elbow down", f"elbow up pitch {m.group(2)} deg")) == []


def test_with_no_one_pitch_for_a_line_the_help_says_so_and_where():
    found = errors("line (157, -138, 67) -> (260, -159, 288) pitch 17 deg\n")
    assert found and found[0].code == "E0401"
    assert found[0].help.startswith("no single pitch reaches every point of the line: at (")
    assert "split it there" in found[0].help


@pytest.mark.parametrize("point, way", [((400.0, 0.0, 100.0), "nearer"), ((300.0, 250.0, 60.0), "nearer"),
                                        ((0.0, -420.0, 250.0), "nearer")])
def test_a_point_no_pitch_reaches_is_told_how_far_to_move_and_that_far_reaches_it(point, way):
    words = move_into_reach_words(ROBOT, point)
    m = re.match(r"move it (\d+) mm (nearer|further from) the robot", words)
    assert m and m.group(2) == way, words
    step = float(m.group(1)) * (-1 if way == "nearer" else 1)
    p = np.asarray(point)
    r = np.hypot(p[0], p[1])

    def reached(d):
        q = np.array([p[0] * (r + d) / r, p[1] * (r + d) / r, p[2]])
        return any(ROBOT.pitch_intervals(q[None, :], e)[0] for e in ("up", "down"))

    assert not reached(0.0) and reached(step) and not reached(step - np.sign(step) * 5.0)


def test_a_move_target_no_pitch_reaches_names_the_distance():
    found = errors("move to (400, 0, 100)\n")
    assert found[0].code == "E0401"
    assert "no pitch and no elbow reaches it: move it 25 mm nearer the robot" in found[0].help


def test_a_named_pitch_keeps_room_inside_what_reaches():
    # on an interval's edge a joint meets its limit: the target is reached, and the path to it by a
    # hair not (found applying the help: "set `pitch` to 0°" of -105°…0° failed half way there)
    rng = np.random.default_rng(7)
    told = 0
    for x, y, z in rng.uniform((60, -300, 0), (320, 300, 320), size=(80, 3)).round():
        found = errors(f"move to ({x:g}, {y:g}, {z:g}) pitch -90 deg\n")
        m = found and re.search(r"to (-?\d+)°: it reaches there \((.*) do\)", found[0].help or "")
        if not m:
            continue
        pitch = float(m.group(1))
        for part in m.group(2).split(", "):
            lo, _, hi = part.replace("°", "").partition("…")
            lo, hi = float(lo), float(hi or lo)
            if lo <= pitch <= hi and hi - lo > 4:
                assert lo + 2 <= pitch <= hi - 2, (x, y, z, found[0].help)
                told += 1
    assert told >= 5


@pytest.mark.parametrize("command, words", [("move to (400, 0, 100) straight", "the move target"),
                                            ("move by (300, 0, 0) straight", "the `move by` target"),
                                            ("up 300 mm", "the `up` target")])
def test_a_straight_move_out_of_reach_names_its_target_as_a_joint_move_does(command, words):
    (found,) = errors(command + "\n")
    assert found.message == f"{words} is out of reach"  # was "straight move by is out of reach"


@pytest.mark.parametrize("command, words", [
    ("line (200, 0, 100) -> (250, 0, 100) -> (400, 0, 100)", "the line's point 3"),
    ("line (200, 0, 100) -> (400, 0, 100) -> (250, 0, 100)", "the line's point 2"),
    ("line (200, 0, 100) -> (250, 0, 100) -> (400, 0, 100) blend 5 mm", "the end of the line"),
])
def test_a_line_out_of_reach_names_the_point_it_cannot_reach(command, words):
    (found, *_) = errors("settings { pitch -60 deg }\nmove to (200, 0, 100)\n" + command + "\n")
    assert found.code == "E0401" and found.message == f"{words} is out of reach"  # was "line is out of reach"


def test_a_straight_move_is_told_its_own_pitch_from_the_pitch_it_starts_at():
    # a straight move turns the tool from the pitch the arm has (here home's) to its own: the help's
    # pitch is tried that way, not as one pitch held all the way (which the start does not have)
    src = "move to (260, 75, 283) straight elbow down pitch -1 deg\n"
    (found,) = errors(src)
    m = re.search(r"use `elbow (up|down)` and set `pitch` \(on the command or in `settings`\) to (-?\d+)°: from the "
                  r"(-?\d+)° the tool has at its start", found.help)
    assert m, found.help
    assert errors(src.replace("elbow down pitch -1 deg", f"elbow {m.group(1)} pitch {m.group(2)} deg")) == []


@pytest.mark.parametrize("holder", ["(0, -45, 45)", "(-40, -140, 60)", "(0, -60, 45)"])
def test_the_pen_pitch_a_pen_command_is_told_reaches_the_holder_and_every_drawing(holder):
    # one `pen pitch` takes the pen, draws and returns it: a help that reached only the point it
    # failed at (above the holder) sent the user to a pitch at which the holder itself, or the
    # drawing, was out of reach
    body = (f"pen holder at {holder}\npaper at z 0 mm\nsettings {{ pen pitch 0 deg }}\npick pen\n"
            "draw on paper {\n  line (180, -20) -> (220, -20)\n  arc center (200, 40) radius 20 from 0 deg to 180 deg\n}\n"
            "return pen\n")
    found = [d for d in errors(body) if d.code == "E0401"]
    assert found
    named = {re.search(r"set `pen pitch` \(in `settings`[^)]*\) to (-?\d+)°", d.help).group(1) for d in found}
    assert len(named) == 1, [d.help for d in found]  # the same pitch, whichever command is told
    fixed = body.replace("pen pitch 0 deg", f"pen pitch {named.pop()} deg")
    assert [d for d in errors(fixed) if d.code == "E0401"] == []


@pytest.mark.parametrize("statement, calls", [
    ("move to p", ["(330, 0, 60)", "(300, 100, 60)"]),
    ("move to p", ["(330, 0, 60)", "(200, 0, 60)", "(300, 100, 60)"]),  # a call that reaches takes part too
    ("line p -> p + (40, 0, 0) -> p + (40, 40, 0) -> close", ["(200, -20, 60)", "(240, 0, 40)"]),
    ("arc center p radius 20 from 0 deg to 360 deg", ["(180, 0, 60)", "(250, 50, 40)"]),
    # ends in reach, a point between them not (the dry run's samples, not the planner's ends)
    ("arc center p radius 50 from -90 deg to 90 deg", ["(200, 0, 60)", "(190, 40, 50)"]),
])
def test_a_tasks_statement_failing_in_several_calls_is_told_one_pitch_for_every_call(statement, calls):
    """The statement is written once: a pitch written on it is every call's. Each call's error
    names the same pitch, one that reaches every call's target or stroke, so following either
    error's help cures both (before, each was told its own target's nearest pitch, and following
    the second's left the first out of reach)."""
    body = "settings { pitch -90 deg }\ntask t(p) {\n  " + statement + "\n}\n" + "".join(f"t({c})\n" for c in calls)
    found = errors(body)
    assert found and {d.span.line for d in found} == {4}
    pitches = {re.search(r"to (-?\d+)°: it reaches .* in all \d calls of its task", d.help).group(1) for d in found}
    assert len(pitches) == 1, [d.help for d in found]
    fixed = body.replace(statement, f"{statement} pitch {pitches.pop()} deg")
    assert errors(fixed) == []


@pytest.mark.parametrize("body, words", [
    ("task t(p) {\n  move to p\n}\nt((370, 0, 20))\nt((10, 0, 315))\n",
     "in all 2 calls of its task (with elbow up): (370, 0, 20) mm -23°…4°, (10, 0, 315) mm 6°…108°; pass each call "
     "its own: a parameter of the task written as its pitch"),
    ("move to (268, 261, 55) pitch -15 deg\nrepeat 2 {\n  up 46 mm\n}\n",
     "in all 2 runs of its repeat (with elbow up): (268, 261, 101) mm -9°…17°, (268, 261, 147) mm no pitch; write "
     "the runs as commands of their own"),
])
def test_a_statement_whose_runs_share_no_pitch_is_told_what_each_needs_not_one_runs_pitch(body, words):
    """One pitch written on the statement is every run's: where none reaches every run's target,
    the help says what each needs, and names no pitch to write (each run's own, written, moved the
    error to the other run, and back: a fix that never ended)."""
    from armscript.interpreter.editor.help_edits import help_changes

    found = errors(body)
    assert found and all(d.help.startswith("no one pitch reaches the target") and words in d.help for d in found), \
        [d.help for d in found]
    assert all(help_changes(d.help) == [] for d in found)


@pytest.mark.parametrize("body, statement, runs", [
    # each run goes 30 mm higher than the last: the first run's own pitch leaves the third out of reach
    ("move to (270, 0, 60) pitch -70 deg\nrepeat 3 {\n  up 30 mm\n}\n", "up 30 mm", "3 runs of its repeat"),
    # the second call starts where the first would have ended, not where its failure left the arm
    ("settings { pitch -90 deg }\nmove to (220, 0, 40)\ntask t(d) {\n  move by d\n}\nt((60, 0, 0))\nt((0, 0, 140))\n",
     "move by d", "2 calls of its task"),
])
def test_a_relative_move_that_runs_more_than_once_is_told_one_pitch_for_every_run(body, statement, runs):
    """`up`, `down` and `move by` go from where the tool is: a run's target is where the runs before
    it would have left the tool. Every run's error names one pitch that reaches all their targets,
    and written on the statement it cures them all (before, the first run's own pitch, after which
    the later runs were out of reach)."""
    found = errors(body)
    assert found and all(f"in all {runs}" in d.help for d in found), [d.help for d in found]
    pitches = {re.search(r"to (-?\d+)°: it reaches the target", d.help).group(1) for d in found}
    assert len(pitches) == 1
    assert errors(body.replace(statement, f"{statement} pitch {pitches.pop()} deg")) == []


def test_a_pitch_on_the_very_edge_of_the_reach_is_not_told():
    """Straight up from home with the elbow down, the target is reached at single pitches only
    (-21.6° and 127°, intervals a hair wide): the help named 127°, which did not reach it. Such
    slivers are the edge of the reach; the help now names the other elbow's pitch, which does."""
    from armscript.robot.model import inner_intervals

    assert inner_intervals([(126.999, 127.001)], 2.0) == []
    assert inner_intervals([(10.0, 11.0), (126.999, 127.001)], 2.0) == [(10.25, 10.75)]  # the middle half
    (found,) = errors("settings { pitch 0 deg }\nup 115 mm elbow down\n")
    assert "127" not in found.help
    m = re.search(r"use `elbow (up|down)` and set a `pitch` on the `up` .* to (-?\d+)°", found.help)
    assert m, found.help
    assert errors(f"settings {{ pitch 0 deg }}\nup 115 mm elbow {m.group(1)} pitch {m.group(2)} deg\n") == []


SCENE = ("cube size 25 mm\nspot a at (150, -100)\nplace 3 cubes at a\npen holder at (60, -160, 45)\n"
         "paper at z 10 mm\n")


def test_a_pitch_that_reaches_but_folds_the_arm_into_itself_is_not_told_another_that_keeps_clear_is():
    """The line is reached from -94° to -38°; the pitch nearest its own (-30°), -40°, brings the
    upper arm into the gripper (E0409). The help is tried on the program and names one that
    reaches and keeps clear, and says why not the nearer one."""
    line = "line (122, -82, 117) -> (95, -83, 14) pitch {} deg\n"
    assert [d.code for d in errors(SCENE + "grip close\n" + line.format(-40))] == ["E0409"]  # the nearest: itself
    (found,) = errors(SCENE + "grip close\n" + line.format(-30))
    assert found.code == "E0401"
    m = re.search(r"set `pitch` \(on the command or in `settings`\) to (-?\d+)°: it reaches every point of the "
                  r"line and keeps clear of itself \(-94°…-38° reach; at -40° the arm would hit itself\)", found.help)
    assert m, found.help
    assert errors(SCENE + "grip close\n" + line.format(m.group(1))) == []


def test_where_every_pitch_that_reaches_hits_something_the_help_says_so():
    """A drawing beside a stack of three cubes: the pen pitch that reaches it, and every other
    tried, bring the gripper into the stack. The help names the pitch (it cures the reach) and
    says what the arm would hit there, and to move the one from the other."""
    body = (SCENE + "pick pen\ndraw on paper {\n  line (234, -125) -> (279, -140)\n"
            "  arc center (234, -125) radius 14 from 0 deg to 180 deg\n}\nreturn pen\n")
    (found,) = errors(body)
    assert found.code == "E0401"
    m = re.search(r"set `pen pitch` .* to (-?\d+)°: .* do\), but the arm would then hit the stack at a, as at every "
                  r"other pitch tried: move the one away from the other", found.help)
    assert m, found.help
    after = errors(body.replace("pick pen", f"settings {{ pen pitch {m.group(1)} deg }}\npick pen"))
    assert after and {d.code for d in after} == {"E0408"} and all("stack at a" in d.message for d in after)


FIT = ('pen holder at (40, -230, 45)\npaper at z 10 mm\n{settings}pick pen\ndraw on paper {{\n'
       '  arc center ({x}, {y}) radius {r} from 0 deg to 360 deg\n}}\nreturn pen\n')


@pytest.mark.parametrize("centre, radius, kinds", [
    ((238, 198), 72, {"moved", "drawn"}),  # 10 mm nearer the robot, or at 80%
    ((200, 0), 140, {"drawn"}),  # moved, it would come too near the base: at 70 % only
])
def test_a_drawing_no_one_pitch_reaches_is_told_how_to_move_or_shrink_it_and_each_way_works(centre, radius, kinds):
    """No single pen pitch reaches the whole circle: the help says how it would be reached, moved
    along its line from the base or drawn smaller about its centre, with the pen pitch then; each
    way was planned on the program before it is told, and followed, the program checks clean."""
    (found,) = errors(FIT.format(settings="", x=centre[0], y=centre[1], r=radius))
    assert found.code == "E0401" and found.help.startswith("no single pitch reaches every point of the drawing")
    told = set()
    for step, way, pitch in re.findall(r"[Mm]oved (\d+) mm (nearer the robot|further from the robot), the drawing "
                                       r"is reached with `pen pitch (-?\d+) deg`", found.help):
        told.add("moved")
        norm = math.hypot(*centre)
        shift = float(step) * (-1 if way == "nearer the robot" else 1) / norm
        x, y = (centre[0] * (1 + shift), centre[1] * (1 + shift))
        assert errors(FIT.format(settings=f"settings {{ pen pitch {pitch} deg }}\n", x=x, y=y, r=radius)) == []
    for share, x, y, pitch in re.findall(r"[Dd]rawn at (\d+)% of its size about \((-?\d+), (-?\d+)\), with "
                                         r"`pen pitch (-?\d+) deg`", found.help):
        told.add("drawn")
        assert (int(x), int(y)) == centre
        smaller = radius * int(share) / 100
        assert errors(FIT.format(settings=f"settings {{ pen pitch {pitch} deg }}\n", x=x, y=y, r=smaller)) == []
    assert told == kinds, found.help


def test_a_way_to_fit_a_drawing_is_not_told_untried():
    """Where the scene cannot exist (the paper under the pen holder), the motions are not checked
    against it, so no way to move or shrink the drawing is tried, and none is told."""
    body = FIT.format(settings="", x=200, y=0, r=140).replace("(40, -230, 45)", "(60, -160, 45)")
    found = [d for d in errors(body) if d.code == "E0401"]
    assert found and "no single pitch" in found[0].help
    assert "Drawn at" not in found[0].help and "Moved" not in found[0].help


@pytest.mark.parametrize("body, line", [
    # the line passes near the base's axis: between the 48 points the help was found at, -64° left
    # the wrist past its limit
    ("line (150, -253, 7) -> (-26, 92, 156)\n", 2),
    # the `up` turns the tool from the pitch it has to its own: on the way, -28° left the wrist past its limit
    ("move to (-16, 30, 119) pitch auto\nup 114 mm\n", 3),
])
def test_a_pitch_that_reaches_the_points_but_not_the_way_between_is_not_told_one_that_plans_is(body, line):
    (found,) = [d for d in errors(body) if d.span.line == line]
    m = re.search(r"set (?:a )?`pitch` .*? to (-?\d+)°", found.help)
    assert m, found.help
    lines = body.splitlines()
    lines[line - 2] += f" pitch {m.group(1)} deg"
    assert [d for d in errors("\n".join(lines) + "\n") if d.span.line == line and d.code == "E0401"] == []


def test_a_tasks_line_whose_calls_share_no_pitch_is_told_what_this_call_needs_not_a_pitch_to_write():
    from armscript.interpreter.editor.help_edits import help_changes

    found = errors("task l(p) {\n  line p -> p + (0, 40, 0)\n}\nl((360, 0, 10))\nl((60, 0, 360))\n")
    assert len(found) == 2
    needs = [re.search(r"in all 2 calls of its task \(with elbow up\): this one needs (-?\d+)°…(-?\d+)°, which leaves "
                       r"another out of reach; pass each call its own", d.help) for d in found]
    assert all(needs), [d.help for d in found]
    assert all(help_changes(d.help) == [] for d in found)
    # what each call needs, passed as the task's parameter, checks
    lo1, hi1 = map(int, needs[0].groups())
    lo2, hi2 = map(int, needs[1].groups())
    body = (f"task l(p, a) {{\n  line p -> p + (0, 40, 0) pitch a\n}}\nl((360, 0, 10), {(lo1 + hi1) // 2} deg)\n"
            f"l((60, 0, 360), {(lo2 + hi2) // 2} deg)\n")
    assert [d for d in errors(body) if d.code == "E0401"] == []
