"""``check(program) -> CheckResult``: the front-end check of a parsed program.

It resolves names (defined before use, never redefined), evaluates every expression with its
units and dimensions, expands tasks and repeats (refusing recursion and explosive expansion),
applies the settings and tracks the world (cubes on spots, the pen) to catch what needs no
kinematics: picking from an empty spot, drawing without the pen, a spot that does not exist.
The result is a flat list of ops (``ops.py``) for the planner; nothing here solves kinematics.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field

import numpy as np

from armscript.robot import ArmError, load_robot

from . import ast
from . import ops as O
from . import units as U
from .diagnostics import Diagnostic, error, warning
from .source import Span

MAX_STEPS = 200_000  # statements evaluated, all repeats and calls unrolled
DEFAULT_ROBOT = "openmanipulator-x"


# -- values ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scalar:
    value: float  # internal unit of ``dim``
    dim: tuple
    bare: bool
    span: Span


@dataclass(frozen=True)
class Vector:
    values: np.ndarray  # mm, 2 or 3 components
    span: Span


@dataclass(frozen=True)
class Unknown:
    """A value whose error was already reported: using it reports nothing more."""

    span: Span


class _Abort(Exception):
    """Stop evaluating the current statement (its error is already recorded)."""


# -- settings ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SettingSpec:
    kind: str  # a units dimension name, or "word"
    default: object
    choices: tuple = ()
    help: str = ""


SETTINGS: dict[str, SettingSpec] = {
    "clearance": SettingSpec("length", 30.0, help="travel height above the tallest stack"),
    "speed": SettingSpec("speed", 50.0, help="tool speed of Cartesian motions and drawing"),
    "joint speed": SettingSpec("angular speed", math.radians(90), help="joint speed of joint-space moves"),
    "profile": SettingSpec("word", "quintic", O.PROFILES, help="velocity profile"),
    "ramp": SettingSpec("percent", 25.0, help="share of a trapezoid's time spent accelerating"),
    "pitch": SettingSpec("angle", math.radians(-90), ("auto",), help="gripper pitch; auto picks a reachable one"),
    "elbow": SettingSpec("word", "up", ("up", "down")),
    "pen lift": SettingSpec("length", 15.0, help="how high the pen rises between strokes"),
    "pen pitch": SettingSpec("angle", math.radians(-60), help="gripper pitch while drawing"),
    "pen speed": SettingSpec("speed", 10.0, help="speed of the pen-down ramp"),
    "grip force": SettingSpec("percent", 40.0, help="gripper force, percent of the maximum current"),
}

_KIND_DIMS = {"length": U.LENGTH, "angle": U.ANGLE, "time": U.TIME, "speed": U.SPEED,
              "angular speed": U.ANGULAR_SPEED, "percent": U.PERCENT}


# -- results -----------------------------------------------------------------------------------------
@dataclass
class CheckedProgram:
    robot: object  # armscript.robot.Robot
    scene: O.Scene
    ops: list
    source: object = None
    final_stacks: dict = field(default_factory=dict)


@dataclass
class CheckResult:
    program: CheckedProgram | None
    diagnostics: list[Diagnostic]

    @property
    def ok(self) -> bool:
        return not any(d.is_error for d in self.diagnostics)


def check(program: ast.Program, robot_override=None) -> CheckResult:
    """Check a parsed program. ``robot_override`` (a Robot) replaces the program's ``robot`` line."""
    checker = _Checker(program, robot_override)
    checker.run()
    diags = _dedupe(checker.diagnostics)
    ok = not any(d.is_error for d in diags)
    result = None
    if ok:
        result = CheckedProgram(checker.robot, checker.scene(), checker.ops, program.source,
                                {k: len(v) for k, v in checker.stacks.items()})
    return CheckResult(result, diags)


def _dedupe(diags: list[Diagnostic]) -> list[Diagnostic]:
    seen, out = set(), []
    for d in diags:
        key = (d.code, d.span.start if d.span else None, d.message, d.label)
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out


@dataclass
class _Binding:
    kind: str  # let | spot | param | task
    value: object
    span: Span
    used: bool = False


@dataclass
class _Frame:
    """A task call being expanded: for notes and for the call stack of ops."""

    task: str
    call_span: Span
    probe: bool = False  # checking a task nothing calls


