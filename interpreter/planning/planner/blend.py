"""Blended corners: a polyline whose corners are rounded so the tool keeps moving through them.

Each corner is replaced by a circular arc tangent to both legs (a fillet). It starts and ends
``e`` from the corner along the legs, and every point of it is within ``e`` of the corner. ``e``
is the blend asked for (``blend R``), shrunk where a leg is short: two fillets may take at most
half of a leg each. A corner sharper than ``MAX_TURN_DEG`` is not blended; the tool stops there,
as it does at the line's two ends.

The speed along the path is planned at once: at most the line's speed on the legs, at most
``sqrt(a · ρ)`` in a fillet of radius ``ρ`` (its sideways acceleration ``v² / ρ`` within ``a``),
and speeding up and slowing down at most ``a`` along the path. The profile is vectorized:
``v(u)² = min over u' of (vmax(u')² + 2 a |u − u'|)``, one running minimum each way. The result
is a path ``s -> points`` over time shares ``s`` in [0, 1]: a segment with the ``linear`` profile
follows it exactly, the speeds baked in. Lengths are mm, speeds mm/s, accelerations mm/s².
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MAX_TURN_DEG = 170.0  # a corner turning more than this (nearly back on itself) is not blended
NO_TURN_DEG = math.degrees(1e-6)  # a "corner" turning less than this is a point on a straight stretch
GRID_MM = 0.05  # the speed profile's resolution along the path
MAX_GRID = 400_000


@dataclass(frozen=True)
class Corner:
    index: int  # which point of the polyline (0 is the start)
    asked_mm: float  # the blend asked for
    used_mm: float  # how far from the corner the fillet starts (0: not blended)
    radius_mm: float  # the fillet's radius (0: not blended)
    turn_deg: float  # how much the direction turns there


@dataclass(frozen=True)
class Part:
    """One segment's share of a blended path, cut at a period boundary."""

    path: object  # s (n,) -> points (n, 3) mm, over this part's time shares s in [0, 1]
    duration_s: float  # whole control periods
    end_mm: np.ndarray  # (3,) where it ends
    length_mm: float


@dataclass(frozen=True)
class BlendedPath:
    path: object  # s (n,) -> points (n, 3) mm, over time shares s in [0, 1]
    duration_s: float  # whole control periods
    length_mm: float
    corners: tuple  # Corner per inner point
    corner_speed_mm_s: tuple  # the lowest speed through each corner (0 where it stops; straight on: the speed there)
    parts: tuple = ()  # the path cut at ``cuts`` (blended_path): one Part per piece, in order
    progress: object = None  # s (n,) -> the share of the length done (n,) in [0, 1], at time shares s
    joints_note: str = ""  # how the planner retimed it for the joints' acceleration ("" when it did not)


def _pieces(points: np.ndarray, blend_mm):
    """The path as pieces ('line', a, b) and ('arc', centre, start vector, axis, angle, radius), the
    Corners, and for each blended corner the index of its arc piece."""
    legs = np.diff(points, axis=0)
    lengths = np.linalg.norm(legs, axis=1)
    dirs = legs / lengths[:, None]
    corners, fillets = [], {}
    for k in range(1, len(points) - 1):
        d1, d2 = dirs[k - 1], dirs[k]
        turn = math.acos(max(-1.0, min(1.0, float(d1 @ d2))))
        asked = float(blend_mm[k - 1])
        e = min(asked, lengths[k - 1] / 2, lengths[k] / 2)
        if math.degrees(turn) < NO_TURN_DEG or math.degrees(turn) > MAX_TURN_DEG or e <= 1e-6:
            corners.append(Corner(k, asked, 0.0, 0.0, math.degrees(turn)))
            continue
        rho = e / math.tan(turn / 2)
        inward = d2 - d1
        inward /= np.linalg.norm(inward)
        centre = points[k] + inward * (rho / math.cos(turn / 2))
        start = points[k] - d1 * e
        axis = np.cross(d1, d2)
        axis /= np.linalg.norm(axis)
        fillets[k] = (centre, start - centre, axis, turn, rho, e)
        corners.append(Corner(k, asked, e, rho, math.degrees(turn)))
    pieces, arc_of = [], {}
    for k in range(len(points) - 1):
        a = points[k] + dirs[k] * (fillets[k][5] if k in fillets else 0.0)
        b = points[k + 1] - dirs[k] * (fillets[k + 1][5] if k + 1 in fillets else 0.0)
        pieces.append(("line", a, b))
        if k + 1 in fillets:
            centre, r0, axis, turn, rho, _ = fillets[k + 1]
            arc_of[k + 1] = len(pieces)
            pieces.append(("arc", centre, r0, axis, turn, rho))
    return pieces, tuple(corners), arc_of


def _piece_length(p) -> float:
    return float(np.linalg.norm(p[2] - p[1])) if p[0] == "line" else p[4] * p[5]


