"""The checker's shared core: values, settings, names, expressions and the statement driver.

``Checker`` holds the state of one check: the scopes of names, the settings in force, the world
as the statements so far have left it (cubes on spots, the pen, the paper, the plate), the task
calls being expanded and the ops produced. It evaluates expressions with their units
(``eval``, ``scalar``, ``point``), builds ``Motion`` options, and runs each statement through the
handler table it is given (``checker.HANDLERS``); the handlers live in ``scene``, ``motions``,
``cubes``, ``pen`` and ``tasks``. An error inside a statement raises ``Abort`` after it is
recorded, so checking goes on with the next statement. Internal units: mm, rad, s.

About 520 lines: names, values and the evaluation of expressions with their units are one piece
of state that every statement family reads and writes; the families themselves live elsewhere.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field

import numpy as np

from armscript.robot import ArmError, load_robot, load_robot_shared

from .. import ast, hints
from .. import ops as O
from .. import units as U
from ..diagnostics import Diagnostic, error, warning
from ..source import Span
from .settings import KIND_DIMS, SETTINGS
from .values import Scalar, Unknown, Vector, bare_to, kind_phrase, show_scalar, unit_hint, value_words

MAX_STEPS = 200_000  # statements evaluated, all repeats and calls unrolled
MAX_CUBES_PER_SPOT = 100
DEFAULT_ROBOT = "openmanipulator-x"
DEFAULT_CUBE_SIZE_MM = 25.0  # `cube size` unless the program says


# what may go inside `draw` (a `draw` there, from a task, is its own E0108)
IN_A_DRAWING = (ast.Let, ast.Line, ast.Arc, ast.Call, ast.Repeat, ast.Draw)


@dataclass
class CheckTrace:
    """What the check saw, for an editor (hover, go to definition), keyed by character offsets of
    the source: given to ``check(..., trace=)``, filled as it goes; costs nothing when absent.

    A task called several times is checked once per call, so an expression in its body can have
    several values: up to ``MAX_VALUES`` are kept, in the order the calls came."""

    MAX_VALUES = 4
    values: dict = field(default_factory=dict)  # (start, end) of an expression -> [Scalar | Vector]
    cubes_before: dict = field(default_factory=dict)  # (start, end) of a statement -> [{spot: cubes on it}]
    uses: set = field(default_factory=set)  # (use start, use end, definition Span, kind)
    spots: dict = field(default_factory=dict)  # spot name -> O.Spot (its position)
    spot_names: dict = field(default_factory=dict)  # (start, end) of a name used as a spot -> [spot names]
    robot: object = None  # the Robot the program declares (or the default)
    paper_z_mm: float | None = None

    def value(self, span: Span, v) -> None:
        seen = self.values.setdefault((span.start, span.end), [])
        if len(seen) < self.MAX_VALUES:
            seen.append(v)

    def use(self, span: Span, definition: Span, kind: str) -> None:
        self.uses.add((span.start, span.end, definition, kind))

    def spot(self, span: Span, name: str) -> None:
        seen = self.spot_names.setdefault((span.start, span.end), [])
        if len(seen) < self.MAX_VALUES:
            seen.append(name)


class Abort(Exception):
    """Stop evaluating the current statement (its error is already recorded)."""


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


@dataclass
class Binding:
    kind: str  # let | spot | param | task
    value: object
    span: Span
    used: bool = False


@dataclass
class Frame:
    """A task call being expanded: for notes and for the call stack of ops."""

    task: str
    call_span: Span
    probe: bool = False  # checking a task nothing calls


class Checker:
    """The state of one check and the operations every statement handler uses (module doc)."""

    def __init__(self, program: ast.Program, robot_override, handlers: dict, trace: CheckTrace | None = None):
        self.program = program
        self.trace = trace
        self.handlers = handlers  # ast statement type -> function(checker, statement)
        self.diagnostics: list[Diagnostic] = []
        self.robot = robot_override
        self.robot_decl: ast.RobotDecl | None = None
        self.scopes: list[dict[str, Binding]] = [{}]
        self.tasks: dict[str, ast.TaskDef] = {}
        self.task_bindings: dict[str, Binding] = {}
        self.settings: dict[str, object] = {k: v.default for k, v in SETTINGS.items()}
        self.setting_spans: dict[str, Span] = {}
        self.settings_used: set[str] = set()
        self.frames: list[Frame] = []
        self.ops: list = []
        self.steps = 0
        self.repeats: list = []  # the repeats being unrolled: (span, repetition from 1, count), outermost first
        self.cube_size = DEFAULT_CUBE_SIZE_MM
        self.spots: dict[str, O.Spot] = {}
        self.stacks: dict[str, list[Span]] = {}
        self.emptied_at: dict[str, Span] = {}
        # spots whose `place` failed (its count is an error already): how many cubes they hold is
        # unknown, and a command taking one from them is not told "no cube" as well
        self.unknown_stacks: set[str] = set()
        self.broken_spots: set[str] = set()  # spots whose declaration is an error (its point)
        self.pen_holder = None
        self.pen_holder_span = None
        self.pen_held_since: Span | None = None
        self.drawing: list | None = None  # the strokes of the `draw` being checked (its body, its calls)
        self.paper_z = None
        self.paper_span = None
        self.plate = None
        self.scene_decls: dict[str, Span] = {}  # `cube size`, `pen holder`, `paper`, `plate`: where each is declared
        self.commands_seen = False
        self.cycle_tasks: set[str] = set()
        self.initial_counts: dict[str, int] = {}

    def _notes(self) -> tuple[str, ...]:
        return tuple(f"in task `{f.task}`, which nothing calls" if f.probe else
                     f"in task `{f.task}`, called at {f.call_span}" for f in reversed(self.frames))

    def err(self, code, message, span, label="", help=None, notes=(), related=(), replacement=None):
        self.diagnostics.append(error(code, message, span, label, notes=tuple(notes) + self._notes(), help=help,
                                      related=related, replacement=replacement))

    def warn(self, code, message, span, label="", help=None, notes=()):
        self.diagnostics.append(warning(code, message, span, label, notes=tuple(notes) + self._notes(), help=help))

    def error_count(self) -> int:
        return sum(d.is_error for d in self.diagnostics)

    @property
    def call_stack(self) -> tuple:
        return tuple(f.call_span for f in self.frames)

    def load_robot(self) -> None:
        if self.robot is not None:
            return
        name = self.robot_decl.profile if self.robot_decl else DEFAULT_ROBOT
        try:
            self.robot = load_robot_shared(self._profile_path(name))
        except ArmError as exc:
            self.err("E0110", "cannot load the robot profile", self.robot_decl.span, exc.message, help=exc.help)
            self.robot = load_robot(DEFAULT_ROBOT)
        if self.robot_decl is None:
            source = getattr(self.program, "source", None)
            where = (self.program.statements[0].span if self.program.statements
                     else source.span(0, 0) if source is not None else None)  # an empty file: its start
            self.warn("W0006", "no robot declared", where, "", help=f'add `robot "{DEFAULT_ROBOT}"` at the top; assuming it')
        self.settings["grip force"] = self.robot.profile.gripper.default_force_percent

    def _profile_path(self, name: str) -> str:
        """A relative profile path (``robot "my-arm.toml"``) is found beside the program first,
        then where ``arm`` runs; a built-in name stays a name."""
        from pathlib import Path

        source = getattr(self.program, "source", None)
        program_path = getattr(source, "path", None)
        if not (name.endswith(".toml") or "/" in name) or Path(name).is_absolute() or not program_path:
            return name
        beside = Path(program_path).parent / name
        return str(beside) if beside.is_file() else name

    def final_warnings(self) -> None:
        for name, b in self.scopes[0].items():
            if not b.used and b.kind == "let" and not isinstance(b.value, Unknown):  # (not one whose value erred)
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
            users = {"draw", "pen"} if key == "pen pitch" else {"draw"}  # `pen pitch` also takes the pen
            if key in self.setting_spans and not self.settings_used & users:
                self.warn("W0004", f"setting `{key}` has no effect", self.setting_spans[key],
                          "this program does not draw", help="remove it")
        if "clearance" in self.setting_spans and not self.settings_used & {"cubes"}:
            self.warn("W0004", "setting `clearance` has no effect", self.setting_spans["clearance"],
                      "this program moves no cube and turns no plate", help="remove it")
        if "blend" in self.setting_spans and not self.settings_used & {"lines"}:
            self.warn("W0004", "setting `blend` has no effect", self.setting_spans["blend"],
                      "this program draws no line", help="remove it; a move blends by its own `blend R`")
        if "grip force" in self.setting_spans and not self.settings_used & {"grips", "cubes"}:
            self.warn("W0004", "setting `grip force` has no effect", self.setting_spans["grip force"],
                      "this program grips nothing with it", help="remove it (a `grip ... force` gives its own)")
        if self.pen_held_since is not None:
            self.warn("W0008", "the program ends holding the pen", self.pen_held_since, "picked up here",
                      help="add `return pen` at the end")

    def lookup(self, name: str, span: Span) -> Binding | None:
        for scope in reversed(self.scopes):
            if name in scope:
                scope[name].used = True
                self.note_use(span, scope[name])
                return scope[name]
        if name in self.task_bindings:
            self.note_use(span, self.task_bindings[name])
            return self.task_bindings[name]
        known = [n for s in self.scopes for n in s] + list(self.task_bindings)
        close = difflib.get_close_matches(name, known, n=1)
        help = f"did you mean `{close[0]}`?" if close else "define it first with `let`, `spot` or as a task parameter"
        if name in U.UNITS and not close:  # `up mm`, `wait s`: the number left out
            help = f"`{name}` is a unit: write the number before it, as in `10 {name}`"
        elif name in hints.keywords() and not close:  # `up grip`, `move to center`: a value left out
            what = "starts a statement" if name in hints.statement_words() else "is a key word"
            help = (f"`{name}` {what}, not a value: write the value here (a number with its unit, a point or a "
                    f"name from `let`)")
        self.err("E0101", f"`{name}` is not defined", span, "not defined here", help=help,
                 replacement=close[0] if close else None)
        return None

    def note_use(self, span: Span, binding: Binding) -> None:
        """Record for the trace that the name at ``span`` means ``binding``."""
        if self.trace is not None and binding.span is not None:
            self.trace.use(span, binding.span, binding.kind)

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
        if len(self.scopes) == 1:  # a top-level name, after a task whose parameter has it
            param = next((p for t in self.tasks.values() for p in t.params if p.text == name.text), None)
            if param is not None:
                self.err("E0102", f"`{name.text}` is already the name of a parameter", name.span,
                         "defined again here", related=((param.span, "the parameter"),),
                         help="choose another name: names share one space")
        self.scopes[-1][name.text] = Binding(kind, value, name.span)

    def eval(self, e) -> Scalar | Vector | Unknown:
        """The value of expression ``e`` (internal units), its errors recorded."""
        v = self._eval(e)
        if self.trace is not None and not isinstance(v, Unknown):
            self.trace.value(e.span, v)
        return v

    def _eval(self, e) -> Scalar | Vector | Unknown:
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
                    self.err("E0203", "a point's coordinate must be a number", item.span, "this is a point",
                             help="a point's coordinates are lengths: `(200, 0, 60)`; add points with `+`")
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
        with np.errstate(all="ignore"):  # an overflow is reported below, as a diagnostic
            result = self._arith(e, a, b, op)
        if isinstance(result, Scalar) and not math.isfinite(result.value) or \
                isinstance(result, Vector) and not np.all(np.isfinite(result.values)):
            self.err("E0204", "the result is too large to represent", e.span, "this overflows",
                     help="use numbers of a sensible size")
            return Unknown(e.span)
        return result

    def _arith(self, e: ast.BinOp, a, b, op: str):
        if isinstance(a, Vector) and isinstance(b, Vector) and op in "*/":
            self.err("E0202", f"cannot {'multiply' if op == '*' else 'divide'} two points", e.span,
                     "both sides are points", help="scale a point by a plain number, e.g. (1, 2, 3) * 2")
            return Unknown(e.span)
        if isinstance(a, Vector) or isinstance(b, Vector):
            if op in "+-":
                if not (isinstance(a, Vector) and isinstance(b, Vector)):
                    scalar = a if isinstance(a, Scalar) else b
                    self.err("E0202", f"cannot {'add' if op == '+' else 'subtract'} a number and a point", e.span,
                             f"`{show_scalar(scalar)}` is a number", help="write the offset as a point, e.g. (0, 0, 10)")
                    return Unknown(e.span)
                if a.values.size != b.values.size:
                    self.err("E0202", f"cannot combine a {a.values.size}-D point with a {b.values.size}-D point",
                             e.span, "different sizes", help="give both points the same number of coordinates")
                    return Unknown(e.span)
                return Vector(a.values + b.values if op == "+" else a.values - b.values, e.span)
            vec, sc = (a, b) if isinstance(a, Vector) else (b, a)
            if op == "/" and isinstance(b, Vector):
                self.err("E0202", "cannot divide by a point", e.right.span, "a point",
                         help="divide a point by a plain number: `p / 2`")
                return Unknown(e.span)
            if not sc.bare and sc.dim != U.NONE:
                self.err("E0201", "a point can only be scaled by a plain number", sc.span,
                         f"this is {U.dim_name(sc.dim)}", help="write the factor without a unit")
                return Unknown(e.span)
            if op == "/" and sc.value == 0:
                self.err("E0206", "division by zero", e.right.span, "this is zero",
                         help="divide by a value other than 0")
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
                         f"{show_scalar(a)} and {show_scalar(b)}", help="both sides need the same kind of unit")
                return Unknown(e.span)
            va = a.value if not a.bare else bare_to(a.value, dim)
            vb = b.value if not b.bare else bare_to(b.value, dim)
            return Scalar(va + vb if op == "+" else va - vb, dim, bare, e.span)
        if op == "/" and b.value == 0:
            self.err("E0206", "division by zero", e.right.span, "this is zero",
                         help="divide by a value other than 0")
            return Unknown(e.span)
        dim = U.combine(a.dim, b.dim, 1 if op == "*" else -1)
        value = a.value * b.value if op == "*" else a.value / b.value
        return Scalar(value, dim, a.bare and b.bare, e.span)

    def scalar(self, e, kind: str, positive: bool = False, allow_zero: bool = True, what: str = "") -> float:
        """Evaluate ``e`` as a scalar of ``kind`` (length, angle, time, speed, angular speed,
        percent, count) in its internal unit, or raise Abort after reporting why not. ``what``
        names the quantity in the error for a value out of range ("the arc's radius")."""
        v = self.eval(e)
        if isinstance(v, Unknown):
            raise Abort
        if isinstance(v, Vector):
            self.err("E0203", f"expected {kind_phrase(kind)}, found a point", e.span, "this is a point",
                     help=f"give {kind_phrase(kind)} here, not a point")
            raise Abort
        if kind == "count":
            if not v.bare and v.dim != U.NONE:
                self.err("E0201", "expected a plain number", e.span, f"this is {U.dim_name(v.dim)}",
                         help="a count has no unit")
                raise Abort
            value = v.value
        else:
            dim = KIND_DIMS[kind]
            if v.bare:
                value = bare_to(v.value, dim)
            elif v.dim != dim:
                self.err("E0201", f"expected {kind_phrase(kind)}, found {U.dim_name(v.dim)}", e.span,
                         f"this is {U.dim_name(v.dim)}", help=f"write it in {unit_hint(kind)}")
                raise Abort
            else:
                value = v.value
        if not math.isfinite(value):
            self.err("E0204", "value is not finite", e.span, "this overflows", help="write a number of a sensible size")
            raise Abort
        limit = U.SANE_LIMIT.get(KIND_DIMS.get(kind, U.NONE), 1e9)
        if kind != "count" and abs(value) > limit:
            self.err("E0205", f"{kind} is absurdly large", e.span,
                     f"{U.to_display(value, KIND_DIMS.get(kind, U.NONE))} is beyond any arm",
                     help=f"the largest accepted is {U.to_display(limit, KIND_DIMS.get(kind, U.NONE))}")
            raise Abort
        if positive and (value < 0 or (value == 0 and not allow_zero)):
            self.err("E0207", f"{what or kind} must be {'positive' if not allow_zero else 'zero or more'}", e.span,
                     f"this is {U.to_display(value, KIND_DIMS.get(kind, U.NONE))}",
                     help=(f"make {what} {'more than 0' if not allow_zero else '0 or more'}" if what else
                           f"give a {kind} {'above 0' if not allow_zero else 'of 0 or more'}"))
            raise Abort
        return value

    def count(self, e, what: str, most: int | None = None) -> int:
        """A whole number from 0 (to ``most``, if given; E0209 otherwise)."""
        value = self.scalar(e, "count")
        if most is not None and value > most:
            self.err("E0209", f"{what} is too large", e.span, f"this is {U.number_text(value)}; at most {most:,}",
                     help=f"use at most {most:,}")
            raise Abort
        if value != int(value) or value < 0:
            rule = "must be a whole number" if value != int(value) else "cannot be negative"
            self.err("E0209", f"{what} {rule}", e.span, f"this is {U.number_text(value)}", help="write 0, 1, 2, ...")
            raise Abort
        return int(value)

    def point(self, e, size: int | None = 3, on_paper: bool = False, stroke: bool = False) -> np.ndarray:
        """A point in mm. ``size`` 3 needs (x, y, z); 2 needs (x, y); None takes either (z = 0).
        ``stroke``: a point of a line or arc (whose help then names the other place it could go)."""
        v = self.eval(e)
        if isinstance(v, Unknown):
            raise Abort
        if isinstance(v, Scalar):
            self.err("E0202", "expected a point", e.span, f"this is {U.dim_name(v.dim) if not v.bare else 'a number'}",
                     help="write a position in mm as (x, y, z)" if size != 2 else "write it as (x, y)")
            raise Abort
        n = v.values.size
        if size == 3 and n != 3:
            self.err("E0202", "expected a point (x, y, z)", e.span, "this point has 2 coordinates",
                     help="add the height: (x, y, z)" + (", or draw it on the paper, inside `draw on paper { }`"
                                                         if stroke else ""))
            raise Abort
        if size == 2 and n != 2:
            self.err("E0202", "points on the paper are (x, y)", e.span, "this point has 3 coordinates",
                     help="drop the z: the paper's height is set by `paper at z ...`" + (
                         " (a line or arc in the air goes outside `draw`)" if stroke else ""))
            raise Abort
        values = v.values if n == 3 else np.append(v.values, 0.0)
        if np.any(np.abs(values) > U.SANE_LIMIT[U.LENGTH]):
            self.err("E0205", "point is absurdly far", e.span, "more than 10 m from the robot",
                     help="coordinates are millimetres")
            raise Abort
        return values

    def step(self, span: Span) -> None:
        self.steps += 1
        if self.steps > MAX_STEPS:
            self.err("E0308", "the program expands to too many steps", span,
                     f"more than {MAX_STEPS:,} statements once every repeat and call is unrolled",
                     help="use fewer repetitions")
            raise Expansion

    def statement(self, s, top_level: bool = False) -> None:
        if self.trace is not None and not any(f.probe for f in self.frames):
            seen = self.trace.cubes_before.setdefault((s.span.start, s.span.end), [])
            if len(seen) < CheckTrace.MAX_VALUES:
                seen.append({name: len(stack) for name, stack in self.stacks.items()})
        try:
            self.step(s.span)
            handler = self.handlers[type(s)]
            if self.drawing is not None and not isinstance(s, IN_A_DRAWING):
                self.err("E0108", f"`{keyword_of(s)}` cannot go inside `draw`", s.span, "not a stroke",
                         help="a drawing holds `line` and `arc` strokes, `let`, `repeat` and calls of tasks that "
                              "draw")
                return
            if not top_level and isinstance(s, ast.DECLARATIONS) and not isinstance(s, ast.Settings):
                self.err("E0106", f"`{keyword_of(s)}` belongs at the top level", s.span, "inside a block",
                         help="declare the scene and tasks outside any block")
                return
            handler(self, s)
        except Abort:
            pass

    def block(self, body, scope: bool = True) -> None:
        if scope:
            self.scopes.append({})
        try:
            for s in body:
                self.statement(s)
        finally:
            if scope:
                scope_dict = self.scopes.pop()
                for name, b in scope_dict.items():
                    if not b.used and b.kind == "let" and not self.frames and not isinstance(b.value, Unknown):
                        self.warn("W0001", f"`{name}` is never used", b.span, "defined here", help="remove it, or use it")

    def before_scene_change(self, s) -> None:
        """E0109 for a scene declaration after the first command. The declaration still counts for
        what follows (one mistake, one error: the pen holder declared late is not also "there is
        no pen holder" at every `pick pen` after it)."""
        if self.commands_seen:
            self.err("E0109", f"`{keyword_of(s)}` describes the initial scene", s.span, "after the first command",
                     help="declare the scene before the first command")

    def declare_once(self, s) -> None:
        """Record a scene declaration a program makes at most once (the second is ``E0102``).
        Call it before evaluating the declaration, so that one with a bad value still counts."""
        word = keyword_of(s)
        first = self.scene_decls.get(word)
        if first is not None:
            self.err("E0102", f"`{word}` is declared twice", s.span, "declared again here",
                     related=((first, "first declared here"),), help=f"keep one `{word}` line")
            raise Abort
        self.scene_decls[word] = s.span

    def spot(self, name: ast.Name) -> O.Spot:
        b = None
        for scope in reversed(self.scopes):
            if name.text in scope:
                b = scope[name.text]
                break
        if b is not None:
            self.note_use(name.span, b)
        if b is None and name.text in self.broken_spots:
            raise Abort  # its declaration is an error already
        if b is None and name.text in self.task_bindings:
            b = self.task_bindings[name.text]
        if b is None or b.kind != "spot":
            if b is not None:
                b.used = True  # (it is used, as what it is not: no "never used" beside the error)
                self.err("E0303", f"`{name.text}` is not a spot", name.span, f"{self._not_a_spot_words(b)} here",
                         help=self._not_a_spot_help(name.text, b))
                raise Abort
            close = difflib.get_close_matches(name.text, list(self.spots), n=1)
            self.err("E0303", f"`{name.text}` is not a spot", name.span, "no such spot",
                     help=f"did you mean `{close[0]}`?" if close else f"declare it: `spot {name.text} at (x, y)`",
                     replacement=close[0] if close else None)
            raise Abort
        b.used = True
        if self.trace is not None:
            self.trace.spot(name.span, b.value.name)
        return b.value

    @staticmethod
    def _not_a_spot_words(b: Binding) -> str:
        """What a name that is not a spot is: "a task", "the point (1, 2)", "5 mm"."""
        return "a task" if b.kind == "task" else value_words(b.value)

    def _not_a_spot_help(self, name: str, b: Binding) -> str:
        """E0303's help where the name is defined, as something else than a spot: a task's
        parameter given a value (the call is to give a spot's name), a `let` (a spot is declared
        with `spot`), or a task."""
        point = b.value if isinstance(b.value, Vector) else None
        at = value_words(point).removeprefix("the point ") if point is not None else "(x, y)"
        if b.kind == "param":
            call = f" in the call at {self.frames[-1].call_span}" if self.frames else ""
            return (f"cubes move between spots: give `{name}` a spot's name{call}"
                    + (f" (for that point, declare `spot NAME at {at}` and pass NAME)" if point is not None else ""))
        if b.kind == "let":
            return f"cubes move between spots: declare it as one, `spot {name} at {at}`, in place of its `let`"
        return "cubes move between spots: give a spot's name here"

    def motion(self, options, straight_default: bool = False, kind: str = "joint",
               keep_pitch_default: bool = False, whole_command: bool = False, blends: bool | str = False) -> O.Motion:
        """The motion options resolved against the settings. ``keep_pitch_default`` (up, down):
        without a `pitch` option the tool keeps the pitch it has, not the setting's.
        ``whole_command`` (a command of several motions): `in T` is the whole command's time
        (``Motion.command_s``), its motions planned at the set speeds and then fitted to it.
        ``blends``: the command has corners to blend (a line: True, the `blend` setting its
        default), or may blend into the next command when it is straight ("straight": a move,
        only by its own option); elsewhere `blend` is an error."""
        st = self.settings
        pitch_setting = st["pitch"]
        pitch = None if pitch_setting == "auto" else pitch_setting
        auto = pitch_setting == "auto"
        elbow_up = st["elbow"] == "up"
        duration = speed = joint_speed = None
        profile = st["profile"]
        straight = straight_default
        blend = st["blend"] if blends is True else None
        seen: dict[str, Span] = {}
        for opt in options:
            if opt.kind in seen:
                self.err("E0212", f"`{opt.kind}` is given twice", opt.span, "again here",
                         related=((seen[opt.kind], "first here"),), help="keep one")
                raise Abort
            seen[opt.kind] = opt.span
            if opt.kind == "pitch":
                if isinstance(opt.value, ast.Word):
                    pitch, auto = None, True
                else:
                    pitch, auto = self.pitch(opt.value), False
            elif opt.kind == "elbow":
                elbow_up = opt.value.text == "up"
            elif opt.kind == "in":
                duration = self.scalar(opt.value, "time", positive=True, allow_zero=False)
            elif opt.kind == "at":
                v = self.eval(opt.value)
                if isinstance(v, Unknown):
                    raise Abort
                if isinstance(v, Scalar) and not v.bare and v.dim == U.ANGULAR_SPEED:
                    joint_speed = self.scalar(opt.value, "angular speed", positive=True, allow_zero=False)
                else:
                    speed = self.scalar(opt.value, "speed", positive=True, allow_zero=False)
            elif opt.kind == "profile":
                name = opt.value.text
                if name not in O.PROFILES:
                    close = difflib.get_close_matches(name, O.PROFILES, n=1)
                    self.err("E0208", f"unknown profile `{name}`", opt.value.span, "not a profile",
                             help=f"did you mean `{close[0]}`?" if close else "profiles: " + ", ".join(O.PROFILES),
                             replacement=close[0] if close else None)
                    raise Abort
                profile = name
            elif opt.kind == "straight":
                straight = True
            elif opt.kind == "blend":
                if not blends:
                    self.err("E0215", "only a line or a move has corners to blend", opt.span,
                             "`blend` here",
                             help="blend the corners of a `line` (`line a -> b -> c blend 3 mm`), or a move into "
                                  "the next move (`move to p blend 5 mm`); other motions stop where they end")
                    raise Abort
                blend = self.scalar(opt.value, "length")
                if blend < 0:
                    self.err("E0207", "a blend cannot be negative", opt.value.span, f"{blend:g} mm",
                             help="give 0 to stop at every corner, or a distance in mm")
                    raise Abort
        if "in" in seen and "at" in seen:
            self.err("E0213", "a motion has either a duration or a speed", seen["at"], "a speed",
                     related=((seen["in"], "and a duration"),), help="keep `in T` or `at SPEED`, not both")
            raise Abort
        command_s = None
        if whole_command and duration is not None:
            command_s, duration = duration, None
        unset = (st["speed"], None) if straight or kind == "cartesian" else (None, st["joint speed"])
        if speed is None and duration is None and joint_speed is None:
            speed, joint_speed = unset
        keep = keep_pitch_default and "pitch" not in seen
        near = pitch_setting if auto and pitch_setting != "auto" else None
        return O.Motion(pitch, auto, elbow_up, duration, speed, joint_speed, profile, st["ramp"] / 100.0, straight,
                        keep, command_s, blend, unset_speeds=unset if "at" in seen else None, auto_near_rad=near)

    def pitch(self, e) -> float:
        """A gripper pitch (rad), -180° to 180°: an orientation, so a larger angle is an error that
        names the same pitch in range (the kinematics would take it modulo a turn, unsaid)."""
        value = self.scalar(e, "angle")
        if abs(value) > math.pi + 1e-9:
            same = math.degrees(math.remainder(value, 2 * math.pi))
            self.err("E0207", "a pitch is -180° to 180°", e.span, f"this is {math.degrees(value):g}°",
                     help=f"it is the same pitch as {same:g}°: write `{same:g} deg`")
            raise Abort
        return value

    def unused_options(self, options, unused: dict, where: str, label: str = "not used") -> None:
        """W0015 for each of ``options`` the command does not use: ``unused`` maps an option's kind
        to the help (why not, and what to do instead); ``where`` names the command ("on `home`")."""
        for opt in options:
            if opt.kind in unused:
                self.warn("W0015", f"`{opt.kind}` does nothing {where}", opt.span, label, help=unused[opt.kind])

    def command(self, op) -> None:
        self.commands_seen = True
        if self.repeats:  # which repetition of which repeat it is (for the planner's messages)
            op = dataclasses.replace(op, repeats=tuple(self.repeats))
        self.ops.append(op)

    def scene(self) -> O.Scene:
        return O.Scene(self.robot.name, self.cube_size, dict(self.spots),
                       {name: self.initial_counts.get(name, 0) for name in self.spots},
                       self.pen_holder, self.paper_z, self.plate,
                       collision_margin_mm=self.settings["collision margin"], pen_holder_span=self.pen_holder_span,
                       paper_span=self.paper_span)


class Expansion(Exception):
    """The whole program expands past MAX_STEPS: stop checking (reported once)."""


def calls_in(body):
    """Every Call in a body, in nested blocks and task bodies too (iteratively)."""
    stack = list(body)
    while stack:
        s = stack.pop()
        if isinstance(s, ast.Call):
            yield s
        inner = getattr(s, "body", None)
        if isinstance(inner, tuple):
            stack.extend(inner)


_KEYWORDS = {ast.RobotDecl: "robot", ast.CubeDecl: "cube size", ast.SpotDecl: "spot", ast.PlaceDecl: "place",
             ast.PenHolderDecl: "pen holder", ast.PaperDecl: "paper", ast.PlateDecl: "plate", ast.Settings: "settings",
             ast.TaskDef: "task", ast.Let: "let", ast.MoveTo: "move to", ast.MoveBy: "move by",
             ast.MoveCube: "move cube", ast.FlipCube: "flip cube", ast.Stack: "stack", ast.Up: "up", ast.Down: "down",
             ast.Home: "home", ast.Grip: "grip", ast.Wait: "wait", ast.PickPen: "pick pen",
             ast.ReturnPen: "return pen", ast.Draw: "draw", ast.Line: "line", ast.Arc: "arc",
             ast.RotatePlate: "rotate_plate", ast.Repeat: "repeat", ast.Call: "call"}


def keyword_of(s) -> str:
    return _KEYWORDS.get(type(s), type(s).__name__)

