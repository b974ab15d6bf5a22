"""Collision distances, vectorized over samples: the arm as capsules, the scene as boxes and
vertical cylinders.

Layouts: ``frames`` (N, 5, 4, 4) from ``Robot.frames`` (base, shoulder, elbow, wrist, tool);
a link is a capsule between two points, each given in one frame's own coordinates (mm), so the
capsules follow the joints (``LinkShape``; sizes in the profile's ``[[collision.links]]``). A
finger point may also move sideways (+y of its frame) by half the gripper's opening. Objects are
oriented boxes (``Box``: centre, half sizes, yaw about z) or vertical cylinders (``Cylinder``).

Distances are signed (negative: the shapes overlap by that much) and exact to well under 0.01 mm:
the signed distance from a point to a convex solid is convex along a segment, so the closest
point of a link's axis is found by golden-section search, vectorized over every sample, link and
object at once (no per-sample Python loop). Capsule-capsule (self-collision) is closed form: the
clamped closest points of two segments, for every pose and pair in one call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FRAME_INDEX = {"base": 0, "shoulder": 1, "elbow": 2, "wrist": 3, "tool": 4}
GOLDEN_STEPS = 24  # golden-section steps: the bracket shrinks to 0.618^24 ≈ 1e-5 of the link (< 0.002 mm)


@dataclass(frozen=True)
class LinkShape:
    """A capsule of ``radius_mm`` from point ``a_mm`` in frame ``a_frame`` to ``b_mm`` in
    ``b_frame``; ``finger`` (+1 or -1) moves both points by that side's half of the opening."""

    name: str
    a_frame: int
    a_mm: tuple
    b_frame: int
    b_mm: tuple
    radius_mm: float
    finger: int = 0


@dataclass(frozen=True)
class Box:
    name: str
    center_mm: tuple  # (3,)
    half_mm: tuple  # (3,) half sizes along the box's own x, y, z
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class Cylinder:
    name: str
    center_xy_mm: tuple  # (2,)
    radius_mm: float
    z_mm: tuple  # (bottom, top)


def link_points(links: list[LinkShape], frames: np.ndarray, opening_mm: np.ndarray | None = None):
    """Each link's end points: (N, L, 3) and (N, L, 3) mm, and the radii (L,)."""
    n = frames.shape[0]
    a = np.empty((n, len(links), 3))
    b = np.empty((n, len(links), 3))
    for j, link in enumerate(links):
        for out, frame, off in ((a, link.a_frame, link.a_mm), (b, link.b_frame, link.b_mm)):
            local = np.broadcast_to(np.asarray(off, dtype=float), (n, 3)).copy()
            if link.finger and opening_mm is not None:
                local[:, 1] += link.finger * np.asarray(opening_mm, dtype=float) / 2
            f = frames[:, frame]
            out[:, j] = np.einsum("nij,nj->ni", f[:, :3, :3], local) + f[:, :3, 3]
    return a, b, np.array([link.radius_mm for link in links])


def box_local(p: np.ndarray, box: Box) -> np.ndarray:
    """Points (..., 3) mm in the box's own axes, its centre the origin (``box_world`` undoes it)."""
    c, s = np.cos(box.yaw_rad), np.sin(box.yaw_rad)
    d = p - np.asarray(box.center_mm, dtype=float)
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], d[..., 2]], axis=-1)


def box_world(local: np.ndarray, box: Box) -> np.ndarray:
    """Points (..., 3) mm in the box's own axes back in the robot frame (``box_local``'s inverse)."""
    c, s = np.cos(box.yaw_rad), np.sin(box.yaw_rad)
    q = np.asarray(local, dtype=float)
    turned = np.stack([c * q[..., 0] - s * q[..., 1], s * q[..., 0] + c * q[..., 1], q[..., 2]], axis=-1)
    return turned + np.asarray(box.center_mm, dtype=float)


def point_box_distance(p: np.ndarray, box: Box) -> np.ndarray:
    """Signed distance (...,) mm from points (..., 3) to an oriented box."""
    q = np.abs(box_local(p, box)) - np.asarray(box.half_mm)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(q.max(axis=-1), 0.0)
    return outside + inside


def segment_box_lower_bound(a: np.ndarray, b: np.ndarray, box: Box) -> np.ndarray:
    """A lower bound (...,) mm on the distance from segments a-b (..., 3) to an oriented box, in
    closed form: the gap between the box and the segment's bounding box in the box's own axes
    (every point of the segment is in that bounding box). Zero where they overlap."""
    half = np.asarray(box.half_mm, dtype=float)
    la, lb = box_local(a, box), box_local(b, box)
    gap = np.maximum(np.maximum(np.minimum(la, lb) - half, -half - np.maximum(la, lb)), 0.0)
    return np.linalg.norm(gap, axis=-1)


