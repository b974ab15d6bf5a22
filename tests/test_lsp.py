"""`arm lsp`, driven over its real JSON-RPC stdio protocol as an editor drives it: diagnostics
on open and on change at exact ranges with codes, hover, completion, definition, references, the
outline and formatting."""

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("pygls", reason="the language server needs the `lsp` extra (pygls)")

from lsp_client import LspClient  # noqa: E402

from armscript.interpreter.editor import features as F  # noqa: E402
from armscript.interpreter.editor.analysis import analyze  # noqa: E402
from armscript.robot import load_robot  # noqa: E402
from armscript.robot.model import format_intervals_deg  # noqa: E402

PROGRAM = """robot "openmanipulator-x"
cube size 25 mm
spot A at (150, -100)
spot B at (225, 0)
place 2 cubes at A
let lift = 2 cm

# moves the top cube of one spot onto another
task shift(from_spot, to_spot) {
  move cube from_spot -> to_spot
}

shift(A, B)
move to (200, 0, 50 + lift) pitch -45 deg
move cube A -> B
"""


def pos(text: str, needle: str, after: int = 0) -> dict:
    """The LSP position (0-based line, UTF-16 column) of ``needle``'s first character (+ ``after``)."""
    return at(text, text.index(needle) + after)


def at(text: str, offset: int) -> dict:
    """The LSP position of a character offset (the tests' texts are all in the BMP)."""
    line = text.count("\n", 0, offset)
    col = offset - (text.rfind("\n", 0, offset) + 1)
    return {"line": line, "character": col}


@pytest.fixture
def client(tmp_path):
    c = LspClient(tmp_path)
    yield c
    c.close()


def doc(uri: str) -> dict:
    return {"textDocument": {"uri": uri}}


def test_server_says_what_it_can_do(client):
    caps = client.capabilities
    for feature in ("hoverProvider", "completionProvider", "definitionProvider", "referencesProvider",
                    "documentSymbolProvider", "documentFormattingProvider"):
        assert caps.get(feature), feature
    assert caps["textDocumentSync"]["change"] == 2  # incremental


def test_diagnostics_on_open_and_on_change_at_exact_ranges(client, tmp_path):
    text = PROGRAM.replace("move cube A -> B\n", "move cube A -> Bee\nlet unused = 3 mm\n")
    uri = client.open(tmp_path / "p.arm", text)
    diags = client.diagnostics(uri, version=1)
    by_code = {d["code"]: d for d in diags}
    assert set(by_code) == {"E0303", "W0001"}
    bad = by_code["E0303"]
    start = pos(text, "Bee")
    assert bad["range"] == {"start": start, "end": {"line": start["line"], "character": start["character"] + 3}}
    assert bad["severity"] == 1 and bad["source"] == "armscript"
    assert "`Bee` is not a spot" in bad["message"] and "help: " in bad["message"]  # the help text travels along
    unused = by_code["W0001"]
    assert unused["severity"] == 2  # a warning stays a warning
    assert unused["range"]["start"] == pos(text, "unused")

    # fix the name with an incremental edit: the error goes, the warning stays
    edit = {"range": {"start": start, "end": {"line": start["line"], "character": start["character"] + 3}},
            "text": "B"}
    client.notify("textDocument/didChange", {"textDocument": {"uri": uri, "version": 2}, "contentChanges": [edit]})
    assert [d["code"] for d in client.diagnostics(uri, version=2)] == ["W0001"]


def test_world_errors_point_to_the_line_that_caused_them(client, tmp_path):
    # A holds 2 cubes: the task takes one, the next line the other, and a third move finds none
    text = PROGRAM + "move cube A -> B\n"
    uri = client.open(tmp_path / "p.arm", text)
    (d,) = client.diagnostics(uri)
    assert d["code"] == "E0301"
    last = text.rindex("move cube A -> B")
    assert d["range"]["start"] == at(text, last + len("move cube "))
    (rel,) = d["relatedInformation"]
    assert rel["message"] == "its last cube left here"
    assert rel["location"]["uri"] == uri
    assert rel["location"]["range"]["start"]["line"] == text[:text.rindex("move cube A -> B", 0, last)].count("\n")