def _evaluate(pieces, starts: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Points (n, 3) at arc lengths ``u`` (n,) mm along the pieces (``starts``: each one's first u)."""
    which = np.clip(np.searchsorted(starts, u, side="right") - 1, 0, len(pieces) - 1)
    out = np.empty((u.size, 3))
    for i in np.flatnonzero(np.bincount(which, minlength=len(pieces))):  # only the pieces the points fall on
        p = pieces[i]
        m = which == i
        length = _piece_length(p)
        t = np.clip((u[m] - starts[i]) / length, 0.0, 1.0) if length > 0 else np.zeros(int(m.sum()))
        if p[0] == "line":
            out[m] = p[1] + (p[2] - p[1]) * t[:, None]
        else:
            _, centre, r0, axis, turn, _ = p
            ang = turn * t
            # Rodrigues: r0 turned about the axis (r0 is perpendicular to it)
            out[m] = centre + np.outer(np.cos(ang), r0) + np.outer(np.sin(ang), np.cross(axis, r0))
    return out


def blended_path(points_mm, blend_mm, speed_mm_s: float, accel_mm_s2: float, period_s: float,
                 cuts=(), slow=None) -> BlendedPath:
    """The polyline ``points_mm`` (K, 3) with its corners blended by ``blend_mm`` (a distance, or
    one per inner point) (module doc), timed to stop at both ends, in whole periods of
    ``period_s``. ``cuts``: indices of inner points where the path is cut into ``parts`` (one
    segment each, for commands drawn as one path: a cut falls on the period nearest the middle of
    that corner's fillet, so every part is whole periods and the speed runs on across it).
    ``slow``: (distances along the path (m,) mm, shares (m,) in (0, 1]) of the line's speed
    allowed there, interpolated between (where the joints need the tool slower than the path
    alone asks)."""
    points = np.asarray(points_mm, dtype=float)
    blends = np.broadcast_to(np.asarray(blend_mm, dtype=float), (max(len(points) - 2, 0),)).copy()
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
    index = np.cumsum(keep) - 1  # where each given point is once repeats are gone
    inner_kept = keep[1:-1]
    cuts = sorted({int(index[c]) for c in cuts if 0 < int(index[c]) < int(index[-1])})
    points = points[keep]  # a point repeated adds nothing
    blends = blends[inner_kept] if len(blends) else blends
    pieces, corners, arc_of = _pieces(points, blends)
    lengths = np.array([_piece_length(p) for p in pieces])
    starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    total = float(lengths.sum())
    n = int(min(MAX_GRID, max(64, math.ceil(total / GRID_MM) + 1)))
    u = np.linspace(0.0, total, n)
    vmax2 = np.full(n, speed_mm_s ** 2)
    if slow is not None:
        vmax2 *= np.interp(u, slow[0], slow[1]) ** 2
    which = np.clip(np.searchsorted(starts, u, side="right") - 1, 0, len(pieces) - 1)
    radius = np.array([p[5] if p[0] == "arc" else np.inf for p in pieces])
    vmax2 = np.minimum(vmax2, accel_mm_s2 * radius[which])
    leg = [i for i, p in enumerate(pieces) if p[0] == "line"]  # the piece of each leg: leg k starts at point k
    straight_on = {}  # inner point -> the grid index where the path goes straight through it
    for c in corners:  # an unblended corner (a line meeting a line) is a stop...
        if c.index in arc_of:
            continue
        at = int(np.argmin(np.abs(u - starts[leg[c.index]])))
        if c.turn_deg < NO_TURN_DEG:  # ...unless it does not turn at all
            straight_on[c.index] = at
        else:
            vmax2[at] = 0.0
    vmax2[0] = vmax2[-1] = 0.0
    two_a = 2.0 * accel_mm_s2
    forward = np.minimum.accumulate(vmax2 - two_a * u) + two_a * u
    backward = (np.minimum.accumulate((vmax2 + two_a * u)[::-1]) - two_a * u[::-1])[::-1]
    v = np.sqrt(np.maximum(np.minimum(forward, backward), 0.0))
    dt = 2.0 * np.diff(u) / np.maximum(v[1:] + v[:-1], 1e-9)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    periods = max(1, math.ceil(t[-1] / period_s - 1e-9))
    duration = periods * period_s
    t_end = t[-1]

    def path(s, pieces=pieces, starts=starts, t=t, u=u, t_end=t_end):
        s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
        return _evaluate(pieces, starts, np.interp(s * t_end, t, u))

    def progress(s, t=t, u=u, t_end=t_end, total=total):
        s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
        return np.interp(s * t_end, t, u) / total if total > 0 else s

    # the parts: cut at the period nearest each cut corner's middle (its fillet's, or the corner)
    bounds = [0]
    for c in cuts:
        if c in arc_of:
            k = arc_of[c]
            u_mid = starts[k] + _piece_length(pieces[k]) / 2
        else:
            u_mid = float(starts[leg[c]])  # the unblended corner: where its next leg starts
        at = int(round(np.interp(u_mid, u, t) / t_end * periods))
        bounds.append(min(max(at, bounds[-1] + 1), periods - (len(cuts) - len(bounds) + 1)))
    bounds.append(periods)
    parts = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        s0, s1 = a / periods, b / periods

        def part(s, s0=s0, s1=s1):
            return path(s0 + (s1 - s0) * np.clip(np.asarray(s, dtype=float), 0.0, 1.0))

        ends = path(np.array([s0, s1]))
        u0, u1 = np.interp(np.array([s0, s1]) * t_end, t, u)
        parts.append(Part(part, (b - a) * period_s, ends[1], float(u1 - u0)))

    def through(c) -> float:  # the lowest speed through a blended corner, the speed straight on, or 0: a stop
        if c.index in arc_of:
            return float(v[which == arc_of[c.index]].min()) if (which == arc_of[c.index]).any() else 0.0
        return float(v[straight_on[c.index]]) if c.index in straight_on else 0.0

    corner_speed = tuple(through(c) for c in corners)
    return BlendedPath(path, duration, total, corners, corner_speed, tuple(parts), progress)
