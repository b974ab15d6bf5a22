"""Messages that lead to a fix: the help of a diagnostic, applied, makes the program check; typos
are named for what they likely meant; printed pitch intervals only hold pitches that work."""

import re

import pytest
from pathlib import Path

import numpy as np
from hypothesis import given, strategies as st

from armscript.interpreter.language import hints
from armscript.interpreter.language.checker import check
from armscript.interpreter.language.parser import parse
from armscript.interpreter.language.source import SourceFile
from armscript.interpreter.planning.dryrun import dry_run
from armscript.robot import load_robot
from armscript.robot.model import base_direction_help, format_intervals_deg

ROOT = Path(__file__).parent.parent
ROBOT = load_robot()


def diagnostics(src):
    parsed = parse(src, "m.arm")
    if parsed.program is None:
        return parsed.diagnostics
    checked = check(parsed.program)
    if not checked.ok:
        return checked.diagnostics
    return list(checked.diagnostics) + dry_run(checked.program).diagnostics


def told_time(diagnostic) -> str:
    """The `in T` a "more time" help tells, as written."""
    return re.search(r"`in ([0-9.]+) s`", diagnostic.help).group(1)


def errors(src):
    return [d for d in diagnostics(src) if d.is_error]


@given(st.lists(st.tuples(st.floats(-180, 180), st.floats(0, 60)), min_size=1, max_size=3))
def test_printed_pitches_are_inside_the_intervals_and_never_minus_zero(raw):
    intervals = sorted((lo, min(180.0, lo + w)) for lo, w in raw)
    text = format_intervals_deg(intervals)
    assert "-0°" not in text and "-0.0°" not in text
    for number in re.findall(r"-?\d+(?:\.\d+)?(?=°)", text):
        v = float(number)
        assert any(lo - 0.051 <= v <= hi + 0.051 for lo, hi in intervals), (text, intervals)


def test_typos_are_named_for_what_they_meant():
    assert hints.closest("mvoe", hints.statement_words()) == "move"
    assert hints.closest("hmoe", hints.statement_words()) == "home"
    assert hints.closest("rotate_plte", hints.statement_words()) == "rotate_plate"
    assert hints.closest("xyzzy", hints.statement_words()) is None
    assert hints.closest("mms", ["mm", "s", "ms", "mm/s"]) == "mm/s"  # one edit: the slash


def test_no_shipped_or_valid_program_has_a_word_mistaken_for_a_unit():
    paths = sorted((ROOT / "programs").glob("*.arm")) + sorted((ROOT / "tests" / "programs" / "valid").glob("*.arm"))
    for path in paths:
        assert hints.unknown_units(SourceFile(str(path), path.read_text())) == [], path


def test_exponents_divisions_and_keywords_after_numbers_are_not_units():
    src = "let a = 2\nmove to (1e2, 0, 6e1)\nup 3 in 2 s\nlet b = 10 mm/a\nplace 2 cubes at A\n"
    assert hints.unknown_units(SourceFile("x.arm", src)) == []


def test_the_pen_pitch_the_help_names_makes_the_drawing_check():
    src = (ROOT / "tests/programs/invalid/E0401_drawing_needs_pen_pitch.arm").read_text()
    (first,) = errors(src)
    assert "`pen pitch`" in first.help and "every point of the drawing" in first.help
    pitch = re.search(r"to (-?\d+)°", first.help).group(1)
    assert errors(src.replace("pen pitch -90 deg", f"pen pitch {pitch} deg")) == []


def test_the_pitch_the_help_names_makes_the_line_check():
    for line in ("(250, -80, 20) -> (250, 80, 20)", "(280, -60, 100) -> (280, 60, 100)"):
        src = f'robot "openmanipulator-x"\nsettings {{ pitch -90 deg }}\nline {line}\n'
        found = [d for d in errors(src) if d.code == "E0401"]
        assert found and "every point of the line" in found[0].help and "`pitch`" in found[0].help
        pitch = re.search(r"to (-?\d+)°", found[0].help).group(1)
        assert errors(src.replace("pitch -90 deg", f"pitch {pitch} deg")) == [], (line, pitch)