class _Checker:
    def __init__(self, program: ast.Program, robot_override):
        self.program = program
        self.diagnostics: list[Diagnostic] = []
        self.robot = robot_override
        self.robot_decl: ast.RobotDecl | None = None
        self.scopes: list[dict[str, _Binding]] = [{}]
        self.tasks: dict[str, ast.TaskDef] = {}
        self.task_bindings: dict[str, _Binding] = {}
        self.settings: dict[str, object] = {k: v.default for k, v in SETTINGS.items()}
        self.setting_spans: dict[str, Span] = {}
        self.settings_used: set[str] = set()
        self.frames: list[_Frame] = []
        self.ops: list = []
        self.steps = 0
        self.cube_size = 25.0
        self.spots: dict[str, O.Spot] = {}
        self.stacks: dict[str, list[Span]] = {}
        self.emptied_at: dict[str, Span] = {}
        self.pen_holder = None
        self.pen_held_since: Span | None = None
        self.paper_z = None
        self.plate = None
        self.commands_seen = False
        self.cycle_tasks: set[str] = set()
        self.initial_counts: dict[str, int] = {}

    # -- reporting --------------------------------------------------------------------------------
    def _notes(self) -> tuple[str, ...]:
        return tuple(f"in task `{f.task}`, which nothing calls" if f.probe else
                     f"in task `{f.task}`, called at {f.call_span}" for f in reversed(self.frames))

    def err(self, code, message, span, label="", help=None, notes=(), related=()):
        self.diagnostics.append(error(code, message, span, label, notes=tuple(notes) + self._notes(), help=help,
                                      related=related))

    def warn(self, code, message, span, label="", help=None, notes=()):
        self.diagnostics.append(warning(code, message, span, label, notes=tuple(notes) + self._notes(), help=help))

    @property
    def call_stack(self) -> tuple:
        return tuple(f.call_span for f in self.frames)

    # -- driver -----------------------------------------------------------------------------------
    def run(self) -> None:
        stmts = self.program.statements
        for s in stmts:
            if isinstance(s, ast.RobotDecl):
                if self.robot_decl is not None:
                    self.err("E0102", "the robot is declared twice", s.span, "second `robot` line",
                             related=((self.robot_decl.span, "first declared here"),),
                             help="keep one `robot` line")
                    continue
                self.robot_decl = s
            elif isinstance(s, ast.TaskDef):
                self._declare_task(s)
        self._load_robot()
        self._find_recursion()
        for call in _calls_in(stmts):  # a task named in any call counts as used
            if call.name.text in self.task_bindings:
                self.task_bindings[call.name.text].used = True
        try:
            for s in stmts:
                self._statement(s, top_level=True)
            self._probe_uncalled_tasks()
        except _Expansion:
            return
        self._final_warnings()

    def _probe_uncalled_tasks(self) -> None:
        """Check the bodies of tasks nothing calls, with unknown arguments, for mistakes of names
        and units; what they would do to the world is not known, so nothing of it is kept."""
        for name, task in self.tasks.items():
            if self.task_bindings[name].used or name in self.cycle_tasks:
                continue
            saved = (len(self.ops), {k: list(v) for k, v in self.stacks.items()}, dict(self.emptied_at),
                     self.pen_held_since, dict(self.settings), self.commands_seen, len(self.diagnostics))
            scopes = self.scopes
            self.scopes = [scopes[0], {p.text: _Binding("param", Unknown(p.span), p.span, used=True)
                                       for p in task.params}]
            self.frames.append(_Frame(name, task.name.span, probe=True))
            try:
                self._block(task.body)
            finally:
                self.frames.pop()
                self.scopes = scopes
            n_ops, stacks, emptied, pen, settings, seen, n_diags = saved
            del self.ops[n_ops:]
            self.stacks, self.emptied_at, self.pen_held_since = stacks, emptied, pen
            self.settings, self.commands_seen = settings, seen
            found = self.diagnostics[n_diags:]
            del self.diagnostics[n_diags:]
            self.diagnostics += [d for d in found if d.code[:3] in ("E01", "E02")]

    def _load_robot(self) -> None:
        if self.robot is not None:
            return
        name = self.robot_decl.profile if self.robot_decl else DEFAULT_ROBOT
        try:
            self.robot = load_robot(name)
        except ArmError as exc:
            self.err("E0110", "cannot load the robot profile", self.robot_decl.span, exc.message, help=exc.help)
            self.robot = load_robot(DEFAULT_ROBOT)
        if self.robot_decl is None:
            self.warn("W0006", "no robot declared", self.program.statements[0].span if self.program.statements else None,
                      "", help=f'add `robot "{DEFAULT_ROBOT}"` at the top; assuming it')
        self.settings["grip force"] = self.robot.profile.gripper.default_force_percent

    def _declare_task(self, t: ast.TaskDef) -> None:
        name = t.name.text
        if name in self.tasks:
            self.err("E0102", f"task `{name}` is defined twice", t.name.span, "defined again here",
                     related=((self.tasks[name].name.span, "first defined here"),), help="rename one of them")
            return
        seen = {}
        for p in t.params:
            if p.text in seen:
                self.err("E0102", f"parameter `{p.text}` appears twice", p.span, "repeated here",
                         related=((seen[p.text], "first here"),))
            seen[p.text] = p.span
        self.tasks[name] = t
        self.task_bindings[name] = _Binding("task", t, t.name.span)

    def _find_recursion(self) -> None:
        """Calls between tasks form a graph; any cycle is refused with the cycle shown."""
        graph: dict[str, list[ast.Call]] = {name: list(_calls_in(t.body)) for name, t in self.tasks.items()}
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
                        self.err("E0104", "tasks call each other in a cycle", call.span, f"`{name}` calls `{callee}`",
                                 notes=(f"the cycle: {shown}",),
                                 help="armscript unrolls every call before the arm moves; use `repeat N` instead")
                    self.cycle_tasks.update(names)
                elif state.get(callee) is None:
                    path.append((callee, call))
                    visit(callee)
                    path.pop()
            state[name] = 2

        for name in self.tasks:
            if state.get(name) is None:
                path.append((name, None))
                visit(name)
                path.pop()

    def _final_warnings(self) -> None:
        for name, b in self.scopes[0].items():
            if not b.used and b.kind == "let":
                self.warn("W0001", f"`{name}` is never used", b.span, "defined here",
                          help="remove it, or use it")
            if not b.used and b.kind == "spot":
                self.warn("W0002", f"spot `{name}` is never used", b.span, "declared here",
                          help="remove it, or move a cube to or from it")
        for name, b in self.task_bindings.items():
            if not b.used:
                self.warn("W0003", f"task `{name}` is never called", b.span, "defined here",
                          help=f"call it as `{name}(...)`, or remove it")
        for key in ("pen lift", "pen pitch", "pen speed"):
            if key in self.setting_spans and not self.settings_used & {"draw"}:
                self.warn("W0004", f"setting `{key}` has no effect", self.setting_spans[key],
                          "this program does not draw", help="remove it")
        if "clearance" in self.setting_spans and not self.settings_used & {"cubes"}:
            self.warn("W0004", "setting `clearance` has no effect", self.setting_spans["clearance"],
                      "this program moves no cube and turns no plate", help="remove it")
        if self.pen_held_since is not None:
            self.warn("W0008", "the program ends holding the pen", self.pen_held_since, "picked up here",
                      help="add `return pen` at the end")

    # -- names ------------------------------------------------------------------------------------
    def lookup(self, name: str, span: Span) -> _Binding | None:
        for scope in reversed(self.scopes):
            if name in scope:
                scope[name].used = True
                return scope[name]
        if name in self.task_bindings:
            return self.task_bindings[name]
        known = [n for s in self.scopes for n in s] + list(self.task_bindings)
        close = difflib.get_close_matches(name, known, n=1)
        help = f"did you mean `{close[0]}`?" if close else "define it first with `let`, `spot` or as a task parameter"
        self.err("E0101", f"`{name}` is not defined", span, "not defined here", help=help)
        return None

    def define(self, name: ast.Name, kind: str, value: object) -> None:
        for scope in self.scopes:
            if name.text in scope:
                prev = scope[name.text]
                self.err("E0102", f"`{name.text}` is already defined", name.span, "defined again here",
                         related=((prev.span, "first defined here"),), help="choose another name")
                return
        if name.text in self.task_bindings and kind != "task":
            self.err("E0102", f"`{name.text}` is already the name of a task", name.span, "defined again here",
                     related=((self.task_bindings[name.text].span, "the task"),), help="choose another name")
            return
        self.scopes[-1][name.text] = _Binding(kind, value, name.span)

    # -- expressions ------------------------------------------------------------------------------
    def eval(self, e) -> Scalar | Vector | Unknown:
        if isinstance(e, ast.Quantity):
            if not math.isfinite(e.value):
                self.err("E0204", "number is not finite", e.span, f"`{e.text}` is too large to represent",
                         help="write a number of a sensible size")
                return Unknown(e.span)
            if e.unit is None:
                return Scalar(e.value, U.NONE, True, e.span)
            dim, factor = U.UNITS[e.unit]
            return Scalar(e.value * factor, dim, False, e.span)
        if isinstance(e, ast.Ref):
            b = self.lookup(e.name, e.span)
            if b is None:
                return Unknown(e.span)
            if b.kind == "task":
                self.err("E0203", f"`{e.name}` is a task, not a value", e.span, "a task", help=f"call it: `{e.name}(...)`")
                return Unknown(e.span)
            if b.kind == "spot":
                return Vector(b.value.position_mm.copy(), e.span)
            v = b.value
            if isinstance(v, Unknown):
                return Unknown(e.span)
            return v
        if isinstance(e, ast.Point):
            comps = []
            for item in e.items:
                v = self.eval(item)
                if isinstance(v, Unknown):
                    return Unknown(e.span)
                if isinstance(v, Vector):
                    self.err("E0203", "a point's coordinate must be a number", item.span, "this is a point")
                    return Unknown(e.span)
                if not v.bare and v.dim != U.LENGTH:
                    self.err("E0201", "a point's coordinate must be a length", item.span,
                             f"this is {U.dim_name(v.dim)}", help="coordinates are mm (or cm, m)")
                    return Unknown(e.span)
                comps.append(v.value)
            return Vector(np.array(comps, dtype=float), e.span)
        if isinstance(e, ast.Neg):
            v = self.eval(e.operand)
            if isinstance(v, Scalar):
                return Scalar(-v.value, v.dim, v.bare, e.span)
            if isinstance(v, Vector):
                return Vector(-v.values, e.span)
            return Unknown(e.span)
        if isinstance(e, ast.BinOp):
            return self._binop(e)
        if isinstance(e, ast.Word):
            self.err("E0203", f"`{e.text}` is not a value here", e.span, "a word", help="give a number or a point")
            return Unknown(e.span)
        raise TypeError(f"not an expression: {e!r}")

    def _binop(self, e: ast.BinOp):
        a, b = self.eval(e.left), self.eval(e.right)
        if isinstance(a, Unknown) or isinstance(b, Unknown):
            return Unknown(e.span)
        op = e.op
        if isinstance(a, Vector) or isinstance(b, Vector):
            if op in "+-":
                if not (isinstance(a, Vector) and isinstance(b, Vector)):
                    scalar = a if isinstance(a, Scalar) else b
                    self.err("E0202", f"cannot {'add' if op == '+' else 'subtract'} a number and a point", e.span,
                             f"`{_show_scalar(scalar)}` is a number", help="write the offset as a point, e.g. (0, 0, 10)")
                    return Unknown(e.span)
                if a.values.size != b.values.size:
                    self.err("E0202", f"cannot combine a {a.values.size}-D point with a {b.values.size}-D point",
                             e.span, "different sizes", help="give both points the same number of coordinates")
                    return Unknown(e.span)
                return Vector(a.values + b.values if op == "+" else a.values - b.values, e.span)
            vec, sc = (a, b) if isinstance(a, Vector) else (b, a)
            if op == "/" and isinstance(b, Vector):
                self.err("E0202", "cannot divide by a point", e.right.span, "a point")
                return Unknown(e.span)
            if not sc.bare and sc.dim != U.NONE:
                self.err("E0201", "a point can only be scaled by a plain number", sc.span,
                         f"this is {U.dim_name(sc.dim)}", help="write the factor without a unit")
                return Unknown(e.span)
            if op == "/" and sc.value == 0:
                self.err("E0206", "division by zero", e.right.span, "this is zero")
                return Unknown(e.span)
            return Vector(vec.values * sc.value if op == "*" else vec.values / sc.value, e.span)
        if op in "+-":
            if a.bare and b.bare:
                dim, bare = U.NONE, True
            elif a.bare or b.bare or a.dim == b.dim:
                dim, bare = (b.dim if a.bare else a.dim), False
            else:
                self.err("E0201", f"cannot {'add' if op == '+' else 'subtract'} {U.dim_name(b.dim)} "
                         f"{'to' if op == '+' else 'from'} {U.dim_name(a.dim)}", e.span,
                         f"{_show_scalar(a)} and {_show_scalar(b)}", help="both sides need the same kind of unit")
                return Unknown(e.span)
            va = a.value if not a.bare else _bare_to(a.value, dim)
            vb = b.value if not b.bare else _bare_to(b.value, dim)
            return Scalar(va + vb if op == "+" else va - vb, dim, bare, e.span)
        if op == "/" and b.value == 0:
            self.err("E0206", "division by zero", e.right.span, "this is zero")
            return Unknown(e.span)
        dim = U.combine(a.dim, b.dim, 1 if op == "*" else -1)
        value = a.value * b.value if op == "*" else a.value / b.value
        return Scalar(value, dim, a.bare and b.bare, e.span)

    # -- expecting a kind of value ----------------------------------------------------------------
    def scalar(self, e, kind: str, positive: bool = False, allow_zero: bool = True) -> float:
        """Evaluate ``e`` as a scalar of ``kind`` (length, angle, time, speed, angular speed,
        percent, count) in its internal unit, or raise _Abort after reporting why not."""
        v = self.eval(e)
        if isinstance(v, Unknown):
            raise _Abort
        if isinstance(v, Vector):
            self.err("E0203", f"expected {_kind_phrase(kind)}, found a point", e.span, "this is a point")
            raise _Abort
        if kind == "count":
            if not v.bare and v.dim != U.NONE:
                self.err("E0201", "expected a plain number", e.span, f"this is {U.dim_name(v.dim)}",
                         help="a count has no unit")
                raise _Abort
            value = v.value
        else:
            dim = _KIND_DIMS[kind]
            if v.bare:
                value = _bare_to(v.value, dim)
            elif v.dim != dim:
                self.err("E0201", f"expected {_kind_phrase(kind)}, found {U.dim_name(v.dim)}", e.span,
                         f"this is {U.dim_name(v.dim)}", help=f"write it in {_unit_hint(kind)}")
                raise _Abort
            else:
                value = v.value
        if not math.isfinite(value):
            self.err("E0204", "value is not finite", e.span, "this overflows", help="write a number of a sensible size")
            raise _Abort
        limit = U.SANE_LIMIT.get(_KIND_DIMS.get(kind, U.NONE), 1e9)
        if kind != "count" and abs(value) > limit:
            self.err("E0205", f"{kind} is absurdly large", e.span,
                     f"{U.to_display(value, _KIND_DIMS.get(kind, U.NONE))} is beyond any arm",
                     help=f"the largest accepted is {U.to_display(limit, _KIND_DIMS.get(kind, U.NONE))}")
            raise _Abort
        if positive and (value < 0 or (value == 0 and not allow_zero)):
            self.err("E0207", f"{kind} must be {'positive' if not allow_zero else 'zero or more'}", e.span,
                     f"this is {U.to_display(value, _KIND_DIMS.get(kind, U.NONE))}")
            raise _Abort
        return value

    def count(self, e, what: str) -> int:
        value = self.scalar(e, "count")
        if value != int(value) or value < 0:
            self.err("E0209", f"{what} must be a whole number", e.span, f"this is {value:g}",
                     help="write 0, 1, 2, ...")
            raise _Abort
        return int(value)

    def point(self, e, size: int | None = 3, on_paper: bool = False) -> np.ndarray:
        """A point in mm. ``size`` 3 needs (x, y, z); 2 needs (x, y); None takes either (z = 0)."""
        v = self.eval(e)
        if isinstance(v, Unknown):
            raise _Abort
        if isinstance(v, Scalar):
            self.err("E0202", "expected a point", e.span, f"this is {U.dim_name(v.dim) if not v.bare else 'a number'}",
                     help="write a position in mm as (x, y, z)" if size != 2 else "write it as (x, y)")
            raise _Abort
        n = v.values.size
        if size == 3 and n != 3:
            self.err("E0202", "expected a point (x, y, z)", e.span, "this point has 2 coordinates",
                     help="add the height: (x, y, z)")
            raise _Abort
        if size == 2 and n != 2:
            self.err("E0202", "points on the paper are (x, y)", e.span, "this point has 3 coordinates",
                     help="drop the z: the paper's height is set by `paper at z ...`")
            raise _Abort
        values = v.values if n == 3 else np.append(v.values, 0.0)
        if np.any(np.abs(values) > U.SANE_LIMIT[U.LENGTH]):
            self.err("E0205", "point is absurdly far", e.span, "more than 10 m from the robot",
                     help="coordinates are millimetres")
            raise _Abort
        return values

    # -- statements -------------------------------------------------------------------------------
    def _step(self, span: Span) -> None:
        self.steps += 1
        if self.steps > MAX_STEPS:
            self.err("E0308", "the program expands to too many steps", span,
                     f"more than {MAX_STEPS:,} statements once every repeat and call is unrolled",
                     help="use fewer repetitions")
            raise _Expansion

    def _statement(self, s, top_level: bool = False) -> None:
        try:
            self._step(s.span)
            method = getattr(self, "_st_" + type(s).__name__)
            if not top_level and isinstance(s, ast.DECLARATIONS) and not isinstance(s, ast.Settings):
                self.err("E0106", f"`{_keyword_of(s)}` belongs at the top level", s.span, "inside a block",
                         help="declare the scene and tasks outside any block")
                return
            method(s)
        except _Abort:
            pass

    def _block(self, body, scope: bool = True) -> None:
        if scope:
            self.scopes.append({})
        try:
            for s in body:
                self._statement(s)
        finally:
            if scope:
                scope_dict = self.scopes.pop()
                for name, b in scope_dict.items():
                    if not b.used and b.kind == "let" and not self.frames:
                        self.warn("W0001", f"`{name}` is never used", b.span, "defined here", help="remove it, or use it")

    def _before_scene_change(self, s) -> None:
        if self.commands_seen:
            self.err("E0109", f"`{_keyword_of(s)}` describes the initial scene", s.span, "after the first task",
                     help="declare the scene before the first command")
            raise _Abort

    # declarations
    def _st_RobotDecl(self, s):
        pass  # handled in run()

    def _st_TaskDef(self, s):
        pass  # bodies run when called

    def _st_CubeDecl(self, s):
        self._before_scene_change(s)
        size = self.scalar(s.size, "length", positive=True, allow_zero=False)
        g = self.robot.profile.gripper
        if size > g.opening_mm[1]:
            self.err("E0312", "cubes are wider than the gripper opens", s.size.span,
                     f"{size:g} mm; the gripper opens {g.opening_mm[1]:g} mm",
                     help="use smaller cubes, or a robot profile with a wider gripper")
            raise _Abort
        self.cube_size = size

    def _st_SpotDecl(self, s):
        self._before_scene_change(s)
        pos = self.point(s.at, size=None)
        spot = O.Spot(s.name.text, pos, s.name.span)
        self.define(s.name, "spot", spot)
        self.spots.setdefault(s.name.text, spot)
        self.stacks.setdefault(s.name.text, [])

    def _st_PlaceDecl(self, s):
        self._before_scene_change(s)
        n = 1 if s.count is None else self.count(s.count, "the number of cubes")
        if n == 0:
            self.warn("W0009", "places no cube", s.span, "zero cubes")
            return
        spot = self._spot(s.spot)
        self.stacks[spot.name].extend([s.span] * n)
        self.initial_counts[spot.name] = self.initial_counts.get(spot.name, 0) + n

    def _st_PenHolderDecl(self, s):
        self._before_scene_change(s)
        self.pen_holder = self.point(s.at, size=3)

    def _st_PaperDecl(self, s):
        self._before_scene_change(s)
        self.paper_z = self.scalar(s.z, "length")

    def _st_PlateDecl(self, s):
        self._before_scene_change(s)
        center = self.point(s.center, size=3)
        radius = self.scalar(s.radius, "length", positive=True, allow_zero=False)
        knob = self.scalar(s.knob_height, "length", positive=True)
        self.plate = O.Plate(center, radius, knob, s.span)

    def _st_Settings(self, s):
        for item in s.items:
            try:
                self._setting(item)
            except _Abort:
                pass

    def _setting(self, item: ast.Setting) -> None:
        spec = SETTINGS.get(item.key)
        if spec is None:
            close = difflib.get_close_matches(item.key, list(SETTINGS), n=1)
            self.err("E0210", f"unknown setting `{item.key}`", item.key_span, "not a setting",
                     help=f"did you mean `{close[0]}`?" if close else f"settings are: {', '.join(SETTINGS)}")
            raise _Abort
        if item.value is None:
            self.err("E0208", f"setting `{item.key}` needs a value", item.span, "no value",
                     help=f"for example `{item.key} {_example_value(spec)}`")
            raise _Abort
        if isinstance(item.value, ast.Word) or spec.kind == "word":
            word = item.value.text if isinstance(item.value, ast.Word) else None
            if word is None or word not in spec.choices:
                choices = " | ".join(spec.choices) if spec.kind == "word" else "a value or " + " | ".join(spec.choices)
                self.err("E0208", f"`{item.key}` takes {choices}", item.value.span,
                         f"`{word}` is not one of them" if word else "not a word",
                         help=f"for example `{item.key} {spec.choices[0] if spec.kind == 'word' else _example_value(spec)}`")
                raise _Abort
            value = word
        else:
            value = self.scalar(item.value, spec.kind, positive=spec.kind in ("length", "speed", "angular speed", "percent"),
                                allow_zero=item.key not in ("speed", "joint speed", "pen speed"))
            if spec.kind == "percent" and value > 100:
                self.err("E0207", f"`{item.key}` is at most 100 %", item.value.span, f"this is {value:g} %")
                raise _Abort
        self.settings[item.key] = value
        self.setting_spans[item.key] = item.span
        if item.key == "ramp" and self.settings["profile"] != "trapezoid":
            self.warn("W0004", "setting `ramp` has no effect", item.span, "the profile is not trapezoid",
                      help="set `profile trapezoid` first, or remove it")

    def _st_Let(self, s):
        value = self.eval(s.value)
        self.define(s.name, "let", value)

    def _spot(self, name: ast.Name) -> O.Spot:
        b = None
        for scope in reversed(self.scopes):
            if name.text in scope:
                b = scope[name.text]
                break
        if b is None or b.kind != "spot":
            close = difflib.get_close_matches(name.text, list(self.spots), n=1)
            what = "not a spot" if b is not None else "no such spot"
            self.err("E0303", f"`{name.text}` is not a spot", name.span, what,
                     help=f"did you mean `{close[0]}`?" if close else f"declare it: `spot {name.text} at (x, y)`")
            raise _Abort
        b.used = True
        return b.value

    # motions
    def motion(self, options, straight_default: bool = False, kind: str = "joint") -> O.Motion:
        st = self.settings
        pitch_setting = st["pitch"]
        pitch = None if pitch_setting == "auto" else pitch_setting
        auto = pitch_setting == "auto"
        elbow_up = st["elbow"] == "up"
        duration = speed = joint_speed = None
        profile = st["profile"]
        straight = straight_default
        seen: dict[str, Span] = {}
        for opt in options:
            if opt.kind in seen:
                self.err("E0212", f"`{opt.kind}` is given twice", opt.span, "again here",
                         related=((seen[opt.kind], "first here"),), help="keep one")
                raise _Abort
            seen[opt.kind] = opt.span
            if opt.kind == "pitch":
                if isinstance(opt.value, ast.Word):
                    pitch, auto = None, True
                else:
                    pitch, auto = self.scalar(opt.value, "angle"), False
            elif opt.kind == "elbow":
                elbow_up = opt.value.text == "up"
            elif opt.kind == "in":
                duration = self.scalar(opt.value, "time", positive=True, allow_zero=False)
            elif opt.kind == "at":
                v = self.eval(opt.value)
                if isinstance(v, Unknown):
                    raise _Abort
                if isinstance(v, Scalar) and not v.bare and v.dim == U.ANGULAR_SPEED:
                    joint_speed = self.scalar(opt.value, "angular speed", positive=True, allow_zero=False)
                else:
                    speed = self.scalar(opt.value, "speed", positive=True, allow_zero=False)
            elif opt.kind == "profile":
                name = opt.value.text
                if name not in O.PROFILES:
                    close = difflib.get_close_matches(name, O.PROFILES, n=1)
                    self.err("E0208", f"unknown profile `{name}`", opt.value.span, "not a profile",
                             help=f"did you mean `{close[0]}`?" if close else "profiles: " + ", ".join(O.PROFILES))
                    raise _Abort
                profile = name
            elif opt.kind == "straight":
                straight = True
        if "in" in seen and "at" in seen:
            self.err("E0213", "a motion has either a duration or a speed", seen["at"], "a speed",
                     related=((seen["in"], "and a duration"),), help="keep `in T` or `at SPEED`, not both")
            raise _Abort
        if speed is None and duration is None and joint_speed is None:
            if straight or kind == "cartesian":
                speed = st["speed"]
            else:
                joint_speed = st["joint speed"]
        return O.Motion(pitch, auto, elbow_up, duration, speed, joint_speed, profile, st["ramp"] / 100.0, straight)

    def _command(self, op) -> None:
        self.commands_seen = True
        self.ops.append(op)

    def _st_MoveTo(self, s):
        target = self.point(s.target, size=3)
        self._command(O.MoveToOp(s.span, self.call_stack, target, self.motion(s.options)))

    def _st_MoveBy(self, s):
        delta = self.point(s.delta, size=3)
        self._command(O.MoveByOp(s.span, self.call_stack, delta, self.motion(s.options)))

    def _st_Up(self, s):
        d = self.scalar(s.distance, "length")
        self._command(O.MoveByOp(s.span, self.call_stack, np.array([0.0, 0.0, d]),
                                 self.motion(s.options, straight_default=True)))

    def _st_Down(self, s):
        d = self.scalar(s.distance, "length")
        self._command(O.MoveByOp(s.span, self.call_stack, np.array([0.0, 0.0, -d]),
                                 self.motion(s.options, straight_default=True)))

    def _st_Home(self, s):
        self._command(O.HomeOp(s.span, self.call_stack, self.motion(s.options)))

    def _st_Grip(self, s):
        force = self.settings["grip force"] if s.force is None else self.scalar(s.force, "percent", positive=True)
        if force > 100:
            self.err("E0207", "grip force is at most 100 %", s.force.span, f"this is {force:g} %")
            raise _Abort
        if self.pen_held_since is not None and s.mode == "open":
            self.err("E0311", "opening the gripper drops the pen", s.span, "the pen is held",
                     related=((self.pen_held_since, "picked up here"),), help="use `return pen` to put it back")
            raise _Abort
        g = self.robot.profile.gripper
        if s.mode == "amount":
            v = self.eval(s.amount)
            if isinstance(v, Unknown):
                raise _Abort
            if isinstance(v, Scalar) and not v.bare and v.dim == U.PERCENT:
                pct = v.value
                if not 0 <= pct <= 100:
                    self.err("E0207", "a grip opening is 0 % to 100 %", s.amount.span, f"this is {pct:g} %")
                    raise _Abort
                op = O.GripOp(s.span, self.call_stack, g.opening_mm[0] + pct / 100 * (g.opening_mm[1] - g.opening_mm[0]),
                              "percent", force)
            else:
                mm = self.scalar(s.amount, "length", positive=True)
                if not g.opening_mm[0] <= mm <= g.opening_mm[1]:
                    self.err("E0207", "the gripper cannot open that far", s.amount.span,
                             f"{mm:g} mm; it opens {g.opening_mm[0]:g} to {g.opening_mm[1]:g} mm")
                    raise _Abort
                op = O.GripOp(s.span, self.call_stack, mm, "width", force)
        else:
            op = O.GripOp(s.span, self.call_stack, None, s.mode, force)
        self._command(op)

    def _st_Wait(self, s):
        self._command(O.WaitOp(s.span, self.call_stack, self.scalar(s.duration, "time", positive=True)))

    def _require_free_gripper(self, s, what: str) -> None:
        if self.pen_held_since is not None:
            self.err("E0304", f"cannot {what} while holding the pen", s.span, "the pen is held",
                     related=((self.pen_held_since, "picked up here"),), help="`return pen` first")
            raise _Abort

    def _take_cube(self, name: ast.Name) -> tuple[O.Spot, int]:
        spot = self._spot(name)
        stack = self.stacks[spot.name]
        if not stack:
            related = ((self.emptied_at[spot.name], "its last cube left here"),) if spot.name in self.emptied_at else ()
            why = "it was emptied before" if related else "no cube was placed there"
            self.err("E0301", f"no cube at `{spot.name}`", name.span, why, related=related,
                     help=f"place one first: `place cube at {spot.name}`" if not related else None)
            raise _Abort
        return spot, len(stack) - 1

    def _flip_angle(self, e, span) -> float:
        angle = self.scalar(e, "angle")
        quarter = angle / (math.pi / 2)
        if abs(quarter - round(quarter)) > 1e-9:
            self.err("E0211", "a cube flips in quarter turns", e.span, f"{math.degrees(angle):g}° is not a multiple of 90°",
                     help="flip by 90, 180 or 270 deg (negative: away from the robot)")
            raise _Abort
        return round(quarter) * math.pi / 2

    def _st_MoveCube(self, s):
        self._require_free_gripper(s, "move a cube")
        src, level = self._take_cube(s.source)
        dst = self._spot(s.dest)
        flip = 0.0
        if s.flip is not None:
            if s.flip.direction is not None:
                flip = math.pi / 2 if s.flip.direction == "toward" else -math.pi / 2
            else:
                flip = self._flip_angle(s.flip.angle, s.flip.span)
        if src.name == dst.name and flip == 0:
            self.err("E0310", "the cube would end where it is", s.span, f"`{src.name}` to itself",
                     help=f"to turn it in place write `flip cube at {src.name} by 90 deg`")
            raise _Abort
        level_to = len(self.stacks[dst.name]) - (1 if src.name == dst.name else 0)
        self._command(O.MoveCubeOp(s.span, self.call_stack, src.name, dst.name, flip, self.motion(s.options),
                                   level, level_to, self.settings["clearance"], self.settings["grip force"]))
        self._move_stack_top(src.name, dst.name, s.span)

    def _move_stack_top(self, src: str, dst: str, span: Span) -> None:
        self.settings_used.add("cubes")
        self.stacks[src].pop()
        if not self.stacks[src]:
            self.emptied_at[src] = span
        self.stacks[dst].append(span)

    def _st_FlipCube(self, s):
        self._require_free_gripper(s, "flip a cube")
        spot, level = self._take_cube(s.spot)
        flip = self._flip_angle(s.angle, s.span)
        if flip == 0:
            self.warn("W0010", "flips by 0°", s.angle.span, "does nothing")
            return
        self.settings_used.add("cubes")
        self._command(O.FlipCubeOp(s.span, self.call_stack, spot.name, flip, level, self.motion(()),
                                   self.settings["clearance"], self.settings["grip force"]))

    def _st_Stack(self, s):
        self._require_free_gripper(s, "stack cubes")
        src, _ = self._take_cube(s.source)
        dst = self._spot(s.dest)
        if src.name == dst.name:
            self.err("E0310", "a stack cannot go onto itself", s.span, f"`{src.name}` onto itself")
            raise _Abort
        motion = self.motion(())
        while self.stacks[src.name]:  # level by level, top cube first
            level = len(self.stacks[src.name]) - 1
            self._command(O.MoveCubeOp(s.span, self.call_stack, src.name, dst.name, 0.0, motion, level,
                                       len(self.stacks[dst.name]), self.settings["clearance"],
                                       self.settings["grip force"]))
            self._move_stack_top(src.name, dst.name, s.span)

    def _st_PickPen(self, s):
        if self.pen_holder is None:
            self.err("E0306", "there is no pen holder", s.span, "nothing to pick",
                     help="declare it: `pen holder at (x, y, z)`")
            raise _Abort
        if self.pen_held_since is not None:
            self.err("E0304", "the pen is already held", s.span, "picked again",
                     related=((self.pen_held_since, "picked up here"),))
            raise _Abort
        self._command(O.PickPenOp(s.span, self.call_stack, self.motion(())))
        self.pen_held_since = s.span

    def _st_ReturnPen(self, s):
        if self.pen_held_since is None:
            self.err("E0302", "the pen is not held", s.span, "nothing to return", help="`pick pen` first")
            raise _Abort
        self._command(O.ReturnPenOp(s.span, self.call_stack, self.motion(())))
        self.pen_held_since = None

    def _st_Draw(self, s):
        if self.paper_z is None:
            self.err("E0307", "there is no paper", s.span, "drawing on nothing", help="declare it: `paper at z 15 mm`")
            raise _Abort
        if self.pen_held_since is None:
            self.err("E0302", "drawing without holding the pen", s.span, "the pen is not held",
                     help="`pick pen` before drawing")
            raise _Abort
        self.settings_used.add("draw")
        strokes = []
        self.scopes.append({})
        try:
            for stmt in s.body:
                try:
                    self._step(stmt.span)
                    if isinstance(stmt, ast.Let):
                        self._st_Let(stmt)
                    elif isinstance(stmt, (ast.Line, ast.Arc)):
                        strokes.append(self._stroke(stmt, on_paper=True))
                    else:
                        self.err("E0108", f"`{_keyword_of(stmt)}` cannot go inside `draw`", stmt.span,
                                 "not a stroke", help="a drawing holds `line` and `arc` strokes (and `let`)")
                except _Abort:
                    pass
        finally:
            self.scopes.pop()
        pen_motion = O.Motion(self.settings["pen pitch"], False, self.settings["elbow"] == "up", None,
                              self.settings["speed"], None, self.settings["profile"], self.settings["ramp"] / 100, True)
        self._command(O.DrawOp(s.span, self.call_stack, tuple(strokes), self.settings["pen lift"],
                               self.settings["pen speed"], pen_motion))

    def _stroke(self, s, on_paper: bool):
        z = self.paper_z if on_paper else None
        if isinstance(s, ast.Line):
            pts = [self.point(p, size=2 if on_paper else 3) for p in s.points]
            pts = np.array(pts)
            if on_paper:
                pts[:, 2] = z
            if len(pts) < 2 and not s.closed:
                self.err("E0214", "a line needs two points", s.span, "one point")
                raise _Abort
            return O.LineOp(s.span, self.call_stack, pts, s.closed, on_paper,
                            self.motion(s.options, straight_default=True, kind="cartesian"))
        center = self.point(s.center, size=2 if on_paper else 3)
        if on_paper:
            center[2] = z
        radius = self.scalar(s.radius, "length", positive=True, allow_zero=False)
        start, end = self.scalar(s.start, "angle"), self.scalar(s.end, "angle")
        if start == end:
            self.err("E0214", "an arc needs two different angles", s.span, "from and to are the same")
            raise _Abort
        return O.ArcOp(s.span, self.call_stack, center, radius, start, end, on_paper,
                       self.motion(s.options, straight_default=True, kind="cartesian"))

    def _st_Line(self, s):
        self._command(self._stroke(s, on_paper=False))

    def _st_Arc(self, s):
        self._command(self._stroke(s, on_paper=False))

    def _st_RotatePlate(self, s):
        if self.plate is None:
            self.err("E0305", "there is no plate", s.span, "nothing to turn",
                     help="declare it: `plate center (x, y, z) radius R knob height H`")
            raise _Abort
        self._require_free_gripper(s, "turn the plate")
        self.settings_used.add("cubes")
        motion = self.motion(s.options, kind="cartesian")
        if s.mode == "face":
            point = self.point(s.value, size=None)
            op = O.RotatePlateOp(s.span, self.call_stack, "face", 0.0, point, motion, self.settings["clearance"],
                                 self.settings["grip force"])
        else:
            op = O.RotatePlateOp(s.span, self.call_stack, s.mode, self.scalar(s.value, "angle"), None, motion,
                                 self.settings["clearance"], self.settings["grip force"])
        self._command(op)

    def _st_Repeat(self, s):
        n = self.count(s.count, "a repeat count")
        if n == 0:
            return
        start = self.steps
        self._block(s.body)
        per_iteration = max(1, self.steps - start)
        if per_iteration * n > MAX_STEPS - start:
            self.err("E0308", "repeat expands too far", s.count.span,
                     f"{n:,} times {per_iteration:,} steps is more than the limit of {MAX_STEPS:,}",
                     help="repeat fewer times; every repetition is planned and checked before the arm moves")
            raise _Abort
        for _ in range(n - 1):
            self._block(s.body)

    def _st_Call(self, s):
        name = s.name.text
        task = self.tasks.get(name)
        if task is None:
            other = next((sc[name] for sc in reversed(self.scopes) if name in sc), None)
            if other is not None:
                other.used = True
                self.err("E0105", f"`{name}` is not a task", s.name.span, f"a {other.kind}",
                         related=((other.span, "defined here"),), help="only tasks can be called")
            else:
                close = difflib.get_close_matches(name, list(self.tasks), n=1)
                self.err("E0105", f"no task named `{name}`", s.name.span, "not defined",
                         help=f"did you mean `{close[0]}`?" if close else f"define it: `task {name}(...) {{ ... }}`")
            raise _Abort
        self.task_bindings[name].used = True
        if name in self.cycle_tasks:
            raise _Abort  # reported once as E0104
        if len(s.args) != len(task.params):
            self.err("E0103", f"`{name}` takes {len(task.params)} argument{'s' if len(task.params) != 1 else ''}, "
                     f"{len(s.args)} given", s.span, "wrong number of arguments",
                     related=((task.name.span, "defined here"),),
                     help=f"call it as `{name}({', '.join(p.text for p in task.params)})`")
            raise _Abort
        values = [self.eval(a) for a in s.args]
        # A task sees the global names and its parameters, not the caller's locals.
        saved = self.scopes
        self.scopes = [saved[0], {}]
        for p, v in zip(task.params, values):
            self.scopes[-1][p.text] = _Binding("param", v, p.span, used=True)
        self.frames.append(_Frame(name, s.span))
        try:
            self._block(task.body)
        finally:
            self.frames.pop()
            self.scopes = saved

    def scene(self) -> O.Scene:
        return O.Scene(self.robot.name, self.cube_size, dict(self.spots),
                       {name: self.initial_counts.get(name, 0) for name in self.spots},
                       self.pen_holder, self.paper_z, self.plate)


