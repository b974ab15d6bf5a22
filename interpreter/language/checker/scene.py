"""Declarations of the scene and the settings: ``cube size``, ``spot``, ``place``, ``pen holder``,
``paper``, ``plate``, ``settings`` and ``let``. The scene is fixed before the first command.
"""

from __future__ import annotations

import difflib

from .. import ast
from .. import ops as O
from .. import units as U
from .core import MAX_CUBES_PER_SPOT, Abort, Checker
from .settings import SETTINGS, ZERO_GRIP_FORCE_HELP, example_value
from .values import kind_phrase


CUBE_ROOM_MM = 4.0  # the open gripper is this much wider than the widest cube it can take (2 mm a side)


def cube_decl(ck: Checker, s):
    ck.before_scene_change(s)
    ck.declare_once(s)
    size = ck.scalar(s.size, "length", positive=True, allow_zero=False, what="the cube size")
    g = ck.robot.profile.gripper
    widest = g.opening_mm[1] - CUBE_ROOM_MM  # the open fingers go round a cube with this much room to spare
    if size > widest:
        over = "wider than the gripper opens" if size > g.opening_mm[1] else "too wide for the fingers to go round"
        ck.err("E0312", f"cubes are {over}", s.size.span,
               f"{size:g} mm; the gripper opens {g.opening_mm[1]:g} mm, and its fingers need {CUBE_ROOM_MM:g} mm "
               "of room around a cube",
               help=f"use cubes of at most {widest:g} mm, or a robot profile with a wider gripper")
        raise Abort
    model = ck.robot.profile.collision
    thinnest = 2 * model.finger_tip_mm if model is not None else 0.0
    if size < thinnest:
        ck.err("E0312", "cubes are thinner than the fingers' tips", s.size.span,
               f"{size:g} mm; the fingers' tips are {thinnest:g} mm high, and holding a cube at its middle they "
               "would reach below it, into what it stands on",
               help=f"use cubes of at least {thinnest:g} mm")
        raise Abort
    ck.cube_size = size


def spot_decl(ck: Checker, s):
    ck.before_scene_change(s)
    try:
        pos = ck.point(s.at, size=None)
    except Abort:
        ck.broken_spots.add(s.name.text)  # declared, with an error in its place: not told "no such spot" too
        raise
    spot = O.Spot(s.name.text, pos, s.name.span)
    ck.define(s.name, "spot", spot)
    ck.spots.setdefault(s.name.text, spot)
    ck.stacks.setdefault(s.name.text, [])


def place_decl(ck: Checker, s):
    ck.before_scene_change(s)
    try:
        n = 1 if s.count is None else ck.count(s.count, "the number of cubes", most=MAX_CUBES_PER_SPOT)
    except Abort:
        ck.unknown_stacks.add(s.spot.text)
        raise
    if n == 0:
        ck.warn("W0009", "places no cube", s.span, "zero cubes", help="remove it, or place 1 or more cubes")
        return
    spot = ck.spot(s.spot)
    ck.stacks[spot.name].extend([s.span] * n)
    ck.initial_counts[spot.name] = ck.initial_counts.get(spot.name, 0) + n


def pen_holder_decl(ck: Checker, s):
    ck.before_scene_change(s)
    ck.declare_once(s)
    ck.pen_holder = ck.point(s.at, size=3)
    ck.pen_holder_span = s.span


def paper_decl(ck: Checker, s):
    ck.before_scene_change(s)
    ck.declare_once(s)
    z = ck.scalar(s.z, "length")
    if z < 0:
        ck.err("E0207", "the paper is below the table", s.z.span, f"z {z:g} mm",
               help="the table is z 0: paper on the table is `paper at z 0 mm`, on a board the board's height")
        raise Abort
    ck.paper_z = z
    ck.paper_span = s.span


def plate_decl(ck: Checker, s):
    ck.before_scene_change(s)
    ck.declare_once(s)
    center = ck.point(s.center, size=3)
    radius = ck.scalar(s.radius, "length", positive=True, allow_zero=False, what="the plate's radius")
    knob = ck.scalar(s.knob_height, "length", positive=True, allow_zero=False, what="the knob's height")
    if center[2] <= 0:
        ck.err("E0207", "the plate's top is not above the table", s.center.span, f"z {center[2]:g} mm",
               help="the centre's z is the height of the plate's top: e.g. `plate center (220, 0, 30) ...`")
        raise Abort
    model = ck.robot.profile.collision
    shortest = 2 * model.finger_tip_mm if model is not None else 0.0
    if knob < shortest:
        ck.err("E0207", "the knob is lower than the fingers' tips", s.knob_height.span,
               f"{knob:g} mm; the fingers' tips are {shortest:g} mm high, and holding the knob at its middle they "
               "would reach into the plate", help=f"give the knob a height of at least {shortest:g} mm")
        raise Abort
    ck.plate = O.Plate(center, radius, knob, s.span)


