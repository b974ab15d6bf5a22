"""Syntax errors a person makes, said in their words: a misspelled statement, a unit the language
does not have, a comment in another language's style, a block left open.

The parser (``parser.py``) asks these before it falls back on lark's view of the error. Each
takes the program text and returns a diagnostic (or a list) with the span of what the user wrote
and what to write instead; none needs the parse to have succeeded.
"""

from __future__ import annotations

import difflib
import re
from functools import lru_cache

from .diagnostics import Diagnostic, error
from .source import SourceFile
from .units import UNITS

UNIT_GROUPS = ("lengths mm, cm, m; angles deg, rad; durations s, ms; speeds mm/s, cm/s, m/s, deg/s, rad/s; "
               "percentages %")
# A number, then (on the same line) the word after it: a unit, a keyword, or a mistake.
# Possessive (no backtracking into a number): linear even on a number 50,000 digits long.
_NUMBER_WORD = re.compile(r"(?<![\w.])(?:\d++(?:\.\d*+)?+|\.\d++)(?:[eE][+-]?+\d++)?+[ \t]*+([A-Za-z_][A-Za-z0-9_]*+)")
_FIRST_WORD = re.compile(r"[ \t]*([A-Za-z_][A-Za-z0-9_]*)")
_NUMBER = re.compile(r"(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")  # the grammar's NUMBER


def typo_distance(a: str, b: str) -> int:
    """Edits (insert, delete, substitute, swap two neighbours) from ``a`` to ``b``."""
    d = [[max(i, j) if min(i, j) == 0 else 0 for j in range(len(b) + 1)] for i in range(len(a) + 1)]
    for i in range(1, len(a) + 1):
        for j in range(1, len(b) + 1):
            cost = a[i - 1] != b[j - 1]
            d[i][j] = min(d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost)
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                d[i][j] = min(d[i][j], d[i - 2][j - 2] + 1)
    return d[len(a)][len(b)]


