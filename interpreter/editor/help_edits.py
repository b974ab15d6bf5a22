"""The change a diagnostic's help names, as an edit the editor can make (a quick fix).

The dry run's helps are tried before they are said (docs/planning.md): "set `pitch` (on the
command or in `settings`) to -44°", "give it `pitch -60 deg`", "use `elbow down` and ...",
"`in 2.4 s` or more", "set `pen pitch` (in `settings` ...) to -63°", "a higher `pen lift` (12 mm
or more)", "set `profile quintic` in `settings`", "write `profile quintic` on the command".
``help_changes`` reads what such a help asks for (nothing, where it says the change brings a
collision); ``help_edits`` turns it into text edits of the document: an option written on the
command (replacing the one it has), or a setting changed where the program sets it last before
the command, else a `settings` line put before it. tests/test_lsp.py follows every such quick
fix in tests/programs/helps and checks that its error is gone, as tests/test_helps_cure.py does
with the help's own words.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..language import ast
from ..planning.reach_help import STILL_HITS
from .analysis import statements_at

_NUMBER = r"(-?\d+(?:\.\d+)?)"
#: (pattern, what it asks for): options on the command ("option", kind, value) or settings ("setting", key, value)
_HELPS = (
    (re.compile(r"reachable with elbow (up|down) and pitch " + _NUMBER + "°…" + _NUMBER + "°"), "middle"),
    (re.compile(r"set `pitch` \(on the command or in `settings`\) to " + _NUMBER + "°"), "pitch"),
    (re.compile(r"set a `pitch` on the `[\w ]+` \(it keeps the tool's without one\) to " + _NUMBER + "°"), "pitch"),
    (re.compile(r"give it `pitch " + _NUMBER + " deg`"), "pitch"),
    (re.compile(r"set `pen pitch` \(in `settings`[^)]*\) to " + _NUMBER + "°"), "pen pitch"),
    (re.compile(r"a higher `pen lift` \(" + _NUMBER + " mm or more\\)"), "pen lift"),
    (re.compile(r"write `profile (quintic)` on the command"), "profile option"),
    (re.compile(r"`in " + _NUMBER + " s` or more"), "in"),
    (re.compile(r"without `in` it takes " + _NUMBER + " s"), "in"),  # the time at the set speeds
    (re.compile(r"set `profile (quintic)` in `settings`"), "profile"),
)
_ELBOW = re.compile(r"use `elbow (up|down)`")
_OPTION_WORDS = {"pitch": "deg", "in": "s"}
_SETTING_WORDS = {"pen pitch": " deg", "pen lift": " mm", "profile": ""}


@dataclass(frozen=True)
class Change:
    """One thing a help asks for: ``where`` "option" (written on the command) or "setting" (in
    `settings`), the option's kind or the setting's key, and its value as the language writes it."""

    where: str
    key: str
    value: str


@dataclass(frozen=True)
class Edit:
    start: int  # character offsets into the document
    end: int
    text: str


def help_changes(help_text: str | None) -> list[Change]:
    """What ``help_text`` asks to write, or [] for a help that names no change to write."""
    text = help_text or ""
    if STILL_HITS in text:  # the change cures the reach, not the collision it brings
        return []
    for pattern, kind in _HELPS:
        m = pattern.search(text)
        if m is None:
            continue
        if kind == "middle":  # the middle of the pitches the other elbow reaches there
            middle = (float(m.group(2)) + float(m.group(3))) / 2
            return [Change("option", "elbow", m.group(1)), Change("option", "pitch", f"{round(middle):g} deg")]
        if kind in _SETTING_WORDS:
            return [Change("setting", kind, f"{m.group(1)}{_SETTING_WORDS[kind]}")]
        if kind == "profile option":
            return [Change("option", "profile", m.group(1))]
        out = [Change("option", kind, f"{m.group(1)} {_OPTION_WORDS[kind]}")]
        if elbow := _ELBOW.search(text):
            out.insert(0, Change("option", "elbow", elbow.group(1)))
        return out
    return []


def help_title(changes: list[Change]) -> str:
    """The quick fix's title: "Write `elbow down pitch -62 deg` on the command"."""
    options = " ".join(f"{c.key} {c.value}" for c in changes if c.where == "option")
    settings = ", ".join(f"`{c.key} {c.value}`" for c in changes if c.where == "setting")
    return f"Write `{options}` on the command" if options else f"Set {settings} in `settings`"


