"""Parsing: spans, syntax errors named by example, several errors per run, the AST's shape."""

import pytest

from armscript.interpreter.language import ast
from armscript.interpreter.language.parser import SYNTAX_EXAMPLES, parse


@pytest.mark.parametrize("example, snippet", [(e, s) for e, snippets in SYNTAX_EXAMPLES.items() for s in snippets],
                         ids=lambda v: v if isinstance(v, str) else v.code)
def test_every_syntax_example_gets_its_own_message(example, snippet):
    result = parse(snippet, "ex.arm")
    assert result.program is None
    assert result.diagnostics[0].code == example.code, (snippet, result.diagnostics[0])


@pytest.mark.parametrize("snippet, code", [("wait 5 5 s\n", "E0016"), ("wait .5.5 s\n", "E0016"),
                                           ("up 3 4 mm\n", "E0016"), ("move to (1 2)\n", "E0018"),
                                           ("move to (1, 2 3)\n", "E0018")])
def test_a_number_after_a_number_is_a_missing_unit_or_operator_unless_in_a_point(snippet, code):
    # outside `( )` it said "point is not closed", where there is no point
    (d,) = parse(snippet, "n.arm").diagnostics
    assert d.code == code, d
    assert ("point" in d.message) == (code == "E0018")


@pytest.mark.parametrize("snippet, code, told", [
    ("move to 200, 0, 60\n", "E0010", "go in parentheses"),  # a point without its parentheses
    ("let a = 1, 2\n", "E0010", "go in parentheses"),
    ("move to (200; 0; 60)\n", "E0018", "with `,`"),  # `;` ends a statement, also inside `( )`
    ("spot A at (1; 2)\n", "E0018", "with `,`"),
])
def test_a_point_written_with_the_wrong_separators_says_how_to_write_it(snippet, code, told):
    d = parse(snippet, "t.arm").diagnostics[0]
    assert d.code == code and told in d.help, d
    assert "end of line" not in d.message  # a `;` is a `;`


@pytest.mark.parametrize("snippet, message, column", [
    # lark reads a statement that could have ended, or a key word taken as a name: it said
    # "expected the end of the statement", "expected what to grip" or "expected a name"
    ("arc center (1, 2) radius 3 from 0 deg 90 deg\n", "expected `to`, found `90`", 39),
    ("arc center (1, 2) 3 from 0 deg to 90 deg\n", "expected `radius`, found `3`", 19),
    ("arc center (1, 2) radius 3 0 deg to 90 deg\n", "expected `from`, found `0`", 28),
    ("arc center (1, 2) radius from 0 deg to 90 deg\n", "expected the value of `radius`, found `from`", 26),
    ("plate center (220, 0, 30) radius 70 height 25\n", "expected `knob`, found `height`", 37),
    ("plate center (220, 0, 30) radius 70 knob 25\n", "expected `height`, found `25`", 42),
    ("plate center radius 70 knob height 25\n", "expected the value of `center`, found `radius`", 14),
    ("spot A (150, 0)\n", "expected `at`, found `(`", 8),
    ("spot A = (150, 0)\n", "expected `at`, found `=`", 8),
    ("spot A\n", "expected `at`, found end of line", 7),
    ("spot A", "expected `at`, found end of line", 7),
])
def test_a_key_word_left_out_is_named(snippet, message, column):
    d = parse(snippet, "k.arm").diagnostics[0]
    assert d.message == message and d.span.column == column, d
    assert d.help.startswith("write `"), d.help


@pytest.mark.parametrize("snippet, code", [("arc center (1 2) radius 3 from 0 deg to 90 deg\n", "E0018"),
                                           ("spot at (1, 2)\n", "E0019"),
                                           ("arc center (1, 2) radius 3 from 0 deg to 90 deg quickly\n", "E0014")])
def test_what_is_not_a_missing_key_word_keeps_its_own_message(snippet, code):
    assert parse(snippet, "k.arm").diagnostics[0].code == code


