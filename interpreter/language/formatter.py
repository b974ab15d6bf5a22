"""``format_program(program) -> str``: one canonical layout for .arm programs.

Two-space indentation, one statement per line, single spaces around operators and arrows,
``(x, y, z)`` with ", ", a space between a number and its unit, settings one per line. Comments
stay where they were (whole-line comments before the statement that follows them, trailing
comments at the end of their line) and one blank line is kept where the source had any.
Idempotent, and ``parse(fmt(p)) == parse(p)``.
"""

from __future__ import annotations

from . import ast

INDENT = "  "
_PRECEDENCE = {"+": 1, "-": 1, "*": 2, "/": 2}


_COMMENT = "\0"  # marks where a trailing comment starts in a line being built (never in a program)


def format_program(program: ast.Program) -> str:
    f = _Formatter(program)
    f.block(program.statements, 0, end=len(program.source.text) if program.source else None)
    lines = _align_trailing_comments(f.lines)
    return "\n".join(lines).rstrip("\n") + "\n" if lines else ""


def _align_trailing_comments(lines: list[str]) -> list[str]:
    """Consecutive lines with trailing comments form a run; in a run every comment starts two
    spaces after the longest line's code (gofmt's rule), so aligned comments stay aligned."""
    out, run = [], []

    def flush():
        width = max(len(code) for code, _ in run) + 2
        out.extend(code.ljust(width) + comment for code, comment in run)
        run.clear()

    for line in lines:
        if _COMMENT in line:
            code, comment = line.split(_COMMENT, 1)
            run.append((code, comment))
            continue
        if run:
            flush()
        out.append(line)
    if run:
        flush()
    return out