def test_too_sudden_help_gives_a_duration_that_works_and_no_quintic_for_quintic():
    src = 'robot "openmanipulator-x"\nmove to (260, 0, 200) pitch 0 deg in 0.2 s\n'  # a short move: too sudden only
    (sudden,) = errors(src)
    assert sudden.code == "E0406" and "quintic" not in sudden.help
    need = told_time(sudden)
    assert errors(src.replace("in 0.2 s", f"in {need} s")) == []
    linear = [d for d in errors(src.replace("0.2 s", "0.5 s profile linear")) if d.code == "E0406"]
    assert linear and "profile quintic" in linear[0].help


@pytest.mark.parametrize("given_s, first", [(2, "profile"), (5.5, "time")])
def test_a_linear_move_too_sudden_is_told_the_profile_first_where_the_time_would_more_than_double(given_s, first):
    """A `linear` motion starts at its full speed within one period: the time that cures that is far
    longer than the motion (6.8 s for a move given 2 s), while `profile quintic` cures it as it is.
    Where the time would more than double the command's, the profile comes first; else the time."""
    src = f'robot "openmanipulator-x"\nmove to (150, 150, 60) in {given_s:g} s profile linear\n'
    (sudden,) = errors(src)
    assert sudden.code == "E0406"
    need = float(told_time(sudden))
    if first == "profile":
        assert sudden.help.startswith("write `profile quintic` on the command: a `linear` motion starts and stops")
        assert need > 2 * given_s
        assert errors(src.replace("profile linear", "profile quintic")) == []
    else:
        assert sudden.help.startswith(f"give it more time: `in {need:g} s` or more, or `profile quintic`")
        assert need <= 2 * given_s
    assert errors(src.replace(f"in {given_s:g} s", f"in {need:g} s")) == []  # the time, as the help says


def test_a_linear_stack_too_sudden_is_told_the_profile_its_quick_fix_writes(tmp_path):
    """A stack of three cubes at 150 mm/s with `profile linear`: more time cures it only at 238 s,
    the profile at the 35 s it takes. The help names the profile, and `arm check --fix` writes it."""
    from armscript.interpreter.cli import main

    src = (ROOT / "tests" / "programs" / "helps" / "linear_stack_too_sudden.arm").read_text()
    (sudden,) = errors(src)
    assert sudden.code == "E0406" and sudden.help.startswith("write `profile quintic` on the command")
    assert float(told_time(sudden)) > 100
    path = tmp_path / "stack.arm"
    path.write_text(src)
    assert main(["check", "--fix", str(path)]) == 0
    assert path.read_text() == src.replace("stack A onto B", "stack A onto B profile quintic")


def test_straight_behind_the_base_is_reachable_and_the_gap_is_named():
    assert base_direction_help(ROBOT, (-150.0, 0.0, 60.0)) is None  # -180° is inside the base's range
    text = base_direction_help(ROBOT, (-150.0, 0.01, 60.0))
    assert "179.996°" in text and "to the side" in text
    res = ROBOT.ik(np.array([[-150.0, 0.0, 60.0]]), pitch_deg=-60.0)
    assert res.reachable[0] and abs(np.degrees(res.joints[0][0]) + 180) < 1e-6


def test_long_bare_waits_warn_and_written_units_do_not():
    head = 'robot "openmanipulator-x"\nmove to (200, 0, 60)\n'
    codes = lambda src: [d.code for d in diagnostics(src) if not d.is_error]  # noqa: E731
    assert codes(head + "wait 500\n") == ["W0012"]
    assert codes(head + "wait 500 ms\n") == [] and codes(head + "wait 40 s\n") == [] and codes(head + "wait 2\n") == []


def test_a_strokes_point_of_the_wrong_size_names_where_it_would_fit():
    paper = 'robot "openmanipulator-x"\npen holder at (60, -160, 45)\npaper at z 15 mm\npick pen\n'
    (air,) = errors('robot "openmanipulator-x"\nline (190, 0) -> (220, 0)\n')
    assert air.code == "E0202" and "inside `draw on paper { }`" in air.help
    (on_paper,) = errors(paper + "draw on paper {\n  line (190, 0, 15) -> (220, 0)\n}\nreturn pen\n")
    assert on_paper.code == "E0202" and "outside `draw`" in on_paper.help
    (move,) = errors('robot "openmanipulator-x"\nmove to (190, 0)\n')
    assert move.help == "add the height: (x, y, z)"  # a move has no paper to go on


