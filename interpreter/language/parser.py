"""``parse(text, path) -> ParseResult``: the .arm text to a typed AST, or syntax diagnostics.

The grammar lives only in ``grammar/arm.lark`` (LALR, positions on). We parse first, then turn the
tree into AST nodes with a non-recursive transformer, so every node keeps its span and deep input
cannot overflow the stack. Syntax errors are named by example (``match_examples``); after the first
one, each top-level statement is parsed alone so one run reports several errors.
"""

from __future__ import annotations

import contextvars
import re
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources

from lark import Lark, Token
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from . import ast, hints
from .ast_builder import AstBuilder
from .diagnostics import Diagnostic, error
from .source import SourceFile

MAX_NESTING = 64  # parentheses and braces
MAX_LINE_CHARS = 100_000  # a line's length without its comment
MAX_EXPRESSION_DEPTH = 200
MAX_SYNTAX_ERRORS = 20


@lru_cache(maxsize=1)
def arm_parser() -> Lark:
    """The LALR parser built from grammar/arm.lark (cached; building takes ~50 ms)."""
    grammar = resources.files("armscript.grammar") / "arm.lark"
    return Lark(grammar.read_text(encoding="utf-8"), parser="lalr", propagate_positions=True,
                keep_all_tokens=True, lexer="contextual", start="start",
                lexer_callbacks={"COMMENT": _on_comment, "_SEP": _on_separator}, cache=_cache_path())


def _cache_path() -> str | bool:
    """Where lark keeps the analysed grammar between runs (halves start-up); False if unwritable."""
    import os
    import tempfile

    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = os.path.join(base, "armscript")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError:
        folder = tempfile.gettempdir()
    if not os.access(folder, os.W_OK):
        return False
    from armscript.interpreter.planning.timeline import armscript_version

    import lark

    return os.path.join(folder, f"arm-grammar-{armscript_version()}-lark{lark.__version__}.cache")


@dataclass
class ParseResult:
    program: ast.Program | None
    diagnostics: list[Diagnostic] = field(default_factory=list)
    source: SourceFile | None = None


def parse(text: str, path: str = "<input>") -> ParseResult:
    """Parse a whole program. ``program`` is None when there are syntax errors."""
    source = SourceFile(path, text)
    too_deep = _nesting_error(source)
    if too_deep:
        return ParseResult(None, [too_deep], source)
    units = hints.unknown_units(source)  # `3 inch` would otherwise parse as `3 in ch`
    comments: list[ast.Comment] = []
    token = _comment_sink.set((comments, source))
    try:
        tree = arm_parser().parse(text)
    except UnexpectedInput as exc:
        _comment_sink.reset(token)
        lines = {d.span.line for d in units}
        syntax = [d for d in _all_syntax_errors(source, exc) if d.span is None or d.span.line not in lines]
        return ParseResult(None, sorted(units + syntax, key=lambda d: d.span.start if d.span else 0), source)
    _comment_sink.reset(token)
    if units:
        return ParseResult(None, units, source)
    builder = AstBuilder(source)
    program = builder.transform(tree)
    deep = _expression_depth_error(program, source)
    if deep:
        return ParseResult(None, [deep], source)
    comments.sort(key=lambda c: c.span.start)
    program = ast.Program(program.statements, comments=tuple(comments), source=source, span=program.span)
    return ParseResult(program, [], source)


def parse_recovering(text: str, path: str = "<input>") -> ast.Program | None:
    """The program without the lines that do not parse (for an editor, while the user types):
    each line a syntax error points at is blanked, its braces kept, until the rest parses; spans
    are those of ``text``. None when that does not converge within ``MAX_SYNTAX_ERRORS`` lines."""
    chars = list(text)
    for _ in range(MAX_SYNTAX_ERRORS + 1):
        attempt = "".join(chars)
        result = parse(attempt, path)
        if result.program is not None:
            return ast.Program(result.program.statements, comments=result.program.comments,
                               source=SourceFile(path, text), span=result.program.span)
        errors = [d for d in result.diagnostics if d.span is not None]
        if not errors:
            return None
        start = attempt.rfind("\n", 0, min(errors[0].span.start, len(attempt))) + 1
        if errors[0].span.start >= len(attempt) and start > 0:  # at the end: the last line with code
            start = attempt.rfind("\n", 0, start - 1) + 1
        end = attempt.find("\n", start)
        end = len(attempt) if end < 0 else end
        line = chars[start:end]
        blanked = [c if c in "{}" else " " for c in line]
        if blanked == line:
            return None
        chars[start:end] = blanked
    return None


