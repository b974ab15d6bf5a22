"""Tasks, calls and repeats: declaring tasks, refusing recursion (the cycle shown), expanding calls
and repeats within ``MAX_STEPS``, and checking the bodies of tasks nothing calls.
"""

from __future__ import annotations

import difflib

from .. import ast, hints
from ...wording import counted
from .core import MAX_STEPS, Abort, Binding, Checker, Frame, calls_in
from .values import Unknown, Vector, value_words


def declare_task(ck: Checker, t: ast.TaskDef) -> None:
    name = t.name.text
    if name in hints.statement_words():  # `home()` would be read as the command (`up(5)` as `up 5 mm`)
        ck.err("E0019", f"`{name}` is a command: a task cannot take its name", t.name.span, "a command's word",
               help=f"rename the task, e.g. `{name}_task`, and call it by that name")
        return
    if name in ck.tasks:
        ck.err("E0102", f"task `{name}` is defined twice", t.name.span, "defined again here",
               related=((ck.tasks[name].name.span, "first defined here"),), help="rename one of them")
        return
    seen = {}
    for p in t.params:
        if p.text in seen:
            ck.err("E0102", f"parameter `{p.text}` appears twice", p.span, "repeated here",
                   related=((seen[p.text], "first here"),), help="give each parameter its own name")
        seen[p.text] = p.span
    ck.tasks[name] = t
    ck.task_bindings[name] = Binding("task", t, t.name.span)


def find_recursion(ck: Checker) -> None:
    """Calls between tasks form a graph; any cycle is refused with the cycle shown."""
    graph: dict[str, list[ast.Call]] = {name: list(calls_in(t.body)) for name, t in ck.tasks.items()}
    state: dict[str, int] = {}
    path: list[tuple[str, ast.Call | None]] = []
    reported: set[frozenset] = set()

    def visit(name: str) -> None:  # depth is bounded by the number of tasks
        state[name] = 1
        for call in graph.get(name, ()):
            callee = call.name.text
            if callee not in graph:
                continue
            if state.get(callee) == 1:
                names = [n for n, _ in path[[n for n, _ in path].index(callee):]]
                cycle = frozenset(names)
                if cycle not in reported:
                    reported.add(cycle)
                    shown = " → ".join(names + [callee])
                    ck.err("E0104", "tasks call each other in a cycle", call.span, f"`{name}` calls `{callee}`",
                           notes=(f"the cycle: {shown}",),
                           help="armscript unrolls every call before the arm moves; use `repeat N` instead")
                ck.cycle_tasks.update(names)
            elif state.get(callee) is None:
                path.append((callee, call))
                visit(callee)
                path.pop()
        state[name] = 2

    for name in ck.tasks:
        if state.get(name) is None:
            path.append((name, None))
            visit(name)
            path.pop()


def probe_uncalled_tasks(ck: Checker) -> None:
    """Check the bodies of tasks nothing calls, with unknown arguments, for mistakes of names
    and units; what they would do to the world is not known, so nothing of it is kept."""
    for name, task in ck.tasks.items():
        if ck.task_bindings[name].used or name in ck.cycle_tasks:
            continue
        scopes = ck.scopes
        ck.scopes = [scopes[0], _parameters(task, [("param", Unknown(p.span)) for p in task.params])]
        ck.frames.append(Frame(name, task.name.span, probe=True))
        try:
            check_without_effect(ck, task.body)
        finally:
            ck.frames.pop()
            ck.scopes = scopes


def check_without_effect(ck: Checker, body) -> None:
    """Check ``body`` for mistakes of names and units (E01xx, E02xx) only, and keep nothing of
    what it would do: its commands, the world (stacks, the pen), its settings and its steps. For
    code that never runs as written: a task nothing calls, a `repeat 0`."""
    saved = (len(ck.ops), {k: list(v) for k, v in ck.stacks.items()}, dict(ck.emptied_at),
             ck.pen_held_since, dict(ck.settings), ck.commands_seen, len(ck.diagnostics), ck.steps,
             None if ck.drawing is None else len(ck.drawing))
    try:
        ck.block(body)
    finally:
        n_ops, stacks, emptied, pen, settings, seen, n_diags, steps, strokes = saved
        del ck.ops[n_ops:]
        if strokes is not None and ck.drawing is not None:
            del ck.drawing[strokes:]
        ck.stacks, ck.emptied_at, ck.pen_held_since = stacks, emptied, pen
        ck.settings, ck.commands_seen, ck.steps = settings, seen, steps
        found = ck.diagnostics[n_diags:]
        del ck.diagnostics[n_diags:]
        ck.diagnostics += [d for d in found if d.code[:3] in ("E01", "E02")]


