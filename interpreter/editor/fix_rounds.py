"""``fixed_source``: a program with every fix its diagnostics name made, round after round.

What `arm check --fix` (and `--diff`) and the editor's "Fix all" (``features.fix_all``) make: the
fixes of one round at once (``help_edits.fix_edits``), then the check again, since a fix can bring
the next command's error to light, until no error with a fix is left. A fix that moves the arm
another way and with which it would hit something in its own command is not made
(``help_edits.collision_left``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..language.source import SourceFile
from ..pipeline import check_file
from .help_edits import apply_edits, collision_left, fix_edits

#: rounds of fixing and checking again: a fix can bring the next command's error to light
MAX_FIX_ROUNDS = 5


@dataclass
class FixRounds:
    """What ``fixed_source`` made of a program."""

    source: SourceFile  # the text with the fixes made (the one given when none was)
    made: list[str] = field(default_factory=list)  # "file:line:col CODE: title", each where it was in its round's text
    first: list = field(default_factory=list)  # the diagnostics of the text given that the first round fixed
    check: tuple | None = None  # ``check_file``'s result for ``source``; None when it was given and none was made
    declined: list[str] = field(default_factory=list)  # "... (with it, MESSAGE: CODE)": a fix not made


def fixed_source(source: SourceFile, checked=None) -> FixRounds:
    """``source`` with the fixes its diagnostics name made, checked and fixed again until none is
    left (at most ``MAX_FIX_ROUNDS`` rounds; a round that would bring back an earlier text, or
    would not parse, is not made). ``checked``: ``(program, diagnostics)`` of ``source`` if they
    are known already (the editor's analysis), else it is checked here. A fix with which the arm
    would hit something in its own command where it did not before is left out, and its round
    made again without it."""
    seen = {source.text}
    out = FixRounds(source)
    if checked is None:
        out.check = check_file(source.path, source=source)
        program, diags = out.check[0].program, out.check[2]
    else:
        program, diags = checked
    for _ in range(MAX_FIX_ROUNDS):
        offered = list(diags)
        while True:
            edits, done = fix_edits(program, source, offered)
            text = apply_edits(source.text, edits)
            if not done or text in seen:
                return out
            candidate = SourceFile(source.path, text)
            after = check_file(source.path, source=candidate)
            if after[0].program is None:
                return out  # (a fix that would not parse is not made)
            left = [(d, title, hit) for d, title in done
                    if (hit := collision_left(program, source, d, edits, diags, after[2])) is not None]
            if not left:
                break
            for d, title, hit in left:
                line = f"{d.span}: {d.code}: {title} (with it, {hit.message}: {hit.code})"
                if line not in out.declined:
                    out.declined.append(line)
            offered = [d for d in offered if all(d is not x for x, _, _ in left)]
        if not out.made:
            out.first = [d for d, _ in done]
        out.made += [f"{d.span}: {d.code}: {title}" for d, title in done]
        seen.add(text)
        source, out.source, out.check = candidate, candidate, after
        program, diags = after[0].program, after[2]
    return out