@pytest.mark.parametrize("snippet, instead", [
    ("left 50 mm\n", "move by (0, 50 mm, 0)"),  # was "did you mean `let`?"
    ("right 5\n", "move by (0, -5 mm, 0)"),
    ("forward 2 cm\n", "move by (2 cm, 0, 0)"),  # was "statement not understood, found `2`"
    ("back 50 mm in 2 s\n", "move by (-50 mm, 0, 0)"),
    ("raise 5 mm\n", "up 5 mm"),
    ("lower 5 mm\n", "down 5 mm"),
])
def test_a_move_by_a_direction_word_is_told_the_move_that_does_it(snippet, instead):
    d = parse(snippet, "d.arm").diagnostics[0]
    assert d.code == "E0023" and d.help.startswith(f"write `{instead}`"), d
    assert d.replacement == instead
    fixed = snippet[:d.span.start] + d.replacement + snippet[d.span.end:]
    assert parse('robot "openmanipulator-x"\n' + fixed, "d.arm").program is not None, fixed


def test_a_task_named_like_a_direction_is_not_told_to_move():
    src = "task left(d) {\n  move by (0, d, 0)\n}\nleft(5 5)\n"
    d = parse(src, "t.arm").diagnostics[0]
    assert "move by" not in (d.help or ""), d


def test_a_single_thing_expected_is_named_alone():
    d = parse("task t(a,) { home }\n", "t.arm").diagnostics[0]
    assert d.code == "E0002" and d.message == "expected a name, found `)`", d
    assert d.help == "write `task name(a, b) { … }`"


def test_examples_match_after_other_statements():
    src = 'robot "openmanipulator-x"\nhome\nrepeat 3 home\n'
    (d,) = parse(src, "p.arm").diagnostics
    assert d.code == "E0013" and (d.span.line, d.span.column) == (3, 10)


def test_spans_point_at_the_source():
    src = 'robot "openmanipulator-x"\nlet c = (200, 0, 50)\nmove to c + (50, 0, 0) pitch -90 deg\n'
    prog = parse(src, "p.arm").program
    move = prog.statements[2]
    assert isinstance(move, ast.MoveTo)
    assert (move.span.line, move.span.column, move.span.end_column) == (3, 1, 37)
    target = move.target
    assert src[target.span.start:target.span.end] == "c + (50, 0, 0)"
    pitch = move.options[0]
    assert pitch.kind == "pitch" and src[pitch.value.span.start:pitch.value.span.end] == "-90 deg"


def test_several_errors_in_one_run():
    src = "spot A at\nhome\nwait 5 kg\nmove to (1, 2\nhome home\n"
    codes = [(d.code, d.span.line) for d in parse(src, "p.arm").diagnostics]
    assert codes == [("E0010", 1), ("E0016", 3), ("E0018", 4), ("E0011", 5)]


def test_settings_words_and_values():
    prog = parse("settings {\n  pen lift 15 mm\n  profile quintic\n  elbow up; pitch auto\n}\n").program
    items = prog.statements[0].items
    assert [(i.key, type(i.value).__name__) for i in items] == [
        ("pen lift", "Quantity"), ("profile", "Word"), ("elbow", "Word"), ("pitch", "Word")]


def test_equality_ignores_spans_and_layout():
    a = parse("move to (1,2,3)  in 2 s\n").program
    b = parse("\n\nmove to ( 1 , 2 , 3 ) in 2 s # comment\n").program
    assert a == b


def test_comments_are_collected_for_the_formatter():
    prog = parse("# one\nhome  # two\n\n# three\nhome\n").program
    assert [c.text for c in prog.comments] == ["# one", "# two", "# three"]


def test_keywords_can_be_names_where_unambiguous():
    prog = parse("let z = 5 mm\nup z\n").program
    assert prog is not None and prog.statements[0].name.text == "z"