def closest(word: str, candidates) -> str | None:
    """The candidate a typo most likely meant: fewest edits (at most a third of the word, at
    least one), ties broken by difflib's similarity; None when nothing is that close."""
    budget = max(1, len(word) // 3)
    scored = [(typo_distance(word.lower(), c.lower()), -difflib.SequenceMatcher(None, word, c).ratio(), c)
              for c in candidates]
    best = min(scored, default=None)
    return best[2] if best is not None and best[0] <= budget else None


@lru_cache(maxsize=1)
def keywords() -> frozenset[str]:
    """Every word of the grammar (``move``, ``at``, ``cubes``, ...)."""
    from .parser import arm_parser

    return frozenset(t.pattern.value for t in arm_parser().terminals
                     if t.pattern.type == "str" and t.pattern.value.isidentifier())


@lru_cache(maxsize=1)
def statement_words() -> tuple[str, ...]:
    """The words a statement can start with (what lark accepts at the start of a program)."""
    from .parser import arm_parser

    parser = arm_parser()
    terms = {t.name: t for t in parser.terminals}
    accepted = parser.parse_interactive("").accepts()
    return tuple(sorted(terms[a].pattern.value for a in accepted
                        if a in terms and terms[a].pattern.type == "str" and terms[a].pattern.value.isidentifier()))


def code_only(text: str) -> str:
    """The text with comments and strings blanked out (same length, same line breaks)."""
    from .parser import _code_chars  # the parser's own reading of what is code

    out = [" "] * len(text)
    for i, ch in _code_chars(text):
        out[i] = ch
    return "".join(out)


def _statement_start(text: str, offset: int) -> int:
    """Where the statement holding ``offset`` starts in ``text`` (code only): after the last `;`,
    `{` or line start before it."""
    line_start = text.rfind("\n", 0, offset) + 1
    return max(line_start, text.rfind(";", line_start, offset) + 1, text.rfind("{", line_start, offset) + 1)


def unknown_units(source: SourceFile) -> list[Diagnostic]:
    """A word after a number that is neither a unit nor a word of the language: `3 inch`,
    `5 kg`, `repeat 3 times {`. (lark alone would read `3 inch` as `3 in ch`.)"""
    out = []
    text = code_only(source.text)
    for m in _NUMBER_WORD.finditer(text):
        word = m.group(1)
        if word in UNITS or word in keywords() or _NUMBER.match(text, m.start()).end() > m.start(1):
            continue  # a unit, a keyword, or the exponent of a number like 1e2
        span = source.span(m.start(1), m.end(1))
        line_start = text.rfind("\n", 0, m.start()) + 1
        statement = _FIRST_WORD.match(text, line_start)
        if statement and statement.group(1) == "repeat" and word in ("times", "x", "time"):
            out.append(error("E0016", f"`{word}` is not a unit", span, "a repeat count is a plain number",
                             help=f"write `repeat {m.group(0)[:m.start(1) - m.start()].strip()} {{`"))
            continue
        close = closest(word, UNITS)
        hint = f"did you mean `{close}`? " if close else ""
        out.append(error("E0016", f"unknown unit `{word}`", span, "not a unit of this language",
                         help=f"{hint}the units are: {UNIT_GROUPS}", replacement=close or None))
    return out


def unknown_statement(source: SourceFile, offset: int) -> Diagnostic | None:
    """A statement that does not start with a statement's word, for a syntax error at ``offset``
    in it: a typo (`mvoe to ...`), two words run together (`flipcube at A`), a setting or a
    motion option outside its place (`speed 40 mm/s`, `at 40 mm/s` on a line of its own), a task
    called without its parentheses, a point alone. None inside `settings { }`, whose lines start
    with a setting's name, and for a task call or a let-like line."""
    text = code_only(source.text)
    start = _statement_start(text, offset)
    if in_settings_block(text, start):
        return None
    if text[start:].lstrip(" \t").startswith("("):
        at = len(text[start:]) - len(text[start:].lstrip(" \t")) + start
        close = _matching_parenthesis(text, at)
        if close is None:
            return None
        point = source.text[at:close + 1]
        return error("E0023", "a point alone is not a statement", source.span(at, close + 1),
                     "no statement starts with a point",
                     help=f"write `move to {point}` to go there, or `let p = {point}` to name it")
    m = _FIRST_WORD.match(text, start)
    if not m:
        return None
    word, span = m.group(1), source.span(m.start(1), m.end(1))
    rest = text[m.end(1):].lstrip(" \t")
    line = source.text[m.start(1):].split("\n", 1)[0].split("#", 1)[0].split(";", 1)[0].strip()
    words = re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text[m.start(1):m.start(1) + len(line)])
    setting = _setting_named(words)

    def unknown(help: str, replacement: str | None = None) -> Diagnostic:
        return error("E0023", f"unknown statement `{word}`", span, "no statement starts with this word",
                     help=help, replacement=replacement)

    def outside_settings(also: str = "") -> Diagnostic:
        return error("E0023", f"`{setting}` is a setting, not a statement", span, "a setting outside `settings`",
                     help=f"put it {_inside_settings(line)}{also}")

    if word in keywords():
        if word in statement_words() and (setting is None or setting == word):
            return None
        if word in MOTION_OPTION_WORDS:
            return error("E0023", f"`{word}` does not start a statement", span, "a motion option on its own",
                         help=f"`{word} …` is an option of a motion: put it after the move it is for, on its line"
                              + (f"; or, for every move, {_inside_settings(line)}" if setting else ""))
        if setting:
            form = STATEMENT_FORMS.get(word)
            return outside_settings(f"; or, as the statement `{word}`, write {form}" if form else "")
        return error("E0023", f"`{word}` does not start a statement", span, "no statement starts with this word",
                     help=foreign_word(word) or _STATEMENTS_HELP)
    if rest.startswith("(") or rest.startswith("="):
        return None  # a task call or a let-like line: not a statement word
    if foreign_word(word):
        after = _setting_named(words[1:])
        if after:  # `set speed 40 mm/s`: a setting
            return unknown(f"`{after}` is a setting: put it {_inside_settings(line[len(word):].strip())}")
        return unknown(foreign_word(word))
    close = closest(word, statement_words())
    joined = max((w for w in statement_words() if len(word) > len(w) and word.startswith(w)
                  and word[len(w)].isalpha()), key=len, default=None)
    tail = word[len(joined):] if joined else ""
    # `flipcube`, `spotC`: two words run together, when the tail is a word of the language, a name
    # the program has elsewhere, or reads as a name (`C`, `A1`); not `gripper` (`grip per`) or `homee`
    run_together = joined and (tail in keywords() or not tail.islower()
                               or re.search(rf"\b{tail}\b", text[m.end(1):]))
    if close and not run_together:
        return unknown(f"did you mean `{close}`?", close)
    if joined:
        instead = f"{joined} {tail}"
        return unknown(f"did you mean `{instead}`? (a space between the words)", instead)
    if setting:
        return outside_settings()
    if re.search(rf"\btask[ \t]+{word}[ \t]*\(", text):
        return error("E0023", f"the task `{word}` is called without its parentheses", span, "a task's name",
                     help=f"call it with its arguments in parentheses: `{word}(…)`")
    return unknown(_STATEMENTS_HELP)