def point_cylinder_distance(p: np.ndarray, cyl: Cylinder) -> np.ndarray:
    """Signed distance (...,) mm from points (..., 3) to a vertical cylinder."""
    radial = np.hypot(p[..., 0] - cyl.center_xy_mm[0], p[..., 1] - cyl.center_xy_mm[1]) - cyl.radius_mm
    half = (cyl.z_mm[1] - cyl.z_mm[0]) / 2
    vertical = np.abs(p[..., 2] - (cyl.z_mm[0] + half)) - half
    q = np.stack([radial, vertical], axis=-1)
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (...,) from points p to segments a-b (all (..., 3))."""
    ab = b - a
    t = np.clip(np.einsum("...i,...i->...", p - a, ab) / np.maximum(np.einsum("...i,...i->...", ab, ab), 1e-12),
                0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def segment_min(f, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """min over t in [0, 1] of f(a + t (b - a)) for a convex f, vectorized: (value, t), each (...).

    Golden-section search: one new evaluation of ``f`` per step, ``GOLDEN_STEPS`` steps."""
    g = (np.sqrt(5.0) - 1) / 2
    ab = b - a
    shape = a.shape[:-1]
    lo, hi = np.zeros(shape), np.ones(shape)
    x1, x2 = np.full(shape, 1 - g), np.full(shape, g)
    f1, f2 = f(a + x1[..., None] * ab), f(a + x2[..., None] * ab)
    for _ in range(GOLDEN_STEPS):
        left = f1 < f2  # the minimum lies in [lo, x2]: x1 becomes the new x2
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        keep_x, keep_f = np.where(left, x1, x2), np.where(left, f1, f2)
        new_x = np.where(left, hi - g * (hi - lo), lo + g * (hi - lo))
        new_f = f(a + new_x[..., None] * ab)
        x1, f1 = np.where(left, new_x, keep_x), np.where(left, new_f, keep_f)
        x2, f2 = np.where(left, keep_x, new_x), np.where(left, keep_f, new_f)
    t = np.where(f1 < f2, x1, x2)
    value = np.minimum(f1, f2)
    for end in (0.0, 1.0):  # the minimum may sit at an end
        fe = f(a + end * ab)
        t = np.where(fe < value, end, t)
        value = np.minimum(fe, value)
    return value, t


def capsule_object_distance(a: np.ndarray, b: np.ndarray, radius: np.ndarray, obj) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (N, L) mm between capsules a-b (N, L, 3) of ``radius`` (L,) and one object,
    and the point of the link's axis (as t in [0, 1]) where it is least."""
    fn = (lambda p: point_box_distance(p, obj)) if isinstance(obj, Box) else \
        (lambda p: point_cylinder_distance(p, obj))
    d, t = segment_min(fn, a, b)
    return d - radius, t


def segment_segment_distance(p1, q1, p2, q2) -> np.ndarray:
    """Distance (...) mm between segments p1-q1 and p2-q2 (each (..., 3)), in closed form.

    The clamped closest points of two segments (Ericson, *Real-Time Collision Detection*, 5.1.9),
    vectorized: degenerate segments (points) and parallel ones included."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    # a segment shorter than 1e-10 mm is a point (treating it so is off by at most its length);
    # two segments are parallel when the sine of their angle is below 1e-6
    seg1, seg2 = a > 1e-20, e > 1e-20  # False: that segment is a point
    sa, se = np.where(seg1, a, 1.0), np.where(seg2, e, 1.0)
    denom = a * e - b * b
    skew = denom > 1e-12 * a * e
    general = np.where(skew, np.clip((b * f - c * e) / np.where(skew, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * general + f) / se
    s = np.where(t < 0.0, np.clip(-c / sa, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / sa, 0.0, 1.0), general))
    t = np.clip(t, 0.0, 1.0)
    # a point against a segment, or two points
    s = np.where(seg2, s, np.clip(-c / sa, 0.0, 1.0))
    t = np.where(seg2, t, 0.0)
    s = np.where(seg1, s, 0.0)
    t = np.where(seg1, t, np.where(seg2, np.clip(f / se, 0.0, 1.0), 0.0))
    c1 = p1 + d1 * s[..., None]
    c2 = p2 + d2 * t[..., None]
    dist = np.linalg.norm(c1 - c2, axis=-1)
    # nearly parallel segments (the sine of their angle below 1e-4): the closed form's choice along
    # them is ill-conditioned, and their nearest points are, to within rounding, at an end of one
    # of them; the least of the four ends' distances to the other segment is taken where smaller
    near = seg1 & seg2 & (denom <= 1e-8 * a * e)
    if np.any(near):
        p1n, q1n, p2n, q2n = (np.broadcast_to(v, near.shape + (3,))[near] for v in (p1, q1, p2, q2))
        ps = point_segment_distance
        ends = np.minimum(np.minimum(ps(p1n, p2n, q2n), ps(q1n, p2n, q2n)),
                          np.minimum(ps(p2n, p1n, q1n), ps(q2n, p1n, q1n)))
        dist = np.array(dist, dtype=float, copy=True)
        dist[near] = np.minimum(dist[near], ends)
    return dist


def capsule_capsule_distance(a1, b1, r1, a2, b2, r2) -> np.ndarray:
    """Signed distance (...) mm between capsules a1-b1 (radius r1) and a2-b2 (radius r2)."""
    return segment_segment_distance(a1, b1, a2, b2) - r1 - r2


def self_distances(model, frames: np.ndarray, opening_mm) -> tuple[np.ndarray, np.ndarray]:
    """The signed distance (N, P) mm of each of the model's ``self_pairs`` (P) of parts, for N poses."""
    a, b, radius = link_points(list(model.links), frames, opening_mm)
    pairs = np.array(model.self_pairs, dtype=int).reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    out = segment_segment_distance(a[:, i], b[:, i], a[:, j], b[:, j]) - radius[i] - radius[j]
    return out, pairs