@pytest.mark.parametrize("snippet, code, message, column", [
    # after a name read as a value lark's state is every place a name can stand: all of these said
    # "expected what to grip"
    ("move to center(200, 0, 100)\n", "E0020", "expected a value, found the key word `center`", 9),
    ("stack A onto B in spot s\n", "E0020", "expected a value, found the key word `spot`", 19),
    ("up grip 60 %\n", "E0020", "expected a value, found the key word `grip`", 4),
    ("move cube A -> B flip by home 2\n", "E0020", "expected a value, found the key word `home`", 26),
    ("grip paper 20 mm\n", "E0017", "expected what to grip, found `paper`", 6),
    ("let x = a b\n", "E0011", "expected the end of the statement, found `b`", 11),
    ("wait t 5\n", "E0011", "expected the end of the statement, found `5`", 8),
    ("stack A onto B in t s\n", "E0011", "expected the end of the statement, found `s`", 21),
    ("move to p(1, 2)\n", "E0011", "expected the end of the statement, found `(`", 10),
    ("move to (a b)\n", "E0018", "point is not closed, found `b`", 12),
    ("repeat n home\n", "E0013", "expected a block, found `home`", 10),
    ("line a -> b c\n", "E0015", "expected `->`, found `c`", 13),
    ("move to p quickly\n", "E0014", "unknown motion option `quickly`", 11),
])
def test_an_error_after_a_name_is_said_by_what_the_name_is(snippet, code, message, column):
    d = parse(snippet, "n.arm").diagnostics[0]
    assert (d.code, d.message, d.span.column) == (code, message, column), d
    assert "grip" not in d.help or "grip" in snippet, d.help


@pytest.mark.parametrize("snippet, told", [
    ("up grip 60 %\n", "`up` takes a distance: `up 20 mm`; `grip …` goes on a line of its own"),
    ("move to center(1, 2, 3)\n", "`to` takes a point: `move to (200, 0, 60)`"),
    ("rotate_plate to knob 5\n", "`to` takes an angle: `rotate_plate to 90 deg`"),
    ("move cube A -> B flip by home 2\n", "`by` takes an angle"),
    ("move to (1, 2, 3) in spot 2\n", "`in` takes a time: `in 2 s`"),
])
def test_a_key_word_taken_for_a_value_is_told_what_value_goes_there(snippet, told):
    d = parse(snippet, "k.arm").diagnostics[0]
    assert d.help.startswith(told), d.help


def test_a_name_the_program_defines_is_not_called_a_key_word():
    src = "let center = (200, 0, 50)\nmove to center 5\ntask t(knob) {\n  wait knob 5\n}\n"
    ds = parse(src, "u.arm").diagnostics
    assert [(d.code, d.span.line) for d in ds] == [("E0011", 2), ("E0011", 4)], ds
    assert all("key word" not in d.message for d in ds)


@pytest.mark.parametrize("snippet, code, message", [
    # an LALR state stands for every place with the same items: the example of one place was said
    # at the others ("expected a block" after any number, "expected `->`" after any point)
    ("move cube A -> B in 20 open s\n", "E0016", "expected a unit or an operator, found `open`"),
    ("down 0 mm in 1 by s\n", "E0016", "expected a unit or an operator, found `by`"),
    ("spot A at (150, -100) the\n", "E0011", "expected the end of the statement, found `the`"),
    ("spot A at (150, -100) 0\n", "E0011", "expected the end of the statement, found `0`"),
    ("home pitch -30 deg straight a pose\n", "E0014", "unknown motion option `a`"),
])
def test_an_example_is_said_only_where_the_parser_accepts_what_it_did(snippet, code, message):
    d = parse(snippet, "s.arm").diagnostics[0]
    assert (d.code, d.message) == (code, message), d
    assert "block" not in d.message + d.help and "`->`" not in d.message + d.help


