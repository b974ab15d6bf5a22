"""What to change when a motion is out of reach (E0401's help), tried before it is said: one
pitch that reaches every point of the motion with the elbow asked, else with the other elbow;
else what the failing point needs; and, where no pitch and no elbow reach the point, how far to
move it, nearer to or further from the robot.

Points are mm; pitches are degrees, as the language writes them.
"""

from __future__ import annotations

import math
import shlex

import numpy as np

from armscript.robot.model import common_intervals, fmt_deg, format_intervals_deg, inner_intervals, nearest_pitch_deg

#: the pitch a help names keeps this far inside the reachable interval's edge where it can (an edge is
#: where a joint meets its limit: a pitch on it reaches the point, and nothing a hair beyond it)
HELP_PITCH_ROOM_DEG = 2.0
#: radial steps (mm) a point out of every pitch's and elbow's reach is moved by to find where it is reached
MOVE_STEP_MM = 5.0
MOVE_MOST_MM = 300.0
#: a pitch help's words when the pitch that reaches brings a collision (as every other tried does):
#: it names no change to make (``editor.help_edits.help_changes``)
STILL_HITS = "but the arm would then hit"


def reach_command(program: str | None, z_mm: float) -> str:
    """The `arm reach` command that draws where each pitch reaches at height ``z_mm``, with the
    program's points (``program``: its file; `<stdin>` and None name none)."""
    z = f"{z_mm:.0f}" if abs(z_mm - round(z_mm)) < 0.05 else f"{z_mm:.1f}"
    shown = shlex.quote(program) if program and not program.startswith("<") else "PROG.arm"
    return f"`arm reach --z {z} {shown}`"


def motion_pitch_help(robot, points_mm, failing_mm, elbow: str, preferred_deg: float, setting: str,
                      words: str, program: str | None = None, fit: tuple | None = None) -> str:
    """The help for a motion along ``points_mm`` (K, 3) held at one pitch, that fails at
    ``failing_mm`` (3,) with ``elbow`` ("up"/"down"): the pitch nearest ``preferred_deg`` named
    by ``setting`` (how the help names what sets the pitch), then the other elbow's, then the
    failing point's own pitches or how far to move it. ``words`` names the motion ("the line");
    ``program``, its file, for the `arm reach` command that shows where each pitch reaches.
    The pitch named keeps HELP_PITCH_ROOM_DEG inside the edge of what reaches, where it can.
    ``fit``: (a drawing's points, the points its pen pitch must reach as well), for a drawing
    that one pitch does not reach: the help is a ``drawing_fit.FitHelp``, with the ways it may be
    moved or drawn smaller so that one does, which the dry run tries before it tells them."""
    points = np.atleast_2d(np.asarray(points_mm, dtype=float))
    failing = np.asarray(failing_mm, dtype=float)
    one = one_pitch_help(robot, np.vstack([points, failing]), elbow, preferred_deg, setting, f"every point of {words}")
    if one is not None:
        return one
    other = "down" if elbow == "up" else "up"
    where = "({:.0f}, {:.0f}, {:.0f}) mm".format(*failing)
    for which in (elbow, other):
        here = robot.pitch_intervals(failing[None, :], which)[0]
        if here:
            elbow_words = "" if which == elbow else f" with `elbow {which}`"
            head = f"no single pitch reaches every point of {words}: at {where} it must be " \
                f"{format_intervals_deg(here)}{elbow_words}"
            reach = f"{reach_command(program, failing[2])} shows where each pitch reaches"
            if fit is not None:
                from .drawing_fit import FitHelp, drawing_fits

                fits = drawing_fits(robot, fit[0], fit[1], elbow, preferred_deg)
                if fits:
                    return FitHelp(head, reach, fits)
            return f"{head}; split it there, or keep it nearer the middle of the arm's reach ({reach})"
    return f"no pitch and no elbow reaches {where}: {move_into_reach_words(robot, failing)}"