class _Formatter:
    def __init__(self, program: ast.Program):
        self.source = program.source
        self.comments = list(program.comments)
        self.lines: list[str] = []
        self._next = 0  # index of the next comment not yet written
        self._closes: list[int] = []  # where each enclosing block ends (after its `}`), innermost last

    # comments ---------------------------------------------------------------------------------
    def _comments_before(self, offset: int) -> list[ast.Comment]:
        out = []
        while self._next < len(self.comments) and self.comments[self._next].span.start < offset:
            out.append(self.comments[self._next])
            self._next += 1
        return out

    def _trailing(self, line: int, before: int | None = None) -> str:
        """The comment at the end of ``line``, if it starts before ``before`` and inside the block
        being written (one after a one-line block's `}` is the `}`'s, not its last statement's)."""
        if self._closes:
            before = self._closes[-1] if before is None else min(before, self._closes[-1])
        if self._next < len(self.comments):
            c = self.comments[self._next]
            if c.span.line == line and (before is None or c.span.start < before):
                self._next += 1
                return _COMMENT + c.text.rstrip()
        return ""

    def _blank_before(self, offset: int) -> bool:
        """Whether the source has a blank line just before ``offset`` (after comments)."""
        if self.source is None:
            return False
        line, _ = self.source.position(offset)
        return line > 1 and self.source.line_text(line - 1).strip() == ""

    def _emit_leading(self, comments, indent: str) -> None:
        for c in comments:
            if self.lines and self.lines[-1] != "" and self._blank_before(c.span.start) and not self._just_opened():
                self.lines.append("")
            self.lines.append(indent + c.text.rstrip())

    def _just_opened(self) -> bool:
        return bool(self.lines) and self.lines[-1].rstrip().endswith("{")

    # statements -------------------------------------------------------------------------------
    def block(self, statements, depth: int, end: int | None = None) -> None:
        indent = INDENT * depth
        for s in statements:
            leading = self._comments_before(s.span.start)
            if self.lines and not self._just_opened() and self.lines[-1] != "":
                first = leading[0].span.start if leading else s.span.start
                if self._blank_before(first):
                    self.lines.append("")
            self._emit_leading(leading, indent)
            if leading and self._blank_before(s.span.start) and self.lines[-1] != "":
                self.lines.append("")
            self.statement(s, depth)
        if end is not None:
            rest = self._comments_before(end)
            self._emit_leading(rest, indent)

    def _open_block(self, head: str, body, depth: int, head_line: int, close_span_end: int) -> None:
        """``head {`` (the brace is always on the head's line), the body, then ``}``."""
        indent = INDENT * depth
        if not body and not self._has_comments_before(close_span_end):
            self.lines.append(f"{indent}{head} {{}}" + self._trailing(self._line_of(close_span_end - 1)))
            return
        first = body[0].span.start if body else close_span_end
        self.lines.append(f"{indent}{head} {{" + self._trailing(head_line, before=first))
        self._closes.append(close_span_end)
        self.block(body, depth + 1, end=close_span_end)
        self._closes.pop()
        self.lines.append(f"{indent}}}" + self._trailing(self._line_of(close_span_end - 1)))

    def _has_comments_before(self, offset: int) -> bool:
        return self._next < len(self.comments) and self.comments[self._next].span.start < offset

    def _line_of(self, offset: int) -> int:
        return self.source.position(max(offset, 0))[0] if self.source else 0

    def statement(self, s, depth: int) -> None:
        indent = INDENT * depth
        if isinstance(s, ast.TaskDef):
            params = ", ".join(p.text for p in s.params)
            self._open_block(f"task {s.name.text}({params})", s.body, depth, s.span.line, s.span.end)
            return
        if isinstance(s, ast.Repeat):
            self._open_block(f"repeat {expr(s.count)}", s.body, depth, s.span.line, s.span.end)
            return
        if isinstance(s, ast.Draw):
            self._open_block("draw on paper", s.body, depth, s.span.line, s.span.end)
            return
        if isinstance(s, ast.Settings):
            if not s.items:
                self.lines.append(f"{indent}settings {{}}")
                return
            self.lines.append(f"{indent}settings {{" + self._trailing(s.span.line, s.items[0].span.start))
            self._closes.append(s.span.end)
            for item in s.items:
                leading = self._comments_before(item.span.start)
                self._emit_leading(leading, indent + INDENT)
                self.lines.append(f"{indent}{INDENT}{setting(item)}" + self._trailing(item.span.end_line))
            rest = self._comments_before(s.span.end)
            self._emit_leading(rest, indent + INDENT)
            self._closes.pop()
            self.lines.append(f"{indent}}}" + self._trailing(s.span.end_line))
            return
        self.lines.append(indent + statement_text(s) + self._trailing(s.span.end_line))


