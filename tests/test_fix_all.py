"""The editor's "Fix all" (`source.fixAll`, what a fix on save runs) makes what `arm check --fix`
makes: round after round, each checked again, a fix that would bring a collision into its own
command left out, and says so. Its edits replace only the lines that change."""

import dataclasses
from armscript.interpreter.cli import main
from armscript.interpreter.editor import fix_rounds
from armscript.interpreter.editor.analysis import analyze
from armscript.interpreter.editor.features import fix_all
from armscript.interpreter.pipeline import check_file

from test_check_fix import BESIDE_THE_STACK


def applied(text: str, edits) -> str:
    for span, new in sorted(edits, key=lambda e: e[0].start, reverse=True):
        text = text[:span.start] + new + text[span.end:]
    return text


#: a misspelled spot: the check stops at it, so the dry run's errors (two moves out of reach at
#: the settings' pitch) come to light only once it is fixed, in the second round
TWO_ROUNDS = ('robot "openmanipulator-x"\nspot far at (250, 0)\nsettings {\n  pitch -90 deg\n}\n'
              "move to far + (0, 0, 350)\nmove to fra + (0, 0, 50)\n")


def test_fix_all_makes_the_fixes_of_every_round_as_check_fix_does(tmp_path, capsys):
    """The first round's fix (the spot's name) brings the next errors to light: Fix all makes
    those too, as `arm check --fix` does. One round left two errors with a fix."""
    path = tmp_path / "two.arm"
    path.write_text(TWO_ROUNDS)
    an = analyze(TWO_ROUNDS, str(path))
    assert [d.code for d in an.diagnostics if d.is_error] == ["E0101"]
    title, edits, fixed_diagnostics = fix_all(an)
    in_the_editor = applied(an.text, edits)
    main(["check", "--fix", str(path)])
    made = [line for line in capsys.readouterr().out.splitlines() if line.startswith("fixed ")]
    assert len(made) == 3 and in_the_editor == path.read_text()
    assert "move to far + (0, 0, 50) pitch" in in_the_editor and "move to far + (0, 0, 350) pitch" in in_the_editor
    assert title == "Fix all: 3 fixes the diagnostics name"
    assert fixed_diagnostics == [d for d in an.diagnostics if d.is_error]  # the document's own: the first round's
    after = analyze(in_the_editor, str(path))
    assert [d for d in after.diagnostics if d.is_error] == [] and fix_all(after) is None
    # whole lines, and only those that change
    lines = an.text.splitlines(keepends=True)
    for span, new in edits:
        assert span.start in {sum(map(len, lines[:k])) for k in range(len(lines) + 1)}
        assert an.text[span.start:span.end] != new


def unforeseeing(d):
    """``d`` with its help made not to know that its pitch brings the arm into something (its last
    words cut), as a help that tried no pitch on the program would not."""
    return dataclasses.replace(d, help=d.help.split(", but the arm")[0]) if d.help else d


def unforeseen_analysis(monkeypatch, text: str, path: str):
    """The editor's analysis of ``text``, and every check of a fix round, with unforeseeing helps."""
    def check(path, **kw):
        parsed, checked, diags, dry = check_file(path, **kw)
        return parsed, checked, [unforeseeing(d) for d in diags], dry

    monkeypatch.setattr(fix_rounds, "check_file", check)
    an = analyze(text, path)
    assert any("would then hit" in (d.help or "") for d in an.diagnostics)
    an.diagnostics = [unforeseeing(d) for d in an.diagnostics]
    return an


def test_fix_all_leaves_out_a_fix_that_would_bring_a_collision_and_says_so(monkeypatch, tmp_path):
    """The drawing's pen pitch brings the gripper into the stack, which its help is made not to
    know: Fix all does not make it, as `arm check --fix` does not ("not fixed ...")."""
    an = unforeseen_analysis(monkeypatch, BESIDE_THE_STACK, str(tmp_path / "beside.arm"))
    assert fix_all(an) is None  # its only fix left out: nothing to make
    rounds = fix_rounds.fixed_source(an.source, (an.program, an.diagnostics))
    assert rounds.made == [] and len(rounds.declined) == 1 and "E0408" in rounds.declined[0]


def test_fix_all_names_the_fixes_left_out_beside_the_ones_it_makes(monkeypatch, tmp_path):
    """A move out of reach at its pitch after the drawing above: its pitch is made, the pen
    pitch's is not, and the title says both."""
    text = BESIDE_THE_STACK + "move to (250, 0, 350) pitch -90 deg\n"
    an = unforeseen_analysis(monkeypatch, text, str(tmp_path / "beside.arm"))
    title, edits, fixed_diagnostics = fix_all(an)
    assert title == "Fix all: 1 fix the diagnostics name (1 other not made: the arm would then hit something)"
    assert applied(an.text, edits) == text.replace("pitch -90 deg", "pitch 32 deg")
    assert [d.span.line for d in fixed_diagnostics] == [text.count("\n")]