class PitchHelp(str):
    """E0401's help that names one pitch to set, "set `pitch` (...) to -44°: it reaches the target
    (-46°…37° do)", with what it asks for as data: ``setting`` (how the help names what sets the
    pitch), ``pitch_deg``, ``elbow`` ("up"/"down" when it asks for the other elbow, else None),
    ``reached`` (what it reaches) and ``intervals_deg`` (every pitch that reaches it). The words are
    the reach's; the dry run then tries the pitch on the program and, where the arm would hit
    something with it, names one of the others that keeps clear (``kept_clear``)."""

    setting: str
    pitch_deg: float
    elbow: str | None
    reached: str
    intervals_deg: list
    clear_of: tuple | None  # (the pitch tried first, what the arm would hit with it[, "alone": no other tried])

    def __new__(cls, setting: str, pitch_deg: float, elbow: str | None, reached: str, intervals_deg: list,
                clear_of: tuple | None = None):
        change = f"set {setting} to {pitch_deg:g}°" if elbow is None else \
            f"use `elbow {elbow}` and set {setting} to {pitch_deg:g}°"
        reach = format_intervals_deg(intervals_deg)
        if clear_of is None:
            text = f"{change}: it reaches {reached} ({reach} do)"
        elif clear_of[0] == pitch_deg:  # no pitch tried keeps clear ("alone": no other was tried)
            also = "" if len(clear_of) > 2 and clear_of[2] == "alone" else ", as at every other pitch tried"
            cure = ("keep what it reaches nearer the middle of the arm's reach, where it folds less"
                    if clear_of[1] == "itself" else "move the one away from the other")
            text = f"{change}: it reaches {reached} ({reach} do), {STILL_HITS} {clear_of[1]}{also}: {cure}"
        else:
            tried, hit = clear_of
            text = (f"{change}: it reaches {reached} and keeps clear of {hit} ({reach} reach; at {tried:g}° the arm "
                    f"would hit {hit})")
        self = super().__new__(cls, text)
        self.setting, self.pitch_deg, self.elbow, self.reached, self.intervals_deg = \
            setting, pitch_deg, elbow, reached, list(intervals_deg)
        self.clear_of = clear_of
        return self

    def __reduce__(self):  # (copied and pickled whole, not as a bare str)
        return PitchHelp, (self.setting, self.pitch_deg, self.elbow, self.reached, self.intervals_deg, self.clear_of)

    def candidates_deg(self, step_deg: float, most: int) -> list[float]:
        """At most ``most`` other whole-degree pitches that reach (HELP_PITCH_ROOM_DEG inside the
        edges where they can), spread over them (at least ``step_deg`` apart), nearest ``pitch_deg`` first."""
        room = inner_intervals(self.intervals_deg, HELP_PITCH_ROOM_DEG)
        out: list[float] = []
        for lo, hi in room:
            out += [float(c) for c in range(math.ceil(lo - 1e-6), math.floor(hi + 1e-6) + 1)]
        step = max(step_deg, sum(hi - lo for lo, hi in room) / max(most, 1))
        out.sort(key=lambda c: (abs(c - self.pitch_deg), c))
        chosen: list[float] = []
        for c in out:
            if all(abs(c - d) >= step for d in chosen + [self.pitch_deg]):
                chosen.append(c)
        return chosen[:most]

    def with_pitch(self, pitch_deg: float) -> "PitchHelp":
        """The same help naming ``pitch_deg`` (one tried on the program where this one's failed)."""
        return PitchHelp(self.setting, pitch_deg, self.elbow, self.reached, self.intervals_deg)

    def kept_clear(self, pitch_deg: float | None, hit: str, others_tried: bool = True) -> "PitchHelp":
        """The same help naming ``pitch_deg``, which keeps clear of ``hit`` (what this one's pitch
        hits); with None, this one's pitch, said to hit ``hit`` (as every other tried does)."""
        if pitch_deg is None:
            return PitchHelp(self.setting, self.pitch_deg, self.elbow, self.reached, self.intervals_deg,
                             (self.pitch_deg, hit) if others_tried else (self.pitch_deg, hit, "alone"))
        return PitchHelp(self.setting, pitch_deg, self.elbow, self.reached, self.intervals_deg,
                         (self.pitch_deg, hit))


def one_pitch_help(robot, points_mm, elbow: str, preferred_deg: float, setting: str, reached: str) -> str | None:
    """"set `pitch` ... to -44°: it reaches ``reached`` (-46°…37° do)" (a ``PitchHelp``): the pitch
    nearest ``preferred_deg``, HELP_PITCH_ROOM_DEG inside the edge where it can, that reaches every
    one of ``points_mm`` (K, 3) with ``elbow``, else with the other elbow; None when neither has one."""
    points = np.atleast_2d(np.asarray(points_mm, dtype=float))
    for which in (elbow, "down" if elbow == "up" else "up"):
        common = common_intervals(robot.pitch_intervals(points, which))
        best = nearest_pitch_deg(inner_intervals(common, HELP_PITCH_ROOM_DEG), preferred_deg)
        if best is not None:
            return PitchHelp(setting, best, None if which == elbow else which, reached, common)
    return None