def test_a_letter_beyond_ascii_in_a_name_says_how_names_are_spelled():
    result = parse('robot "openmanipulator-x"\nlet café = 3\n', "t.arm")
    (diag,) = [d for d in result.diagnostics if d.code == "E0001"]
    assert (diag.span.line, diag.span.column) == (2, 8) and "a-z" in diag.help and "accents" in diag.help
    # a symbol is still just removed
    (symbol,) = [d for d in parse('robot "openmanipulator-x"\nlet x = 3 @\n', "t.arm").diagnostics if d.code == "E0001"]
    assert "comments start with" in symbol.help


def test_a_relative_move_out_of_reach_names_its_own_pitch_and_that_pitch_makes_it_check():
    # `up` and `move by` keep the tool's pitch: the settings' pitch would change nothing
    for command in ("up 120 mm", "move by (0, 0, 120)"):
        src = ('robot "openmanipulator-x"\nsettings { pitch -90 deg }\nmove to (200, 0, 100) pitch -45 deg\n'
               f"{command}\n")
        (found,) = [d for d in errors(src) if d.code == "E0401"]
        word = command.split(" (")[0].split(" 1")[0]
        assert f"a `pitch` on the `{word}`" in found.help, found.help
        pitch = re.search(r"to (-?\d+)°", found.help).group(1)
        assert errors(src.replace(command, f"{command} pitch {pitch} deg")) == [], (command, pitch)


def test_a_blended_line_too_sudden_is_told_a_time_that_works_and_no_profile():
    # the planner times a blended line itself (its profile is not used): `profile quintic` would do nothing
    src = ('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (240, 0, 80)\n'
           "line (240, 0, 80) -> (168, 24, 80) -> (212, -38, 80) blend 3 mm in 0.3 s\n")
    (sudden,) = [d for d in errors(src) if d.code == "E0406"]
    assert "profile" not in sudden.help, sudden.help
    need = told_time(sudden)
    assert errors(src.replace("in 0.3 s", f"in {need} s")) == []


def test_no_grasp_on_a_tall_stack_says_how_high_its_top_cube_is():
    src = (ROOT / "tests/programs/invalid/E0402_stack_too_tall.arm").read_text()
    (found,) = errors(src)
    assert found.code == "E0402" and "at A (30th cube up, z 738 mm): none" in found.notes[-1], found.notes
    assert "keep the stacks lower" in found.help


def test_too_fast_and_too_sudden_is_one_error_whose_time_makes_it_check():
    src = (ROOT / "tests/programs/invalid/E0405_too_fast.arm").read_text()
    (found,) = errors(src)
    assert found.code == "E0405" and any("it is also too sudden for joint" in n for n in found.notes)
    assert errors(src.replace("in 0.2 s", f"in {told_time(found)} s")) == []


CUBES = 'robot "openmanipulator-x"\ncube size 25 mm\nspot A at (150, -100)\nspot B at (225, 0)\nplace cube at A\n'


def test_the_time_a_cube_move_is_told_is_the_whole_commands():
    # `in T` on a cube move is the whole move; the help once gave one motion's time (`in 0.4 s`).
    # (`at 300 mm/s` was too sudden too: the planner now times the move's own parts for the joints)
    src = CUBES + "move cube A -> B in 3 s\n"
    (found,) = errors(src)
    assert float(told_time(found)) > 4.0
    assert errors(src.replace("in 3 s", f"in {told_time(found)} s")) == []


def test_a_unit_without_its_number_is_named_as_a_unit():
    for line, unit in (("up mm", "mm"), ("wait s", "s")):
        (found,) = errors(f'robot "openmanipulator-x"\nmove to (200, 0, 100) pitch -60 deg\n{line}\n')
        assert found.code == "E0101" and f"`{unit}` is a unit: write the number before it" in found.help


def test_a_key_word_where_a_value_goes_is_named_as_a_key_word():
    # `up grip` parses (a key word is a name where a value goes) and said "define it first with `let`"
    for line, word, what in (("up grip", "grip", "starts a statement"), ("move by home", "home", "starts a statement"),
                             ("wait center", "center", "is a key word")):
        (found,) = errors(f'robot "openmanipulator-x"\nmove to (200, 0, 100) pitch -60 deg\n{line}\n')
        assert found.code == "E0101" and found.help.startswith(f"`{word}` {what}, not a value"), found.help
        assert "`let`" in found.help


