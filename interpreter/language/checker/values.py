"""The values expressions evaluate to: a ``Scalar`` with its dimension, a ``Vector`` (a point in
mm), or ``Unknown`` (its error is already reported), and the words used to describe them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import units as U
from ..source import Span


@dataclass(frozen=True)
class Scalar:
    value: float  # internal unit of ``dim``
    dim: tuple
    bare: bool
    span: Span


@dataclass(frozen=True)
class Vector:
    values: np.ndarray  # mm, 2 or 3 components
    span: Span


@dataclass(frozen=True)
class Unknown:
    """A value whose error was already reported: using it reports nothing more."""

    span: Span


def bare_to(value: float, dim) -> float:
    """A bare number in the default unit of ``dim``, converted to the internal unit."""
    unit = U.DEFAULT_UNIT.get(dim)
    return value * U.UNITS[unit][1] if unit else value


def show_scalar(s: Scalar) -> str:
    return f"{s.value:g}" if s.bare else U.to_display(s.value, s.dim)


def kind_phrase(kind: str) -> str:
    return {"length": "a length", "angle": "an angle", "time": "a duration", "speed": "a speed",
            "angular speed": "an angular speed", "percent": "a percentage", "count": "a plain number"}[kind]


def unit_hint(kind: str) -> str:
    return {"length": "mm, cm or m", "angle": "deg or rad", "time": "s or ms", "speed": "mm/s (or deg/s for joints)",
            "angular speed": "deg/s or rad/s", "percent": "%", "count": "a plain number"}[kind]


def value_words(v) -> str:
    """How a diagnostic names a value: "the point (150, -100)", "5 mm", "an angle of 30°"."""
    if isinstance(v, Vector):
        return "the point (" + ", ".join(f"{c:g}" for c in np.round(v.values, 1)) + ")"
    if isinstance(v, Scalar):
        return show_scalar(v)
    return "a value"
