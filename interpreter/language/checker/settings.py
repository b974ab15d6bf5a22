"""The settings a program may give (``settings { ... }``): each one's kind, default and choices.

Defaults are in internal units (mm, rad, s, percent); ``kind`` names the dimension a value must
have (``KIND_DIMS``), or ``word`` for a choice among ``choices``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import ops as O
from .. import units as U


@dataclass(frozen=True)
class SettingSpec:
    kind: str  # a units dimension name, or "word"
    default: object
    choices: tuple = ()
    help: str = ""


SETTINGS: dict[str, SettingSpec] = {
    "clearance": SettingSpec("length", 30.0, help="travel height above the tallest stack"),
    "speed": SettingSpec("speed", 50.0, help="tool speed of Cartesian motions and drawing"),
    "joint speed": SettingSpec("angular speed", math.radians(90), help="joint speed of joint-space moves"),
    "profile": SettingSpec("word", "quintic", O.PROFILES, help="velocity profile"),
    "ramp": SettingSpec("percent", 25.0, help="share of a trapezoid's time spent accelerating"),
    "pitch": SettingSpec("angle", math.radians(-90), ("auto",), help="gripper pitch; auto picks a reachable one"),
    "elbow": SettingSpec("word", "up", ("up", "down")),
    "pen lift": SettingSpec("length", 15.0, help="how high the pen rises between strokes"),
    "pen pitch": SettingSpec("angle", math.radians(-60), help="gripper pitch while drawing"),
    "pen speed": SettingSpec("speed", 10.0, help="speed of the pen-down ramp"),
    "blend": SettingSpec("length", None, help="how far from each corner of a line the tool starts to round it "
                         "(default: 2 mm for pen strokes, 0 for other lines; 0 stops at every corner)"),
    "grip force": SettingSpec("percent", 40.0, help="gripper force, percent of the maximum current"),
    "collision margin": SettingSpec("length", None, help="how far every part of the arm stays from every object "
                                    "(default: the robot profile's, 5 mm)"),
}

#: why a grip force of 0 % is refused, in the settings and on a `grip ... force`
ZERO_GRIP_FORCE_HELP = "the gripper closes by its current: at 0 % it does not move and holds nothing"

KIND_DIMS = {"length": U.LENGTH, "angle": U.ANGLE, "time": U.TIME, "speed": U.SPEED,
              "angular speed": U.ANGULAR_SPEED, "percent": U.PERCENT}


def example_value(spec: SettingSpec) -> str:
    return {"length": "30 mm", "angle": "-90 deg", "time": "1 s", "speed": "50 mm/s", "angular speed": "60 deg/s",
            "percent": "40 %", "word": spec.choices[0] if spec.choices else "?"}[spec.kind]