# Comments are not in the tree: the lexer hands them to whoever is parsing (the formatter needs them).
_comment_sink: contextvars.ContextVar = contextvars.ContextVar("comment_sink", default=None)


def _on_comment(tok: Token) -> Token:
    sink = _comment_sink.get()
    if sink is not None:
        comments, source = sink
        body = tok.value.rstrip("\r")
        comments.append(ast.Comment(body, span=source.span(tok.start_pos, tok.start_pos + len(body))))
    return tok


def _on_separator(tok: Token) -> Token:
    sink = _comment_sink.get()
    if sink is not None:
        comments, source = sink
        for m in re.finditer(r"#[^\n]*", tok.value):
            start = tok.start_pos + m.start()
            body = m.group().rstrip("\r")
            comments.append(ast.Comment(body, span=source.span(start, start + len(body))))
    return tok


# -- pre-checks --------------------------------------------------------------------------------------
_OPEN, _CLOSE = "({", ")}"


def _code_chars(text: str):
    """(offset, character) of the text outside strings and comments, and of every newline."""
    in_string = in_comment = False
    for i, ch in enumerate(text):
        if ch == "\n":
            in_string = in_comment = False
            yield i, ch
        elif in_comment:
            continue
        elif in_string:
            in_string = ch != '"'
        elif ch == "#":
            in_comment = True
        elif ch == '"':
            in_string = True
        else:
            yield i, ch


def _nesting_error(source: SourceFile) -> Diagnostic | None:
    """Refuse nesting deeper than MAX_NESTING and lines longer than MAX_LINE_CHARS before parsing:
    a clear message instead of deep recursion or seconds of parsing."""
    depth = 0
    for i, ch in _code_chars(source.text):
        if ch in _OPEN:
            depth += 1
            if depth > MAX_NESTING:
                return error("E0004", "nesting is too deep", source.span(i, i + 1),
                             f"more than {MAX_NESTING} open brackets here",
                             help="split the expression with `let` or flatten the blocks")
        elif ch in _CLOSE:
            depth = max(0, depth - 1)
    line_start = 0
    for i, ch in enumerate(source.text):
        if ch == "\n" or i == len(source.text) - 1:
            if i - line_start > MAX_LINE_CHARS:
                code_part = source.text[line_start:i].split("#", 1)[0]
                if len(code_part) > MAX_LINE_CHARS:
                    return error("E0006", "line is too long", source.span(line_start, line_start + 1),
                                 f"{len(code_part):,} characters of code on this line",
                                 help=f"split it: at most {MAX_LINE_CHARS:,} characters a line")
            line_start = i + 1
    return None


def _expression_depth_error(program: ast.Program, source: SourceFile) -> Diagnostic | None:
    """Expressions longer than MAX_EXPRESSION_DEPTH operators are refused (iteratively measured)."""
    stack = [(s, 0) for s in program.statements]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_EXPRESSION_DEPTH:
            return error("E0005", "expression is too long", node.span, f"more than {MAX_EXPRESSION_DEPTH} levels",
                         help="split it into smaller `let` steps")
        for value in vars(node).values():
            items = value if isinstance(value, tuple) else (value,)
            for child in items:
                if isinstance(child, ast.Node):
                    stack.append((child, depth + 1))
    return None


# -- syntax errors -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Example:
    code: str
    message: str
    label: str
    help: str