def _setting_named(words: list[str]) -> str | None:
    """The setting (`speed`, `pen lift`) that ``words`` start with, its longest name first, or None."""
    from .checker.settings import SETTINGS

    return next((" ".join(words[:k]) for k in (2, 1) if len(words) >= k and " ".join(words[:k]) in SETTINGS), None)


def _inside_settings(setting_line: str) -> str:
    """'inside `settings { … }`: `settings { speed 40 mm/s }`' for a setting written as ``setting_line``."""
    return f"inside `settings {{ … }}`: `settings {{ {setting_line} }}`"


#: words other robot and programming languages start a statement with, and what this one writes
#: (URScript's movej/movel, RAPID's MoveJ/MoveL, KRL's PTP/LIN, LOGO, Python, ...), by lower case
FOREIGN_WORDS = {
    **dict.fromkeys(("goto", "moveto", "move_to", "movej", "movep", "ptp", "moveabsj"),
                    "a move to a point is `move to (x, y, z)` (a joint move; `straight` for a straight one)"),
    **dict.fromkeys(("movel", "lin", "move_linear", "movelinear"),
                    "a straight move is `move to (x, y, z) straight`, or `line (x, y, z) -> (x, y, z)`"),
    **dict.fromkeys(("movec", "circ"), "a circle is `arc center (x, y, z) radius R from A deg to B deg`"),
    **dict.fromkeys(("sleep", "delay", "pause", "waittime", "wait_time"), "a wait is `wait 1 s`"),
    **dict.fromkeys(("gripper", "gripper_open", "open_gripper", "opengripper"),
                    "the gripper is `grip open`, `grip close`, `grip 20 mm` or `grip 60 %`"),
    **dict.fromkeys(("open", "release"), "the gripper opens with `grip open`"),
    **dict.fromkeys(("close", "grasp"), "the gripper closes with `grip close` (or to a width: `grip 20 mm`)"),
    **dict.fromkeys(("for", "while", "loop"), "a loop is `repeat N { … }` (N times; there is no loop variable: a "
                    "task with parameters draws each shape)"),
    "if": "a program has no conditions: it is one plan, checked whole before the arm moves",
    **dict.fromkeys(("def", "function", "func", "proc", "sub"), "a task is `task name(a, b) { … }`, called as "
                    "`name(1, 2)`"),
    **dict.fromkeys(("var", "const", "set", "local"), "a name is given a value with `let name = 20 mm`"),
    **dict.fromkeys(("print", "echo", "log"), "a program prints nothing: `arm check --explain` shows the plan, "
                    "line by line"),
}


def foreign_word(word: str) -> str | None:
    """What this language writes for a statement another language starts with ``word``, or None."""
    return FOREIGN_WORDS.get(word.lower())


_STATEMENTS_HELP = ("a statement starts with `move`, `up`, `down`, `home`, `grip`, `wait`, `flip`, `stack`, `pick`, "
                    "`return`, `draw`, `line`, `arc`, `rotate_plate`, `repeat`, `let`, `task` or a task's name; a "
                    "scene with `robot`, `cube`, `spot`, `place`, `pen`, `paper`, `plate` or `settings` "
                    "(docs/language.md)")