def test_a_statement_too_sudden_in_a_repeat_is_one_error_with_its_own_time_not_the_repeats():
    # its runs are one statement: one error, and the time of one run (a stack's is the whole stack's)
    src = ('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nrepeat 3 {\n  move to (150, 150, 60) in 0.2 s\n'
           "  move to (240, 0, 80) in 0.2 s\n}\n")
    found = errors(src)
    assert [d.span.line for d in found] == [4, 5] and {d.code for d in found} <= {"E0405", "E0406"}
    fixed = "\n".join(line.replace("in 0.2 s", f"in {told_time(found[k - 4])} s") if k in (4, 5) else line
                      for k, line in enumerate(src.split("\n"), start=1))
    assert errors(fixed) == []


def test_a_stack_too_sudden_is_one_error_whose_time_is_the_whole_stacks():
    src = CUBES + "place 2 cubes at A\nstack A onto B in 6 s\n"
    (found,) = errors(src)  # (it was one per cube move, each with its own time)
    assert found.code in ("E0405", "E0406")
    assert errors(src.replace("in 6 s", f"in {told_time(found)} s")) == []


@pytest.mark.parametrize("command", [
    "move cube A -> B in 2 s",  # where two of its motions meet, a step (6.1 s was told, and too sudden)
    "move to (150, 150, 60) in 0.2 s",
    "move to (260, 0, 200) pitch 0 deg in 0.1 s",
    "move to (200, 0, 60) straight in 0.1 s",
    "line (240, 0, 80) -> (168, 24, 80) -> (212, -38, 80) blend 3 mm in 0.3 s",
    "arc center (220, 0, 80) radius 20 from 0 deg to 180 deg in 0.2 s",
    "home in 0.1 s",
])
def test_the_time_a_too_fast_or_too_sudden_command_is_told_makes_it_check(command):
    # the help's `in T` is tried on the command before it is given: following it is enough
    src = CUBES + f"settings {{ pitch -60 deg }}\nmove to (240, 0, 80)\n{command}\n"
    found = [d for d in errors(src) if d.code in ("E0405", "E0406")]
    assert found, errors(src)
    old = re.search(r"in ([0-9.]+) s$", command).group(1)
    assert errors(src.replace(f"in {old} s", f"in {told_time(found[0])} s")) == [], (command, found[0].help)


def test_a_cube_turned_with_the_plate_is_told_the_turn_that_brings_it_back():
    src = (ROOT / "tests/programs/invalid/E0316_cube_turned_with_the_plate.arm").read_text()
    (found,) = errors(src)
    assert found.code == "E0316" and "they are at (220, 42)" in found.label
    back = re.search(r"`(rotate_plate to [-0-9.]+ deg)`", found.help).group(1)
    fixed = src.replace("move cube edge -> home_spot", f"{back}\nmove cube edge -> home_spot")
    assert errors(fixed) == []


@pytest.mark.parametrize("value, text", [(100000.0, "100,000"), (12345.6, "12,346"), (1e9, "1,000,000,000"),
                                         (2.5, "2.5"), (0.25, "0.25"), (-40.0, "-40"), (0.0, "0"),
                                         (1e20, "1e+20"), (1.5e-5, "1.5e-05")])
def test_numbers_in_messages_are_written_as_people_write_them(value, text):
    from armscript.interpreter.language.units import number_text

    assert number_text(value) == text


def test_an_absurd_value_is_told_without_an_exponent():
    src = 'robot "openmanipulator-x"\nsettings {\n  joint speed 100000 deg/s\n}\n'
    (d,) = check(parse(src, "t.arm").program).diagnostics
    assert d.code == "E0205" and d.label.startswith("100,000 deg/s") and "e+" not in d.label


def test_a_more_time_help_after_a_failing_command_is_tried_from_where_the_dry_run_starts_it():
    # the failing cube move is left out of the dry run (the arm stays at home), so the straight move
    # starts from home; its time was tried from after the cube move, where 0.4 s works, and failed
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot a at (150, -100)\nspot c at (150, 100)\n'
           'place 3 cubes at a\nhome in 0.5 s\nmove cube a -> c flip away in 4 s\n'
           'move to (213, 76, 32) straight in 0.2 s\n')
    found = {d.span.line: d for d in errors(src)}
    assert found[7].code == "E0406" and found[8].code == "E0406"
    fixed = src.replace("straight in 0.2 s", f"straight in {told_time(found[8])} s")
    assert 8 not in {d.span.line for d in errors(fixed)}