# Known bad snippets and what to say about them (lark's match_examples). Keep this tested:
# tests/test_parser.py checks every example still lands on its own message.
SYNTAX_EXAMPLES: dict[_Example, list[str]] = {
    _Example("E0010", "expected a point", "expected a point like (x, y, z) here",
             "write a position in mm as (x, y) or (x, y, z)"): [
        "spot A at\n", "pen holder at\n", "move to\n", "move by\n",
    ],
    _Example("E0011", "expected the end of the statement", "expected a newline or `;` here",
             "put each statement on its own line, or separate them with `;`"): [
        "home home\n", "move to (1, 2, 3) (4, 5, 6)\n", "wait 1 s 2 s\n", "grip open open\n",
        "settings { speed 5 mm/s pitch 3 }\n",
    ],
    _Example("E0012", "block is not closed", "this block has no closing `}`",
             "add `}` after the block's last statement"): [
        "repeat 2 {\nhome\n", "draw on paper {\n", "settings {\n", "task t() {\n",
    ],
    _Example("E0013", "expected a block", "expected `{` here", "write the statements between `{` and `}`"): [
        "repeat 3 home\n", "draw on paper home\n", "settings speed 5\n", "task t() home\n",
    ],
    _Example("E0014", "unknown motion option", "not a motion option", hints.OPTIONS_WORDS): [
        "move to (1, 2, 3) quickly\n", "home fast\n", "up 5 mm slowly\n",
    ],
    _Example("E0015", "expected `->`", "expected `->` here", "write `move cube A -> B` or `line P -> Q`"): [
        "move cube A B\n", "line (1, 2) (3, 4)\n",
    ],
    _Example("E0016", "expected a unit or an operator", "not a unit",
             "units are mm, cm, m, deg, rad, s, ms, mm/s, cm/s, m/s, deg/s, rad/s and %"): [
        "wait 5 kg\n", "move by (1, 2, 3 kg)\n", "let x = 5 inches\n",
    ],
    _Example("E0017", "expected what to grip", "expected `open`, `close`, a width or a percentage",
             "write `grip open`, `grip close`, `grip 20 mm` or `grip 60 %`"): [
        "grip\n",
    ],
    _Example("E0018", "point is not closed", "expected `,` or `)` here",
             "a point has 2 or 3 coordinates: (x, y) or (x, y, z)"): [
        "move to (1, 2\n", "move to (1, 2, 3, 4)\n", "spot A at (1 2)\n", "move to (1\n",
    ],
    _Example("E0018", "point is not closed", "expected a coordinate here",
             "a point has 2 or 3 coordinates: (x, y) or (x, y, z)"): [
        "move to (1,\n", "spot A at (1, 2,\n",
    ],
    _Example("E0019", "expected a name", "expected a name here", "names start with a letter or `_`"): [
        "spot at (1, 2)\n", "let = 5\n", "task (a) {}\n", "place cube at\n", "move cube -> B\n",
    ],
    _Example("E0020", "expected a value", "a value goes here",
             "said by the word before it (hints.value_wanted)"): [
        "wait\n", "up\n", "let x =\n", "repeat {\n}\n", "cube size\n", "move to (1, 2, 3) in\n",
        "move to (1, 2, 3) pitch\n", "arc center (1, 2) radius 3 from 0 to\n", "move to (\n", "move to (1, -\n",
    ],
    _Example("E0021", "expected `=`", "expected `=` here", "write `let NAME = VALUE`"): [
        "let x 5\n",
    ],
    _Example("E0022", "expected a parameter list", "expected `(` here", "write `task NAME(a, b) { ... }`"): [
        "task t { }\n",
    ],
    _Example("E0026", "expected the setting's value", "remove the `=`",
             "write a setting as its name and value: `speed 40 mm/s`"): [
        "settings { speed = 5 }\n", "settings {\n  pitch = -90 deg\n}\n",
    ],
    _Example("E0024", "expected `on paper`", "expected `on paper` here", "a drawing is `draw on paper { ... }`"): [
        "draw {\n}\n", "draw paper {\n}\n",
    ],
    _Example("E0025", "expected what comes after `->`", "expected the spot here",
             "`move cube A -> B` names the spot the cube goes to"): [
        "move cube A ->\n",
    ],
    _Example("E0025", "expected what comes after `->`", "expected a point here",
             "`line P -> Q` gives the next point, or `-> close` to return to the first"): [
        "line (1, 2) ->\n", "line (1, 2) -> (3, 4) ->\n",
    ],
    _Example("E0023", "statement not understood", "no statement starts like this",
             "see docs/language.md for the statements"): [
        "5\n", "(1, 2)\n", "mov to (1, 2)\n", "-> B\n", "}\n",
    ],
}