def in_settings_block(text: str, offset: int) -> bool:
    """Whether ``offset`` (in code-only text) is directly inside a `settings { }` block."""
    depth, opener = 0, None
    for i in range(offset - 1, -1, -1):
        ch = text[i]
        if ch == "}":
            depth += 1
        elif ch == "{":
            if depth == 0:
                opener = i
                break
            depth -= 1
    if opener is None:
        return False
    words = re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text[_statement_start(text, opener):opener])
    return words[:1] == ["settings"]


def _matching_parenthesis(text: str, at: int) -> int | None:
    """Where the `(` at ``at`` closes on its line, or None."""
    depth = 0
    for i in range(at, len(text)):
        ch = text[i]
        if ch == "\n":
            return None
        depth += {"(": 1, ")": -1}.get(ch, 0)
        if depth == 0:
            return i
    return None


#: words for a relative move that other robot languages (and LOGO) have and this one writes as
#: `move by` in the robot frame (x forward, y to the left, z up) or as `up`/`down`: the vector's sign
_DIRECTIONS = {"forward": (1, 0, 0), "forwards": (1, 0, 0), "back": (-1, 0, 0), "backward": (-1, 0, 0),
               "backwards": (-1, 0, 0), "left": (0, 1, 0), "right": (0, -1, 0), "raise": (0, 0, 1),
               "lower": (0, 0, -1)}
_DIRECTION = re.compile(r"[ \t]*([A-Za-z]+)(?:[ \t]+(\d+(?:\.\d*)?|\.\d+)[ \t]*(mm|cm|m)?\b)?")


def direction_word(source: SourceFile, offset: int) -> Diagnostic | None:
    """`left 50 mm`, `forward 20 mm`, `raise 5 mm`: a relative move by a word this language does
    not have; said as the `move by` (or `up`/`down`) that does it, for a syntax error at
    ``offset`` on that line."""
    text = code_only(source.text)
    start = _statement_start(text, offset)
    m = _DIRECTION.match(text, start)
    if not m or m.group(1) not in _DIRECTIONS or text[m.end(1):].lstrip(" \t")[:1] in ("(", "="):
        return None  # not one of those words, or a task call or a let-like line
    word, amount, unit = m.group(1), m.group(2), m.group(3) or "mm"
    sign = _DIRECTIONS[word]
    if word in ("raise", "lower"):
        instead = f"{'up' if sign[2] > 0 else 'down'} {amount or 'N'} {unit}"
    else:
        d = f"{amount} {unit}" if amount else "d"
        instead = "move by (" + ", ".join("0" if c == 0 else (d if c > 0 else f"-{d}") for c in sign) + ")"
    end = m.end() if amount else m.end(1)
    frame = "" if word in ("raise", "lower") else ", in the robot's frame (x forward, y to the left, z up)"
    return error("E0023", f"unknown statement `{word}`", source.span(m.start(1), end),
                 "no statement starts with this word",
                 help=f"write `{instead}`: a move relative to where the tool is{frame}",
                 replacement=instead if amount else None)


#: the motion options' first words (grammar/arm.lark, _motion_option)
MOTION_OPTION_WORDS = ("pitch", "elbow", "in", "at", "profile", "straight", "blend")
#: the commands that take no motion option, and why (what sets their time and way instead)
_NO_OPTIONS = {
    "grip": "a grip takes the gripper's own time (`move_time_s` in the robot profile); it takes only "
            "`force`, as in `grip close force 30 %`",
    "wait": "`wait T` is its own time, and the arm stands still",
    "pick": "the pen is taken at the `pen pitch` setting, at the planner's own speed for the pen",
    "return": "the pen is returned at the `pen pitch` setting, at the planner's own speed for the pen",
}


