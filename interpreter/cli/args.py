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