def test_a_motion_out_of_reach_is_told_its_reach_not_its_speed_as_well():
    # at the edge of the reach the joints turn fast: a time told for that was no cure (after it the
    # motion still left the reach, and was as sudden); the pitch the reach help names is
    src = ('robot "openmanipulator-x"\n'
           'arc center (261, -107, 71) radius 14 from 0 deg to -169 deg pitch -60 deg\n')
    (only,) = errors(src)
    assert only.code == "E0401"
    pitch = re.search(r"to (-?\d+)°", only.help).group(1)
    assert errors(src.replace("pitch -60 deg", f"pitch {pitch} deg")) == []


def test_a_more_time_help_whose_tries_all_fail_tells_the_time_without_in(monkeypatch):
    # a time that was never tried is not told as one that works: with the estimate made too short
    # and one try, the help tells the time the move takes without `in` (tried: it checks)
    from armscript.interpreter.planning import dryrun

    src = 'robot "openmanipulator-x"\nmove to (150, 0, 100)\nmove to (150, 120, 60) in 0.2 s\n'
    (ok,) = errors(src)
    assert re.search(r"`in [0-9.]+ s` or more", ok.help)
    monkeypatch.setattr(dryrun, "TIME_HELP_MARGIN", 0.4)
    monkeypatch.setattr(dryrun, "TIME_HELP_TRIES", 1)
    (short,) = errors(src)
    assert re.search(r"`in [0-9.]+ s` or more", short.help), short.help  # not "more than" a failed time
    monkeypatch.undo()
    assert errors(src.replace("in 0.2 s", f"in {told_time(short)} s")) == []


@pytest.mark.parametrize("command", ["move cube a -> c in 1 s", "move cube a -> c flip toward in 2 s",
                                     "flip cube at a by 90 deg in 1 s"])
def test_a_command_given_too_little_time_is_told_the_time_it_takes_at_its_speeds(command):
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot a at (150, -100)\nspot c at (150, 100)\n'
           f'place cube at a\n{command}\n')
    (found,) = errors(src)
    assert found.code == "E0314" and "give it at least" in found.help  # the floor: grips, holds, a period each
    own = re.search(r"without `in` it takes ([0-9.]+) s at the set speeds", found.help).group(1)
    assert errors(src.replace(re.search(r" in [0-9.]+ s", command).group(0), f" in {own} s")) == []


@pytest.mark.parametrize("given", ["3", "8"])
def test_the_time_told_for_a_squeezed_cube_move_is_near_what_it_needs(given):
    # its estimate, from the worst sample of a move squeezed into 3 s, was 113 s; narrowing it by
    # halving in seconds, three plans, told 30.5 s, where 19.7 s checks: halved in proportion, the
    # time told checks, and a fifth less than it does not
    src = (CUBES.replace("place cube at A\n", "spot C at (150, 100)\nplace 2 cubes at A\nplace cube at C\n")
           + f"settings {{\n  clearance 30 mm\n  speed 80 mm/s\n  profile quintic\n}}\n"
           f"move cube A -> C flip toward in {given} s\n")
    found = [d for d in errors(src) if d.code in ("E0405", "E0406")]
    told = float(told_time(found[0]))
    assert errors(src.replace(f"in {given} s", f"in {told:g} s")) == []
    assert [d for d in errors(src.replace(f"in {given} s", f"in {0.8 * told:.1f} s")) if d.code in ("E0405", "E0406")]


@pytest.mark.parametrize("command", ["move cube A -> C flip by 90 deg at 215 mm/s",
                                     "flip cube at A by 270 deg at 272 mm/s",
                                     "stack A onto C at 198 mm/s"])
def test_a_command_with_its_own_speed_is_told_a_time_that_works_in_place_of_it(command):
    # `in T` cannot go with `at`, so following the help replaces the speed: the time was tried
    # with the command's `at` kept (a plan nobody can write), and told 48.9 s where 59.2 s works.
    # (At `profile linear`: each motion starts at its speed, a step the planner's timing for the
    # joints leaves to the dry run; a smooth profile's it now times itself.)
    src = (CUBES.replace("place cube at A\n", "spot C at (222, 150)\nplace 2 cubes at A\nplace cube at C\n")
           + "settings {\n  speed 95 mm/s\n  profile linear\n}\n" + command + "\n")
    found = [d for d in errors(src) if d.code in ("E0405", "E0406")]
    assert found, errors(src)
    speed = re.search(r" at [0-9.]+ mm/s", command).group(0)
    fixed = src.replace(speed, f" in {told_time(found[0])} s")
    assert not [d for d in errors(fixed) if d.span.line == found[0].span.line], errors(fixed)


