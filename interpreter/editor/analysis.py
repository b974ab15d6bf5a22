"""``analyze(text, path) -> Analysis``: one document as the editor sees it.

The same check as ``arm check`` (parse, names and units, the kinematic dry run), with a
``CheckTrace`` filled on the way, plus the names the program declares, taken from its AST. What
the editor features ask (``features.py``) is answered from this, by character offsets into the
text; converting them to the client's line/column units is the server's job.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..language import ast
from ..language.checker import CheckTrace
from ..language.diagnostics import Diagnostic
from ..language.source import SourceFile, Span


@dataclass(frozen=True)
class Definition:
    """A name the program declares: a spot, a ``let``, a task or a task's parameter."""

    name: str
    kind: str  # spot | let | task | param
    span: Span  # the name where it is declared
    statement: object  # the declaring ast node (SpotDecl, Let, TaskDef)
    scope: Span | None = None  # where it can be used: the block it is in (None: the whole program)


@dataclass
class Analysis:
    path: str
    source: SourceFile
    program: ast.Program | None  # None when the text does not parse
    diagnostics: list[Diagnostic]
    outline: ast.Program | None = None  # the program without the lines that do not parse (names, symbols)
    trace: CheckTrace = field(default_factory=CheckTrace)
    definitions: list[Definition] = field(default_factory=list)
    robot: object | None = None  # the Robot the check used (None when it did not get that far)
    paper_z_mm: float | None = None

    @property
    def text(self) -> str:
        return self.source.text


def analyze(text: str, path: str) -> Analysis:
    """Check ``text`` as the program at ``path`` (relative profile paths are found beside it)."""
    from ..cli.program import check_file

    trace = CheckTrace()
    parsed, checked, diags, dry = check_file(path, source=SourceFile(path, text), trace=trace)
    outline = _outline(parsed, text, path)
    if parsed.program is None and outline is not None:
        # the lines that parse are checked for names and values alone (what hover and go to
        # definition need while a line is being typed); only the syntax errors are shown
        from ..language.checker import check

        check(outline, None, trace)
    defs = definitions(outline) if outline is not None else []
    return Analysis(path, parsed.source, parsed.program, list(diags), outline, trace, defs, trace.robot,
                    trace.paper_z_mm)


def _outline(parsed, text: str, path: str) -> ast.Program | None:
    from ..language.parser import parse_recovering

    return parsed.program if parsed.program is not None else parse_recovering(text, path)


def light_analysis(text: str, path: str, previous: Analysis | None = None) -> Analysis:
    """A parse of ``text`` without the check (for completion and formatting as you type): its own
    definitions when what parses of it has any, else those of ``previous`` (the last full analysis)."""
    from ..language.parser import parse

    parsed = parse(text, path)
    outline = _outline(parsed, text, path)
    if outline is not None:
        defs = definitions(outline)
    else:
        defs = previous.definitions if previous is not None else []
    return Analysis(path, parsed.source, parsed.program, list(parsed.diagnostics), outline, CheckTrace(), defs)


def definitions(program: ast.Program) -> list[Definition]:
    """Every spot, let, task and parameter the program declares, in source order."""
    out: list[Definition] = []

    def block(body, scope: Span | None) -> None:
        for s in body:
            if isinstance(s, ast.SpotDecl):
                out.append(Definition(s.name.text, "spot", s.name.span, s, scope))
            elif isinstance(s, ast.Let):
                out.append(Definition(s.name.text, "let", s.name.span, s, scope))
            elif isinstance(s, ast.TaskDef):
                out.append(Definition(s.name.text, "task", s.name.span, s, None))
                for p in s.params:
                    out.append(Definition(p.text, "param", p.span, s, s.span))
                block(s.body, s.span)
            elif isinstance(s, (ast.Repeat, ast.Draw)):
                block(s.body, s.span)

    block(program.statements, None)
    return sorted(out, key=lambda d: d.span.start)


def statements_at(program: ast.Program, offset: int) -> list:
    """The statements whose spans hold ``offset``, outermost first (a task, then a repeat in it...)."""
    chain, body = [], program.statements
    while True:
        inner = next((s for s in body if s.span.start <= offset <= s.span.end), None)
        if inner is None:
            return chain
        chain.append(inner)
        body = getattr(inner, "body", ())