def help_edits(program: ast.Program | None, source, diagnostic) -> list[Edit]:
    """The edits of ``source`` (the SourceFile ``program`` was parsed from) that make the change
    ``diagnostic``'s help names, or [] when it names none or its command is not in the document."""
    changes = help_changes(diagnostic.help)
    span = diagnostic.span
    if not changes or span is None or span.file != source.path or program is None:
        return []
    chain = statements_at(program, span.start)
    if not chain:
        return []
    command = chain[-1]
    if changes[0].where == "setting":
        return _setting_edits(program, source.text, chain, changes)
    if not hasattr(command, "options"):
        return []
    return _option_edits(source.text, command, changes)


def _option_edits(text: str, command, changes: list[Change]) -> list[Edit]:
    """Each change written on ``command``: its option of that kind replaced, else added at its end;
    a time (`in`) replaces a speed (`at`) too, which it cannot stand beside."""
    edits, added = [], []
    for change in changes:
        drop = {change.key} | ({"at"} if change.key == "in" else set())
        mine = [o for o in command.options if o.kind in drop]
        if mine:
            first, *rest = mine
            edits.append(Edit(first.span.start, first.span.end, f"{change.key} {change.value}"))
            edits += [_removal(text, o.span) for o in rest]
        else:
            added.append(f"{change.key} {change.value}")
    if added:
        end = command.span.end
        edits.append(Edit(end, end, " " + " ".join(added)))
    return edits


def _removal(text: str, span) -> Edit:
    """Removing an option and the space before it."""
    start = span.start
    while start > 0 and text[start - 1] in " \t":
        start -= 1
    return Edit(start, span.end, "")


def _setting_edits(program: ast.Program, text: str, chain: list, changes: list[Change]) -> list[Edit]:
    """Each setting changed where the program sets it last before the command (the last of
    ``chain``, the statements that hold it; a stroke's drawing, or for taking and returning the
    pen the first drawing, whose `pen pitch` they take), else set on a line of its own before it."""
    command = chain[-1]
    drawing = next((s for s in chain if isinstance(s, ast.Draw)), None)  # a stroke's: its drawing's
    before = drawing or command
    if changes[0].key == "pen pitch" and isinstance(command, (ast.PickPen, ast.ReturnPen)):
        drawing = next((s for s in program.statements if isinstance(s, ast.Draw)), None)
        before, chain = (drawing, [drawing]) if drawing is not None else (command, chain)
    # the settings blocks that run before it: at the top level, and in the blocks that hold it
    blocks = [program.statements] + [getattr(s, "body", ()) for s in chain]
    settings = sorted((s for body in blocks for s in body if isinstance(s, ast.Settings)
                       and s.span.end <= before.span.start), key=lambda s: s.span.start)
    edits = []
    for change in changes:
        last = None
        for s in settings:
            last = next((i for i in reversed(s.items) if i.key == change.key), last)
        if last is not None and _set_between(program, change.key, last.span.end, before.span.start):
            last = None  # another may set it after that one (in a repeat, a task called): set it just before
        if last is not None:
            edits.append(Edit(last.span.start, last.span.end, f"{change.key} {change.value}"))
        else:
            line_start = text.rfind("\n", 0, before.span.start) + 1
            indent = text[line_start:before.span.start]
            indent = indent if not indent.strip() else ""
            newline = "\r\n" if "\r\n" in text else "\n"  # the document's own line ending
            edits.append(Edit(line_start, line_start, f"{indent}settings {{ {change.key} {change.value} }}{newline}"))
    return edits


def _statements(body):
    """Every statement of ``body`` and of the blocks in it, nested."""
    for s in body:
        yield s
        yield from _statements(getattr(s, "body", ()) or ())


def _sets(body, key: str) -> bool:
    return any(isinstance(s, ast.Settings) and any(i.key == key for i in s.items) for s in _statements(body))


def _set_between(program: ast.Program, key: str, start: int, end: int) -> bool:
    """Whether the setting ``key`` may be set again between offsets ``start`` and ``end`` as the
    program runs: a `settings` in any block written there (a repeat's, a task's), or a call there
    of a task that sets it."""
    tasks = {s.name.text: s for s in _statements(program.statements) if isinstance(s, ast.TaskDef)}
    for s in _statements(program.statements):
        if not start <= s.span.start < end:
            continue
        if isinstance(s, ast.Settings) and any(i.key == key for i in s.items):
            return True
        if isinstance(s, ast.Call) and s.name.text in tasks and _sets(tasks[s.name.text].body, key):
            return True
    return False