def repeat(ck: Checker, s):
    n = ck.count(s.count, "a repeat count")
    if n == 0:
        ck.warn("W0017", "this repeat runs nothing", s.count.span, "0 times",
                help="its body is checked for mistakes of names and units, and never runs; remove it, or "
                     "give it a count")
        check_without_effect(ck, s.body)
        return
    start = ck.steps
    ck.repeats.append((s.span, 1, n))
    try:
        ck.block(s.body)
    finally:
        ck.repeats.pop()
    per_iteration = max(1, ck.steps - start)
    if per_iteration * n > MAX_STEPS - start:
        ck.err("E0308", "repeat expands too far", s.count.span,
               f"{counted(n, 'repetition')} of {counted(per_iteration, 'step')}: {n * per_iteration:,} steps, more "
               f"than the limit of {MAX_STEPS:,}",
               help="repeat fewer times; every repetition is planned and checked before the arm moves")
        raise Abort
    for k in range(2, n + 1):
        ck.repeats.append((s.span, k, n))
        try:
            ck.block(s.body)
        finally:
            ck.repeats.pop()


#: how a diagnostic names what a name is
_NAME_KINDS = {"let": "a `let`", "spot": "a spot", "param": "a task's parameter"}


def _not_a_task_help(name: str, b) -> str:
    """E0105's help for a name that is defined as something else than a task: what it is, and
    how such a name is used."""
    if b.kind == "spot" or isinstance(b.value, Vector):
        what = "a spot" if b.kind == "spot" else value_words(b.value)
        return f"only tasks can be called: `{name}` is {what}, which the tool goes to with `move to {name}`" + (
            f" and cubes move to and from with `move cube {name} -> ...`" if b.kind == "spot" else "")
    return f"only tasks can be called: `{name}` is {value_words(b.value)}, a value"


def call(ck: Checker, s):
    name = s.name.text
    task = ck.tasks.get(name)
    if task is None:
        other = next((sc[name] for sc in reversed(ck.scopes) if name in sc), None)
        if other is not None:
            other.used = True
            ck.err("E0105", f"`{name}` is not a task", s.name.span, _NAME_KINDS.get(other.kind, f"a {other.kind}"),
                   related=((other.span, "defined here"),), help=_not_a_task_help(name, other))
        else:
            close = difflib.get_close_matches(name, list(ck.tasks), n=1)
            instead = hints.foreign_word(name)
            ck.err("E0105", f"no task named `{name}`", s.name.span, "not defined",
                   help=f"did you mean `{close[0]}`?" if close else instead
                   or f"define it: `task {name}(...) {{ ... }}`", replacement=close[0] if close else None)
        raise Abort
    ck.task_bindings[name].used = True
    ck.note_use(s.name.span, ck.task_bindings[name])
    if name in ck.cycle_tasks:
        raise Abort  # reported once as E0104
    if len(s.args) != len(task.params):
        ck.err("E0103", f"`{name}` takes {counted(len(task.params), 'argument')}, "
               f"{len(s.args)} given", s.span, "wrong number of arguments",
               related=((task.name.span, "defined here"),),
               help=f"call it as `{name}({', '.join(p.text for p in task.params)})`")
        raise Abort
    # A spot passed by name stays a spot inside the task (`move cube src -> dst`); anything else
    # is a value (a spot used as a value is its position).
    errors_before = ck.error_count()
    values = [_argument(ck, a) for a in s.args]
    if ck.error_count() > errors_before:
        raise Abort  # an argument with an error: its body would only repeat it
    # A task sees the global names and its parameters, not the caller's locals.
    saved = ck.scopes
    ck.scopes = [saved[0], _parameters(task, values)]
    ck.frames.append(Frame(name, s.span))
    try:
        ck.block(task.body)
    finally:
        ck.frames.pop()
        ck.scopes = saved


def _parameters(task: ast.TaskDef, values) -> dict[str, Binding]:
    """The scope of a task's parameters bound to ``values`` ((kind, value) each). (A top-level
    name that is also a parameter's is refused where it is defined: ``Checker.define``.)"""
    return {p.text: Binding(kind, v, p.span, used=True) for p, (kind, v) in zip(task.params, values)}


def _argument(ck: Checker, arg) -> tuple[str, object]:
    """('spot', the Spot) for a spot passed by name, else ('param', its value)."""
    if isinstance(arg, ast.Ref):
        b = next((sc[arg.name] for sc in reversed(ck.scopes) if arg.name in sc), None)
        if b is not None and b.kind == "spot":
            b.used = True
            ck.note_use(arg.span, b)
            return "spot", b.value
    return "param", ck.eval(arg)
