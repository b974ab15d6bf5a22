"""Argument types shared by the commands' parsers."""

from __future__ import annotations

import argparse
import math


def finite_float(text: str) -> float:
    """A float argument that is a finite number: ``nan``, ``inf`` and ``1e400`` are bad usage
    (exit 2) at the option that gave them, not a pose, a picture or a speed computed from them."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


def pitch_deg(text: str) -> float:
    """A gripper pitch in degrees, -180 to 180 (an orientation, as in a program: ``E0207``)."""
    value = finite_float(text)
    if abs(value) > 180:
        same = math.degrees(math.remainder(math.radians(value), 2 * math.pi))
        raise argparse.ArgumentTypeError(f"a pitch is -180 to 180 degrees, not {text} (the same pitch is {same:g})")
    return value


def settle_tolerance_ticks(text: str) -> int:
    """How far (whole ticks, 0 to 12) a settled joint may read from its target (``arm run
    --settle-tolerance``): 0 waits for the exact tick, which servos that stop short may never give
    before the settle's timeout."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a whole number of ticks, not {text!r}") from None
    if not 0 <= value <= 12:
        raise argparse.ArgumentTypeError(f"0 to 12 ticks (a tick is 0.088°), not {value}")
    return value