def _all_syntax_errors(source: SourceFile, first: UnexpectedInput) -> list[Diagnostic]:
    """The first error, then one per later top-level statement that fails on its own."""
    diags = [_syntax_diagnostic(source, first, 0)]
    first_offset = _error_offset(source, first, 0)
    for start, chunk in _top_level_chunks(source.text):
        if start + len(chunk) <= first_offset or len(diags) >= MAX_SYNTAX_ERRORS:
            continue
        if start <= first_offset < start + len(chunk):
            continue  # the statement with the first error
        try:
            arm_parser().parse(chunk)
        except UnexpectedInput as exc:
            diags.append(_syntax_diagnostic(source, exc, start, chunk))
    return diags


def _top_level_chunks(text: str):
    """(offset, text) of each top-level statement: split at newlines outside braces.

    Parentheses never span lines in this grammar, so a newline closes any left open.
    """
    braces, start = 0, 0
    for i, ch in _code_chars(text):
        if ch == "{":
            braces += 1
        elif ch == "}":
            braces = max(0, braces - 1)
        if ch == "\n" and braces == 0:
            if text[start:i].strip():
                yield start, text[start:i + 1]
            start = i + 1
    if text[start:].strip():
        yield start, text[start:] + "\n"


def _error_offset(source: SourceFile, exc: UnexpectedInput, base: int) -> int:
    if isinstance(exc, UnexpectedToken) and exc.token.type == "$END":
        return len(source.text)
    pos = getattr(exc, "pos_in_stream", None)
    if pos is None and isinstance(exc, UnexpectedToken):
        pos = exc.token.start_pos
    return base + (pos or 0)


_TOKEN_WORDS = {"NAME": "a name", "NUMBER": "a number", "UNIT": "a unit", "STRING": "a string",
                "_SEP": "a newline", "$END": "the end of the file", "LPAR": "`(`", "RPAR": "`)`",
                "LBRACE": "`{`", "RBRACE": "`}`", "COMMA": "`,`", "SEMICOLON": "`;`", "PLUS": "`+`",
                "MINUS": "`-`", "STAR": "`*`", "SLASH": "`/`", "EQUAL": "`=`"}


def _describe_token(tok: Token) -> str:
    if tok.type == "$END":
        return "end of file"
    if tok.type == "_SEP":
        return "`;`" if tok.value.strip().startswith(";") else "end of line"
    text = tok.value if len(tok.value) <= 20 else tok.value[:20] + "…"
    return f"`{text}`"