def option_without_a_motion(source: SourceFile, offset: int, word: str) -> Diagnostic | None:
    """A motion option (``word``, at ``offset``) on a command that takes none: `grip open in 1 s`,
    `pick pen straight`."""
    if word not in MOTION_OPTION_WORDS:
        return None
    text = code_only(source.text)
    start = _statement_start(text, offset)
    m = _FIRST_WORD.match(text, start)
    if not m or m.group(1) not in _NO_OPTIONS:
        return None
    command = {"pick": "pick pen", "return": "return pen"}.get(m.group(1), m.group(1))
    return error("E0014", f"`{command}` takes no motion option", source.span(offset, offset + len(word)),
                 f"`{word}` is an option of a motion", help=f"remove it: {_NO_OPTIONS[m.group(1)]}")


# Statements whose values are separated by key words, in this order (grammar/arm.lark), and how
# they are written: a word left out is said by its name, not as the end of the statement.
_KEYWORD_FORMS = {
    "arc": (("center", "radius", "from", "to"), "`arc center (x, y) radius R from A deg to B deg`"),
    "plate": (("center", "radius", "knob", "height"), "`plate center (x, y, z) radius R knob height H`"),
}
_NO_VALUE = frozenset({"knob"})  # a key word of those followed by another, not by a value


def missing_keyword(source: SourceFile, offset: int, word: str) -> Diagnostic | None:
    """A key word, or the value after one, left out of a statement that separates its values with
    key words (``_KEYWORD_FORMS``): `arc center (1, 2) radius 3 from 0 deg 90 deg` lacks `to`, and
    `... radius from 0 deg ...` the radius, where lark sees a statement that could have ended or a
    name. ``word`` is the token found at ``offset``."""
    text = code_only(source.text)
    start = _statement_start(text, offset)
    m = _FIRST_WORD.match(text, start)
    if not m or m.group(1) not in _KEYWORD_FORMS:
        return None
    order, form = _KEYWORD_FORMS[m.group(1)]
    done, last_end = 0, m.end()
    for w in re.finditer(r"[A-Za-z_][A-Za-z0-9_]*", text[:offset + len(word)]):
        if w.start() < m.end() or done == len(order) or w.group() != order[done]:
            continue
        if done and order[done - 1] not in _NO_VALUE and not text[last_end:w.start()].strip():
            return error("E0020", f"expected the value of `{order[done - 1]}`, found `{w.group()}`",
                         source.span(w.start(), w.end()), f"a value after `{order[done - 1]}` goes here",
                         help=f"write {form}")
        done, last_end = done + 1, w.end()
    if done == 0 or done == len(order) or word == order[done] or last_end > offset:
        return None
    if order[done - 1] not in _NO_VALUE and not text[last_end:offset].strip():
        return None  # the value of the last word is missing: lark says what it expected
    expected = order[done]
    return error("E0002", f"expected `{expected}`, found `{word}`", source.span(offset, offset + max(1, len(word))),
                 f"`{expected}` goes here", help=f"write {form}")


_SPOT = re.compile(r"[ \t]*spot[ \t]+([A-Za-z_][A-Za-z0-9_]*)[ \t]*")


def spot_without_at(source: SourceFile, offset: int, word: str) -> Diagnostic | None:
    """`spot A (150, 0)` or `spot A = (150, 0)`: the `at` after the spot's name left out (lark,
    which reads `at` as a name there, would say a name was expected)."""
    text = code_only(source.text)
    start = _statement_start(text, offset)
    m = _SPOT.match(text, start)
    if not m or m.group(1) in keywords():
        return None
    if not text[m.end():].strip():  # the file ends after the name
        offset, word = m.end(), ""
    elif m.end() != offset:
        return None
    found = f"`{word}`" if word.strip() else "end of line"
    return error("E0002", f"expected `at`, found {found}", source.span(offset, offset + max(1, len(word.strip()))),
                 "expected `at` here", help=f"write `spot {m.group(1)} at (x, y)`")


def foreign_comment(source: SourceFile, offset: int) -> Diagnostic | None:
    """`//` or `/*` where the error is: comments start with `#`."""
    text = source.text
    line_start = text.rfind("\n", 0, offset) + 1
    line_end = text.find("\n", offset)
    line = text[line_start:line_end if line_end >= 0 else len(text)]
    for mark in ("//", "/*"):
        k = line.find(mark)
        if k >= 0 and line_start + k <= offset + 1 and "#" not in line[:k]:
            return error("E0002", f"`{mark}` does not start a comment", source.span(line_start + k, line_start + k + 2),
                         "not a comment in this language", help="comments start with `#`: write `# ...`")
    return None