@pytest.mark.parametrize("command", ["pick pen", "return pen"])
def test_a_pen_command_too_sudden_is_told_the_setting_not_a_time_it_cannot_take(command):
    # `pick pen in 4.6 s` is E0014: the way to the holder moves as the settings say
    src = ('robot "openmanipulator-x"\npen holder at (97, -202, 45)\npaper at z 0 mm\n'
           "settings {\n  profile linear\n}\npick pen\ndraw on paper {\n  line (200, 0) -> (220, 0)\n}\nreturn pen\n")
    line = src.split("\n").index(command) + 1
    (found,) = [d for d in errors(src) if d.span.line == line]
    assert found.code == "E0406" and "`in" not in found.help.replace("take no `in`", ""), found.help
    assert "set `profile quintic` in `settings`" in found.help
    assert not [d for d in errors(src.replace("profile linear", "profile quintic")) if d.span.line == line]


@pytest.mark.parametrize("calls", ["t(-69)\nt(20 mm)\n", "repeat 2 {\n  t(-69)\n  t(20 mm)\n}\n"])
def test_a_task_line_too_sudden_is_told_a_time_that_works_for_every_call(calls):
    # the time was tried on one call: written on the task's line, it is every call's, and the
    # second call (from where the first ends) was still too sudden at it (3.3 s told, 4 s needed)
    src = ('robot "openmanipulator-x"\nsettings {\n  pitch auto\n  speed 32 mm/s\n  profile linear\n}\n'
           "move to (200, 0, 100)\ntask t(d) {\n  move by (0, d, 0) in 0.1 s\n}\n" + calls)
    found = [d for d in errors(src) if d.span.line == 9]
    assert len(found) == 1 and found[0].code in ("E0405", "E0406"), errors(src)  # one error for the line
    fixed = src.replace("in 0.1 s", f"in {told_time(found[0])} s")
    assert not [d for d in errors(fixed) if d.span.line == 9], errors(fixed)


def test_a_linear_move_that_stops_dead_at_the_end_is_too_sudden_though_its_start_is_blamed_on_another():
    # where the faster first move meets the second, the step is the first's; the second's own stop
    # at the end was then not told at all (its samples were grouped with the junction's), so a
    # time tried on it passed where the dry run, with more after it, found it too sudden
    from armscript.interpreter.planning import dryrun

    src = ('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 100)\n'
           "move by (0, 80, 0) in 0.5 s profile linear\nmove by (0, 40, 0) in 0.5 s profile linear\n")
    checked = check(parse(src, "m.arm").program).program
    p = dryrun.plan(checked)
    found = {d.span.line: d for d in dryrun._check_samples(p, dryrun.sample(p, checked.robot), checked.robot)}
    assert set(found) == {4, 5} and {d.code for d in found.values()} == {"E0406"}, found
    assert "100%" in found[5].label, found[5].label  # the second move's stop


def test_an_estimate_far_short_is_widened_to_a_time_that_works_not_told_as_more_than():
    # three tries 10 % apart from 0.6 s all failed, and the help said "more than `in 0.6 s`"
    # where 1 s checks: twice and four times the last try are tried before giving up
    src = (ROOT / "tests/programs/helps/linear_stop_after_a_task_call.arm").read_text()
    line = src.split("\n").index("  move by (0, d, 0) blend 8 mm") + 1
    (found,) = [d for d in errors(src) if d.span.line == line]
    assert re.search(r"`in [0-9.]+ s` or more", found.help), found.help
    fixed = src.replace("  move by (0, d, 0) blend 8 mm", f"  move by (0, d, 0) in {told_time(found)} s")
    assert not [d for d in errors(fixed) if d.span.line == line]


def test_a_spot_emptied_before_is_told_how_many_to_place_with_the_scene():
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot A at (150, -100)\nspot B at (150, 100)\n'
           "place cube at A\nmove cube A -> B\nmove cube A -> B\n")
    (found,) = errors(src)
    assert found.code == "E0301" and "`place 2 cubes at A`" in found.help, found.help
    fixed = src.replace("place cube at A", "place 2 cubes at A")  # placed with the scene, as told
    assert errors(fixed) == []