def diagnostic_fix(program: ast.Program | None, source, diagnostic) -> tuple[str, list[Edit]] | None:
    """(title, edits) of the one fix ``diagnostic`` offers, or None: its ``replacement`` of its own
    span ("Replace `Bb` with `B`"), else the change its help names (``help_edits``)."""
    span = diagnostic.span
    if span is None or span.file != source.path:
        return None
    if diagnostic.replacement:
        return (f"Replace `{source.text[span.start:span.end]}` with `{diagnostic.replacement}`",
                [Edit(span.start, span.end, diagnostic.replacement)])
    edits = help_edits(program, source, diagnostic)
    return (help_title(help_changes(diagnostic.help)), edits) if edits else None


def apply_fixes(program: ast.Program | None, source, diagnostics) -> tuple[str, list]:
    """``source``'s text with every fix of ``diagnostics`` made (``arm check --fix``), and the
    (diagnostic, title) of each fix made (``fix_edits``)."""
    made, done = fix_edits(program, source, diagnostics)
    return apply_edits(source.text, made), done


def apply_edits(text: str, edits: list[Edit]) -> str:
    """``text`` with ``edits`` of it (none overlapping) made."""
    for e in sorted(edits, key=lambda e: (e.start, e.end), reverse=True):
        text = text[:e.start] + e.text + text[e.end:]
    return text


def fix_edits(program: ast.Program | None, source, diagnostics) -> tuple[list[Edit], list]:
    """The edits that make every fix of ``diagnostics`` at once (none overlapping another), and
    the (diagnostic, title) of each fix they make. A fix whose edits overlap one made already is
    left for the next round (its diagnostic may be another's consequence); one that makes the same
    edits as one made (two calls of a task's statement) is made once."""
    made: list[Edit] = []
    done = []
    for d in diagnostics:
        fix = diagnostic_fix(program, source, d)
        if fix is None:
            continue
        title, edits = fix
        if all(e in made for e in edits):
            continue
        if any(_overlap(e, m) for e in edits for m in made):
            continue
        made += edits
        done.append((d, title))
    return made, done


#: what the arm would hit (the table, an object, itself): what a change of its posture can bring
COLLISION_CODES = frozenset({"E0404", "E0408", "E0409"})
#: the changes that move the arm another way, not only at another time
POSTURE_KEYS = frozenset({"pitch", "elbow", "pen pitch", "pen lift"})


def shifted(offset: int, edits: list[Edit]) -> int:
    """Where the character at ``offset`` of a text is once ``edits`` of it (none overlapping) are
    made: an insertion at ``offset`` itself comes before it."""
    return offset + sum(len(e.text) - (e.end - e.start) for e in edits if e.end <= offset)


def collision_left(program: ast.Program | None, source, diagnostic, edits: list[Edit], before, after) -> object | None:
    """The error of ``after`` (the diagnostics of ``source`` with ``edits`` made, this fix's and the
    others of its round) that says the arm would hit something (COLLISION_CODES) in the command
    ``diagnostic``'s fix changed, and that ``before`` (the diagnostics of ``source``) did not say
    there, when that fix moves the arm another way (POSTURE_KEYS): such a fix trades its error for
    a collision, which cures nothing, so `arm check --fix` does not make it. None when there is
    none, or the fix is a replacement or only a time."""
    if diagnostic.replacement or program is None or diagnostic.span is None:
        return None
    if not any(c.key in POSTURE_KEYS for c in help_changes(diagnostic.help)):
        return None
    chain = statements_at(program, diagnostic.span.start)
    if not chain:
        return None
    span = chain[-1].span
    had = {(d.code, d.message) for d in _errors_within(before, source.path, span.start, span.end)}
    return next((d for d in _errors_within(after, source.path, shifted(span.start, edits), shifted(span.end, edits))
                 if d.code in COLLISION_CODES and (d.code, d.message) not in had), None)


def _errors_within(diagnostics, path: str, start: int, end: int) -> list:
    """The errors of ``diagnostics`` that start in ``path`` between offsets ``start`` and ``end``."""
    return [d for d in diagnostics if d.is_error and d.span is not None and d.span.file == path
            and start <= d.span.start <= end]


def _overlap(a: Edit, b: Edit) -> bool:
    """Whether two edits touch the same text (or insert at one place)."""
    if a.start == a.end or b.start == b.end:
        return a.start <= b.end and b.start <= a.end
    return a.start < b.end and b.start < a.end