def test_the_dry_runs_motion_errors_reach_the_editor(client, tmp_path):
    text = PROGRAM + "move to (420, 0, 60)\n"
    uri = client.open(tmp_path / "p.arm", text)
    (d,) = client.diagnostics(uri)
    assert d["code"] == "E0401" and d["severity"] == 1
    assert d["range"]["start"] == pos(text, "move to (420")
    assert d["message"].startswith("the move target is out of reach: 179.8 mm beyond reach")
    assert "help: no pitch and no elbow reaches it" in d["message"]


def test_several_quick_changes_are_checked_once_settled(client, tmp_path):
    uri = client.open(tmp_path / "p.arm", PROGRAM)
    assert client.diagnostics(uri, version=1) == []
    for version, name in enumerate(["C", "Cx", "Cxy"], start=2):  # typing a spot's name, one key at a time
        client.notify("textDocument/didChange", {"textDocument": {"uri": uri, "version": version},
                                                 "contentChanges": [{"text": PROGRAM + f"move cube B -> {name}\n"}]})
    (d,) = client.diagnostics(uri, version=4)
    assert d["code"] == "E0303" and "`Cxy` is not a spot" in d["message"]


def test_hover_tells_values_reach_spots_and_tasks(client, tmp_path):
    uri = client.open(tmp_path / "p.arm", PROGRAM)
    client.diagnostics(uri)

    def hover(needle, after=0):
        return client.request("textDocument/hover", {**doc(uri), "position": pos(PROGRAM, needle, after)})

    h = hover("2 cm")
    assert h["contents"]["kind"] == "markdown" and h["contents"]["value"].startswith("20 mm")
    assert hover("-45 deg")["contents"]["value"].startswith("-45° (an angle, -0.785398 rad)")
    # a point: where it is and the pitches that reach it, as the kinematics says
    point = hover("(200, 0, 50 + lift)")["contents"]["value"]
    assert point.startswith("(200, 0, 70) mm") and "reachable" in point
    up = load_robot().pitch_intervals([[200.0, 0.0, 70.0]], elbow="up")[0]
    assert f"elbow up: {format_intervals_deg(up)}" in point
    # a spot: its position, and the cubes on it at that line (2 before the task took one)
    spot = hover("A, B)")["contents"]["value"]
    assert "(150, -100, 0) mm" in spot and "cubes on it at this line: 2" in spot
    later = hover("A -> B\n", 0)
    assert "cubes on it at this line: 1" in later["contents"]["value"]
    # inside the task, a parameter is the spot it was given
    inside = hover("from_spot -> to_spot")["contents"]["value"]
    assert "**parameter** `from_spot` of task `shift`" in inside and "spot `A`" in inside
    task = hover("shift(A")["contents"]["value"]
    assert "task shift(from_spot, to_spot)" in task and "moves the top cube" in task and "called 1 time" in task
    robot = hover("openmanipulator-x")["contents"]["value"]  # the profile the program runs on
    assert "**robot** `openmanipulator-x`" in robot and "servos: 11, 12, 13, 14, 15" in robot
    assert "control period 10 ms" in robot


def test_completion_knows_the_grammar_and_the_names(client, tmp_path):
    text = PROGRAM + "move \nmove cube A -> \nwait 5\nsettings {\n  sp\n}\nmove to (1, 2, 3) profile \n"
    uri = client.open(tmp_path / "p.arm", text)
    client.diagnostics(uri)

    def labels(needle, after):
        result = client.request("textDocument/completion", {**doc(uri), "position": pos(text, needle, after)})
        return [i["label"] for i in result["items"]]

    assert labels("move \n", 5) == ["by", "cube", "to"]
    spots = labels("move cube A -> \n", 15)
    assert {"A", "B"} <= set(spots) and "lift" not in spots and "move" not in spots
    units = labels("wait 5\n", 6)
    assert {"s", "ms", "mm"} <= set(units)
    assert labels("  sp\n", 4) == ["speed"]
    assert labels("profile \n", 8) == ["linear", "cubic", "quintic", "trapezoid"]
    statement_start = labels("shift(A, B)", 0)
    assert {"move", "home", "shift", "lift", "A"} <= set(statement_start)
    assert "from_spot" not in statement_start  # a parameter is only known inside its task
    inside = labels("move cube from_spot", 10)
    assert {"from_spot", "to_spot", "A", "B"} <= set(inside)