def _syntax_diagnostic(source: SourceFile, exc: UnexpectedInput, base: int, chunk: str | None = None) -> Diagnostic:
    text = source.text if chunk is None else chunk
    offset = _error_offset(source, exc, base)
    if isinstance(exc, UnexpectedCharacters):
        ch = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else ""
        shown = {"\x00": "NUL", "\t": "tab"}.get(ch, ch if ch.isprintable() else f"U+{ord(ch):04X}")
        if ch == '"':
            return error("E0003", "string is not closed", source.span(offset, offset + 1),
                         "this string has no closing `\"` on its line", help="close the string on the same line")
        if ch.isalnum():  # a letter or digit beyond ASCII, most often in a name
            return error("E0001", f"unexpected character `{shown}`", source.span(offset, offset + 1),
                         "not part of the language",
                         help="names use the letters a-z and A-Z, the digits 0-9 and `_`: spell it without "
                              "accents (comments, after `#`, take any text)")
        return error("E0001", f"unexpected character `{shown}`", source.span(offset, offset + 1),
                     "not part of the language", help="remove it; comments start with `#`")
    hint = (hints.foreign_comment(source, offset) or hints.direction_word(source, min(offset, len(source.text)))
            or hints.unknown_statement(source, min(offset, len(source.text))))
    if hint is not None:
        return hint
    at_end = getattr(getattr(exc, "token", None), "type", "$END") == "$END"
    if isinstance(exc, (UnexpectedToken, UnexpectedEOF)) and at_end:
        unclosed = hints.unclosed_brace(source)
        if unclosed is not None:
            return unclosed
    # what the parser would have taken there (lark copies the parser for each terminal: once)
    accepts = _accepts(exc) if isinstance(exc, UnexpectedToken) else None
    example = _match_example(exc, accepts)
    if isinstance(exc, UnexpectedToken):
        tok = exc.token
        end = offset + (len(tok.value) if tok.type not in ("$END", "_SEP") else 1)
        if tok.type == "$END" or offset >= len(source.text):
            offset = max(0, len(source.text.rstrip()) - 1) if source.text.strip() else 0
            end = offset + 1
        span = source.span(offset, min(end, max(offset + 1, len(source.text))))
        found = _describe_token(tok)
        inside = _inside_parentheses(source.text, offset)
        if tok.type == "COMMA" and not inside and "COMMA" not in exc.expected:
            return error("E0010", "expected a point, found `,`", span, "a `,` outside `( )`",
                         help="a point's coordinates go in parentheses: `move to (200, 0, 60)`")
        option = hints.option_without_a_motion(source, offset, tok.value) or (
            hints.missing_keyword(source, offset, tok.value) if tok.type not in ("$END", "_SEP") and not inside
            else None) or hints.spot_without_at(source, offset, tok.value)
        if option is not None:
            return option
        if exc.state is not None and exc.state.position in _after_a_name_states():
            after = hints.after_a_name(source, min(offset, len(source.text)), tok.value, tok.type, accepts,
                                       inside)
            if after is not None:
                return after
        if found == "`;`" and inside:
            return error("E0018", "point is not closed, found `;`", span, "`;` ends the statement",
                         help="separate a point's coordinates with `,`: (x, y, z)")
        if example is not None and example.code == "E0018" and not inside:
            # the state after a number in a point is the state after any number: outside `( )` a
            # number that cannot follow is one missing its unit or operator, not a point's
            return error("E0016", f"expected a unit or an operator, found {found}", span, "not expected here",
                         help="after a number comes its unit (`5 mm`) or an operator (`5 + 2`), not another "
                              "value; two statements on one line need a `;`")
        if tok.type in ("LBRACE", "RBRACE"):
            stray = hints.stray_brace(source, offset)
            if stray is not None:
                return stray
        if (example.code == "E0020") if example is not None else _VALUE_START <= accepts:  # a value left out
            return error("E0020", f"expected a value, found {found}", span, "a value goes here",
                         help=hints.value_wanted(source, min(offset, len(source.text))))
        if tok.type == "NAME" and (unknown := hints.unknown_option_at(source, offset, tok.value, accepts)) is not None:
            return unknown
        if example is not None:
            return error(example.code, f"{example.message}, found {found}", span, example.label, help=example.help)
        expected = sorted({_TOKEN_WORDS.get(t, f"`{_keyword(t)}`") for t in accepts})
        listed = ", ".join(expected[:8]) + (", …" if len(expected) > 8 else "")
        wanted = f"expected {listed}" if len(expected) == 1 else f"expected one of: {listed}"
        if any(_keyword(t) == "->" for t in accepts) and found not in ("end of line", "end of file"):
            form = hints.statement_form(source, min(offset, len(source.text)))
            return error("E0015", f"expected `->`, found {found}", span, "expected `->` here",
                         help=f"write {form}" if form else "`->` goes between the points")
        if 1 <= len(accepts) <= 3 and not accepts & (_AFTER_ANY_VALUE | {"_SEP", "$END"}):
            # one of a few words or signs: say them, and how the statement is written
            few = " or ".join(sorted(_TOKEN_WORDS.get(t, f"`{_keyword(t)}`") for t in accepts))
            form = hints.statement_form(source, min(offset, len(source.text)))
            return error("E0002", f"expected {few}, found {found}", span, f"{few} goes here",
                         help=f"write {form}" if form else wanted)
        if found in ("end of line", "end of file"):  # a statement cut short, not a stray token
            return error("E0002", "the statement is not finished", span, f"{found}: something is missing here",
                         help=wanted)
        if "_SEP" in accepts:  # the statement could have ended here
            ends = "put each statement on its own line, or separate them with `;`"
            return error("E0011", f"expected the end of the statement, found {found}", span, "not expected here",
                         help=ends if accepts <= {"_SEP", "$END", "RBRACE"} else f"{wanted}; or: {ends}")
        return error("E0002", f"unexpected {found}", span, "not expected here", help=wanted)
    span = source.span(offset, offset + 1)  # UnexpectedEOF
    return error("E0012", "unexpected end of file", span, "the program ends here",
                 help="close every `(` and `{`")


