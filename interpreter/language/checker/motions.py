"""Commands that move the tool or the gripper: ``move to``, ``move by``, ``up``, ``down``, ``home``,
``grip`` and ``wait``; each becomes one op with its ``Motion`` options resolved.
"""

from __future__ import annotations

import numpy as np

from .. import ops as O
from .. import units as U
from .core import Abort, Checker
from .settings import ZERO_GRIP_FORCE_HELP
from .values import Scalar, Unknown


def move_to(ck: Checker, s):
    target = ck.point(s.target, size=3)
    ck.command(O.MoveToOp(s.span, ck.call_stack, target, ck.motion(s.options, blends="straight")))


def move_by(ck: Checker, s):
    """``move by D``: to where the tool is plus D, keeping the pitch it has unless it says `pitch`
    (as `up` and `down` do: a relative move of the tool, not a new orientation)."""
    delta = ck.point(s.delta, size=3)
    motion = ck.motion(s.options, keep_pitch_default=True, blends="straight")
    _warn_if_still(ck, s, float(np.linalg.norm(delta)))
    ck.command(O.MoveByOp(s.span, ck.call_stack, delta, motion))


def up(ck: Checker, s):
    _vertical(ck, s, +1.0)


def down(ck: Checker, s):
    _vertical(ck, s, -1.0)


def _vertical(ck: Checker, s, sign: float) -> None:
    """``up d`` (sign +1) or ``down d`` (-1): straight, keeping the tool's pitch; d is 0 or more."""
    word, other = ("up", "down") if sign > 0 else ("down", "up")
    d = ck.scalar(s.distance, "length")
    if d < 0:
        ck.err("E0207", f"`{word}` takes a distance of 0 or more", s.distance.span, f"this is {U.number_text(d)} mm",
               help=f"to go the other way write `{other} {-d:g} mm`")
        raise Abort
    motion = ck.motion(s.options, straight_default=True, keep_pitch_default=True, blends="straight")
    _warn_if_still(ck, s, d)
    ck.command(O.MoveByOp(s.span, ck.call_stack, np.array([0.0, 0.0, sign * d]), motion, word))


def _warn_if_still(ck: Checker, s, distance_mm: float) -> None:
    if distance_mm == 0:
        ck.warn("W0019", "the move goes nowhere", s.span, "by 0 mm",
                help="remove it, or write `wait T` to wait")


HOME_IS_A_POSE = {  # `home`'s options that its pose sets
    "pitch": "`home` is a pose of the joints (the profile's): its pitch is the pose's",
    "elbow": "`home` is a pose of the joints (the profile's): its elbow is the pose's",
    "straight": "`home` is a joint move to a pose of the joints; to reach a point in a straight line, `move to` "
                "it `straight`",
}


def home(ck: Checker, s):
    motion = ck.motion(s.options, blends="straight")
    ck.unused_options(s.options, HOME_IS_A_POSE, "on `home`")
    ck.command(O.HomeOp(s.span, ck.call_stack, motion))


def grip(ck: Checker, s):
    if s.force is None:
        ck.settings_used.add("grips")
    force = ck.settings["grip force"] if s.force is None else ck.scalar(s.force, "percent", positive=True)
    if force > 100:
        ck.err("E0207", "grip force is at most 100 %", s.force.span, f"this is {U.number_text(force)} %",
               help="give a force from 1 % to 100 % of the gripper's current limit")
        raise Abort
    if force == 0 and s.force is not None:
        ck.err("E0207", "grip force must be more than 0 %", s.force.span, "this is 0 %",
               help=ZERO_GRIP_FORCE_HELP)
        raise Abort
    if ck.pen_held_since is not None and s.mode == "open":
        ck.err("E0311", "opening the gripper drops the pen", s.span, "the pen is held",
               related=((ck.pen_held_since, "picked up here"),), help="use `return pen` to put it back")
        raise Abort
    g = ck.robot.profile.gripper
    if s.mode == "amount":
        v = ck.eval(s.amount)
        if isinstance(v, Unknown):
            raise Abort
        if isinstance(v, Scalar) and not v.bare and v.dim == U.PERCENT:
            pct = v.value
            if not 0 <= pct <= 100:
                ck.err("E0207", "a grip opening is 0 % to 100 %", s.amount.span, f"this is {U.number_text(pct)} %",
                       help="0 % is closed, 100 % wide open; or give the width in mm")
                raise Abort
            op = O.GripOp(s.span, ck.call_stack, g.opening_mm[0] + pct / 100 * (g.opening_mm[1] - g.opening_mm[0]),
                          "percent", force)
        else:
            mm = ck.scalar(s.amount, "length", positive=True)
            if not g.opening_mm[0] <= mm <= g.opening_mm[1]:
                ck.err("E0207", "the gripper cannot open that far", s.amount.span,
                       f"{mm:g} mm; it opens {g.opening_mm[0]:g} to {g.opening_mm[1]:g} mm",
                       help=f"give a width from {g.opening_mm[0]:g} to {g.opening_mm[1]:g} mm, or `grip open`")
                raise Abort
            op = O.GripOp(s.span, ck.call_stack, mm, "width", force)
    else:
        op = O.GripOp(s.span, ck.call_stack, None, s.mode, force)
    ck.command(op)


LONG_BARE_WAIT_S = 30.0  # a bare-number wait this long is warned of (W0012): it was likely meant in ms


def wait(ck: Checker, s):
    seconds = ck.scalar(s.duration, "time", positive=True)
    if seconds >= LONG_BARE_WAIT_S and getattr(ck.eval(s.duration), "bare", False):
        ck.warn("W0012", "a long wait in bare seconds", s.duration.span, f"this waits {seconds:g} s",
                help=f"write the unit: `wait {seconds:g} ms` if that is what it means, or `wait {seconds:g} s`")
    ck.command(O.WaitOp(s.span, ck.call_stack, seconds))
