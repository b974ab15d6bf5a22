"""`arm check --fix` and `--diff` as a user runs them: the fixes the diagnostics name (a
misspelling's replacement, a dry run help's pitch, elbow, time or setting) made in the file, the
program checked again, and what is left reported; `--diff` shows the same fixes and changes
nothing; `--format json` gives each diagnostic's fix as edits."""

import dataclasses
import difflib
import io
import json
import re
import shutil
from pathlib import Path

import pytest

from armscript.interpreter.cli import main
from armscript.interpreter.editor.help_edits import diagnostic_fix
from armscript.interpreter.planning.reach_help import STILL_HITS
from armscript.interpreter.pipeline import check_file

HELPS = sorted((Path(__file__).parent / "programs" / "helps").glob("*.arm"))


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def fixable_errors(path: Path) -> tuple[list, list]:
    """(errors, errors that offer a fix) of a program as `arm check` finds them."""
    parsed, _, diags, _ = check_file(str(path))
    errors = [d for d in diags if d.is_error]
    return errors, [d for d in errors if diagnostic_fix(parsed.program, parsed.source, d) is not None]


@pytest.mark.parametrize("program", HELPS, ids=lambda p: p.stem)
def test_fix_makes_every_fix_and_leaves_no_error_that_has_one(program, tmp_path, capsys):
    path = tmp_path / program.name
    shutil.copy(program, path)
    before, fixable = fixable_errors(path)
    if not fixable:  # every help here names a pitch that reaches but hits something: no fix is offered
        assert any(STILL_HITS in (d.help or "") for d in before), program.name
        code, out, _ = run(capsys, "check", "--fix", str(path))
        assert code == 1 and "fixed" not in out and path.read_text() == program.read_text()
        return

    code, out, _ = run(capsys, "check", "--fix", str(path))

    fixed = [line for line in out.splitlines() if line.startswith("fixed ")]
    assert fixed and all(f"{path}:" in line for line in fixed)
    after, still_fixable = fixable_errors(path)
    assert not still_fixable, [d.message for d in still_fixable]  # the rounds ran until none was left
    assert len(after) < len(before)
    assert code == (1 if after else 0)
    assert path.read_text() != program.read_text()


@pytest.mark.parametrize("program", HELPS[::4], ids=lambda p: p.stem)
def test_diff_shows_the_fixes_fix_makes_and_changes_no_file(program, tmp_path, capsys):
    shown, written = tmp_path / "shown" / program.name, tmp_path / "written" / program.name
    for path in (shown, written):
        path.parent.mkdir()
        shutil.copy(program, path)

    code, diff, err = run(capsys, "check", "--diff", str(shown))
    assert code == 1 and "would be made" in err
    assert shown.read_text() == program.read_text()
    run(capsys, "check", "--fix", str(written))

    original = program.read_text().splitlines(keepends=True)
    assert original[-1].endswith("\n")  # (a last line without one is marked as diff marks it)
    expected = "".join(difflib.unified_diff(original, written.read_text().splitlines(keepends=True),
                                            str(shown), str(shown)))
    assert diff == expected


def test_a_misspelled_spot_is_replaced_and_the_program_then_checks(tmp_path, capsys):
    path = tmp_path / "typo.arm"
    path.write_text('robot "openmanipulator-x"\nspot A at (200, 0)\nspot B at (200, 80)\n'
                    "place cube at A\nmove cube Aa -> B\n")
    code, out, err = run(capsys, "check", "--fix", str(path))
    assert f"fixed {path}:5:11: E0303: Replace `Aa` with `A`" in out, out + err
    assert "move cube A -> B\n" in path.read_text()
    assert code == 0 and f"{path}: ok" in out


#: a drawing beside a stack of three cubes: the pen pitch that reaches it brings the gripper into
#: the stack, as every other pitch does (tests/test_reach_help.py)
BESIDE_THE_STACK = ('robot "openmanipulator-x"\ncube size 25 mm\nspot a at (150, -100)\nplace 3 cubes at a\n'
                    "pen holder at (60, -160, 45)\npaper at z 10 mm\npick pen\ndraw on paper {\n"
                    "  line (234, -125) -> (279, -140)\n  arc center (234, -125) radius 14 from 0 deg to 180 deg\n}\n"
                    "return pen\n")