def test_a_path_round_behind_the_robot_is_told_the_base_cannot_turn_past_its_range():
    # the knob's circle crosses the line behind the robot: it said "keep the path away from the base
    # axis and from the reach limit", and of the point at 180° "change its height"
    src = ('robot "openmanipulator-x"\nplate center (-230, 0, 30) radius 70 knob height 37.5\n'
           "rotate_plate by 360 deg\n")
    found = errors(src)
    jump = [d for d in found if d.code == "E0407"]
    assert jump and "goes round behind the robot" in jump[0].help and "turn past 180°" in jump[0].help, found
    reach = [d for d in found if d.code == "E0401"]
    assert reach and "behind the robot, past the base's range" in reach[0].help, reach


def test_a_stack_out_of_reach_is_one_error_not_one_a_cube():
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot A at (150, -100)\nspot B at (490, 0)\n'
           "place 3 cubes at A\nstack A onto B\n")
    found = errors(src)
    assert [(d.code, d.span.line) for d in found] == [("E0402", 6)], found


def test_a_place_that_fails_is_one_error_not_one_more_for_every_cube_taken_from_there():
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot A at (150, -100)\nspot B at (150, 100)\n'
           "place -7.6 cubes at A\nmove cube A -> B\nstack A onto B\n")
    found = errors(src)
    assert [(d.code, d.span.line) for d in found] == [("E0209", 5)], found
    # and B, where the cubes were to go, is used: no "never used" warning either
    assert not [d for d in check(parse(src, "p.arm").program).diagnostics if d.code == "W0002"]


def test_a_spot_whose_point_is_an_error_is_not_told_missing_where_it_is_used():
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot A at (150 deg, -100)\nspot B at (150, 100)\n'
           "place cube at A\nmove cube A -> B\n")
    found = errors(src)
    assert [(d.code, d.span.line) for d in found] == [("E0201", 3)], found


@pytest.mark.parametrize("call, told", [("movej((200, 0, 100))", "`move to (x, y, z)`"),
                                        ("MoveL((200, 0, 100))", "`move to (x, y, z) straight`"),
                                        ("goto((200, 0, 100))", "`move to (x, y, z)`")])
def test_a_move_another_robot_language_calls_is_told_this_ones(call, told):
    (found,) = errors(f'robot "openmanipulator-x"\n{call}\n')
    assert found.code == "E0105" and told in found.help, found.help
    # a task of that name is the program's own
    own = 'robot "openmanipulator-x"\ntask goto(p) {\n  move to p pitch -60 deg\n}\ngoto((200, 0, 100))\n'
    assert errors(own) == []


@pytest.mark.parametrize("line, told, fixed", [
    ("down 150 mm", "go down less: `down 100 mm` reaches the table", "down 100 mm"),
    ("move to (200, 0, -20) pitch -60 deg", "raise the target (it is at z -20 mm)",
     "move to (200, 0, 20) pitch -60 deg"),
])
def test_a_target_in_the_table_is_told_to_be_raised_not_another_pitch(line, told, fixed):
    # the tool's target below z 0: no pitch or elbow helps, which the help said
    src = 'robot "openmanipulator-x"\nmove to (200, 0, 100) pitch -60 deg\n'
    (found,) = errors(src + line + "\n")
    assert found.code == "E0404" and found.help.startswith(told) and "pitch" not in found.help, found.help
    assert errors(src + fixed + "\n") == []


def test_a_repeated_down_that_goes_into_the_table_is_said_so_not_out_of_reach():
    src = ('robot "openmanipulator-x"\nmove to (3, 249, 102) pitch 6 deg\nrepeat 3 {\n  down 120 mm pitch 6 deg\n}\n')
    found = errors(src)
    assert found and all(d.code == "E0404" for d in found), found
    assert "below the table" in found[0].message or "hit the table" in found[0].message


def test_a_joint_move_that_dips_into_the_table_is_told_to_go_straight():
    src = 'robot "openmanipulator-x"\nmove to (120, -150, 5) pitch -90 deg\nmove to (300, 0, 5) pitch 0 deg\n'
    (found,) = errors(src)
    assert found.code == "E0404" and "dips below the table" in found.help and "`straight`" in found.help, found
    assert errors(src.replace("pitch 0 deg\n", "pitch 0 deg straight\n")) == []


SPOTS = 'robot "openmanipulator-x"\nspot A at (150, -100)\nspot B at (220, 0)\nplace cube at A\n'


