"""The three renderers of diagnostics, against saved output."""

import json

from armscript.interpreter.language.diagnostics import error, render_concise, render_full, render_json, warning
from armscript.interpreter.language.source import SourceFile

SRC = SourceFile("cubes.arm", 'robot "openmanipulator-x"\nspot A at (150, -100)\nmove cube A -> Q\n\tup 5 deg\n')


def test_full_rendering_is_rustc_style():
    d = error("E0303", "`Q` is not a spot", SRC.span(SRC.text.index("Q"), SRC.text.index("Q") + 1), "no such spot",
              help="declare it: `spot Q at (x, y)`", notes=("spots are declared at the top",),
              related=((SRC.span(26, 32), "spot A is here"),))
    assert render_full(d, {"cubes.arm": SRC}) == (
        "error[E0303]: `Q` is not a spot\n"
        " --> cubes.arm:3:16\n"
        "  |\n"
        "2 | spot A at (150, -100)\n"
        "  | ------ spot A is here\n"
        "3 | move cube A -> Q\n"
        "  |                ^ no such spot\n"
        "  |\n"
        "  = note: spots are declared at the top\n"
        "  = help: declare it: `spot Q at (x, y)`")


def test_notes_and_help_line_up_with_the_gutter_of_a_long_file():
    """Past line 9 the gutter widens; `=` stays under `|`, as rustc draws it."""
    text = 'robot "openmanipulator-x"\n' + "home\n" * 10 + "up 20\n"
    src = SourceFile("long.arm", text)
    at = text.index("up 20")
    d = error("E0401", "the `up` target is out of reach", src.span(at, at + 5), "beyond reach",
              notes=("the target is (200, 40, 150) mm",), help="set a `pitch`")
    assert render_full(d, {"long.arm": src}).splitlines() == [
        "error[E0401]: the `up` target is out of reach",
        "  --> long.arm:12:1",
        "   |",
        "12 | up 20",
        "   | ^^^^^ beyond reach",
        "   |",
        "   = note: the target is (200, 40, 150) mm",
        "   = help: set a `pitch`"]


def test_tabs_and_multi_line_spans_keep_the_caret_under_the_text():
    start = SRC.text.index("5 deg")
    d = warning("W0001", "odd", SRC.span(start, start + 5), "here")
    lines = render_full(d, {"cubes.arm": SRC}).splitlines()
    assert lines[3] == "4 |     up 5 deg"
    assert lines[4] == "  |        ^^^^^ here"


def test_concise_and_json():
    d = error("E0201", "expected an angle, found a length", SRC.span(40, 44), "this is a length", help="use deg")
    assert render_concise(d) == "cubes.arm:2:15: error[E0201]: expected an angle, found a length: this is a length"
    (obj,) = json.loads(render_json([d]))
    assert obj["code"] == "E0201" and obj["severity"] == "error" and obj["span"]["line"] == 2
    assert obj["span"]["column"] == 15 and obj["help"] == "use deg" and obj["label"] == "this is a length"