def test_a_help_whose_pitch_reaches_but_hits_something_offers_no_fix_and_the_file_is_left(tmp_path, capsys):
    """The help names the pitch that cures the reach and says the arm would then hit the stack:
    writing it would trade one error for two, so neither --fix nor --diff nor the JSON's fix makes it."""
    path = tmp_path / "beside.arm"
    path.write_text(BESIDE_THE_STACK)
    code, out, err = run(capsys, "check", "--fix", str(path))
    assert code == 1 and "fixed" not in out and "error[E0401]" in err and "would then hit the stack" in err
    assert path.read_text() == BESIDE_THE_STACK
    assert run(capsys, "check", "--diff", str(path))[::2] == (0, "no fixes to make\n")
    code, out, _ = run(capsys, "check", "--format", "json", str(path))
    assert [(d["code"], d["fix"]) for d in json.loads(out)] == [("E0401", None)]


def test_a_fix_that_would_bring_a_collision_its_help_did_not_foresee_is_not_made(monkeypatch, tmp_path, capsys):
    """--fix checks each round's text: a pitch (or elbow, pen pitch, pen lift) that puts the arm
    into something in the command it was written for cures nothing, so it is not made, and it is
    said why ("not fixed ... (with it, the arm would hit the stack at a: E0408)"). Here the help is
    made not to know (its last words cut), as a help that tried no pitch on the program would not."""
    import armscript.interpreter.cli.program as program
    import armscript.interpreter.editor.fix_rounds as fix_rounds

    def unforeseeing(path, **kw):
        parsed, checked, diags, dry = check_file(path, **kw)
        return parsed, checked, [dataclasses.replace(d, help=d.help.split(", but the arm")[0]) if d.help else d
                                 for d in diags], dry

    monkeypatch.setattr(program, "check_file", unforeseeing)
    monkeypatch.setattr(fix_rounds, "check_file", unforeseeing)
    path = tmp_path / "beside.arm"
    path.write_text(BESIDE_THE_STACK)
    code, out, err = run(capsys, "check", "--fix", str(path))
    assert path.read_text() == BESIDE_THE_STACK and code == 1
    assert "\nfixed " not in "\n" + out
    assert re.search(rf"^not fixed {re.escape(str(path))}:8:1: E0401: Set `pen pitch -?\d+ deg` in `settings` "
                     r"\(with it, the arm would hit the stack at a: E0408\)$", out, re.M), out
    code, diff, err = run(capsys, "check", "--diff", str(path))
    assert code == 0 and diff == "" and "not fixed" in err and err.endswith("no fixes to make\n")


def test_a_pitch_fix_is_made_where_its_command_hit_the_table_before_it_too(tmp_path, capsys):
    """The `move by` ends in the table and passes through the stack: the help's pitch keeps it
    clear of the stack, and is made; the table, which no pitch changes, was hit before the fix as
    after it, so it is not the fix's doing (it is left, with its own help)."""
    path = tmp_path / "below.arm"
    path.write_text('robot "openmanipulator-x"\ncube size 25 mm\nspot a at (150, -100)\nplace 3 cubes at a\n'
                    "move to (309, -181, 45) pitch auto\nsettings { pitch -62 deg }\nmove by (-73, -23, -51)\n")
    assert sorted(d.code for d in fixable_errors(path)[0]) == ["E0404", "E0408"]
    code, out, err = run(capsys, "check", "--fix", str(path))
    assert re.search(rf"^fixed {re.escape(str(path))}:7:1: E0408: Write `pitch -?\d+ deg` on the command$", out, re.M)
    assert "not fixed" not in out and code == 1
    assert [d.code for d in fixable_errors(path)[0]] == ["E0404"]


def test_a_program_without_fixes_is_not_written(tmp_path, capsys):
    path = tmp_path / "clean.arm"
    path.write_text('robot "openmanipulator-x"\nmove to (200, 0, 80)\n')
    stamp = path.stat().st_mtime_ns
    code, out, _ = run(capsys, "check", "--fix", str(path))
    assert code == 0 and "fixed" not in out and f"{path}: ok" in out
    assert path.stat().st_mtime_ns == stamp
    code, diff, err = run(capsys, "check", "--diff", str(path))
    assert (code, diff, err) == (0, "", "no fixes to make\n")


