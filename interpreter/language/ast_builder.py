"""The lark parse tree to the typed AST (``ast``), every node with its ``Span``.

``AstBuilder`` is a non-recursive transformer, so deep input cannot overflow the stack; it
collects what the grammar accepts but the language does not (``errors``) instead of raising.
"""

from __future__ import annotations

from lark import Token, Transformer_NonRecursive, v_args

from . import ast
from .diagnostics import Diagnostic
from .source import SourceFile, Span

_KEEP = {"NAME", "NUMBER", "UNIT", "STRING", "UP", "DOWN", "AUTO", "OPEN", "CLOSE", "TOWARD", "AWAY", "CUBE",
         "CUBES"}


def _kids(children):
    """Children without the grammar's punctuation and keywords."""
    return [c for c in children if c is not None and (not isinstance(c, Token) or c.type in _KEEP)]


@v_args(meta=True)
class AstBuilder(Transformer_NonRecursive):
    def __init__(self, source: SourceFile):
        super().__init__()
        self.source = source
        self.errors: list[Diagnostic] = []

    def _span(self, meta) -> Span:
        if getattr(meta, "empty", True):
            return self.source.span(0, 0)
        return self.source.span(meta.start_pos, meta.end_pos)

    def _tok_span(self, tok: Token) -> Span:
        return self.source.span(tok.start_pos, tok.end_pos)

    def _name(self, tok: Token) -> ast.Name:
        return ast.Name(str(tok), span=self._tok_span(tok))

    # program and blocks
    def start(self, meta, children):
        return ast.Program(tuple(_kids(children)), span=self._span(meta))

    def block(self, meta, children):
        return tuple(_kids(children))

    # expressions
    def quantity(self, meta, children):
        kids = _kids(children)
        number, unit = kids[0], (str(kids[1]) if len(kids) > 1 else None)
        try:
            value = float(number)
        except ValueError:
            value = float("nan")
        return ast.Quantity(value, str(number), unit, span=self._span(meta))

    def ref(self, meta, children):
        (tok,) = _kids(children)
        return ast.Ref(str(tok), span=self._span(meta))

    def point(self, meta, children):
        return ast.Point(tuple(_kids(children)), span=self._span(meta))

    def _binop(op):
        def build(self, meta, children):
            left, right = _kids(children)
            return ast.BinOp(op, left, right, span=self._span(meta))
        return build

    add, sub, mul, div = _binop("+"), _binop("-"), _binop("*"), _binop("/")

    def neg(self, meta, children):
        (operand,) = _kids(children)
        return ast.Neg(operand, span=self._span(meta))

    def _paren(self, meta, children):
        (inner,) = _kids(children)
        return inner

    unary = unary_nn = _paren  # "(" expr ")" keeps its inner expression

    def word(self, meta, children):
        (tok,) = _kids(children)
        return ast.Word(str(tok), span=self._span(meta))

    # declarations
    def robot_decl(self, meta, children):
        (tok,) = _kids(children)
        return ast.RobotDecl(str(tok)[1:-1], span=self._span(meta))

    def cube_decl(self, meta, children):
        return ast.CubeDecl(_kids(children)[-1], span=self._span(meta))

    def spot_decl(self, meta, children):
        name, at = _kids(children)
        return ast.SpotDecl(self._name(name), at, span=self._span(meta))

    def place_decl(self, meta, children):
        kids = _kids(children)
        count = kids[0] if len(kids) == 3 and not isinstance(kids[0], Token) else None
        return ast.PlaceDecl(count, self._name(kids[-1]), span=self._span(meta))

    def pen_decl(self, meta, children):
        return ast.PenHolderDecl(_kids(children)[0], span=self._span(meta))

    def paper_decl(self, meta, children):
        return ast.PaperDecl(_kids(children)[0], span=self._span(meta))

    def plate_decl(self, meta, children):
        center, radius, height = _kids(children)
        return ast.PlateDecl(center, radius, height, span=self._span(meta))

    def settings(self, meta, children):
        return ast.Settings(tuple(_kids(children)), span=self._span(meta))

    def setting(self, meta, children):
        kids = _kids(children)
        words = [k for k in kids if isinstance(k, Token) and k.type == "NAME"]
        rest = [k for k in kids if not (isinstance(k, Token) and k.type == "NAME")]
        value = rest[0] if rest else None
        if value is None and len(words) > 1:
            last = words.pop()
            value = ast.Word(str(last), span=self._tok_span(last))
        key_span = self.source.span(words[0].start_pos, words[-1].end_pos)
        return ast.Setting(" ".join(str(w) for w in words), value, key_span=key_span, span=self._span(meta))

    def let_decl(self, meta, children):
        name, value = _kids(children)
        return ast.Let(self._name(name), value, span=self._span(meta))

    def task_def(self, meta, children):
        kids = _kids(children)
        name, *params, body = kids
        return ast.TaskDef(self._name(name), tuple(self._name(p) for p in params), body, span=self._span(meta))

    # commands
    def _options(self, items):
        return tuple(i for i in items if isinstance(i, ast.MotionOption))

    def move_to(self, meta, children):
        target, *opts = _kids(children)
        return ast.MoveTo(target, self._options(opts), span=self._span(meta))

    def move_by(self, meta, children):
        delta, *opts = _kids(children)
        return ast.MoveBy(delta, self._options(opts), span=self._span(meta))

    def move_cube(self, meta, children):
        kids = [k for k in _kids(children) if not (isinstance(k, Token) and k.type in ("CUBE", "CUBES"))]
        src, dst, *rest = kids
        flip = next((r for r in rest if isinstance(r, ast.FlipOption)), None)
        return ast.MoveCube(self._name(src), self._name(dst), flip, self._options(rest), span=self._span(meta))

    def flip_option(self, meta, children):
        (kid,) = _kids(children)
        if isinstance(kid, Token):
            return ast.FlipOption(str(kid), None, span=self._span(meta))
        return ast.FlipOption(None, kid, span=self._span(meta))

    def flip_cube(self, meta, children):
        kids = [k for k in _kids(children) if not (isinstance(k, Token) and k.type == "CUBE")]
        spot, angle, *opts = kids
        return ast.FlipCube(self._name(spot), angle, self._options(opts), span=self._span(meta))

    def stack(self, meta, children):
        src, dst, *opts = _kids(children)
        return ast.Stack(self._name(src), self._name(dst), self._options(opts), span=self._span(meta))

    def up(self, meta, children):
        _, distance, *opts = _kids(children)
        return ast.Up(distance, self._options(opts), span=self._span(meta))

    def down(self, meta, children):
        _, distance, *opts = _kids(children)
        return ast.Down(distance, self._options(opts), span=self._span(meta))

    def home(self, meta, children):
        return ast.Home(self._options(_kids(children)), span=self._span(meta))

    def grip(self, meta, children):
        kids = _kids(children)
        first = kids[0]
        force = kids[1] if len(kids) > 1 else None
        if isinstance(first, Token) and first.type in ("OPEN", "CLOSE"):
            return ast.Grip(str(first), None, force, span=self._span(meta))
        return ast.Grip("amount", first, force, span=self._span(meta))

    def wait(self, meta, children):
        return ast.Wait(_kids(children)[0], span=self._span(meta))

    def pick_pen(self, meta, children):
        return ast.PickPen(span=self._span(meta))

    def return_pen(self, meta, children):
        return ast.ReturnPen(span=self._span(meta))

    def draw(self, meta, children):
        return ast.Draw(_kids(children)[0], span=self._span(meta))

    def line(self, meta, children):
        kids = _kids(children)
        points, closed, opts = [], False, []
        for k in kids:
            if isinstance(k, Token) and k.type == "CLOSE":
                closed = True
            elif isinstance(k, ast.MotionOption):
                opts.append(k)
            else:
                points.append(k)
        return ast.Line(tuple(points), closed, tuple(opts), span=self._span(meta))

    def arc(self, meta, children):
        center, radius, start, end, *opts = _kids(children)
        return ast.Arc(center, radius, start, end, self._options(opts), span=self._span(meta))

    def _rotate(mode):
        def build(self, meta, children):
            value, *opts = _kids(children)
            return ast.RotatePlate(mode, value, self._options(opts), span=self._span(meta))
        return build

    rotate_plate_by, rotate_plate_to, rotate_plate_face = _rotate("by"), _rotate("to"), _rotate("face")

    def repeat(self, meta, children):
        count, body = _kids(children)
        return ast.Repeat(count, body, span=self._span(meta))

    def call(self, meta, children):
        name, *args = _kids(children)
        return ast.Call(self._name(name), tuple(args), span=self._span(meta))

    # motion options
    def _option(kind):
        def build(self, meta, children):
            kids = _kids(children)
            value = kids[0] if kids else None
            if isinstance(value, Token):
                value = ast.Word(str(value), span=self._tok_span(value))
            return ast.MotionOption(kind, value, span=self._span(meta))
        return build

    opt_pitch, opt_elbow, opt_duration = _option("pitch"), _option("elbow"), _option("in")
    opt_speed, opt_profile, opt_straight = _option("at"), _option("profile"), _option("straight")
    opt_blend = _option("blend")