def runs_apart_words(repeats: bool) -> str:
    """What to do where the runs of a statement share no pitch: a task's calls pass their own, a
    repeat's runs are written apart."""
    return ("pass each call its own: a parameter of the task written as its pitch (`pitch a`)" if not repeats
            else "write the runs as commands of their own")


def runs_share_no_pitch_help(robot, this_mm, elbow: str, what: str, runs: str, repeats: bool) -> str | None:
    """E0401's help for a line or an arc that runs more than once (``runs``: "2 calls of its
    task") where no one pitch reaches every run's points but this run's ``this_mm`` (K, 3) are
    reached at one: what this one needs, and to give the runs their own, not a pitch to write
    (written, one run's pitch puts another out of reach); None when this run alone has no pitch."""
    common = common_intervals(robot.pitch_intervals(np.atleast_2d(np.asarray(this_mm, dtype=float)), elbow))
    if nearest_pitch_deg(inner_intervals(common, HELP_PITCH_ROOM_DEG), 0.0) is None:
        return None
    return (f"no one pitch reaches {what} in all {runs} (with elbow {elbow}): this one needs "
            f"{format_intervals_deg(common)}, which leaves another out of reach; {runs_apart_words(repeats)}")


def blended_pitch_help(robot, points_mm, shares, start_deg: float, elbow: str, preferred_deg: float,
                       setting: str) -> str:
    """The help for a straight move along ``points_mm`` (K, 3) whose pitch turns from
    ``start_deg`` (where the move before it left the tool) to its own, ``shares`` (K,) of the way
    at each point: the own pitch nearest ``preferred_deg``, on a 1° grid, that reaches every point
    with the start's as it is; else to give the move before it the pitch too."""
    points = np.atleast_2d(np.asarray(points_mm, dtype=float))
    shares = np.asarray(shares, dtype=float)
    grid = np.arange(-180.0, 181.0)
    grid = grid[np.argsort(np.abs(grid - preferred_deg), kind="stable")]
    for which in (elbow, "down" if elbow == "up" else "up"):
        pitch = np.radians(start_deg + (grid[:, None] - start_deg) * shares[None, :])  # (P, K)
        ok = robot.feasible(np.broadcast_to(points, pitch.shape + (3,)), pitch, which == "up").all(axis=1)
        # keep room: the pitches either side reach every point too
        room = ok & np.isin(grid + 1, grid[ok]) & np.isin(grid - 1, grid[ok])
        if room.any():
            best = float(grid[int(np.argmax(room))])
            change = f"set {setting} to {best:g}°" if which == elbow else \
                f"use `elbow {which}` and set {setting} to {best:g}°"
            return (f"{change}: from the {fmt_deg(start_deg)} the tool has at its start, it reaches every "
                    "point of this straight move")
    return ("no pitch of its own reaches every point of this straight move from the "
            f"{fmt_deg(start_deg)} the tool has at its start: give the move before it a pitch nearer its own, or "
            "go there with a joint move (without `straight`)")


def move_into_reach_words(robot, point_mm) -> str:
    """How far to move ``point_mm`` (3,) along its line from the base axis until some pitch with
    either elbow reaches it: 'move it 35 mm nearer the robot' / '... further from ...'; the nearer
    way when both are as far."""
    p = np.asarray(point_mm, dtype=float)
    r = math.hypot(p[0], p[1])
    if r < 1e-9:
        return "move it away from the base axis"
    steps = np.arange(MOVE_STEP_MM, MOVE_MOST_MM + MOVE_STEP_MM / 2, MOVE_STEP_MM)
    signed = np.stack([-steps, steps], axis=1).ravel()  # nearer 5, further 5, nearer 10, ...
    signed = signed[r + signed > 0]
    scale = (r + signed) / r
    candidates = np.column_stack([p[0] * scale, p[1] * scale, np.full(signed.size, p[2])])
    reached = np.zeros(signed.size, dtype=bool)
    for elbow in ("up", "down"):
        reached |= np.array([bool(iv) for iv in robot.pitch_intervals(candidates, elbow)])
    if not reached.any():
        return "change its height: no point along its line from the robot is in reach"
    step = float(signed[int(np.argmax(reached))])
    return f"move it {abs(step):g} mm {'nearer' if step < 0 else 'further from'} the robot, or change its height"