def test_fix_on_the_standard_input_is_bad_usage_and_diff_reads_it(monkeypatch, capsys):
    text = (HELPS[0]).read_text()
    monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(text.encode())))
    code, _, err = run(capsys, "check", "--fix", "-")
    assert code == 2 and "`--diff`" in err
    code, diff, _ = run(capsys, "check", "--diff", "-")
    assert code == 1 and diff.startswith("--- <stdin>\n+++ <stdin>\n")


def test_json_gives_each_fix_as_edits_of_the_checked_text(tmp_path, capsys):
    program = next(p for p in HELPS if p.stem == "target_other_elbow")
    code, out, _ = run(capsys, "check", "--format", "json", str(program))
    items = json.loads(out)
    assert code == 1 and all("fix" in item for item in items)
    fixes = [item["fix"] for item in items if item["fix"]]
    assert fixes and all(item["fix"] is None for item in items if item["severity"] == "warning")
    text = program.read_text()
    lines = text.splitlines(keepends=True)
    def offset(line, column):
        return sum(len(text) for text in lines[:line - 1]) + column - 1

    edits = [(offset(e["span"]["line"], e["span"]["column"]), offset(e["span"]["end_line"], e["span"]["end_column"]),
              e["text"]) for fix in fixes for e in fix["edits"]]
    for start, end, new in sorted(edits, reverse=True):  # from the end, so each span is the checked text's
        text = text[:start] + new + text[end:]
    assert "elbow up" in text and fixes[0]["title"].startswith("Write `elbow up pitch")
    fixed = tmp_path / program.name
    fixed.write_text(text)
    assert fixable_errors(fixed) == ([], [])


@pytest.mark.parametrize("command", [["check", "--fix"], ["fmt"]])
def test_a_program_edited_through_a_symbolic_link_keeps_the_link(command, tmp_path, capsys):
    program = next(p for p in HELPS if p.stem == "target_pitch")
    real = tmp_path / "real" / "prog.arm"
    real.parent.mkdir()
    before = program.read_text().replace("move to", "move   to")  # spaces for fmt to take out
    real.write_text(before)
    link = tmp_path / "prog.arm"
    link.symlink_to(real)
    run(capsys, *command, str(link))
    assert link.is_symlink() and link.resolve() == real
    assert real.read_text() != before  # the file it names was rewritten


def test_a_file_with_windows_line_endings_keeps_them(tmp_path, capsys):
    program = next(p for p in HELPS if p.stem == "drawing_pen_pitch")  # a settings line is written in
    path = tmp_path / "crlf.arm"
    path.write_bytes(program.read_bytes().replace(b"\n", b"\r\n"))
    code, out, _ = run(capsys, "check", "--fix", str(path))
    data = path.read_bytes()
    assert code == 0 and b"settings { pen pitch" in data and out.count("fixed ") == 2
    assert data.count(b"\n") == data.count(b"\r\n") == program.read_bytes().count(b"\n") + 1


@pytest.mark.parametrize("between", [
    "repeat 2 {\n  settings { pen pitch -52 deg }\n}\n",  # a repeat's settings outlast it
    "task low() {\n  settings { pen pitch -52 deg }\n}\nlow()\n",  # so do a called task's
])
def test_a_setting_set_again_after_the_last_settings_line_is_written_just_before_the_command(between, tmp_path,
                                                                                             capsys):
    """The help's `pen pitch` changed in the top-level `settings` would be set again by the block
    between (the fix then cured nothing): it is written on a line just before the drawing."""
    path = tmp_path / "again.arm"
    path.write_text('robot "openmanipulator-x"\npen holder at (60, -160, 45)\npaper at z 10 mm\n'
                    f"settings {{ pen pitch -41 deg }}\n{between}pick pen\ndraw on paper {{\n"
                    "  line (296, -120) -> (336, -155)\n  arc center (296, -120) radius 35 from 0 deg to 180 deg\n}\n"
                    "return pen\n")
    code, out, _ = run(capsys, "check", "--fix", str(path))
    text = path.read_text()
    assert code == 0 and f"{path}: ok" in out, out
    assert "settings { pen pitch -41 deg }" in text  # left as it was
    assert re.search(r"pick pen\nsettings \{ pen pitch -?\d+ deg \}\ndraw on paper", text), text