def test_definition_references_and_outline(client, tmp_path):
    uri = client.open(tmp_path / "p.arm", PROGRAM)
    client.diagnostics(uri)
    at_use = pos(PROGRAM, "A, B)")
    found = client.request("textDocument/definition", {**doc(uri), "position": at_use})
    assert found["uri"] == uri and found["range"]["start"] == pos(PROGRAM, "A at")
    refs = client.request("textDocument/references", {**doc(uri), "position": at_use,
                                                      "context": {"includeDeclaration": True}})
    starts = [r["range"]["start"] for r in refs]
    assert starts == [pos(PROGRAM, "A at"), pos(PROGRAM, "A\nlet"), at_use, pos(PROGRAM, "A -> B\n")]
    param = client.request("textDocument/definition", {**doc(uri), "position": pos(PROGRAM, "to_spot\n")})
    assert param["range"]["start"] == pos(PROGRAM, "to_spot)")

    outline = client.request("textDocument/documentSymbol", doc(uri))
    names = [(s["name"], s["kind"]) for s in outline]
    assert ("A", 14) in names and ("lift", 13) in names and ("shift", 12) in names
    task = next(s for s in outline if s["name"] == "shift")
    assert [c["name"] for c in task["children"]] == ["from_spot", "to_spot"]
    assert task["selectionRange"]["start"] == pos(PROGRAM, "shift(from")


def test_formatting_uses_the_formatter(client, tmp_path):
    messy = 'robot "openmanipulator-x"\nspot  A at (150,-100)\nmove to (200,0,50)   pitch -45deg\n'
    uri = client.open(tmp_path / "p.arm", messy)
    client.diagnostics(uri)
    (edit,) = client.request("textDocument/formatting", {**doc(uri), "options": {"tabSize": 2, "insertSpaces": True}})
    from armscript.interpreter.language.formatter import format_program
    from armscript.interpreter.language.parser import parse

    assert edit["newText"] == format_program(parse(messy).program)
    assert edit["range"]["start"] == {"line": 0, "character": 0}
    # an unparsable document is left alone
    client.notify("textDocument/didChange", {"textDocument": {"uri": uri, "version": 2},
                                             "contentChanges": [{"text": "move to (\n"}]})
    options = {"tabSize": 2, "insertSpaces": True}
    assert client.request("textDocument/formatting", {**doc(uri), "options": options}) == []


def test_a_document_never_opened_nor_on_disk_is_answered_as_empty_not_with_a_traceback(client, tmp_path):
    # a request about a file the editor did not open was an internal error carrying the server's traceback
    uri = (tmp_path / "gone.arm").as_uri()
    assert client.request("textDocument/hover", {**doc(uri), "position": {"line": 0, "character": 0}}) is None
    options = {"tabSize": 2, "insertSpaces": True}
    assert client.request("textDocument/formatting", {**doc(uri), "options": options}) == []
    assert client.request("textDocument/documentSymbol", doc(uri)) == []
    # and the server goes on answering for the documents it has
    live = client.open(tmp_path / "p.arm", 'robot "openmanipulator-x"\nhome\n')
    assert client.request("textDocument/hover", {**doc(live), "position": {"line": 0, "character": 1}}) is not None


def test_a_syntax_error_is_reported_where_it_is(client, tmp_path):
    text = 'robot "openmanipulator-x"\nmove to (200, 0, 50\nhome\n'
    uri = client.open(tmp_path / "p.arm", text)
    diags = client.diagnostics(uri)
    assert diags and diags[0]["code"].startswith("E00") and diags[0]["severity"] == 1
    assert diags[0]["range"]["start"]["line"] in (1, 2)


def test_columns_are_utf16_code_units():
    """LSP counts UTF-16 units by default: a character outside the BMP before a span is two."""
    from pygls.workspace import PositionCodec

    from armscript.interpreter.editor.server import span_range
    from armscript.interpreter.language.source import SourceFile

    text = "# 🙂 smile\nmove to (1, 2, 3)  # 🙂 x\n"
    src = SourceFile("t.arm", text)
    x = text.rindex("x")
    rng = span_range(src.span(x, x + 1), PositionCodec(), text.splitlines(True))
    assert (rng.start.line, rng.start.character, rng.end.character) == (1, 24, 25)  # 23 characters, 24 units