class _Expansion(Exception):
    """The whole program expands past MAX_STEPS: stop checking (reported once)."""


def _calls_in(body):
    """Every Call in a body, in nested blocks and task bodies too (iteratively)."""
    stack = list(body)
    while stack:
        s = stack.pop()
        if isinstance(s, ast.Call):
            yield s
        inner = getattr(s, "body", None)
        if isinstance(inner, tuple):
            stack.extend(inner)


def _bare_to(value: float, dim) -> float:
    """A bare number in the default unit of ``dim``, converted to the internal unit."""
    unit = U.DEFAULT_UNIT.get(dim)
    return value * U.UNITS[unit][1] if unit else value


def _show_scalar(s: Scalar) -> str:
    return f"{s.value:g}" if s.bare else U.to_display(s.value, s.dim)


def _kind_phrase(kind: str) -> str:
    return {"length": "a length", "angle": "an angle", "time": "a duration", "speed": "a speed",
            "angular speed": "an angular speed", "percent": "a percentage", "count": "a plain number"}[kind]


def _unit_hint(kind: str) -> str:
    return {"length": "mm, cm or m", "angle": "deg or rad", "time": "s or ms", "speed": "mm/s (or deg/s for joints)",
            "angular speed": "deg/s or rad/s", "percent": "%", "count": "a plain number"}[kind]