@pytest.mark.parametrize("body, label, told", [
    # a task's parameter given a point: the call is to pass a spot's name, and the point can be one
    ("task go(s, d) {\n  move cube s -> d\n}\ngo((200, 80), B)\n", "the point (200, 80) here",
     r"give `s` a spot's name in the call at m\.arm:8:1 \(for that point, declare `spot NAME at \(200, 80\)` "
     r"and pass NAME\)"),
    ("task go(s, d) {\n  move cube s -> d\n}\ngo(5 mm, B)\n", "5 mm here",
     r"give `s` a spot's name in the call at m\.arm:8:1$"),
    # a `let` of a point: a spot is declared with `spot`, at that point
    ("let C = (200, 80)\nmove cube A -> C\n", "the point (200, 80) here",
     r"declare it as one, `spot C at \(200, 80\)`, in place of its `let`"),
    # a task's name: names share one space, so "declare `spot go at`" would be E0102
    ("task go() {\n  home\n}\nmove cube A -> go\n", "a task here", r"give a spot's name here$"),
])
def test_a_name_that_is_something_else_than_a_spot_is_told_what_it_is_and_how_to_give_a_spot(body, label, told):
    """Before, every such name was told "declare it: `spot s at (x, y)`", which for a name already
    defined is a second definition (E0102), and a `let` used as a spot was also "never used"."""
    found = diagnostics(SPOTS + body)
    (e,) = [d for d in found if d.is_error]
    assert e.code == "E0303" and e.label == label, (e.label, e.help)
    assert re.search(told, e.help), e.help
    assert "declare it: `spot" not in e.help and not [d for d in found if d.code == "W0001"]


@pytest.mark.parametrize("setting, value, takes", [
    ("speed", "20 mm/s", "a speed"), ("pitch", "-45 deg", "an angle or `auto`"), ("clearance", "40 mm", "a length"),
    ("grip force", "30 %", "a percentage"),
])
def test_a_setting_given_a_name_without_parentheses_is_told_to_write_them_and_the_fix_does(setting, value, takes):
    """`settings { speed v }` reads `v` as a word (`profile quintic`); before, the message was
    "`speed` takes a value or " (its choices, none) and the `let` was also "never used"."""
    src = f'robot "openmanipulator-x"\nlet v = {value}\nsettings {{ {setting} v }}\nwait 1 s\n'
    found = diagnostics(src)
    (e,) = [d for d in found if d.is_error]
    assert (e.code, e.message, e.label) == ("E0208", f"`{setting}` takes {takes}", "`v` is read as a word here")
    assert e.help.endswith(f"`{setting} (v)`") and e.replacement == "(v)"
    assert not [d for d in found if d.code == "W0001"]
    fixed = src[:e.span.start] + e.replacement + src[e.span.end:]
    assert errors(fixed) == []


def test_a_setting_given_a_word_it_does_not_take_names_what_it_takes():
    (e,) = errors('robot "openmanipulator-x"\nsettings { speed fast }\n')
    assert (e.code, e.message, e.label) == ("E0208", "`speed` takes a speed", "`fast` is not one of them")
    assert e.replacement is None and "`speed 50 mm/s`" in e.help


@pytest.mark.parametrize("defined, label, told", [
    ("let c = (200, 80, 50)\n", "a `let`", "`c` is the point (200, 80, 50), which the tool goes to with `move to c`"),
    ("spot c at (150, -100)\n", "a spot", "`c` is a spot, which the tool goes to with `move to c` and cubes move to "
                                          "and from with `move cube c -> ...`"),
    ("let c = 5 mm\n", "a `let`", "`c` is 5 mm, a value"),
])
def test_a_call_of_a_name_that_is_not_a_task_says_what_it_is_and_how_it_is_used(defined, label, told):
    (e,) = errors('robot "openmanipulator-x"\n' + defined + "c()\n")
    assert (e.code, e.label) == ("E0105", label)
    assert e.help == "only tasks can be called: " + told


@pytest.mark.parametrize("paper_z, where", [(0, "on"), (15, "under")])
def test_a_spot_where_the_paper_lies_is_on_it_on_the_table_and_under_it_on_a_board(paper_z, where):
    """Paper on the table (z 0): a cube at the spot would stand on it, not under it."""
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot A at (200, 40)\nplace cube at A\n'
           f'pen holder at (60, -160, 45)\npaper at z {paper_z} mm\npick pen\ndraw on paper {{\n'
           "  line (180, 20) -> (230, 60)\n}\nreturn pen\n")
    assert [d.message for d in errors(src)] == [f"the spot is {where} the paper"]
