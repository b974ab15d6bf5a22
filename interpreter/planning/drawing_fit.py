"""A drawing that no one `pen pitch` reaches, brought within reach: moved along its line from the
robot's base, or drawn smaller about its centre (E0401's help, the "reach map" gap of the prior
art: a drawing that does not fit is told how it would).

``drawing_fits`` screens the ways by the reach alone, vectorized; the dry run then tries each on
the program (``fits_kept_clear``: the drawing's strokes moved or scaled, the pen held at the
pitch found, the scene checked with the paper where the drawing now is, every sample planned,
within the joints' limits and clear of everything), and tells only those that pass.

Points are mm, pitches degrees, as the language writes them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from armscript.robot.model import common_intervals, format_intervals_deg, inner_intervals, nearest_pitch_deg

from ..language import ops as O
from .reach_help import HELP_PITCH_ROOM_DEG

#: the ways tried: moved along the line from the base through the drawing's centre, in these steps
#: (mm) up to the most, and drawn smaller about its centre at these scales; screened at this many of
#: its points; and how many of each kind that reach are tried on the program
FIT_STEP_MM = 10.0
FIT_MOST_MM = 150.0
FIT_SCALES = (0.9, 0.8, 0.7, 0.6, 0.5)
FIT_POINTS = 32
FIT_TRIALS = 3


@dataclass(frozen=True)
class DrawingFit:
    """One way a drawing comes within one pitch's reach: ``kind`` "move" (``value`` mm along the
    line from the base through ``centre_mm``, negative nearer the robot) or "scale" (``value``,
    a share of its size about ``centre_mm``), with the pitch nearest the one asked that reaches
    every point then (``pitch_deg``) and all that do (``intervals_deg``)."""

    kind: str
    value: float
    centre_mm: tuple
    pitch_deg: float
    intervals_deg: list

    def apply(self, points_mm: np.ndarray) -> np.ndarray:
        """``points_mm`` (K, 3) moved or scaled so (x and y; z stays)."""
        out = np.array(points_mm, dtype=float, copy=True)
        centre = np.asarray(self.centre_mm, dtype=float)
        if self.kind == "move":
            out[..., :2] += centre / np.linalg.norm(centre) * self.value
        else:
            out[..., :2] = centre + (out[..., :2] - centre) * self.value
        return out

    def words(self) -> str:
        pitch = f"`pen pitch {self.pitch_deg:g} deg` ({format_intervals_deg(self.intervals_deg)} do)"
        if self.kind == "move":
            way = "nearer the robot" if self.value < 0 else "further from the robot"
            return f"moved {abs(self.value):g} mm {way}, the drawing is reached with {pitch}"
        x, y = (round(c) + 0 for c in self.centre_mm)
        return f"drawn at {self.value * 100:.0f}% of its size about ({x}, {y}), with {pitch}"


class FitHelp(str):
    """E0401's help for a drawing no one pitch reaches: its words without the ways to fit it
    (what is said until they are tried), ``head`` and ``reach`` to word it with them, and the
    ways the reach allows (``fits``), which the dry run tries (``told``)."""

    head: str
    reach: str
    fits: tuple

    def __new__(cls, head: str, reach: str, fits):
        self = super().__new__(cls, f"{head}; split it there, or keep it nearer the middle of the arm's reach "
                                    f"({reach})")
        self.head, self.reach, self.fits = head, reach, tuple(fits)
        return self

    def __reduce__(self):  # (copied and pickled whole, not as a bare str)
        return FitHelp, (self.head, self.reach, self.fits)

    def told(self, kept: list[DrawingFit]) -> str:
        """The help with the ways ``kept`` (those tried and found to work), or without any."""
        if not kept:
            return str(self)
        ways = "; ".join(f.words() for f in kept)
        return f"{self.head}. {ways[0].upper()}{ways[1:]}; or split it there ({self.reach})"


def drawing_fits(robot, drawing_mm, fixed_mm, elbow: str, preferred_deg: float) -> list[DrawingFit]:
    """The ways (up to FIT_TRIALS of each kind, the least change first) in which a drawing whose
    points ``drawing_mm`` (K, 3) no one pitch reaches together with ``fixed_mm`` (M, 3: what its
    `pen pitch` reaches as well and stays where it is, the pen's way into its holder) is reached
    with one pitch of ``elbow``: moved along its line from the base (FIT_STEP_MM steps up to
    FIT_MOST_MM, nearer first where equal), or drawn smaller about its centre (FIT_SCALES). Screened
    at FIT_POINTS of the points in one solve; each way kept is checked with all of them."""
    points = np.atleast_2d(np.asarray(drawing_mm, dtype=float))
    fixed = np.asarray(fixed_mm, dtype=float).reshape(-1, 3)
    if points.size == 0:
        return []
    lo, hi = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    centre = tuple(float(c) for c in (lo + hi) / 2)
    radius = math.hypot(*centre)
    tries = []
    if radius > 1e-6:
        for step in np.arange(FIT_STEP_MM, FIT_MOST_MM + 1e-9, FIT_STEP_MM):
            tries += [("move", float(v)) for v in (-step, step) if radius + v > 0]
    tries += [("scale", k) for k in FIT_SCALES]
    few = points[np.linspace(0, len(points) - 1, min(len(points), FIT_POINTS)).astype(int)]
    ways = [DrawingFit(kind, value, centre, 0.0, []) for kind, value in tries]
    screened = robot.pitch_intervals(np.concatenate([w.apply(few) for w in ways]), elbow)
    fixed_intervals = robot.pitch_intervals(fixed, elbow) if len(fixed) else []

    def best(intervals):
        common = common_intervals(fixed_intervals + intervals)
        return nearest_pitch_deg(inner_intervals(common, HELP_PITCH_ROOM_DEG), preferred_deg), common

    out: list[DrawingFit] = []
    n = len(few)
    for k, way in enumerate(ways):
        if sum(f.kind == way.kind for f in out) >= FIT_TRIALS or best(screened[k * n:(k + 1) * n])[0] is None:
            continue
        pitch, common = best(robot.pitch_intervals(way.apply(points), elbow))  # every point, as told
        if pitch is not None:
            out.append(dataclasses.replace(way, pitch_deg=pitch, intervals_deg=common))
    return out


def moved_drawing(op: O.DrawOp, fit: DrawingFit) -> O.DrawOp:
    """``op`` with its strokes moved or scaled by ``fit``, held at its pitch."""
    strokes = []
    for stroke in op.strokes:
        if isinstance(stroke, O.LineOp):
            strokes.append(dataclasses.replace(stroke, points_mm=fit.apply(stroke.points_mm)))
        else:
            radius = stroke.radius_mm * (fit.value if fit.kind == "scale" else 1.0)
            strokes.append(dataclasses.replace(stroke, center_mm=fit.apply(stroke.center_mm), radius_mm=radius))
    motion = dataclasses.replace(op.motion, pitch_rad=math.radians(fit.pitch_deg))
    return dataclasses.replace(op, strokes=tuple(strokes), motion=motion)


def fits_kept_clear(checked, plan, op_index: int, help_: FitHelp) -> str:
    """``help_`` told with the first way of each kind that works on the program: the drawing at
    ``checked.ops[op_index]`` moved or scaled, every command that holds the pen at the way's pitch,
    the scene declared sound with the paper where the drawing now lies, and the program up to the
    pen's return planned with every sample of those commands reachable, within the joints' limits
    and clear of everything (``collisions.trial_outcome``)."""
    from . import collisions

    ops = list(checked.ops)
    pen_ops = [k for k, o in enumerate(ops) if isinstance(o, (O.DrawOp, O.PickPenOp, O.ReturnPenOp))
               and o.motion is not None]
    end = next((k for k in pen_ops if k > op_index and isinstance(ops[k], O.ReturnPenOp)), op_index)
    kept: list[DrawingFit] = []
    for fit in help_.fits:
        if any(f.kind == fit.kind for f in kept):
            continue
        changed = collisions.with_pitch(ops, pen_ops, math.radians(fit.pitch_deg))
        changed[op_index] = moved_drawing(ops[op_index], fit)
        whole = dataclasses.replace(checked, ops=changed)
        if any(d.is_error for d in collisions.declaration_diagnostics(whole)):
            continue  # the paper where it would lie: under the holder or the plate, on a spot
        judged = [k for k in pen_ops if k <= end]
        if collisions.trial_outcome(collisions.trial_program(whole, changed[:end + 1]), plan, judged)[0]:
            kept.append(fit)
    return help_.told(kept)