def _example_value(spec: SettingSpec) -> str:
    return {"length": "30 mm", "angle": "-90 deg", "time": "1 s", "speed": "50 mm/s", "angular speed": "60 deg/s",
            "percent": "40 %", "word": spec.choices[0] if spec.choices else "?"}[spec.kind]


_KEYWORDS = {ast.RobotDecl: "robot", ast.CubeDecl: "cube size", ast.SpotDecl: "spot", ast.PlaceDecl: "place",
             ast.PenHolderDecl: "pen holder", ast.PaperDecl: "paper", ast.PlateDecl: "plate", ast.Settings: "settings",
             ast.TaskDef: "task", ast.Let: "let", ast.MoveTo: "move to", ast.MoveBy: "move by",
             ast.MoveCube: "move cube", ast.FlipCube: "flip cube", ast.Stack: "stack", ast.Up: "up", ast.Down: "down",
             ast.Home: "home", ast.Grip: "grip", ast.Wait: "wait", ast.PickPen: "pick pen",
             ast.ReturnPen: "return pen", ast.Draw: "draw", ast.Line: "line", ast.Arc: "arc",
             ast.RotatePlate: "rotate_plate", ast.Repeat: "repeat", ast.Call: "call"}


def _keyword_of(s) -> str:
    return _KEYWORDS.get(type(s), type(s).__name__)