@pytest.mark.parametrize("snippet, close, flip", [
    ("move to (1, 2, 3) pich 0 deg\n", "pitch", False),
    ("move cube A -> B flap toward\n", "flip", True),  # right after a cube move's target, `flip` may stand
    ("move cube A -> B pitch 0 deg flp toward\n", None, False),  # not after an option
    ("home quickly\n", None, False),
])
def test_an_unknown_option_is_told_the_nearest_and_the_options_with_placeholders_that_are_not_names(
        snippet, close, flip):
    d = parse(snippet, "o.arm").diagnostics[0]
    assert d.code == "E0014"
    assert d.help.startswith(f"did you mean `{close}`?") == (close is not None), d.help
    assert ("`flip toward|away|by ANGLE`" in d.help) == flip
    assert "pitch ANGLE, elbow up|down, in TIME" in d.help and "pitch A," not in d.help


@pytest.mark.parametrize("snippet, message, told", [
    ("cube at A\n", "expected `size`, found `at`", "write `cube size 25 mm`"),
    ("paper z 15 mm\n", "expected `at`, found `z`", "write `paper at z 15 mm`"),
    ("pick 0 pen\n", "expected `pen`, found `0`", "write `pick pen`"),
    ("rotate_plate 360 deg\n", "expected `by` or `to`, found `360`", "write `rotate_plate by 90 deg`"),
    ("robot openmanipulator\n", "expected a string, found `openmanipulator`", 'write `robot "openmanipulator-x"`'),
    ("draw on up paper {\n}\n", "expected `paper`, found `up`", "write `draw on paper { … }`"),
    ("line (200, 10)\n", "expected `->`, found end of line", "write `line (x, y) -> (x, y)`"),
    # a clause's word is told how the clause is written, not the statement
    ("move cube A -> B flip 90 deg\n", "expected `away` or `by` or `toward`, found `90`",
     "write `flip toward`, `flip away` or `flip by 90 deg`"),
    ("move to (200, 0, 50) elbow left\n", "expected `down` or `up`, found `left`", "write `elbow up` or `elbow down`"),
    ("flip cube at A toward\n", "expected `by`, found `toward`", "write `flip cube at A by 90 deg`"),
    # `at` is a motion option's word too, but here the statement's own: it was "unknown motion
    # option `A`", its help listing `pitch A` among the options; and the statement's first word is
    # not the clause (`flip A` was told how a cube move's `flip` is written)
    ("flip cube A by 90 deg\n", "expected `at`, found `A`", "write `flip cube at A by 90 deg`"),
    ("flip A by 90 deg\n", "expected `cube`, found `A`", "write `flip cube at A by 90 deg`"),
])
def test_a_word_the_statement_needs_is_named_with_how_the_statement_is_written(snippet, message, told):
    d = parse(snippet, "w.arm").diagnostics[0]
    assert d.message == message and d.help.startswith(told), d


@pytest.mark.parametrize("snippet, told", [
    ("move to (200, 0, 60) blend\n", "`blend` takes a radius: `blend 5 mm`"),
    ("wait\n", "`wait` takes a time: `wait 1 s`"),
    ("arc center (190, 0) radius { 12 from 0 deg to 360 deg\n", "`radius` takes a radius"),
    ("move by (, 20, 0)\n", "a value goes here"),
])
def test_a_value_left_out_is_told_what_value_goes_there(snippet, told):
    d = parse(snippet, "v.arm").diagnostics[0]
    assert d.code == "E0020" and d.message.startswith("expected a value, found") and d.help.startswith(told), d


@pytest.mark.parametrize("snippet, code, message, line", [
    ("home\n}\n", "E0023", "`}` closes no block", 2),
    ("repeat 2 {\n  home\n}\n}\n", "E0023", "`}` closes no block", 4),
    ("{ pitch -60 deg }\n", "E0023", "a block without its statement", 1),
])
def test_a_brace_without_its_block_is_said_so(snippet, code, message, line):
    d = parse(snippet, "b.arm").diagnostics[0]
    assert (d.code, d.message, d.span.line) == (code, message, line), d


