"""The checked, expanded program: a flat list of operations in internal units (mm, rad, s).

The checker produces these from the AST (tasks called, repeats unrolled, names and units
resolved, settings applied); the planner turns each into motion segments. Every op keeps the
``span`` of its source line and ``call_stack``, the spans of the task calls it came through.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .source import Span

PROFILES = ("linear", "cubic", "quintic", "trapezoid")


@dataclass(frozen=True)
class Motion:
    """How a motion moves: pitch (rad, or None for auto), elbow, timing, interpolation."""

    pitch_rad: float | None
    pitch_auto: bool
    elbow_up: bool
    duration_s: float | None  # 'in 2 s'
    speed_mm_s: float | None  # 'at 50 mm/s' (or the speed setting for Cartesian moves)
    joint_speed_rad_s: float | None  # 'at 30 deg/s' (or the joint speed setting)
    profile: str
    ramp_share: float  # trapezoid: share of the time spent accelerating (each end)
    straight: bool
    keep_pitch: bool = False  # `up`/`down` without `pitch`: the pitch the tool has when it starts
    command_s: float | None = None  # `in T` for a whole command of several motions (the planner fits it)
    blend_mm: float | None = None  # `blend R` of a line's corners (None: the default, PEN_BLEND_MM on paper)
    #: with its own `at`: the (speed_mm_s, joint_speed_rad_s) the settings give it without one (what
    #: `in T` written instead of the `at` plans with); None without `at`
    unset_speeds: tuple | None = None
    #: with `pitch auto` on the command: the `pitch` setting (rad) it takes the reachable pitch
    #: nearest to; None where that is `auto` too (then −90°, pointing down)
    auto_near_rad: float | None = None

    def preferred_pitch_rad(self, default: float) -> float:
        """The pitch (rad) a solve prefers: the one asked for, else (`pitch auto`) the setting's,
        else ``default``."""
        if self.pitch_rad is not None:
            return self.pitch_rad
        return default if self.auto_near_rad is None else self.auto_near_rad


@dataclass(frozen=True)
class Op:
    span: Span = field(compare=False)
    call_stack: tuple = field(default=(), compare=False)
    #: the repeats it runs in, outermost first: (the repeat's Span, this repetition from 1, how many)
    repeats: tuple = field(default=(), compare=False, kw_only=True)


def stack_moves(ops) -> dict[int, list[int]]:
    """The cube moves of each `stack` command among ``ops``: the index of its first -> the indices
    of all of them, in order."""
    out: dict[int, list[int]] = {}
    for i, op in enumerate(ops):
        if getattr(op, "stack", None) is not None:
            out.setdefault(op.stack, []).append(i)
    return out


def repeat_notes(op) -> tuple:
    """The notes that say which run of which repeat ``op`` is (none outside a repeat), innermost first."""
    return tuple(f"in repetition {k} of {n} of the repeat at line {span.line}"
                 for span, k, n in reversed(getattr(op, "repeats", ())))


@dataclass(frozen=True)
class MoveToOp(Op):
    target_mm: np.ndarray = None
    motion: Motion = None


@dataclass(frozen=True)
class MoveByOp(Op):
    delta_mm: np.ndarray = None
    motion: Motion = None
    word: str = "move by"  # the command as written: `move by`, `up` or `down`


@dataclass(frozen=True)
class HomeOp(Op):
    motion: Motion = None


@dataclass(frozen=True)
class GripOp(Op):
    opening_mm: float | None = None  # None: fully closed ('close') or fully open ('open')
    mode: str = "open"  # open | close | width | percent
    force_percent: float = 40.0


@dataclass(frozen=True)
class WaitOp(Op):
    seconds: float = 0.0


@dataclass(frozen=True)
class MoveCubeOp(Op):
    source: str = ""
    dest: str = ""
    flip_rad: float = 0.0  # signed: + toward the robot, - away (a multiple of pi/2)
    motion: Motion = None
    level_from: int = 0  # cubes below the one picked (0 = on the spot)
    level_to: int = 0  # cubes below where it is placed
    clearance_mm: float = 30.0
    force_percent: float = 40.0
    stack: int | None = None  # of a `stack`: the index of its first cube move among the ops (one command)


@dataclass(frozen=True)
class FlipCubeOp(Op):
    spot: str = ""
    flip_rad: float = 0.0
    level: int = 0
    motion: Motion = None
    clearance_mm: float = 30.0
    force_percent: float = 40.0


@dataclass(frozen=True)
class PickPenOp(Op):
    motion: Motion = None
    force_percent: float | None = None  # the grip on the pen (the `grip force` setting)
    pen_pitch_rad: float | None = None  # the `pen pitch` setting here (a program that never draws)


@dataclass(frozen=True)
class ReturnPenOp(Op):
    motion: Motion = None
    pen_pitch_rad: float | None = None  # the `pen pitch` setting here (a program that never draws)


@dataclass(frozen=True)
class LineOp(Op):
    points_mm: np.ndarray = None  # (k, 3); on paper, z is the paper's
    closed: bool = False
    on_paper: bool = False
    motion: Motion = None


@dataclass(frozen=True)
class ArcOp(Op):
    center_mm: np.ndarray = None  # (3,)
    radius_mm: float = 0.0
    start_rad: float = 0.0
    end_rad: float = 0.0
    on_paper: bool = False
    motion: Motion = None


@dataclass(frozen=True)
class DrawOp(Op):
    strokes: tuple = ()  # LineOp / ArcOp with on_paper=True
    pen_lift_mm: float = 15.0
    pen_speed_mm_s: float = 10.0
    motion: Motion = None


@dataclass(frozen=True)
class RotatePlateOp(Op):
    mode: str = "by"  # by | to | face
    angle_rad: float = 0.0  # for by / to
    face_point_mm: np.ndarray | None = None  # for face: an object's position on the plate
    motion: Motion = None
    clearance_mm: float = 30.0
    force_percent: float = 40.0


@dataclass(frozen=True)
class Spot:
    name: str
    position_mm: np.ndarray  # (3,), z = the surface the cubes stand on
    span: Span


@dataclass(frozen=True)
class Plate:
    center_mm: np.ndarray
    radius_mm: float
    knob_height_mm: float
    span: Span


@dataclass(frozen=True)
class Scene:
    """The declared scene and its initial state."""

    robot_name: str
    cube_size_mm: float
    spots: dict
    initial_stacks: dict  # spot name -> number of cubes
    pen_holder_mm: np.ndarray | None
    paper_z_mm: float | None
    plate: Plate | None
    clearance_mm: float = 30.0
    collision_margin_mm: float | None = None  # None: the robot profile's
    pen_holder_span: Span | None = None  # where the holder is declared (for its diagnostics)
    paper_span: Span | None = None  # where the paper is declared