def unclosed_brace(source: SourceFile) -> Diagnostic | None:
    """The `{` that is still open at the end of the file (the innermost one), or None."""
    text = code_only(source.text)
    stack = []
    for i, ch in enumerate(text):
        if ch == "{":
            stack.append(i)
        elif ch == "}" and stack:
            stack.pop()
    if not stack:
        return None
    at = stack[-1]
    line_start = text.rfind("\n", 0, at) + 1
    opener = text[line_start:at].strip()
    what = f"`{opener.split()[0]}`" if opener else "this"
    end = max(0, len(source.text.rstrip()) - 1)
    return error("E0012", "block is not closed", source.span(at, at + 1), f"this `{{` of {what} is never closed",
                 help="add `}` after the block's last statement",
                 related=((source.span(end, end + 1), "the file ends here, inside the block"),))


def _defined_by_the_user(text: str, name: str) -> bool:
    """Whether ``name`` is given a value in the program: by `let` or as a task's parameter."""
    if re.search(rf"\blet[ \t]+{name}[ \t]*=", text):
        return True
    return any(name in re.findall(r"[A-Za-z_][A-Za-z0-9_]*", params)
               for params in re.findall(r"\btask[ \t]+[A-Za-z_][A-Za-z0-9_]*[ \t]*\(([^)\n]*)\)", text))


#: what the value after a word is, by the word (and, for some, the statement's first word)
_VALUES = {"in": "a time: `in 2 s`", "up": "a distance: `up 20 mm`", "down": "a distance: `down 20 mm`",
           "wait": "a time: `wait 1 s`", "pitch": "an angle: `pitch -60 deg`", "blend": "a radius: `blend 5 mm`",
           "radius": "a radius: `radius 30 mm`", "repeat": "a count: `repeat 3 { … }`",
           "size": "a length: `cube size 25 mm`", "height": "a height: `knob height 25 mm`",
           "force": "a percentage: `force 30 %`", "z": "a height: `paper at z 20 mm`",
           "from": "an angle: `from 0 deg`", "=": "the value: `let d = 20 mm`",
           ("move", "to"): "a point: `move to (200, 0, 60)`", ("move", "by"): "a point: `move by (0, 0, 20)`",
           ("rotate_plate", "to"): "an angle: `rotate_plate to 90 deg`",
           ("rotate_plate", "by"): "an angle: `rotate_plate by 90 deg`", ("flip", "by"): "an angle: `by 90 deg`",
           ("spot", "at"): "a point: `spot A at (150, 0)`", ("pen", "at"): "a point: `pen holder at (90, -170, 45)`",
           ("arc", "to"): "an angle: `to 90 deg`", ("arc", "center"): "a point: `center (200, 0)`",
           ("plate", "center"): "a point: `center (220, 0, 30)`", "at": "a speed: `at 40 mm/s`"}


def value_wanted(source: SourceFile, offset: int) -> str:
    """What value goes at ``offset`` (a syntax error where one was expected), said by the word
    before it: "`in` takes a time: `in 2 s`"."""
    text = code_only(source.text)
    start = _statement_start(text, offset)
    word = _WORD_BEFORE.search(text, start, offset)
    before = word.group(1) or ""
    before2 = _WORD_BEFORE.search(text, start, word.start()).group(1) or ""
    first = _FIRST_WORD.match(text, start)
    return _value_wanted((before2, first.group(1) if first else ""), before)


