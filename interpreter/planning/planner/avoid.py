"""Joint moves that go around what is in their way: the planner's side of the collision check.

A task's own travel (above a cube, the carry, above the pen holder or the knob, the pen's way to a stroke) is a
straight line in joint space. Before it is planned, ``clear_joint_move`` probes that line against the scene as it is now
(the stacks, the holder, the plate and its knob, the carried cube; ``collisions.find_hits``) and
the table. If it would come within the margin of something, it tries one via pose instead:
points above the straight line's midpoint, higher and nearer the base, the lowest and shortest
that clears first; the move becomes two joint moves through it and ``--explain`` says why. When
no via pose clears, the direct move is planned and the dry run reports it at its source line
(E0408/E0409) with the part, the object and the depth.

Costs: a probe is about 30 poses per candidate, all candidates in one vectorized call; the
search only runs for a move that collides.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from armscript.robot import kinematics as kin

from ...language import ops as O
from .. import collisions
from .core import PlanContext

PROBE_STEP_RAD = math.radians(2.0)  # a probe samples the joint line at least this finely
MIN_PROBE_POSES = 16
VIA_RISE_MM = (20.0, 40.0, 60.0, 90.0, 120.0, 160.0)  # above the higher end of the move
VIA_RADIUS_SHARE = (1.0, 0.85, 0.7, 0.55)  # of the midpoint's distance from the base axis


def _line(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Poses (K, 4) along the joint-space line from q0 to q1, ends included."""
    k = max(MIN_PROBE_POSES, int(math.ceil(float(np.max(np.abs(q1 - q0))) / PROBE_STEP_RAD)) + 1)
    s = np.linspace(0.0, 1.0, k)[:, None]
    return q0 + (q1 - q0) * s


def hits(ctx: PlanContext, paths: list[np.ndarray], gripper_mm: float | None = None, world: dict | None = None):
    """Per path (K_i, 4): the closest collision (collisions.Hit) or a table hit, or None; the
    gripper open ``gripper_mm`` (default: as it is) in ``world`` (default: the scene as it is now,
    ``ctx.world()``)."""
    model = ctx.profile.collision
    q = np.concatenate(paths)
    owner = np.repeat(np.arange(len(paths)), [len(p) for p in paths])
    frames = ctx.robot.frames(q)
    low = (frames[:, 2:4, 2, 3] < ctx.profile.limits.table_clearance_mm - 1e-6).any(axis=1) | (frames[:, 4, 2, 3] < 0)
    out: list = [None] * len(paths)
    for i in np.flatnonzero(np.bincount(owner[low], minlength=len(paths))):  # the paths that go low
        out[int(i)] = collisions.Hit(-1.0, 0, "arm", "the table", "table")
    if model is None:
        return out
    margin = model.margin_for(ctx.scene.collision_margin_mm)
    objects = collisions.scene_objects(ctx.scene, ctx.stacks, [ctx.plate_angle],
                                       {name: {turn} for name, turn in ctx.spot_turns().items()})
    worlds = [SimpleNamespace(**(world or ctx.world())) for _ in paths]
    opening = ctx.gripper_mm if gripper_mm is None else gripper_mm
    found = collisions.find_hits(ctx.robot, objects, worlds, owner, q, np.full(len(q), opening), margin)
    for (i, _kind), hit in found.items():
        if out[i] is None or hit.distance_mm < out[i].distance_mm:
            out[i] = hit
    return out


def clear_joint_move(ctx: PlanContext, q_end: np.ndarray, motion: O.Motion, label: str) -> None:
    """``ctx.joint_move(q_end, ...)``, through a via pose if the straight joint line would hit
    something (see the module doc)."""
    q0, q1 = ctx.q.copy(), np.asarray(q_end, dtype=float)
    direct = hits(ctx, [_line(q0, q1)])[0]
    if direct is None or ctx.profile.collision is None:
        ctx.joint_move(q1, motion, label)
        return
    via = _via_pose(ctx, q0, q1)
    if via is None:
        ctx.explain(f"`{label}`: {collisions.describe(direct, 0).removeprefix('the ')} and no way around "
                    "was found")
        ctx.joint_move(q1, motion, label)
        return
    q_via, point, rise_mm, inward_mm = via
    ctx.joint_move(q_via, motion, f"{label} (detour)")
    ctx.joint_move(q1, motion, label)
    margin = ctx.profile.collision.margin_for(ctx.scene.collision_margin_mm)
    how = f"{rise_mm:.0f} mm above its higher end" + (f", {inward_mm:.0f} mm nearer the base" if inward_mm > 0.5 else "")
    ctx.explain(f"`{label}` raised: it detours through ({point[0]:.0f}, {point[1]:.0f}, {point[2]:.0f}) mm ({how}); "
                f"the direct path would have hit: {collisions.describe(direct, margin)}")


def _via_pose(ctx: PlanContext, q0: np.ndarray, q1: np.ndarray):
    """The first via pose (joints, tool point mm, rise mm, drawn in mm) whose two joint lines clear everything, trying
    low and far before high and near; None when none does."""
    geo = ctx.robot.geometry
    ends, pitches = kin.forward(geo, np.stack([q0, q1]))
    mid_angle = (q0[0] + q1[0]) / 2
    mid_r = float(np.mean(np.hypot(ends[:, 0], ends[:, 1])))
    top = float(ends[:, 2].max())
    pitch = float(np.mean(pitches))
    candidates = []
    for rise in VIA_RISE_MM:
        for share in VIA_RADIUS_SHARE:
            r = mid_r * share
            candidates.append([r * math.cos(mid_angle), r * math.sin(mid_angle), top + rise])
    pts = np.array(candidates)
    # the pitch nearest the move's own that reaches each candidate, in 10° steps towards vertical
    tries = pitch + np.radians(np.array([0.0, -10.0, 10.0, -20.0, 20.0, -30.0, -45.0]))
    for p_try in tries:
        raw = kin.inverse(geo, pts, np.full(len(pts), p_try), True,
                          np.full(len(pts), mid_angle))
        ok = np.flatnonzero(raw.status == kin.IKStatus.OK)
        if ok.size == 0:
            continue
        paths = []
        for k in ok:
            paths += [_line(q0, raw.q[k]), _line(raw.q[k], q1)]
        found = hits(ctx, paths)
        for n, k in enumerate(ok):
            if found[2 * n] is None and found[2 * n + 1] is None:
                return raw.q[k].copy(), pts[k], pts[k][2] - top, mid_r - math.hypot(pts[k][0], pts[k][1])
    return None
