"""Cube commands: ``move cube``, ``flip cube`` and ``stack``, tracking which spot holds how many cubes
and where each stack was last emptied (for the error that points there).
"""

from __future__ import annotations

import dataclasses

import math

from .. import ast
from .. import ops as O
from ..source import Span
from .core import Abort, Checker


CUBE_MOVE_CHOOSES = {  # a cube move's options that its planner sets itself
    "pitch": "the planner chooses each grasp's pitch (a flip needs its own); `--explain` gives them",
    "elbow": "cubes are moved elbow up",
    "straight": "the approach, the lift and the descent are straight already, the carry a joint move",
}


def move_cube(ck: Checker, s):
    require_free_gripper(ck, s, "move a cube")
    src, level = _take_from(ck, s)
    dst = ck.spot(s.dest)
    flip = 0.0
    if s.flip is not None:
        if s.flip.direction is not None:
            flip = math.pi / 2 if s.flip.direction == "toward" else -math.pi / 2
        else:
            flip = _flip_angle(ck, s.flip.angle, s.flip.span)
    if src.name == dst.name and flip == 0:
        ck.err("E0310", "the cube would end where it is", s.span, f"`{src.name}` to itself",
               help=f"to turn it in place write `flip cube at {src.name} by 90 deg`")
        raise Abort
    level_to = len(ck.stacks[dst.name]) - (1 if src.name == dst.name else 0)
    motion = ck.motion(s.options, whole_command=True)
    ck.unused_options(s.options, CUBE_MOVE_CHOOSES, "on `move cube`")
    ck.command(O.MoveCubeOp(s.span, ck.call_stack, src.name, dst.name, flip, motion,
                            level, level_to, ck.settings["clearance"], ck.settings["grip force"]))
    _move_stack_top(ck, src.name, dst.name, s.span)


def flip_cube(ck: Checker, s):
    require_free_gripper(ck, s, "flip a cube")
    spot, level = _take_cube(ck, s.spot)
    flip = _flip_angle(ck, s.angle, s.span)
    if flip == 0:
        ck.warn("W0010", "flips by 0°", s.angle.span, "does nothing",
                help="drop it, or flip by 90, 180 or 270 deg")
        return
    ck.settings_used.add("cubes")
    motion = ck.motion(s.options, whole_command=True)
    ck.unused_options(s.options, CUBE_MOVE_CHOOSES, "on `flip cube`")
    ck.command(O.FlipCubeOp(s.span, ck.call_stack, spot.name, flip, level, motion,
                            ck.settings["clearance"], ck.settings["grip force"]))


def stack(ck: Checker, s):
    require_free_gripper(ck, s, "stack cubes")
    src, _ = _take_from(ck, s)
    dst = ck.spot(s.dest)
    if src.name == dst.name:
        ck.err("E0310", "a stack cannot go onto itself", s.span, f"`{src.name}` onto itself",
               help=f"name the spot it goes onto: `stack {src.name} onto B`, with B another spot")
        raise Abort
    motion = ck.motion(s.options, whole_command=True)
    ck.unused_options(s.options, CUBE_MOVE_CHOOSES, "on `stack`")
    if motion.command_s is not None:  # `in T` is the whole stack: each of its cube moves a share
        motion = dataclasses.replace(motion, command_s=motion.command_s / len(ck.stacks[src.name]))
    first = len(ck.ops)  # the stack's cube moves are one command (its `in T`, its errors)
    while ck.stacks[src.name]:  # level by level, top cube first
        level = len(ck.stacks[src.name]) - 1
        ck.command(O.MoveCubeOp(s.span, ck.call_stack, src.name, dst.name, 0.0, motion, level,
                                len(ck.stacks[dst.name]), ck.settings["clearance"],
                                ck.settings["grip force"], stack=first))
        _move_stack_top(ck, src.name, dst.name, s.span)


def require_free_gripper(ck: Checker, s, what: str) -> None:
    if ck.pen_held_since is not None:
        ck.err("E0304", f"cannot {what} while holding the pen", s.span, "the pen is held",
               related=((ck.pen_held_since, "picked up here"),), help="`return pen` first")
        raise Abort


def _take_from(ck: Checker, s) -> tuple[O.Spot, int]:
    """The cube a command carrying one from ``s.source`` to ``s.dest`` takes; when it cannot, the
    destination's name is checked all the same (and counts as used) before the command stops."""
    try:
        return _take_cube(ck, s.source)
    except Abort:
        ck.spot(s.dest)
        raise


def _take_cube(ck: Checker, name: ast.Name) -> tuple[O.Spot, int]:
    spot = ck.spot(name)
    stack = ck.stacks[spot.name]
    if not stack and spot.name in ck.unknown_stacks:
        raise Abort  # its `place` is an error already: how many it holds is not known
    if not stack:
        related = ((ck.emptied_at[spot.name], "its last cube left here"),) if spot.name in ck.emptied_at else ()
        why = "it was emptied before" if related else "no cube was placed there"
        ck.err("E0301", f"no cube at `{spot.name}`", name.span, why, related=related,
               help=f"place one first: `place cube at {spot.name}`" if not related else
               f"every cube placed at `{spot.name}` has left it by here: take this one from where it went, or "
               f"place one more there with the scene (`place {ck.initial_counts.get(spot.name, 0) + 1} cubes at "
               f"{spot.name}`)")
        raise Abort
    return spot, len(stack) - 1


def _flip_angle(ck: Checker, e, span) -> float:
    angle = ck.scalar(e, "angle")
    quarter = angle / (math.pi / 2)
    if abs(quarter - round(quarter)) > 1e-9:
        ck.err("E0211", "a cube flips in quarter turns", e.span, f"{math.degrees(angle):g}° is not a multiple of 90°",
               help="flip by 90, 180 or 270 deg (negative: away from the robot)")
        raise Abort
    turns = round(quarter)
    if turns and turns % 4 == 0:
        ck.warn("W0010", f"flips by {math.degrees(angle):g}°: the cube ends as it was", e.span,
                "whole turns", help="a whole turn moves the cube through every side and back: flip by 90, 180 or "
                                    "270 deg to turn it, or drop the flip")
    return turns * math.pi / 2


def _move_stack_top(ck: Checker, src: str, dst: str, span: Span) -> None:
    ck.settings_used.add("cubes")
    ck.stacks[src].pop()
    if not ck.stacks[src]:
        ck.emptied_at[src] = span
    ck.stacks[dst].append(span)