def _inside_parentheses(text: str, offset: int) -> bool:
    """Whether ``offset`` is inside a `(` left open on its line (parentheses never span lines)."""
    start = text.rfind("\n", 0, offset) + 1
    depth = 0
    for i, ch in _code_chars(text[start:offset]):
        depth += {"(": 1, ")": -1}.get(ch, 0)
    return depth > 0


def _keyword(terminal: str) -> str:
    try:
        pattern = arm_parser().get_terminal(terminal).pattern
        return pattern.value if pattern.type == "str" else terminal.lower()
    except KeyError:
        return terminal.lower()


def _match_example(exc: UnexpectedInput, accepts: frozenset[str] | None = None) -> _Example | None:
    """The example whose parse fails in the same parser state and the same place (and, best, on
    the same kind of token).

    Like lark's ``match_examples``, but compares only the state on top of the stack, so an error
    matches its example whatever statements came before it. An LALR state stands for every place
    with the same items (after a number: in a `repeat` count, a move's time, a point), so the
    place is told by what the parser accepts there: an example whose snippets failed where the
    same terminals were accepted is the best; one of the same state only when this place accepts
    what its snippets all did (an `expected a block` wants a `{` to be acceptable).
    """
    if not isinstance(exc, (UnexpectedToken, UnexpectedEOF)):
        return None
    position = exc.state.position if getattr(exc, "state", None) is not None else None
    token_type = getattr(getattr(exc, "token", None), "type", "$END")
    if accepts is None and isinstance(exc, UnexpectedToken):
        accepts = _accepts(exc)
    ranked = []
    for example, state, tok_type, example_accepts in _example_states():
        if state != position:
            continue
        same_place = accepts is None or example_accepts == accepts
        if not same_place and not _required(example) <= (accepts or frozenset()):
            continue
        ranked.append((not same_place, tok_type != token_type, example))
    return min(ranked, key=lambda r: r[:2])[2] if ranked else None


#: what a value can start with: where all of these are accepted, a value was expected
_VALUE_START = frozenset({"LPAR", "MINUS", "NAME", "NUMBER"})
#: what may follow any value: these say nothing of the place an example is for
_AFTER_ANY_VALUE = frozenset({"MINUS", "PLUS", "SLASH", "STAR", "UNIT"})


@lru_cache(maxsize=None)
def _required(example: _Example) -> frozenset[str]:
    """The terminals every snippet of ``example`` accepted where it failed, but those that may
    follow any value."""
    sets = [a for e, _, _, a in _example_states() if e == example and a is not None]
    return frozenset.intersection(*sets) - _AFTER_ANY_VALUE if sets else frozenset()


def _accepts(exc: UnexpectedToken) -> frozenset[str]:
    """The terminals the parser would have taken where it failed: lark's ``accepts()`` on the
    parser as it stood, which reduces on the real stack (``exc.expected``, the state's own, is every
    terminal of every place that state stands for)."""
    interactive = getattr(exc, "interactive_parser", None)
    return frozenset(interactive.accepts() if interactive is not None else exc.expected)


@lru_cache(maxsize=1)
def _after_a_name_states() -> frozenset:
    """The parser states right after a name read as a value (`wait t` then anything)."""
    out = set()
    for snippet in ("wait t 5\n", "let x = a b\n"):
        try:
            arm_parser().parse(snippet)
        except UnexpectedToken as ut:
            out.add(ut.state.position)
    return frozenset(out)


@lru_cache(maxsize=1)
def _example_states() -> list:
    out = []
    for example, snippets in SYNTAX_EXAMPLES.items():
        for snippet in snippets:
            try:
                arm_parser().parse(snippet)
            except (UnexpectedToken, UnexpectedEOF) as ut:
                accepts = _accepts(ut) if isinstance(ut, UnexpectedToken) else None
                out.append((example, ut.state.position, getattr(getattr(ut, "token", None), "type", "$END"), accepts))
            except UnexpectedInput:
                pass
    return out
