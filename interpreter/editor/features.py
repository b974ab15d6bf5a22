"""What the editor asks about an analysed document: hover, completion, go to definition,
references, the outline and formatting. Positions are character offsets into the document's
text; results carry ``Span``s. Nothing here knows the Language Server Protocol (``server.py``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from ..language import ast
from ..language import units as U
from ..language.checker import SETTINGS
from ..language.checker.values import Scalar, Vector
from ..language.formatter import expr, format_program, setting, statement_text
from ..language.hints import code_only, in_settings_block
from ..language.source import Span
from ..wording import counted
from .analysis import Analysis, Definition, statements_at

KIND_WORDS = {"spot": "spot", "let": "let", "task": "task", "param": "parameter"}


# -- names -------------------------------------------------------------------------------------------
def _target(an: Analysis, offset: int) -> tuple[Span, str] | None:
    """(the declaring span, kind) of the name at ``offset``: a use the check resolved, or a declaration."""
    best = None
    for start, end, span, kind in an.trace.uses:
        if start <= offset <= end and (best is None or end - start < best[0]):
            best = (end - start, span, kind)
    if best is not None:
        return best[1], best[2]
    for d in an.definitions:
        if d.span.start <= offset <= d.span.end:
            return d.span, d.kind
    return None


def _definition(an: Analysis, span: Span) -> Definition | None:
    return next((d for d in an.definitions if d.span.start == span.start), None)


def definition_at(an: Analysis, offset: int) -> Span | None:
    """Where the name at ``offset`` is declared (None: no name there, or one that is not declared)."""
    found = _target(an, offset)
    return found[0] if found else None


def references_at(an: Analysis, offset: int, include_declaration: bool = True) -> list[Span]:
    """Every use of the name at ``offset`` (and its declaration), in source order."""
    found = _target(an, offset)
    if found is None:
        return []
    target = found[0]
    spans = {(s, e) for s, e, span, _ in an.trace.uses if span.start == target.start and span.file == target.file}
    if include_declaration:
        spans.add((target.start, target.end))
    return [an.source.span(s, e) for s, e in sorted(spans)]


# -- hover -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Hover:
    markdown: str
    span: Span


def hover_at(an: Analysis, offset: int) -> Hover | None:
    """What the thing at ``offset`` is: a name's declaration and value, a quantity in base units, a
    point's reach and the pitches that reach it, a spot's position and the cubes on it there."""
    found = _target(an, offset)
    if found is not None:
        use = _use_span(an, offset) or found[0]
        text = _describe_name(an, found[0], found[1], offset)
        if text:
            return Hover(text, use)
    robot_line = _robot_line_at(an, offset)
    if robot_line is not None and an.robot is not None:
        return Hover(_describe_robot(an.robot), robot_line.span)
    expr = _expression_at(an, offset)
    if expr is not None:
        span, values = expr
        return Hover(_describe_values(an, values, offset), an.source.span(*span))
    command = _command_at(an, offset)
    if command is not None:
        key, runs = command
        return Hover(_describe_timing(runs), an.source.span(*key))
    return None


def _command_at(an: Analysis, offset: int):
    """((start, end), [Timing]) of the innermost planned command around ``offset``."""
    best = None
    for (start, end), runs in an.timing.items():
        if start <= offset <= end and (best is None or end - start < best[0][1] - best[0][0]):
            best = ((start, end), runs)
    return best


def _describe_timing(runs) -> str:
    """What the plan does for a command: its time, when it runs, and what the planner chose."""
    if len(runs) == 1:
        r = runs[0]
        head = f"**planned:** {r.duration_s:.2f} s, from {r.start_s:.2f} s to {r.start_s + r.duration_s:.2f} s"
    else:
        total = sum(r.duration_s for r in runs)
        at = ", ".join(f"{r.start_s:.1f} s" for r in runs[:6]) + (", ..." if len(runs) > 6 else "")
        head = f"**planned:** {len(runs)} runs, {total:.2f} s in all (starting at {at})"
    lines = list(dict.fromkeys(e for r in runs for e in r.explain))  # the same choice once
    return head + ("\n\n" + "\n".join(f"- {e}" for e in lines[:8]) if lines else "")


def inlay_hints(an: Analysis, start: int, end: int) -> list[tuple[int, str]]:
    """(offset, label) at the end of each planned command's first line within [start, end]: how
    long it takes ('1.45 s', or '3 × 1.2 s' for a command in a task called three times)."""
    out = []
    for (s0, s1), runs in sorted(an.timing.items()):
        if not (start <= s0 <= end):
            continue
        line_end = an.text.find("\n", s0)
        at = min(s1, line_end if line_end >= 0 else len(an.text))
        if {r.duration_s for r in runs} == {runs[0].duration_s} and len(runs) > 1:
            label = f"{len(runs)} × {runs[0].duration_s:.2f} s"
        elif len(runs) > 1:
            label = f"{len(runs)} runs, {sum(r.duration_s for r in runs):.2f} s"
        else:
            label = f"{runs[0].duration_s:.2f} s"
        out.append((at, label))
    return out


def _robot_line_at(an: Analysis, offset: int):
    if an.outline is None:
        return None
    return next((s for s in an.outline.statements if isinstance(s, ast.RobotDecl)
                 and s.span.start <= offset <= s.span.end), None)


def _describe_robot(robot) -> str:
    """The profile the program runs on: its joints, servos, limits and timing."""
    p = robot.profile
    joints = ", ".join(f"{j.name} {math.degrees(j.limits_rad[0]):.0f}°…{math.degrees(j.limits_rad[1]):.0f}°"
                       for j in p.joints)
    lines = [f"**robot** `{p.name}`" + (f": {p.description}" if p.description else ""),
             f"joints: {joints}",
             f"servos: {', '.join(str(i) for i in p.servo_ids)} (the gripper's last), {p.baud_rate:,} baud, "
             f"Protocol {p.protocol:g}",
             f"control period {p.control_period_s * 1000:g} ms; joint speed at most "
             f"{math.degrees(p.limits.planning_speed_rad_s):.0f} deg/s",
             f"profile file: {p.source}"]
    return "\n\n".join(lines)


def _use_span(an: Analysis, offset: int) -> Span | None:
    for start, end, _, _ in an.trace.uses:
        if start <= offset <= end:
            return an.source.span(start, end)
    return None


def _expression_at(an: Analysis, offset: int):
    """((start, end), values) of the innermost expression the check evaluated around ``offset``."""
    best = None
    for (start, end), values in an.trace.values.items():
        if start <= offset <= end and (best is None or end - start < best[0][1] - best[0][0]):
            best = ((start, end), values)
    return best


def _describe_name(an: Analysis, span: Span, kind: str, offset: int) -> str | None:
    d = _definition(an, span)
    if d is None:
        return None
    use = _use_span(an, offset)
    if d.kind == "spot":
        spot = an.trace.spots.get(d.name)
        lines = [f"**spot** `{d.name}`"]
        if spot is not None:
            lines[0] += f" at {_point_text(spot.position_mm)} mm"
        counts = _cubes_here(an, [d.name], offset)
        if counts:
            lines.append(f"cubes on it at this line: {counts}")
        return "\n\n".join(lines)
    if d.kind == "task":
        t = d.statement
        sig = f"task {t.name.text}({', '.join(p.text for p in t.params)})"
        doc = _comment_above(an, t.span)
        calls = sum(1 for s, e, sp, k in an.trace.uses if k == "task" and sp.start == span.start)
        text = f"```arm\n{sig}\n```"
        if doc:
            text += "\n\n" + doc
        return text + f"\n\ncalled {counted(calls, 'time')}"
    if d.kind == "let":
        values = an.trace.values.get((d.statement.value.span.start, d.statement.value.span.end), [])
        head = f"**let** `{d.name}`"
        return head + (f" = {_values_text(values)}" if values else "") + _reach_text(an, values, offset)
    if d.kind == "param":
        head = f"**parameter** `{d.name}` of task `{d.statement.name.text}`"
        names = an.trace.spot_names.get((use.start, use.end), []) if use else []
        values = an.trace.values.get((use.start, use.end), []) if use else []
        if names:  # a spot passed by name
            head += "\n\nhere it is spot " + ", then ".join(f"`{n}`" for n in names)
            counts = _cubes_here(an, names, offset)
            if counts:
                head += f"\n\ncubes on it at this line: {counts}"
        elif values:
            head += f"\n\nhere: {_values_text(values)}" + (" (one per call)" if len(values) > 1 else "")
        return head
    return None


def _cubes_here(an: Analysis, spots: list[str], offset: int) -> str:
    """The cubes on the spot before the innermost statement at ``offset`` ('2', or '2, then 1' when
    a task runs it several times; ``spots``: the spot's name in each of those runs, or one name);
    '' outside any statement the check ran."""
    best = None
    for (start, end), counts in an.trace.cubes_before.items():
        if start <= offset <= end and (best is None or end - start < best[0]):
            best = (end - start, counts)
    if best is None:
        return ""
    names = spots if len(spots) == len(best[1]) else [spots[0]] * len(best[1])
    return ", then ".join(str(c.get(name, 0)) for c, name in zip(best[1], names))


def _comment_above(an: Analysis, span: Span) -> str:
    """The whole-line comments directly above ``span``'s line (a task's description)."""
    lines, n = [], span.line - 1
    while n >= 1:
        text = an.source.line_text(n).strip()
        if not text.startswith("#"):
            break
        lines.append(text.lstrip("#").strip())
        n -= 1
    return " ".join(reversed(lines))


def _describe_values(an: Analysis, values: list, offset: int) -> str:
    text = _values_text(values)
    if len(values) == 1 and isinstance(values[0], Scalar) and values[0].bare:
        text += " (a bare number: it takes the unit its place expects, mm, deg, s or mm/s)"
    return text + _reach_text(an, values, offset)


def _values_text(values: list) -> str:
    shown = []
    for v in values:
        s = _value_text(v)
        if s not in shown:
            shown.append(s)
    return " · ".join(shown)


def _value_text(v) -> str:
    if isinstance(v, Vector):
        return f"{_point_text(v.values)} mm"
    if v.bare:
        return f"{v.value:g}"
    shown = U.to_display(v.value, v.dim)
    base = _base_units(v)
    return f"{shown} ({U.dim_name(v.dim)}{', ' + base if base != shown else ''})"


def _base_units(v: Scalar) -> str:
    """The value in the units armscript computes in: mm, rad, s."""
    unit = {U.LENGTH: "mm", U.ANGLE: "rad", U.TIME: "s", U.SPEED: "mm/s", U.ANGULAR_SPEED: "rad/s",
            U.PERCENT: "%"}.get(v.dim)
    return f"{v.value:.6g} {unit}" if unit else f"{v.value:.6g}"


def _point_text(p) -> str:
    return "(" + ", ".join(f"{c:.4g}" for c in np.asarray(p, dtype=float)) + ")"


def _reach_text(an: Analysis, values: list, offset: int) -> str:
    """For a point: whether the arm reaches it and at which gripper pitches, per elbow."""
    from armscript.robot.model import format_intervals_deg

    points = [v.values for v in values if isinstance(v, Vector)]
    if not points or an.robot is None:
        return ""
    p = np.asarray(points[0], dtype=float)
    if p.size == 2:
        if an.paper_z_mm is None or not _in_draw(an, offset):
            return ""
        p = np.array([p[0], p[1], an.paper_z_mm])  # a point on the paper
    if p.size != 3 or not np.isfinite(p).all():
        return ""
    parts = []
    on_paper = len(points[0]) == 2
    robot = an.robot.pen_robot if on_paper else an.robot  # on the paper the pen's tip is the tool
    for elbow in ("up", "down"):
        intervals = robot.pitch_intervals(p[None, :], elbow=elbow)[0]
        parts.append(f"elbow {elbow}: {format_intervals_deg(intervals)}" if intervals else f"elbow {elbow}: none")
    reach = "reachable" if any("none" not in x for x in parts) else "**out of reach**"
    where = " (on the paper)" if on_paper else ""
    return f"\n\n{reach}{where}; gripper pitches that reach it: " + "; ".join(parts)


def _in_draw(an: Analysis, offset: int) -> bool:
    return an.outline is not None and any(isinstance(s, ast.Draw) for s in statements_at(an.outline, offset))


# -- completion --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Completion:
    label: str
    kind: str  # keyword | spot | let | task | param | unit | setting | word
    detail: str = ""
    insert: str | None = None  # text to insert, when not the label


UNIT_WORDS = {"mm": "millimetres", "cm": "centimetres", "m": "metres", "deg": "degrees", "rad": "radians",
              "s": "seconds", "ms": "milliseconds", "mm/s": "speed", "cm/s": "speed", "m/s": "speed",
              "deg/s": "joint speed", "rad/s": "joint speed", "%": "percent"}
SPOT_AFTER = {"cube", "->", "onto", "at", "stack"}  # a NAME after these words is a spot
WORD_AT = {"profile": ("linear", "cubic", "quintic", "trapezoid")}


def completions_at(an: Analysis, offset: int) -> list[Completion]:
    """What may be typed at ``offset``: the keywords the grammar accepts there, the names declared
    before it (spots where a spot goes), units after a number, setting names in ``settings``."""
    text = an.text
    word = re.search(r"[A-Za-z_][A-Za-z0-9_]*$", text[:offset])
    start = word.start() if word else offset
    typed = word.group() if word else ""
    accepts = _accepted_terminals(text, start)
    if accepts is None:
        return []
    before = re.findall(r"->|[A-Za-z_][A-Za-z0-9_]*|\S", code_only(text[:start]))
    previous = before[-1] if before else ""
    out: list[Completion] = []
    if in_settings_block(code_only(text[:start]), start):
        if "NAME" in accepts and (previous in ("{", ";") or "\n" in text[_line_start(text, start):start] or
                                  not text[_line_start(text, start):start].strip()):
            return [Completion(k, "setting", spec.help, f"{k} ") for k, spec in SETTINGS.items() if k.startswith(typed)]
    from armscript.interpreter.language.parser import arm_parser

    parser = arm_parser()
    for term in sorted(accepts):
        if term in ("NAME", "UNIT", "NUMBER", "STRING", "$END") or term.startswith("_"):
            continue
        pattern = parser.get_terminal(term).pattern
        if pattern.type == "str" and pattern.value[0].isalpha():
            out.append(Completion(pattern.value, "keyword"))
    if "UNIT" in accepts and re.search(r"\d\s*$", text[:start]):
        out += [Completion(u, "unit", what) for u, what in UNIT_WORDS.items()]
    if "NAME" in accepts:
        if previous in WORD_AT:
            out += [Completion(w, "word", f"{previous} {w}") for w in WORD_AT[previous]]
        else:
            out += _names_before(an, start, spots_only=previous in SPOT_AFTER)
    return [c for c in out if c.label.startswith(typed)] if typed else out


def _accepted_terminals(text: str, offset: int) -> set[str] | None:
    """The terminals the grammar accepts at ``offset``: parsed from the start, or, when something
    earlier does not parse, from the start of the line (inside a block, as a statement there)."""
    from lark.exceptions import LarkError

    from armscript.interpreter.language.parser import arm_parser

    for prefix in (text[:offset], text[_line_start(text, offset):offset]):
        try:
            ip = arm_parser().parse_interactive(prefix)
            ip.exhaust_lexer()
            return set(ip.accepts())
        except LarkError:
            continue
    return None


def _line_start(text: str, offset: int) -> int:
    return text.rfind("\n", 0, offset) + 1


def _names_before(an: Analysis, offset: int, spots_only: bool) -> list[Completion]:
    """The names declared before ``offset`` that can be used there (a task's parameters inside it)."""
    seen, out = set(), []
    for d in an.definitions:
        if d.kind != "task" and d.span.start > offset:
            continue
        if d.scope is not None and not (d.scope.start <= offset <= d.scope.end):
            continue
        if spots_only and d.kind not in ("spot", "param"):
            continue
        if d.name in seen:
            continue
        seen.add(d.name)
        detail = _definition_detail(d)
        out.append(Completion(d.name, d.kind, detail, f"{d.name}()" if d.kind == "task" and not d.statement.params
                              else None))
    return out


def _definition_detail(d: Definition) -> str:
    if d.kind == "task":
        return f"task {d.name}({', '.join(p.text for p in d.statement.params)})"
    if d.kind == "param":
        return f"parameter of {d.statement.name.text}"
    return statement_text(d.statement)


# -- the outline and formatting ----------------------------------------------------------------------
@dataclass(frozen=True)
class Symbol:
    name: str
    kind: str  # task | spot | let | param | settings | setting | scene | block | robot
    span: Span  # the whole declaration
    selection: Span  # its name
    detail: str = ""
    children: tuple = field(default=())


def document_symbols(an: Analysis) -> list[Symbol]:
    """The program's outline: the robot, the scene, the settings, spots, lets, tasks (with their
    parameters and lets) and the top-level draw and repeat blocks."""
    if an.outline is None:
        return []
    return [s for s in (_symbol(st) for st in an.outline.statements) if s is not None]


def _symbol(s) -> Symbol | None:
    if isinstance(s, ast.TaskDef):
        kids = tuple(Symbol(p.text, "param", p.span, p.span) for p in s.params)
        kids += tuple(k for k in (_symbol(b) for b in s.body) if k is not None)
        return Symbol(s.name.text, "task", s.span, s.name.span, f"({', '.join(p.text for p in s.params)})", kids)
    if isinstance(s, ast.SpotDecl):
        return Symbol(s.name.text, "spot", s.span, s.name.span, statement_text(s))
    if isinstance(s, ast.Let):
        return Symbol(s.name.text, "let", s.span, s.name.span, statement_text(s))
    if isinstance(s, ast.Settings):
        kids = tuple(Symbol(i.key, "setting", i.span, i.key_span or i.span, setting(i)) for i in s.items)
        return Symbol("settings", "settings", s.span, s.span, "", kids)
    if isinstance(s, ast.RobotDecl):
        return Symbol(f"robot {s.profile}", "robot", s.span, s.span)
    if isinstance(s, (ast.CubeDecl, ast.PlaceDecl, ast.PenHolderDecl, ast.PaperDecl, ast.PlateDecl)):
        return Symbol(statement_text(s), "scene", s.span, s.span)
    if isinstance(s, (ast.Draw, ast.Repeat)):
        head = "draw on paper" if isinstance(s, ast.Draw) else f"repeat {expr(s.count)}"
        kids = tuple(k for k in (_symbol(b) for b in s.body) if k is not None)
        return Symbol(head, "block", s.span, s.span, "", kids)
    return None


def formatted(an: Analysis) -> str | None:
    """The document in the canonical layout (``arm fmt``), or None when it does not parse."""
    if an.program is None:
        return None
    return format_program(an.program)



# -- quick fixes and renaming ------------------------------------------------------------------------
@dataclass(frozen=True)
class Fix:
    title: str
    edits: tuple  # of (Span, text): the text to replace, and what to put there
    diagnostic: object  # the Diagnostic it fixes


def fix_all(an: Analysis) -> tuple[str, tuple, list] | None:
    """(title, edits as (Span, text) of the document, the diagnostics fixed) of every fix
    `arm check --fix` would make (``fix_rounds.fixed_source``: round after round, each checked
    again, a fix that brings a collision into its command left out), or None when there is none:
    the editor's `source.fixAll` action (what a fix-on-save runs). The edits replace the lines
    that change; the title counts the fixes made and the ones left out."""
    from .fix_rounds import fixed_source

    if an.program is None:
        return None
    rounds = fixed_source(an.source, (an.program, an.diagnostics))
    if not rounds.made:
        return None
    title = f"Fix all: {counted(len(rounds.made), 'fix', 'fixes')} the diagnostics name"
    if rounds.declined:
        title += f" ({counted(len(rounds.declined), 'other')} not made: the arm would then hit something)"
    return title, _line_edits(an.source, rounds.source.text), rounds.first


def _line_edits(source, new_text: str) -> tuple:
    """(Span, text) edits that turn ``source``'s text into ``new_text``, whole lines at a time
    (the lines that differ; the others, and a cursor on them, stay as they are)."""
    import difflib

    old_lines, new_lines = source.text.splitlines(keepends=True), new_text.splitlines(keepends=True)
    starts = [0]
    for line in old_lines:
        starts.append(starts[-1] + len(line))
    matcher = difflib.SequenceMatcher(None, old_lines, new_lines, autojunk=False)
    return tuple((source.span(starts[i1], starts[i2]), "".join(new_lines[j1:j2]))
                 for op, i1, i2, j1, j2 in matcher.get_opcodes() if op != "equal")


def fixes_in(an: Analysis, start: int, end: int) -> list[Fix]:
    """Quick fixes for the diagnostics whose spans meet [start, end]: a misspelled name, unit,
    setting, profile or statement word replaced by the one the diagnostic suggests; and the change
    a dry run's help names written into the program (``help_edits``: a pitch, an elbow or a time on
    the command, a pen pitch or pen lift in the settings)."""
    from .help_edits import diagnostic_fix

    out = []
    for d in an.diagnostics:
        s = d.span
        if s is None or s.file != an.path or not (s.start <= end and start <= s.end):
            continue
        if (fix := diagnostic_fix(an.program, an.source, d)) is not None:
            title, edits = fix
            out.append(Fix(title, tuple((an.source.span(e.start, e.end), e.text) for e in edits), d))
    return out


class RenameError(ValueError):
    """A rename that cannot be done; the message says why."""


def rename_target(an: Analysis, offset: int) -> Span | None:
    """The span of the name at ``offset`` if it can be renamed (a spot, let, task or parameter)."""
    found = _target(an, offset)
    if found is None:
        return None
    for start, end, span, _ in an.trace.uses:
        if start <= offset <= end and span.start == found[0].start:
            return an.source.span(start, end)
    return found[0]


def rename_edits(an: Analysis, offset: int, new_name: str) -> list[Span]:
    """The spans to replace with ``new_name`` to rename the name at ``offset``: its declaration
    and every use. Raises RenameError for a name that is not an identifier, is a keyword, or is
    already declared where it would clash."""
    from ..language.hints import keywords

    found = _target(an, offset)
    if found is None:
        raise RenameError("there is no spot, let, task or parameter here to rename")
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", new_name):
        raise RenameError(f"`{new_name}` is not a name: letters, digits and _, starting with a letter or _")
    if new_name in keywords():
        raise RenameError(f"`{new_name}` is a keyword of the language")
    target = _definition(an, found[0])
    if target is not None:
        for d in an.definitions:
            if d.name == new_name and d.span.start != target.span.start and _scopes_meet(d, target):
                raise RenameError(f"`{new_name}` is already the name of a {KIND_WORDS[d.kind]} (line {d.span.line})")
    return references_at(an, offset, include_declaration=True)


def _scopes_meet(a: Definition, b: Definition) -> bool:
    """Whether two declarations can be seen from one place (the same name there would clash)."""
    if a.scope is None or b.scope is None:
        return True
    return a.scope.start <= b.scope.end and b.scope.start <= a.scope.end


# -- signature help ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Signature:
    label: str  # "task shift(from_spot, to_spot)"
    params: tuple  # the parameters' names
    active: int  # which one the cursor is on
    doc: str = ""


def signature_at(an: Analysis, offset: int) -> Signature | None:
    """Inside the parentheses of a call to a task: its signature and the argument being typed."""
    code = code_only(an.text[:offset])
    depth, commas = 0, 0
    for i in range(len(code) - 1, -1, -1):
        ch = code[i]
        if ch in ")}":
            depth += 1
        elif ch == "(":
            if depth == 0:
                name = re.search(r"([A-Za-z_][A-Za-z0-9_]*)\s*$", code[:i])
                if name is None:
                    return None  # a point, not a call
                task = next((d for d in an.definitions if d.kind == "task" and d.name == name.group(1)), None)
                if task is None:
                    return None
                params = tuple(p.text for p in task.statement.params)
                return Signature(f"task {task.name}({', '.join(params)})", params, min(commas, max(len(params) - 1, 0)),
                                 _comment_above(an, task.statement.span))
            depth -= 1
        elif ch == "{" or ch == "\n" and depth == 0:
            return None  # calls do not span lines
        elif ch == "," and depth == 0:
            commas += 1
    return None
