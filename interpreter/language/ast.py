"""The typed AST of an .arm program: frozen dataclasses, each with the ``span`` it came from.

Spans do not take part in equality, so ``parse(fmt(p)) == parse(p)`` compares meaning only.
Numbers keep their source text (``Quantity.text``) so the formatter writes them back unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .source import Span


@dataclass(frozen=True)
class Node:
    span: Span = field(compare=False, repr=False, kw_only=True)


# -- expressions -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Quantity(Node):
    value: float
    text: str
    unit: str | None  # "mm", "deg", "mm/s", "%", ... or None for a bare number


@dataclass(frozen=True)
class Ref(Node):
    name: str


@dataclass(frozen=True)
class Point(Node):
    items: tuple  # 2 or 3 expressions


@dataclass(frozen=True)
class BinOp(Node):
    op: str  # + - * /
    left: object
    right: object


@dataclass(frozen=True)
class Neg(Node):
    operand: object


@dataclass(frozen=True)
class Word(Node):
    """A word value: a profile name (quintic), elbow up/down, pitch auto."""

    text: str


@dataclass(frozen=True)
class Name(Node):
    """An identifier where one is declared or referenced by name (spots, tasks, parameters)."""

    text: str


# -- the scene -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RobotDecl(Node):
    profile: str


@dataclass(frozen=True)
class CubeDecl(Node):
    size: object


@dataclass(frozen=True)
class SpotDecl(Node):
    name: Name
    at: object


@dataclass(frozen=True)
class PlaceDecl(Node):
    count: object | None
    spot: Name


@dataclass(frozen=True)
class PenHolderDecl(Node):
    at: object


@dataclass(frozen=True)
class PaperDecl(Node):
    z: object


@dataclass(frozen=True)
class PlateDecl(Node):
    center: object
    radius: object
    knob_height: object


@dataclass(frozen=True)
class Setting(Node):
    key: str  # its words joined by one space: "pen lift"
    value: object  # an expression or a Word
    key_span: Span = field(compare=False, repr=False, default=None)


@dataclass(frozen=True)
class Settings(Node):
    items: tuple


@dataclass(frozen=True)
class Let(Node):
    name: Name
    value: object


@dataclass(frozen=True)
class TaskDef(Node):
    name: Name
    params: tuple  # of Name
    body: tuple


# -- commands --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MotionOption(Node):
    kind: str  # pitch | elbow | in | at | profile | straight | blend
    value: object | None  # expression, Word, or None for straight


@dataclass(frozen=True)
class MoveTo(Node):
    target: object
    options: tuple


@dataclass(frozen=True)
class MoveBy(Node):
    delta: object
    options: tuple


@dataclass(frozen=True)
class FlipOption(Node):
    direction: str | None  # toward | away, or None with an angle
    angle: object | None


@dataclass(frozen=True)
class MoveCube(Node):
    source: Name
    dest: Name
    flip: FlipOption | None
    options: tuple


@dataclass(frozen=True)
class FlipCube(Node):
    spot: Name
    angle: object
    options: tuple = ()


@dataclass(frozen=True)
class Stack(Node):
    source: Name
    dest: Name
    options: tuple = ()


@dataclass(frozen=True)
class Up(Node):
    distance: object
    options: tuple


@dataclass(frozen=True)
class Down(Node):
    distance: object
    options: tuple


@dataclass(frozen=True)
class Home(Node):
    options: tuple


@dataclass(frozen=True)
class Grip(Node):
    mode: str  # open | close | amount
    amount: object | None
    force: object | None


@dataclass(frozen=True)
class Wait(Node):
    duration: object


@dataclass(frozen=True)
class PickPen(Node):
    pass


@dataclass(frozen=True)
class ReturnPen(Node):
    pass


@dataclass(frozen=True)
class Draw(Node):
    body: tuple


@dataclass(frozen=True)
class Line(Node):
    points: tuple
    closed: bool
    options: tuple


@dataclass(frozen=True)
class Arc(Node):
    center: object
    radius: object
    start: object
    end: object
    options: tuple


@dataclass(frozen=True)
class RotatePlate(Node):
    mode: str  # by | to | face
    value: object
    options: tuple


@dataclass(frozen=True)
class Repeat(Node):
    count: object
    body: tuple


@dataclass(frozen=True)
class Call(Node):
    name: Name
    args: tuple


@dataclass(frozen=True)
class Comment(Node):
    text: str  # with its leading '#'


@dataclass(frozen=True)
class Program(Node):
    statements: tuple
    comments: tuple = field(default=(), compare=False, repr=False)  # for the formatter
    source: object = field(default=None, compare=False, repr=False)  # the SourceFile


COMMANDS = (MoveTo, MoveBy, MoveCube, FlipCube, Stack, Up, Down, Home, Grip, Wait, PickPen, ReturnPen, Draw,
            Line, Arc, RotatePlate, Repeat, Call)
DECLARATIONS = (RobotDecl, CubeDecl, SpotDecl, PlaceDecl, PenHolderDecl, PaperDecl, PlateDecl, Settings, TaskDef)
