"""Calibration: the servo offsets measured at the reference pose, checked, and written into a copy
of a profile (``arm calibrate``). The packaged profiles are never edited.

The reference pose is the profile's zero pose: every joint at 0 rad (for the OpenManipulator-X:
the arm pointing straight forward, the upper arm upright, the forearm and the gripper level). At
that pose ``tick = zero_tick + direction * offset * ticks_per_rev / 2pi`` (``ServoMapping``), so
the offset is what the servo reads there, less ``zero_tick``, in the joint's own direction.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np

from .errors import UsageError
from .profile import RobotProfile, parse_profile

#: An offset beyond this is not a mounting tolerance: the arm was not in the reference pose, or a
#: servo is mounted a spline tooth or more off, or the IDs are swapped.
MAX_OFFSET_DEG = 20.0


def offsets_deg(profile: RobotProfile, ticks, directions) -> np.ndarray:
    """The offsets (4,) deg that make joint ticks (4,) read at the reference pose mean 0 rad,
    with the joints' ``directions`` (4,) of +-1."""
    s = profile.servo
    t = np.asarray(ticks, dtype=float)
    return (t - s.zero_tick) / np.asarray(directions, dtype=float) * 360.0 / s.ticks_per_rev


def offset_problems(profile: RobotProfile, offsets) -> list[str]:
    """A sentence per joint whose offset is beyond ``MAX_OFFSET_DEG``."""
    out = []
    for joint, off in zip(profile.joints, offsets):
        if not abs(off) <= MAX_OFFSET_DEG:
            out.append(f"the {joint.name} (servo {joint.servo_id}) reads {off:+.1f}° from the profile's zero "
                       f"(more than {MAX_OFFSET_DEG:g}°)")
    return out


def with_calibration(profile: RobotProfile, offsets, directions) -> RobotProfile:
    """``profile`` with the offsets (4,) deg and directions (4,) (in memory, for the checks)."""
    servo = dataclasses.replace(profile.servo, offset_rad=tuple(math.radians(float(v)) for v in offsets),
                                direction=tuple(int(d) for d in directions))
    return dataclasses.replace(profile, servo=servo)


def _replace_in_servo_table(text: str, key: str, value: str, source: str) -> str:
    section = re.search(r"(?ms)^\[servo\][^\n]*\n(.*?)(?=^\[|\Z)", text)
    if section is None:
        raise UsageError(f"{source}: no [servo] table to write the calibration into")
    body = section.group(1)
    pattern = re.compile(rf"(?m)^(\s*{key}\s*=\s*)\[[^\]\n]*\]")
    if len(pattern.findall(body)) != 1:
        raise UsageError(f"{source}: [servo] {key} is not one line `{key} = [...]`",
                         help="write it on one line, then calibrate again")
    body = pattern.sub(lambda m: m.group(1) + value, body)
    return text[:section.start(1)] + body + text[section.end(1):]


def calibrated_text(data: bytes, source: str, name: str, offsets, directions, note: str) -> str:
    """The profile ``data`` (bytes of its TOML) with ``name``, the offsets (deg) and directions
    written in (comments and layout kept) and ``note`` as a comment at the top. The result is
    parsed back, and must say what was measured."""
    text = data.decode("utf-8")
    offs = ", ".join(f"{float(v):.3f}" for v in offsets)
    dirs = ", ".join(str(int(d)) for d in directions)
    text = _replace_in_servo_table(text, "offset_deg", f"[{offs}]", source)
    text = _replace_in_servo_table(text, "direction", f"[{dirs}]", source)
    first_table = re.search(r"(?m)^\[", text)
    head, rest = (text[:first_table.start()], text[first_table.start():]) if first_table else (text, "")
    named = re.compile(r'(?m)^name\s*=\s*"[^"\n]*"')
    if len(named.findall(head)) != 1:
        raise UsageError(f"{source}: no single top-level `name = \"...\"` line to rename")
    text = named.sub(lambda m: f'name = "{name}"', head) + rest
    text = f"# {note}\n" + text
    back = parse_profile(text.encode("utf-8"), name)
    if not (np.allclose(np.degrees(back.servo.offset_rad), np.round(np.asarray(offsets, dtype=float), 3))
            and tuple(back.servo.direction) == tuple(int(d) for d in directions)):
        raise UsageError(f"{source}: the calibrated copy does not read back as written")
    return text
