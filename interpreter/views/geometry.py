"""The collision model drawn in a 3-D axis: the arm's capsules at a pose and the scene's objects
as wireframes (``arm plot --geometry``). Sizes are the ones the dry run checks, in mm."""

from __future__ import annotations

import math

import numpy as np

from armscript.robot import collision as col

ARM_COLOR = "#4c72b0"
OBJECT_COLOR = "#aa6600"
RING_POINTS = 16


def _ring(center, axis, radius: float) -> np.ndarray:
    """Points (RING_POINTS + 1, 3) of a circle of ``radius`` around ``axis`` through ``center``."""
    axis = np.asarray(axis, dtype=float)
    n = np.linalg.norm(axis)
    axis = axis / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    th = np.linspace(0.0, 2 * math.pi, RING_POINTS + 1)[:, None]
    return np.asarray(center, dtype=float) + radius * (np.cos(th) * u + np.sin(th) * v)


def draw_capsule(ax, a, b, radius: float, color: str = ARM_COLOR, lw: float = 0.6) -> None:
    """A capsule from ``a`` to ``b`` (mm): rings at both ends and the middle, four side lines."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    axis = b - a
    rings = [_ring(a + axis * s, axis, radius) for s in (0.0, 0.5, 1.0)]
    for r in rings:
        ax.plot(r[:, 0], r[:, 1], r[:, 2], color=color, lw=lw, alpha=0.7)
    for k in range(0, RING_POINTS, RING_POINTS // 4):
        ax.plot(*zip(rings[0][k], rings[2][k]), color=color, lw=lw, alpha=0.7)


def draw_box(ax, box: col.Box, color: str = OBJECT_COLOR, lw: float = 0.8) -> None:
    """The twelve edges of an oriented box."""
    c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    corners = (signs * np.asarray(box.half_mm)) @ rot.T + np.asarray(box.center_mm)
    for i in range(8):
        for j in range(i + 1, 8):
            if np.sum(signs[i] != signs[j]) == 1:
                ax.plot(*zip(corners[i], corners[j]), color=color, lw=lw)


def draw_cylinder(ax, cyl: col.Cylinder, color: str = OBJECT_COLOR, lw: float = 0.8) -> None:
    """A vertical cylinder: its top and bottom circles and four side lines."""
    x, y = cyl.center_xy_mm
    low, high = cyl.z_mm
    rings = [_ring((x, y, z), (0.0, 0.0, 1.0), cyl.radius_mm) for z in (low, high)]
    for r in rings:
        ax.plot(r[:, 0], r[:, 1], r[:, 2], color=color, lw=lw)
    for k in range(0, RING_POINTS, RING_POINTS // 4):
        ax.plot(*zip(rings[0][k], rings[1][k]), color=color, lw=lw)


def draw_arm(ax, robot, q_rad: np.ndarray, gripper_mm: float, pen_mm: float = 0.0) -> None:
    """The profile's capsules with the arm at joints ``q_rad`` (4,) and the gripper open ``gripper_mm``,
    and the held pen's part ``pen_mm`` beyond the tool point (0: none), as the collision check has it."""
    from ..planning.collisions import pen_capsule

    model = robot.profile.collision
    if model is None:
        return
    frames = robot.frames(np.asarray(q_rad, dtype=float)[None, :])
    a, b, radius = col.link_points(list(model.links), frames, np.array([gripper_mm]))
    for j in range(len(model.links)):
        draw_capsule(ax, a[0, j], b[0, j], float(radius[j]))
    if pen_mm > 0:
        ends_a, ends_b, pen_radius = pen_capsule(frames, pen_mm)
        draw_capsule(ax, ends_a[0], ends_b[0], pen_radius)


def draw_objects(ax, objects) -> None:
    """The scene's objects (``collisions.SceneObject``), every cube the program ever stacks."""
    for obj in objects:
        if isinstance(obj.shape, col.Box):
            draw_box(ax, obj.shape)
        else:
            draw_cylinder(ax, obj.shape)