#: how each statement that has key words after its first is written (docs/language.md)
STATEMENT_FORMS = {
    "robot": '`robot "openmanipulator-x"`', "cube": "`cube size 25 mm`", "spot": "`spot A at (150, 0)`",
    "place": "`place cube at A` or `place 3 cubes at A`", "pen": "`pen holder at (90, -170, 45)`",
    "paper": "`paper at z 15 mm`", "pick": "`pick pen`", "return": "`return pen`",
    "draw": "`draw on paper { … }`", "rotate_plate": "`rotate_plate by 90 deg`, `rotate_plate to 0 deg` or "
    "`rotate_plate to face A`", "flip": "`flip cube at A by 90 deg`", "stack": "`stack A onto B`",
    "arc": _KEYWORD_FORMS["arc"][1], "plate": _KEYWORD_FORMS["plate"][1], "task": "`task name(a, b) { … }`",
    "let": "`let name = 20 mm`", "repeat": "`repeat 3 { … }`", "line": "`line (x, y) -> (x, y)`",
    "move": "`move to (x, y, z)`, `move by (dx, dy, dz)` or `move cube A -> B`",
    "grip": "`grip open`, `grip close`, `grip 20 mm` or `grip 20 mm force 30 %`",
}


#: how the clauses whose first word takes one of a few words are written, by that word
CLAUSE_FORMS = {
    "flip": "`flip toward`, `flip away` or `flip by 90 deg`", "elbow": "`elbow up` or `elbow down`",
}


def statement_form(source: SourceFile, offset: int) -> str | None:
    """How the clause or statement holding ``offset`` is written: the clause the word before it
    starts (`flip`, `elbow`, ...), else the statement by its first word; or None."""
    text = code_only(source.text)
    start = _statement_start(text, offset)
    word = _WORD_BEFORE.search(text, start, offset)
    first = _FIRST_WORD.match(text, start)
    # a clause's word, not the statement's first (`flip A` is the statement `flip cube at A ...`)
    if word.group(1) in CLAUSE_FORMS and not (first and first.start(1) == word.start(1)):
        return CLAUSE_FORMS[word.group(1)]
    return STATEMENT_FORMS.get(first.group(1)) if first else None


def stray_brace(source: SourceFile, offset: int) -> Diagnostic | None:
    """A `}` at ``offset`` that closes no block, or a `{` that starts a statement (its statement's
    words left out)."""
    text = code_only(source.text)
    ch = text[offset:offset + 1]
    span = source.span(offset, offset + 1)
    if ch == "}" and text[:offset].count("{") <= text[:offset].count("}"):
        return error("E0023", "`}` closes no block", span, "no `{` is open here",
                     help="remove it, or open the block it should close (`repeat 3 {`, `task t() {`, ...)")
    if ch == "{" and not text[_statement_start(text, offset):offset].strip():
        return error("E0023", "a block without its statement", span, "a `{` cannot start a statement",
                     help="write what the block is for before it: `settings {`, `repeat 3 {`, `draw on paper {` "
                          "or `task name() {`")
    return None


def _value_wanted(words: tuple[str, str], before: str) -> str:
    """What the value after the word ``before`` is; ``words`` are the word before it and the
    statement's first word, the first of them in ``_VALUES`` with ``before`` deciding."""
    what = next((_VALUES[w, before] for w in words if (w, before) in _VALUES), None) or _VALUES.get(before)
    if what is None:
        return "a value goes here: a number with its unit (`25 mm`), a point (`(150, 0, 20)`) or a name from `let`"
    return f"`{before}` takes {what}"


_NAME_BEFORE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)[ \t]*$")
_WORD_BEFORE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*|\S)?[ \t]*$")
#: the lexer's terminals for the motion options' first words
OPTION_TERMINALS = frozenset(w.upper() for w in MOTION_OPTION_WORDS)


#: the motion options as the helps list them (the placeholders are not names: `pitch A` read as a spot)
OPTIONS_WORDS = ("options are: pitch ANGLE, elbow up|down, in TIME, at SPEED, profile NAME, straight, and on a line "
                 "blend RADIUS")


def unknown_option_at(source: SourceFile, offset: int, word: str, accepts: frozenset[str]) -> Diagnostic | None:
    """E0014 for the name ``word`` at ``offset`` where the parser ``accepts`` the motion options,
    else None: `at` alone is a statement's own word (`flip cube at A`), not the options' place."""
    if len(accepts & OPTION_TERMINALS) < 2:
        return None
    return unknown_option(source, offset, word, flip="FLIP" in accepts)