def test_without_pygls_the_command_says_what_to_install():
    code = ("import sys; sys.modules['pygls'] = None; sys.modules['pygls.lsp'] = None; "
            "sys.modules['pygls.lsp.server'] = None\nfrom armscript.interpreter.cli import main\n"
            "raise SystemExit(main(['lsp']))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "pip install 'armscript[lsp]'" in done.stderr and "Traceback" not in done.stderr


def test_every_shipped_program_answers_hover_everywhere_without_failing():
    """Every position of every example program: hover, definition and completion give an answer
    or nothing, never an exception (what a user pointing around the file does)."""
    for path in sorted(Path("programs").glob("*.arm")):
        an = analyze(path.read_text(), str(path))
        assert not [d for d in an.diagnostics if d.is_error], path
        step = max(1, len(an.text) // 300)
        for offset in range(0, len(an.text), step):
            F.hover_at(an, offset)
            F.definition_at(an, offset)
            F.completions_at(an, offset)
        assert F.document_symbols(an)


def test_while_a_line_does_not_parse_the_names_and_the_outline_stay(client, tmp_path):
    text = PROGRAM.replace("  move cube from_spot -> to_spot\n", "  move cube \n") + "move to (\n"
    uri = client.open(tmp_path / "p.arm", text)
    diags = client.diagnostics(uri)
    assert diags and all(d["code"].startswith("E00") for d in diags)  # syntax errors only
    outline = [s["name"] for s in client.request("textDocument/documentSymbol", doc(uri))]
    assert {"A", "B", "lift", "shift"} <= set(outline)
    result = client.request("textDocument/completion", {**doc(uri), "position": pos(text, "move cube \n", 10)})
    assert {"from_spot", "to_spot", "A", "B"} <= {i["label"] for i in result["items"]}
    found = client.request("textDocument/definition", {**doc(uri), "position": pos(text, "A, B)")})
    assert found["range"]["start"] == pos(text, "A at")  # the lines that parse are still checked for names


def test_a_dry_run_help_that_names_a_change_is_a_quick_fix_that_writes_it(client, tmp_path):
    """E0401's help names a pitch for a task's move, one that reaches both calls' targets: the code
    action writes it on the command, in the task, and the program then checks clean."""
    text = ('robot "openmanipulator-x"\nsettings { pitch -90 deg }\ntask hop(p) {\n  move to p  # there\n}\n'
            "hop((330, 0, 60))\nhop((300, 100, 60))\n")
    uri = client.open(tmp_path / "h.arm", text)
    diags = client.diagnostics(uri)
    assert [d["code"] for d in diags] == ["E0401", "E0401"]
    start = pos(text, "move to p")
    actions = client.request("textDocument/codeAction", {**doc(uri), "range": {"start": start, "end": start},
                                                         "context": {"diagnostics": diags}})
    titles = {a["title"] for a in actions}
    assert titles == {"Write `pitch -44 deg` on the command"}  # both calls' errors: the same change
    (edit,) = actions[0]["edit"]["changes"][uri]
    assert edit["newText"] == " pitch -44 deg" and edit["range"]["start"] == pos(text, "  # there")
    fixed = text.replace("move to p", "move to p pitch -44 deg")
    client.notify("textDocument/didChange", {"textDocument": {"uri": uri, "version": 2},
                                             "contentChanges": [{"text": fixed}]})
    assert client.diagnostics(uri, version=2) == []


def test_fix_all_makes_every_fix_of_the_document_at_once_as_a_source_action(client, tmp_path):
    """`source.fixAll` (the editor's source actions, or a fix on save): one action with every
    fix's edits; applied, the program checks clean. A quick-fix request does not get it."""
    text = ('robot "openmanipulator-x"\nsettings { pitch -90 deg }\nmove to (250, 0, 350)\n'
            "line (250, 0, 50) -> (250, 100, 50)\n")
    uri = client.open(tmp_path / "all.arm", text)
    diags = client.diagnostics(uri)
    assert [d["code"] for d in diags] == ["E0401", "E0401"]
    anywhere = {"start": pos(text, "move to"), "end": pos(text, "move to")}

    def actions(*only):
        return client.request("textDocument/codeAction", {**doc(uri), "range": anywhere,
                                                          "context": {"diagnostics": diags, "only": list(only)}})

    (fix_all,) = actions("source.fixAll")
    assert fix_all["kind"] == "source.fixAll" and fix_all["title"] == "Fix all: 2 fixes the diagnostics name"
    assert len(fix_all["diagnostics"]) == 2
    assert actions("source") == [fix_all]  # asked for every source action
    assert all(a["kind"] == "quickfix" for a in actions("quickfix"))
    edits = fix_all["edit"]["changes"][uri]
    lines = text.splitlines(keepends=True)

    def offset(p):
        return sum(len(line) for line in lines[:p["line"]]) + p["character"]

    fixed = text
    for e in sorted(edits, key=lambda e: offset(e["range"]["start"]), reverse=True):
        fixed = fixed[:offset(e["range"]["start"])] + e["newText"] + fixed[offset(e["range"]["end"]):]
    assert "move to (250, 0, 350) pitch 32 deg\n" in fixed and "(250, 100, 50) pitch -72 deg\n" in fixed
    client.notify("textDocument/didChange", {"textDocument": {"uri": uri, "version": 2},
                                             "contentChanges": [{"text": fixed}]})
    assert client.diagnostics(uri, version=2) == []
    assert actions("source.fixAll") == []  # nothing left to fix


def test_quick_fixes_replace_a_misspelling_with_what_the_diagnostic_suggests(client, tmp_path):
    text = PROGRAM.replace("move cube A -> B\n", "move cube A -> Bb\nwait 2 sx\n").replace("speed", "sped")
    text = text.replace("let lift = 2 cm", "let lift = 2 cm\nsettings {\n  sped 40 mm/s\n}")
    uri = client.open(tmp_path / "p.arm", text)
    diags = client.diagnostics(uri)
    assert diags

    def fixes(needle, length):
        start = pos(text, needle)
        end = {"line": start["line"], "character": start["character"] + length}
        return client.request("textDocument/codeAction", {**doc(uri), "range": {"start": start, "end": end},
                                                          "context": {"diagnostics": diags}})

    unit = fixes("sx", 2)  # a syntax-level hint: the unit
    assert unit and unit[0]["kind"] == "quickfix"
    (edit,) = unit[0]["edit"]["changes"][uri]
    assert edit["newText"] == "s" and edit["range"]["start"] == pos(text, "sx")
    # fixed, the program parses; then the names: `Bb` is `B`, `sped` is `speed`
    text = text.replace("2 sx", "2 s")
    client.notify("textDocument/didChange", {"textDocument": {"uri": uri, "version": 2},
                                             "contentChanges": [{"text": text}]})
    diags = client.diagnostics(uri, version=2)
    (spot,) = fixes("Bb", 2)
    assert spot["title"] == "Replace `Bb` with `B`" and spot["diagnostics"][0]["code"] == "E0303"
    (setting,) = fixes("sped", 4)
    assert setting["edit"]["changes"][uri][0]["newText"] == "speed"
    assert fixes("move cube A", 4) == []  # nothing to fix there


def test_rename_changes_the_declaration_and_every_use(client, tmp_path):
    uri = client.open(tmp_path / "p.arm", PROGRAM)
    client.diagnostics(uri)
    at = pos(PROGRAM, "A, B)")
    rng = client.request("textDocument/prepareRename", {**doc(uri), "position": at})
    assert rng["start"] == at
    edit = client.request("textDocument/rename", {**doc(uri), "position": at, "newName": "Left"})
    starts = sorted((e["range"]["start"]["line"], e["range"]["start"]["character"]) for e in edit["changes"][uri])
    expect = sorted((p["line"], p["character"]) for p in [pos(PROGRAM, "A at"), pos(PROGRAM, "A\nlet"), at,
                                                          pos(PROGRAM, "A -> B\n")])
    assert starts == expect and all(e["newText"] == "Left" for e in edit["changes"][uri])
    # a parameter is renamed inside its task only
    param = client.request("textDocument/rename", {**doc(uri), "position": pos(PROGRAM, "to_spot)"), "newName": "dst"})
    assert len(param["changes"][uri]) == 2
    # refused: a keyword, a clash, not a name
    for bad in ("move", "B", "2x"):
        with pytest.raises(AssertionError, match="rename failed"):
            client.request("textDocument/rename", {**doc(uri), "position": at, "newName": bad})


def test_the_plan_shows_in_the_editor_times_and_choices(client, tmp_path):
    uri = client.open(tmp_path / "p.arm", PROGRAM)
    client.diagnostics(uri)
    from armscript.interpreter.planning.dryrun import dry_run

    assert analyze(PROGRAM, str(tmp_path / "p.arm")).timing  # the analysis keeps the plan's times
    # hover over a command: its time in the plan, when it runs, what the planner chose
    h = client.request("textDocument/hover", {**doc(uri), "position": pos(PROGRAM, "move cube A -> B\n", 2)})
    text = h["contents"]["value"]
    assert text.startswith("**planned:** ") and " s, from " in text
    # inside the task, called once here: one run
    inside = client.request("textDocument/hover", {**doc(uri), "position": pos(PROGRAM, "move cube from", 2)})
    assert inside["contents"]["value"].startswith("**planned:** ")
    # inlay hints: each command's time at the end of its line, adding up to the program's
    end = {"line": PROGRAM.count("\n"), "character": 0}
    hints = client.request("textDocument/inlayHint", {**doc(uri), "range": {"start": {"line": 0, "character": 0},
                                                                          "end": end}})
    by_line = {h["position"]["line"]: h["label"] for h in hints}
    move_line = pos(PROGRAM, "move to (200")["line"]
    assert by_line[move_line].endswith(" s")
    from armscript.interpreter.language.checker import check as check_program
    from armscript.interpreter.language.parser import parse as parse_program

    program = check_program(parse_program(PROGRAM, "p.arm").program).program
    total = dry_run(program).samples.t_s[-1]
    seconds = sum(float(label.split()[-2]) * (int(label.split()[0]) if "×" in label else 1) for label in by_line.values())
    assert abs(seconds - total) < 0.05 * len(by_line)


def test_signature_help_inside_a_task_call(client, tmp_path):
    text = PROGRAM + "shift(B, \n"
    uri = client.open(tmp_path / "p.arm", text)
    client.diagnostics(uri)
    at = pos(text, "shift(B, \n", len("shift(B, "))
    help_ = client.request("textDocument/signatureHelp", {**doc(uri), "position": at})
    (sig,) = help_["signatures"]
    assert sig["label"] == "task shift(from_spot, to_spot)" and "moves the top cube" in sig["documentation"]
    assert [p["label"] for p in sig["parameters"]] == ["from_spot", "to_spot"]
    assert help_["activeParameter"] == 1  # the second argument is being typed
    first = client.request("textDocument/signatureHelp", {**doc(uri), "position": pos(text, "A, B)", 0)})
    assert first["activeParameter"] == 0
    # a point is not a call
    assert client.request("textDocument/signatureHelp", {**doc(uri), "position": pos(text, "200, 0, 50", 1)}) is None


def test_a_feature_that_fails_answers_null_and_says_so_in_the_log_not_with_a_traceback():
    pytest.importorskip("pygls")
    from pygls.exceptions import JsonRpcInvalidParams

    from armscript.interpreter.editor.server import _guarded

    class Server:
        def __init__(self):
            self.handlers, self.logged = {}, []

        def feature(self, name, options=None):
            return lambda handler: self.handlers.setdefault(name, handler)

        def window_log_message(self, params):
            self.logged.append(params.message)

    server = Server()
    feature = _guarded(server)

    @feature("textDocument/hover")
    def broken(ls, params):
        raise KeyError("a bug")

    @feature("textDocument/rename")
    def refused(ls, params):
        raise JsonRpcInvalidParams("not a name")

    assert server.handlers["textDocument/hover"](server, None) is None
    assert len(server.logged) == 1 and "textDocument/hover failed (KeyError" in server.logged[0]
    with pytest.raises(JsonRpcInvalidParams):  # the protocol's own answers go through
        server.handlers["textDocument/rename"](server, None)


def test_a_request_refused_on_purpose_leaves_no_traceback_in_the_servers_log():
    pytest.importorskip("pygls")
    import logging
    import sys as _sys

    from pygls.exceptions import JsonRpcInvalidParams

    from armscript.interpreter.editor.server import _NotAFailure

    def record(exc):
        try:
            raise exc
        except Exception:
            return logging.LogRecord("pygls.protocol.json_rpc", logging.ERROR, __file__, 1, "Exception occurred", (),
                                     _sys.exc_info())

    keep = _NotAFailure()
    assert not keep.filter(record(JsonRpcInvalidParams("not a name")))  # a rename refused: an answer
    assert keep.filter(record(KeyError("a bug")))  # a failure stays in the log