def settings(ck: Checker, s):
    for item in s.items:
        try:
            _setting(ck, item)
        except Abort:
            pass


def _setting(ck: Checker, item: ast.Setting) -> None:
    spec = SETTINGS.get(item.key)
    if spec is None:
        close = difflib.get_close_matches(item.key, list(SETTINGS), n=1)
        ck.err("E0210", f"unknown setting `{item.key}`", item.key_span, "not a setting",
               help=f"did you mean `{close[0]}`?" if close else f"settings are: {', '.join(SETTINGS)}",
               replacement=close[0] if close else None)
        raise Abort
    if item.value is None:
        ck.err("E0208", f"setting `{item.key}` needs a value", item.span, "no value",
               help=f"for example `{item.key} {example_value(spec)}`")
        raise Abort
    if isinstance(item.value, ast.Word) or spec.kind == "word":
        word = item.value.text if isinstance(item.value, ast.Word) else None
        if word is None or word not in spec.choices:
            if spec.kind == "word":
                choices = " | ".join(spec.choices)
            else:
                choices = kind_phrase(spec.kind) + "".join(f" or `{c}`" for c in spec.choices)
            named = next((scope[word] for scope in reversed(ck.scopes) if word in scope), None) \
                if word is not None and spec.kind != "word" else None
            if named is not None:  # a name from `let` or a parameter: read as a word unless in parentheses
                named.used = True  # (meant as used: no "never used" beside the error)
                ck.err("E0208", f"`{item.key}` takes {choices}", item.value.span,
                       f"`{word}` is read as a word here", help=f"a setting's value that is a name goes in "
                       f"parentheses: `{item.key} ({word})`", replacement=f"({word})")
                raise Abort
            ck.err("E0208", f"`{item.key}` takes {choices}", item.value.span,
                   f"`{word}` is not one of them" if word else "not a word",
                   help=f"for example `{item.key} {spec.choices[0] if spec.kind == 'word' else example_value(spec)}`")
            raise Abort
        value = word
    elif spec.kind == "angle":  # `pitch`, `pen pitch`
        value = ck.pitch(item.value)
    else:
        value = ck.scalar(item.value, spec.kind, positive=spec.kind in ("length", "speed", "angular speed", "percent"),
                          allow_zero=item.key not in ("speed", "joint speed", "pen speed"))
        if spec.kind == "percent" and value > 100:
            ck.err("E0207", f"`{item.key}` is at most 100 %", item.value.span, f"this is {U.number_text(value)} %",
                   help="give a percentage from 0 to 100")
            raise Abort
        if item.key == "ramp" and not 0 < value <= 50:
            # a share of the time at each end: none would be an infinite acceleration, and two ends
            # of more than half each would overlap
            ck.err("E0207", "`ramp` is more than 0 % and at most 50 %", item.value.span, f"this is {U.number_text(value)} %",
                   help="the share of a trapezoid's time spent accelerating at each end: 50 % accelerates "
                        "half the time and slows down the other half")
            raise Abort
        if item.key == "pen lift" and value == 0:
            ck.err("E0207", "`pen lift` must be more than 0 mm", item.value.span, "this is 0 mm",
                   help="at 0 the pen drags across the paper from one stroke to the next: give it a few mm "
                        f"(the default is {SETTINGS['pen lift'].default:g} mm)")
            raise Abort
        if item.key == "grip force" and value == 0:
            ck.err("E0207", "`grip force` must be more than 0 %", item.value.span, "this is 0 %",
                   help=ZERO_GRIP_FORCE_HELP)
            raise Abort
    ck.settings[item.key] = value
    ck.setting_spans[item.key] = item.span
    if item.key == "ramp" and ck.settings["profile"] != "trapezoid":
        ck.warn("W0004", "setting `ramp` has no effect", item.span, "the profile is not trapezoid",
                help="set `profile trapezoid` first, or remove it")


def let(ck: Checker, s):
    value = ck.eval(s.value)
    ck.define(s.name, "let", value)