def unknown_option(source: SourceFile, offset: int, word: str, flip: bool = False) -> Diagnostic:
    """The word at ``offset`` where a motion option may stand, not one; ``flip``: where a cube
    move's `flip` may stand too (right after its target)."""
    close = closest(word, MOTION_OPTION_WORDS + (("flip",) if flip else ()))
    flips = "here a cube move takes `flip toward|away|by ANGLE`, and the " if flip else ""
    return error("E0014", f"unknown motion option `{word}`", source.span(offset, offset + len(word)),
                 "not a motion option", help=(f"did you mean `{close}`? " if close else "") + flips + OPTIONS_WORDS)


def after_a_name(source: SourceFile, offset: int, found: str, found_type: str, accepts: frozenset[str],
                 inside: bool) -> Diagnostic | None:
    """A syntax error right after a name used as a value: the parser state after any name, where
    lark's own expectations are those of every place a name can stand (it said "expected what to
    grip" for `move to center(1, 2)`). ``found`` (of lark type ``found_type``) is the token at
    ``offset``, ``accepts`` what the parser would have taken there (lark's interactive
    ``accepts()``), ``inside`` whether a `(` is open. Said by what the name is: a key word or a
    statement word taken for a value, a name with a unit, a name followed by another value."""
    text = code_only(source.text)
    start = _statement_start(text, offset)
    m = _NAME_BEFORE.search(text, start, offset)
    if m is None:
        return None
    name = m.group(1)
    span = source.span(m.start(1), m.end(1))
    before = _WORD_BEFORE.search(text, start, m.start(1)).group(1) or ""
    first_word = _FIRST_WORD.match(text, start)
    first = first_word.group(1) if first_word else ""
    shown = found if found_type in ("$END", "_SEP") else f"`{found[:20]}`"
    if found_type == "$END" or (found_type == "_SEP" and not found.strip().startswith(";")):
        shown = "end of line"
    here = source.span(offset, offset + max(1, len(found) if found_type not in ("$END", "_SEP") else 1))
    if name in keywords() and not _defined_by_the_user(text, name):
        statement = name in statement_words()
        label = f"`{name}` starts a statement" if statement else f"`{name}` is a key word, not a value"
        own_line = f"; `{name} …` goes on a line of its own, or after `;`" if statement else ""
        if before == "grip":
            return error("E0017", f"expected what to grip, found `{name}`", span,
                         "expected `open`, `close`, a width or a percentage",
                         help=f"write `grip open`, `grip close`, `grip 20 mm` or `grip 60 %`{own_line}")
        return error("E0020", f"expected a value, found the key word `{name}`", span, label,
                     help=value_wanted(source, m.start(1)) + own_line)
    if inside:
        return error("E0018", f"point is not closed, found {shown}", here, "expected `,` or `)` here",
                     help="a point has 2 or 3 coordinates: (x, y) or (x, y, z); values in it are joined "
                          f"by an operator: `{name} + 5 mm`")
    if "LBRACE" in accepts and found_type != "LBRACE":
        return error("E0013", f"expected a block, found {shown}", here, "expected `{` here",
                     help="write the statements between `{` and `}`")
    if first == "line" and found_type in ("NAME", "LPAR", "NUMBER"):
        return error("E0015", f"expected `->`, found {shown}", here, "expected `->` here",
                     help="write `line P -> Q`: `->` goes between the points")
    if found_type == "NAME" and (option := unknown_option_at(source, offset, found, accepts)) is not None:
        return option
    if "_SEP" not in accepts:
        return None
    if found_type == "UNIT":
        return error("E0011", f"expected the end of the statement, found {shown}", here,
                     f"`{name}` is a name: its value has its unit already",
                     help=f"write `{name}` alone (a `let` name keeps its unit), or a number with the unit")
    if found_type == "LPAR" and offset == m.end(1):
        help_ = (f"a task is called on a line of its own: `{name}(…)`; a point after a value needs an operator: "
                 f"`{name} + (0, 0, 20)`")
    else:
        help_ = (f"two values need an operator between them (`{name} + 5 mm`); two statements on one line need "
                 "`;`")
    return error("E0011", f"expected the end of the statement, found {shown}", here, f"after the name `{name}`",
                 help=help_)