@pytest.mark.parametrize("snippet, message, told", [
    ("flipcube at A by 90 deg\n", "unknown statement `flipcube`", "did you mean `flip cube`?"),
    ("spotC at (140, 120)\n", "unknown statement `spotC`", "did you mean `spot C`?"),
    ("homee\n", "unknown statement `homee`", "did you mean `home`?"),
    ("speed 80 mm/s\n", "`speed` is a setting, not a statement", "put it inside `settings { … }`: `settings { speed"),
    ("pen lift 10 mm\n", "`pen lift` is a setting, not a statement", "put it inside `settings { … }`"),
    ("grip force 30 %\n", "`grip force` is a setting, not a statement", "put it inside"),
    ("move to (200, 0, 60)\n  at 40 mm/s\n", "`at` does not start a statement", "`at …` is an option of a motion"),
    ("pitch -60 deg\n", "`pitch` does not start a statement", "`pitch …` is an option of a motion"),
    ("to 0 deg\n", "`to` does not start a statement", "a statement starts with `move`"),
    ("foo 5\n", "unknown statement `foo`", "a statement starts with `move`"),
    ("(130, -150)\n", "a point alone is not a statement", "write `move to (130, -150)` to go there"),
    ("task sq(c) {\n  home\n}\nsq 5\n", "the task `sq` is called without its parentheses", "call it with"),
])
def test_a_statement_that_starts_with_no_statement_word_is_said_by_what_it_starts_with(snippet, message, told):
    d = parse(snippet, "u.arm").diagnostics[0]
    assert d.code == "E0023" and d.message == message and told in d.help, d
    if d.replacement:  # the replacement parses
        fixed = snippet[:d.span.start] + d.replacement + snippet[d.span.end:]
        assert parse('robot "openmanipulator-x"\nspot A at (150, 0)\nspot C at (1, 2)\n' + fixed).program, fixed


def test_the_list_of_statements_is_the_grammars():
    from armscript.interpreter.language.hints import _STATEMENTS_HELP, statement_words
    import re
    assert set(re.findall(r"`([a-z_]+)`", _STATEMENTS_HELP)) == set(statement_words())


def test_a_settings_line_is_not_told_it_is_an_unknown_statement():
    d = parse("settings {\n  speed 5 5\n}\n", "s.arm").diagnostics[0]
    assert d.code == "E0016" and "statement" not in d.message, d


@pytest.mark.parametrize("snippet, told", [
    # what a user of URScript, RAPID, KRL, LOGO or Python writes first, told in this language
    ("sleep 1\n", "`wait 1 s`"), ("delay 2 s\n", "`wait 1 s`"),
    ("for i in 1..3 {\n  home\n}\n", "`repeat N { … }`"), ("while x {\n  home\n}\n", "`repeat N { … }`"),
    ("if x > 3 {\n  home\n}\n", "no conditions"),
    ("def sq(c) {\n  home\n}\n", "`task name(a, b) { … }`"),
    ("gripper open\n", "`grip open`"), ("open\n", "`grip open`"), ("close\n", "`grip close`"),
    ("var d = 5\n", "`let name = 20 mm`"),
    ("set speed 40 mm/s\n", "`settings { speed 40 mm/s }`"),
])
def test_a_statement_another_language_starts_with_is_told_this_ones(snippet, told):
    d = parse('robot "openmanipulator-x"\n' + snippet, "f.arm").diagnostics[0]
    assert d.code == "E0023" and told in d.help, d


def test_no_word_told_as_another_language_s_is_a_statement_of_this_one():
    from armscript.interpreter.language.hints import FOREIGN_WORDS, statement_words

    assert not set(FOREIGN_WORDS) & set(statement_words())
    assert all(k == k.lower() for k in FOREIGN_WORDS)  # looked up by lower case
