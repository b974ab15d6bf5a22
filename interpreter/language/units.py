"""Units and dimensions of the language. Millimetres and degrees at the surface; inside, values are
kept in mm, rad, s, mm/s, rad/s and percent.

A dimension is the exponents of (length, angle, time, percent). A number without a unit is *bare*:
it takes the default unit of the place it is used in (mm for lengths, deg for angles, s for
times, mm/s and deg/s for speeds, % for percentages), and in ``a + 5`` the unit of ``a``.
"""

from __future__ import annotations

import math

Dim = tuple  # (length, angle, time, percent) exponents

NONE: Dim = (0, 0, 0, 0)
LENGTH: Dim = (1, 0, 0, 0)
ANGLE: Dim = (0, 1, 0, 0)
TIME: Dim = (0, 0, 1, 0)
SPEED: Dim = (1, 0, -1, 0)
ANGULAR_SPEED: Dim = (0, 1, -1, 0)
PERCENT: Dim = (0, 0, 0, 1)

#: unit -> (dimension, factor to the internal unit)
UNITS: dict[str, tuple[Dim, float]] = {
    "mm": (LENGTH, 1.0), "cm": (LENGTH, 10.0), "m": (LENGTH, 1000.0),
    "deg": (ANGLE, math.pi / 180), "rad": (ANGLE, 1.0),
    "s": (TIME, 1.0), "ms": (TIME, 1e-3),
    "mm/s": (SPEED, 1.0), "cm/s": (SPEED, 10.0), "m/s": (SPEED, 1000.0),
    "deg/s": (ANGULAR_SPEED, math.pi / 180), "rad/s": (ANGULAR_SPEED, 1.0),
    "%": (PERCENT, 1.0),
}

#: what a bare number means where a dimension is expected (its factor to the internal unit)
DEFAULT_UNIT: dict[Dim, str] = {LENGTH: "mm", ANGLE: "deg", TIME: "s", SPEED: "mm/s", ANGULAR_SPEED: "deg/s",
                                PERCENT: "%"}

DIM_NAMES: dict[Dim, str] = {NONE: "a plain number", LENGTH: "a length", ANGLE: "an angle", TIME: "a duration",
                             SPEED: "a speed", ANGULAR_SPEED: "an angular speed", PERCENT: "a percentage"}

#: the largest magnitude that makes sense, in internal units; beyond it a value is surely a mistake
SANE_LIMIT: dict[Dim, float] = {LENGTH: 10_000.0, ANGLE: 100 * 2 * math.pi, TIME: 3600.0, SPEED: 10_000.0,
                                ANGULAR_SPEED: 100.0, PERCENT: 1000.0, NONE: 1e9}


def dim_name(dim: Dim) -> str:
    if dim in DIM_NAMES:
        return DIM_NAMES[dim]
    parts = []
    for exp, unit in zip(dim, ("mm", "rad", "s", "%")):
        if exp:
            parts.append(unit if exp == 1 else f"{unit}^{exp}")
    return "a value in " + "·".join(parts)


def combine(a: Dim, b: Dim, sign: int) -> Dim:
    return tuple(x + sign * y for x, y in zip(a, b))


def number_text(value: float) -> str:
    """A number for a message: four significant digits, whole with thousands separators from
    10,000 up ('100,000', not '1e+05'), an exponent only beyond 10^15 or below 10^-3."""
    a = abs(value)
    if a == 0 or 1e-3 <= a < 1e4:
        return f"{value:.4g}"
    if 1e4 <= a < 1e15:
        return f"{round(value):,}"
    return f"{value:.3g}"


def to_display(value: float, dim: Dim) -> str:
    """An internal value in the language's surface unit: '12.5 mm', '90°', '1.5 s'."""
    if dim == ANGLE:
        return f"{number_text(math.degrees(value))}°"
    if dim == ANGULAR_SPEED:
        return f"{number_text(math.degrees(value))} deg/s"
    unit = DEFAULT_UNIT.get(dim)
    return f"{number_text(value)} {unit}" if unit else number_text(value)
