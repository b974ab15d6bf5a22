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


@dataclass(frozen=True)
class Timing:
    """One run of a command in the plan: when it starts and how long it takes (s), and what the
    planner chose for it (``--explain``'s lines)."""

    start_s: float
    duration_s: float
    explain: tuple = ()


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
    timing: dict = field(default_factory=dict)  # (start, end) of a command -> [Timing], one per time it runs

    @property
    def text(self) -> str:
        return self.source.text


def analyze(text: str, path: str) -> Analysis:
    """Check ``text`` as the program at ``path`` (relative profile paths are found beside it)."""
    from ..pipeline import check_file

    trace = CheckTrace()
    parsed, checked, diags, dry = check_file(path, source=SourceFile(path, text), trace=trace)
    outline = _outline(parsed, text, path)
    if parsed.program is None and outline is not None:
        # the lines that parse are checked for names and values alone (what hover and go to
        # definition need while a line is being typed); only the syntax errors are shown
        from ..language.checker import check

        check(outline, None, trace)
    defs = definitions(outline) if outline is not None else []
    timing = plan_timing(checked.program, dry) if dry is not None else {}
    return Analysis(path, parsed.source, parsed.program, list(diags), outline, trace, defs, trace.robot,
                    trace.paper_z_mm, timing)


def plan_timing(checked, dry) -> dict:
    """(start, end) of each command's span -> [Timing] in the order they run (a command in a task
    runs once per call)."""
    starts, durations, clock = {}, {}, 0.0
    for seg in dry.plan.segments:
        starts.setdefault(seg.op_index, clock)
        durations[seg.op_index] = durations.get(seg.op_index, 0.0) + seg.duration_s
        clock += seg.duration_s
    out: dict = {}
    for i, op in enumerate(checked.ops):
        if i in starts:
            key = (op.span.start, op.span.end)
            out.setdefault(key, []).append(Timing(starts[i], durations[i], tuple(dry.plan.explain.get(i, ()))))
    return out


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
