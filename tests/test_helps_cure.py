"""A help that names a change is followed, and the error goes: tests/programs/helps holds programs
from a generator of random programs, one for each kind of help that names the pitch, the elbow,
the pen pitch, the pen lift, the profile (in the settings or on the command) or the time to write.
Each error's help is applied to its line (as a user would write it) and the program checked again:
that error is gone from that line.
(The generator found 22 of 302 helps that did not cure: a line's start told its own pitch, a time
tried from the wrong start, a pitch on the edge of what reaches. A later one found 5 of 127 that
did not, a time tried with the command's own `at` kept, and `pick pen` and `return pen` told an
`in` they cannot take.)"""

import re
from pathlib import Path

import pytest

from armscript.interpreter.language.checker import check
from armscript.interpreter.language.parser import parse
from armscript.interpreter.planning.dryrun import dry_run
from armscript.interpreter.planning.reach_help import STILL_HITS

HERE = Path(__file__).parent / "programs" / "helps"
PROGRAMS = sorted(HERE.glob("*.arm"))

_PITCH = re.compile(r"\spitch (-?\d+(\.\d+)?|auto)( deg)?")
_ELBOW = re.compile(r"\selbow (up|down)")
_TIME = re.compile(r"\s(in [\d.]+ s|at [\d.]+ (mm|deg)/s)")
_PROFILE = re.compile(r"\sprofile \w+")


def errors(text: str, name: str):
    checked = check(parse(text, name).program)
    assert checked.ok, checked.diagnostics
    return [d for d in dry_run(checked.program).diagnostics if d.is_error]


def follow(lines: list[str], line: int, help: str, the_time: bool = False) -> tuple[list[str], int] | None:
    """The program's lines with ``help`` done to line ``line`` (1-based), and how far that line
    moved; None for a help that names no change to write (or one that says what does not work).
    ``the_time``: of a help that names the profile first, its time instead."""
    out, at = list(lines), line - 1
    text = out[at]
    if m := re.search(r"set `pitch` \(on the command or in `settings`\) to (-?\d+)°", help):
        text = _PITCH.sub("", text) + f" pitch {m.group(1)} deg"
        if e := re.search(r"use `elbow (up|down)`", help):
            text = _ELBOW.sub("", text) + f" elbow {e.group(1)}"
    elif m := re.search(r"reachable with elbow (up|down) and pitch (-?\d+)°…(-?\d+)°", help):
        middle = (int(m.group(2)) + int(m.group(3))) // 2
        text = _ELBOW.sub("", _PITCH.sub("", text)) + f" elbow {m.group(1)} pitch {middle} deg"
    elif m := re.search(r"set a `pitch` on the `[\w ]+` \(it keeps the tool's without one\) to (-?\d+)°", help):
        text = _PITCH.sub("", text) + f" pitch {m.group(1)} deg"  # `up`, `down`, `move by`: their own pitch
        if e := re.search(r"use `elbow (up|down)`", help):
            text = _ELBOW.sub("", text) + f" elbow {e.group(1)}"
    elif m := re.search(r"give it `pitch (-?\d+) deg`", help):  # E0409: the command's own pitch
        text = _PITCH.sub("", text) + f" pitch {m.group(1)} deg"
    elif m := re.search(r"set `pen pitch` .* to (-?\d+)°", help):
        # the error's own `pick pen`, or the one before; else the line itself (a drawing before any)
        pick = max((k for k in range(at + 1) if out[k].startswith("pick pen")), default=at)
        out.insert(pick, f"settings {{ pen pitch {m.group(1)} deg }}")
        return out, 1
    elif m := re.search(r"a higher `pen lift` \((\d+) mm or more\)", help):
        draw = max(k for k in range(at + 1) if out[k].startswith("draw on paper"))
        out.insert(draw, f"settings {{ pen lift {m.group(1)} mm }}")
        return out, 1
    elif "set `profile quintic` in `settings`" in help:  # `pick pen`, `return pen`: no `in` of their own
        setting = next(k for k, text in enumerate(out) if re.fullmatch(r"\s*profile \w+", text))
        out[setting] = re.sub(r"profile \w+", "profile quintic", out[setting])
        return out, 0
    elif "write `profile quintic` on the command" in help and not the_time:  # a linear motion's step: the profile first
        text = _PROFILE.sub("", text) + " profile quintic"
    elif (m := re.search(r"`in ([\d.]+) s` or more", help)) or (m := re.search(r"without `in` it takes ([\d.]+) s",
                                                                              help)):
        text = _TIME.sub("", text) + f" in {m.group(1)} s"
    else:
        return None
    out[at] = text
    return out, 0


@pytest.mark.parametrize("path", PROGRAMS, ids=[p.stem for p in PROGRAMS])
def test_every_help_that_names_a_change_cures_its_error(path):
    text = path.read_text()
    lines = text.split("\n")
    followed = 0
    for d in errors(text, path.name):
        # a help that names the profile first names the time after it: both cure
        for the_time in (False, True) if "write `profile quintic`" in (d.help or "") else (False,):
            done = follow(lines, d.span.line, d.help or "", the_time)
            if done is None:
                continue
            new, moved = done
            after = [e for e in errors("\n".join(new), path.name)
                     if e.code == d.code and e.span.line == d.span.line + moved]
            assert not after, (d.span.line, d.help, the_time, after[0].message, after[0].label, after[0].help)
            followed += 1
    assert followed, "no help here names a change to write: the program no longer tests one"


def _apply(text: str, edits) -> str:
    for span, new in sorted(edits, key=lambda e: e[0].start, reverse=True):
        text = text[:span.start] + new + text[span.end:]
    return text


@pytest.mark.parametrize("path", PROGRAMS, ids=[p.stem for p in PROGRAMS])
def test_the_editors_quick_fix_makes_the_change_the_help_names_and_cures_its_error(path):
    """The editor offers each such help as a quick fix (``editor.help_edits``): applied to the
    document as the editor would, the error is gone from its command, and the fix does no more than
    the help says (the text outside the edits is the same)."""
    from armscript.interpreter.editor.analysis import analyze
    from armscript.interpreter.editor.features import fixes_in

    text = path.read_text()
    an = analyze(text, str(path))
    fixed = withheld = 0
    for d in [d for d in an.diagnostics if d.is_error]:
        fixes = [f for f in fixes_in(an, d.span.start, d.span.start) if f.diagnostic is d]
        if follow(text.split("\n"), d.span.line, d.help or "") is None or STILL_HITS in (d.help or ""):
            # a help that names nothing to write offers no fix, nor one whose pitch cures the reach
            # but brings a collision (tests/test_check_fix.py)
            assert not fixes, (d.help, fixes)
            withheld += STILL_HITS in (d.help or "")
            continue
        (fix,) = fixes
        new = _apply(text, fix.edits)
        moved = sum(e[1].count("\n") for e in fix.edits if e[0].start <= d.span.start)
        after = [e for e in errors(new, path.name) if e.code == d.code and e.span.line == d.span.line + moved]
        assert not after, (d.span.line, d.help, fix.title, after[0].message, after[0].help)
        fixed += 1
    assert fixed or withheld, "no quick fix here, and none withheld: the program no longer tests one"