def statement_text(s) -> str:
    """One simple statement on one line (no blocks)."""
    if isinstance(s, ast.RobotDecl):
        return f'robot "{s.profile}"'
    if isinstance(s, ast.CubeDecl):
        return f"cube size {expr(s.size)}"
    if isinstance(s, ast.SpotDecl):
        return f"spot {s.name.text} at {expr(s.at)}"
    if isinstance(s, ast.PlaceDecl):
        if s.count is None:
            return f"place cube at {s.spot.text}"
        word = "cube" if isinstance(s.count, ast.Quantity) and s.count.value == 1 else "cubes"
        return f"place {expr(s.count)} {word} at {s.spot.text}"
    if isinstance(s, ast.PenHolderDecl):
        return f"pen holder at {expr(s.at)}"
    if isinstance(s, ast.PaperDecl):
        return f"paper at z {expr(s.z)}"
    if isinstance(s, ast.PlateDecl):
        return f"plate center {expr(s.center)} radius {expr(s.radius)} knob height {expr(s.knob_height)}"
    if isinstance(s, ast.Let):
        return f"let {s.name.text} = {expr(s.value)}"
    if isinstance(s, ast.MoveTo):
        return f"move to {expr(s.target)}{options(s.options)}"
    if isinstance(s, ast.MoveBy):
        return f"move by {expr(s.delta)}{options(s.options)}"
    if isinstance(s, ast.MoveCube):
        flip = ""
        if s.flip is not None:
            flip = f" flip {s.flip.direction}" if s.flip.direction else f" flip by {expr(s.flip.angle)}"
        return f"move cube {s.source.text} -> {s.dest.text}{flip}{options(s.options)}"
    if isinstance(s, ast.FlipCube):
        return f"flip cube at {s.spot.text} by {expr(s.angle)}{options(s.options)}"
    if isinstance(s, ast.Stack):
        return f"stack {s.source.text} onto {s.dest.text}{options(s.options)}"
    if isinstance(s, ast.Up):
        return f"up {expr(s.distance)}{options(s.options)}"
    if isinstance(s, ast.Down):
        return f"down {expr(s.distance)}{options(s.options)}"
    if isinstance(s, ast.Home):
        return f"home{options(s.options)}"
    if isinstance(s, ast.Grip):
        what = s.mode if s.mode != "amount" else expr(s.amount)
        return f"grip {what}" + (f" force {expr(s.force)}" if s.force is not None else "")
    if isinstance(s, ast.Wait):
        return f"wait {expr(s.duration)}"
    if isinstance(s, ast.PickPen):
        return "pick pen"
    if isinstance(s, ast.ReturnPen):
        return "return pen"
    if isinstance(s, ast.Line):
        pts = " -> ".join(expr(p) for p in s.points) + (" -> close" if s.closed else "")
        return f"line {pts}{options(s.options)}"
    if isinstance(s, ast.Arc):
        return (f"arc center {expr(s.center)} radius {expr(s.radius)} from {expr(s.start)} to {expr(s.end)}"
                f"{options(s.options)}")
    if isinstance(s, ast.RotatePlate):
        mode = {"by": "by", "to": "to", "face": "to face"}[s.mode]
        return f"rotate_plate {mode} {expr(s.value)}{options(s.options)}"
    if isinstance(s, ast.Call):
        return f"{s.name.text}({', '.join(expr(a) for a in s.args)})"
    raise TypeError(f"cannot format {type(s).__name__}")


def setting(item: ast.Setting) -> str:
    if item.value is None:
        return item.key
    value = item.value.text if isinstance(item.value, ast.Word) else expr(item.value, setting_value=True)
    return f"{item.key} {value}"


def options(opts) -> str:
    out = []
    for o in opts:
        if o.kind == "straight":
            out.append("straight")
        elif isinstance(o.value, ast.Word):
            out.append(f"{o.kind} {o.value.text}")
        else:
            out.append(f"{o.kind} {expr(o.value)}")
    return "".join(" " + o for o in out)


def expr(e, setting_value: bool = False) -> str:
    """An expression with the fewest parentheses that keep its meaning."""
    text = _expr(e, 0)
    if setting_value and _starts_with_name(e):
        text = f"({text})"  # a setting's value cannot start with a bare name
    return text


def _starts_with_name(e) -> bool:
    while isinstance(e, ast.BinOp):
        e = e.left
    return isinstance(e, ast.Ref)


def _expr(e, parent: int, right: bool = False) -> str:
    if isinstance(e, ast.Quantity):
        return e.text if e.unit is None else f"{e.text} {e.unit}"
    if isinstance(e, ast.Ref):
        return e.name
    if isinstance(e, ast.Word):
        return e.text
    if isinstance(e, ast.Point):
        return "(" + ", ".join(_expr(i, 0) for i in e.items) + ")"
    if isinstance(e, ast.Neg):
        inner = _expr(e.operand, 3)
        return f"-({inner})" if inner.startswith("-") else f"-{inner}"  # `- -5` as -(-5), not --5
    if isinstance(e, ast.BinOp):
        prec = _PRECEDENCE[e.op]
        text = f"{_expr(e.left, prec)} {e.op} {_expr(e.right, prec, right=True)}"
        if prec < parent or (right and prec == parent):
            return f"({text})"
        return text
    raise TypeError(f"cannot format {type(e).__name__}")
