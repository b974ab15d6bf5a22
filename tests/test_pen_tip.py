"""A pen whose tip is beyond the tool point (the profile's ``[drawing] pen_tip_mm``): a drawing's
points are the tip's, at every pen pitch, and what the dry run says of them too."""

import math
import re

import numpy as np
import pytest

from armscript.interpreter.language.checker import check
from armscript.interpreter.language.parser import parse
from armscript.interpreter.planning.dryrun import dry_run
from armscript.robot.profile import load_profile, read_profile_bytes

PAPER_Z_MM = 15.0
DRAWING = '''robot "{profile}"
pen holder at (60, -160, 45)
paper at z 15 mm
settings {{
  speed 30 mm/s
  pen pitch {pitch}
}}
pick pen
draw on paper {{
  line (170, -40) -> (230, -40)
  arc center (200, 0) radius 25 from 0 deg to 360 deg
}}
return pen
'''


def _profile(tmp_path, tip_mm: float) -> str:
    """The built-in profile with a pen tip and no base-play compensation (arcs stay round)."""
    text = read_profile_bytes("openmanipulator-x")[0].decode()
    text = re.sub(r"base_play_gain = [0-9.]+", f"base_play_gain = 0.0\npen_tip_mm = {tip_mm}", text)
    path = tmp_path / f"pen{tip_mm:g}.toml"
    path.write_text(text)
    return str(path)


def _dry(src: str, where):
    checked = check(parse(src, str(where / "d.arm")).program)
    assert checked.ok, [d.message for d in checked.diagnostics]
    return checked.program, dry_run(checked.program)


def _pen_tips(robot, q, tip_mm):
    """Where the pen's tip is, by the forward kinematics' own frames (not the planner's
    conversion): the tool frame's origin plus ``tip_mm`` along its x axis."""
    frames = robot.frames(q)
    return frames[:, 4, :3, 3] + tip_mm * frames[:, 4, :3, 0]


@pytest.mark.parametrize("tip_mm", [0.0, 25.0, 40.0])
@pytest.mark.parametrize("pitch", ["-80 deg", "-60 deg", "-45 deg"])
def test_the_pen_tip_draws_the_drawing_at_every_pen_pitch(tmp_path, tip_mm, pitch):
    program, dry = _dry(DRAWING.format(profile=_profile(tmp_path, tip_mm), pitch=pitch), tmp_path)
    assert dry.ok, [d.message for d in dry.diagnostics]
    s = dry.samples
    labels = np.array([dry.plan.segments[i].label for i in s.segment])
    tips = _pen_tips(program.robot, s.q, tip_mm)
    line = tips[labels == "line"]
    arc = tips[labels == "arc"]
    assert len(line) > 50 and len(arc) > 50
    assert np.abs(line[:, 1] + 40).max() < 0.01 and np.abs(line[:, 2] - PAPER_Z_MM).max() < 0.01
    assert line[:, 0].min() > 170 - 0.01 and line[:, 0].max() < 230 + 0.01 and np.ptp(line[:, 0]) > 59.9
    radius = np.hypot(arc[:, 0] - 200, arc[:, 1])
    assert np.abs(radius - 25).max() < 0.01 and np.abs(arc[:, 2] - PAPER_Z_MM).max() < 0.01
    from armscript.interpreter.planning.dryrun import explain

    said = next(line for line in explain(program) if "mm of ink" in line)
    assert (f"the pen's tip {tip_mm:g} mm beyond the tool point" in said) == bool(tip_mm), said
    if tip_mm:  # and the tool point itself is not on the paper: the tip is
        tool = program.robot.fk(s.q[labels == "line"])[0]
        assert np.abs(tool[:, 2] - PAPER_Z_MM).min() > 0.5 * tip_mm * np.sin(np.radians(45)) - 1e-6


def test_the_timeline_rounds_the_tool_point_the_pen_tip_needs(tmp_path):
    # the samples' targets are the tool point's (what the rounding and the runtime's deviation
    # measure by the servos' own forward kinematics), not the tip's
    program, dry = _dry(DRAWING.format(profile=_profile(tmp_path, 25.0), pitch="-60 deg"), tmp_path)
    s = dry.samples
    tool = program.robot.fk(s.q)[0]
    ok = np.isfinite(s.target_mm).all(axis=1)
    assert np.abs(tool[ok] - s.target_mm[ok]).max() < 1e-6


def test_a_drawing_out_of_reach_for_the_tip_is_told_the_pen_pitch_that_reaches_it(tmp_path):
    # with the tip 25 mm below the tool point, straight down does not reach the drawing's far
    # side; the pen pitch the help names does, for the tip (followed, the program checks)
    src = DRAWING.format(profile=_profile(tmp_path, 25.0), pitch="-90 deg")
    _, dry = _dry(src, tmp_path)
    helps = [d.help for d in dry.diagnostics if d.code == "E0401"]
    assert helps, [d.message for d in dry.diagnostics]
    pitch = re.search(r"set `pen pitch`.* to (-?\d+)°: it reaches every point of the drawing", helps[0]).group(1)
    _, cured = _dry(src.replace("pen pitch -90 deg", f"pen pitch {pitch} deg"), tmp_path)
    assert cured.ok, [d.message for d in cured.diagnostics]


def test_the_profile_takes_a_pen_tip_of_0_to_200_mm(tmp_path):
    from armscript.robot.profile import ProfileError

    assert load_profile(_profile(tmp_path, 25.0)).pen_tip_mm == 25.0
    assert load_profile("openmanipulator-x").pen_tip_mm == 0.0  # the key is optional
    for bad in (-1.0, 250.0):
        with pytest.raises(ProfileError, match="drawing.pen_tip_mm"):
            load_profile(_profile(tmp_path, bad))


def test_the_reach_map_of_a_drawing_is_of_the_pen_tip(tmp_path, capsys):
    # the map at the paper is of where the pen's tip reaches, with the drawing's points where the
    # tip draws them: on the paper (the tool point is 22 mm above it at -60°)
    from armscript.interpreter.cli.app import main

    out = tmp_path / "r.png"
    told = {}
    for tip in (0.0, 25.0):
        prog = tmp_path / f"d{tip:g}.arm"
        prog.write_text(DRAWING.format(profile=_profile(tmp_path, tip), pitch="-60 deg"))
        assert main(["reach", str(prog), "-o", str(out)]) == 0
        told[tip] = capsys.readouterr().out
    points = {tip: int(re.search(r"([\d,]+) program points at that height", text).group(1).replace(",", ""))
              for tip, text in told.items()}
    assert points[25.0] >= points[0.0] > 100  # the strokes, the pen's ups and downs near the paper
    share = {tip: int(re.search(r"(\d+)% of the 800 x 800 mm square", text).group(1)) for tip, text in told.items()}
    assert share[25.0] != share[0.0]  # the tip reaches another part of the plane than the tool point


def test_hover_on_a_paper_point_tells_the_pitches_that_reach_it_with_the_tip(tmp_path):
    from armscript.interpreter.editor import features as F
    from armscript.interpreter.editor.analysis import analyze

    hovers = {}
    for tip in (0.0, 40.0):
        text = DRAWING.format(profile=_profile(tmp_path, tip), pitch="-60 deg")
        an = analyze(text, str(tmp_path / f"h{tip:g}.arm"))
        hover = F.hover_at(an, text.index("(230, -40)"))
        hovers[tip] = hover.markdown
        assert "(on the paper)" in hovers[tip]
    assert hovers[0.0] != hovers[40.0]  # the pitches that reach the tip's point, not the tool point's


def test_the_views_draw_the_ink_where_the_tip_draws_it(tmp_path):
    # the pictures' pen-down samples (the ink) are where the tip is on the paper, not where the
    # tool point is (25 mm back along the pen, off the paper at -60°)
    from armscript.interpreter.views.plotting import pen_down_mask
    from armscript.interpreter.views.web import page_data

    program, dry = _dry(DRAWING.format(profile=_profile(tmp_path, 25.0), pitch="-60 deg"), tmp_path)
    labels = np.array([g.label for g in dry.plan.segments] + ["start"])[dry.samples.segment]
    down = pen_down_mask(program, dry)
    assert down.sum() >= 0.9 * np.isin(labels, ["line", "arc"]).sum() > 100
    ink = page_data(program, dry, "d")["paths"]["pen"]  # the web view's path of the pen on the paper
    z = np.array([v for v in ink["z"] if v is not None])
    assert len(z) > 100 and np.abs(z - PAPER_Z_MM).max() < 0.01


def test_the_web_view_draws_the_held_pen_from_its_grip_to_its_return(tmp_path):
    """`arm view` shows the pen beyond the fingers as the collision check has it: one more part,
    from the tool point to 5 mm short of the tip (its rounded end on the tip), in the frames
    between the grip of `pick pen` and the release of `return pen`, and nowhere else."""
    from armscript.interpreter.views.web import page_data

    tip = 25.0
    program, dry = _dry(DRAWING.format(profile=_profile(tmp_path, tip), pitch="-60 deg"), tmp_path)
    data = page_data(program, dry, "d")
    names = [link["name"] for link in data["links"]]
    assert names[-1] == "held pen" and data["links"][-1]["radius_mm"] == 5.0
    frames, n = data["frames"], len(names)
    a = np.array([np.nan if v is None else v for v in frames["a"]], dtype=float).reshape(-1, n, 3)[:, -1]
    b = np.array([np.nan if v is None else v for v in frames["b"]], dtype=float).reshape(-1, n, 3)[:, -1]
    held = np.array([dry.plan.segments[dry.samples.segment[r]].pen_mm > 0 if dry.samples.segment[r] >= 0 else False
                     for r in frames["row"]])
    assert held.any() and (~held).any()
    assert np.isnan(a[~held]).all() and not np.isnan(a[held]).any()
    q = np.nan_to_num(dry.samples.q[np.array(frames["row"])[held]])
    tips = _pen_tips(program.robot, q, tip)
    assert np.allclose(a[held], program.robot.frames(q)[:, 4, :3, 3], atol=0.06)  # from the tool point
    assert np.allclose(np.linalg.norm(tips - b[held], axis=1), 5.0, atol=0.1)  # to a radius short of the tip


# -- the pen that sticks out is a solid: it keeps the margin from the scene and the table ------------


HELD = '''robot "{profile}"
cube size 25 mm
spot A at (200, 60)
place 2 cubes at A
pen holder at (60, -160, 45)
paper at z 15 mm
{before}
move to (200, 60, {z})
{after}
'''


def _errors(src, where):
    _, dry = _dry(src, where)
    return [d for d in dry.diagnostics if d.is_error]


def test_the_held_pen_beyond_the_fingers_keeps_clear_of_a_stack_and_only_while_it_is_held(tmp_path):
    # the fingers 20 mm over the stack, the pen's 25 mm below them: into it (no part of the arm is)
    profile = _profile(tmp_path, 25.0)
    held = HELD.format(profile=profile, before="pick pen", z=70, after="return pen")
    found = _errors(held, tmp_path)
    assert [(d.code, d.span.line) for d in found] == [("E0408", 8)]
    assert found[0].label.startswith("the pen passes") and "the stack at A" in found[0].label
    # higher by what it says, or without the pen, or with a pen whose tip is at the tool point: clear
    deep = float(re.search(r"passes ([\d.]+) mm", found[0].label).group(1))
    assert _errors(HELD.format(profile=profile, before="pick pen", z=70 + math.ceil(deep + 5) + 1, after="return pen"),
                   tmp_path) == []
    assert _errors(HELD.format(profile=profile, before="pick pen\nreturn pen", z=70, after=""), tmp_path) == []
    assert _errors(HELD.format(profile=_profile(tmp_path, 0.0), before="pick pen", z=70, after="return pen"),
                   tmp_path) == []


def test_the_held_pens_tip_is_kept_above_the_table_and_the_help_raises_the_target_enough(tmp_path):
    profile = _profile(tmp_path, 25.0)
    found = _errors(HELD.format(profile=profile, before="pick pen", z=20, after="return pen").replace(
        "spot A at (200, 60)\nplace 2 cubes at A\n", ""), tmp_path)
    assert [(d.code, d.span.line) for d in found] == [("E0404", 6)]
    assert "the pen's tip at z -5.0 mm" in found[0].label
    more = int(re.search(r"raise the target (\d+) mm or more", found[0].help).group(1))
    assert _errors(HELD.format(profile=profile, before="pick pen", z=20 + more, after="return pen").replace(
        "spot A at (200, 60)\nplace 2 cubes at A\n", ""), tmp_path) == []


@pytest.mark.parametrize("tip_mm", [25.0, 60.0])
def test_the_pen_comes_out_of_its_holder_tip_and_all(tmp_path, tip_mm):
    # taken out by 40 mm, a pen 60 mm beyond the fingers would still stand 20 mm in its holder
    from armscript.interpreter.planning import collisions

    src = HELD.format(profile=_profile(tmp_path, tip_mm), before="pick pen", z=80, after="return pen")
    src = src.replace("place 2 cubes at A\n", "").replace("(60, -160, 45)", f"(60, -160, {tip_mm + 20:g})")
    program, dry = _dry(src, tmp_path)
    assert dry.ok, [d.message for d in dry.diagnostics]
    s = dry.samples
    holder_top = program.scene.pen_holder_mm[2] - collisions.HOLDER_BELOW_GRIP_MM
    for label in ("lift the pen out", "above the holder"):
        rows = np.flatnonzero([dry.plan.segments[i].label == label if i >= 0 else False for i in s.segment])
        tip = _pen_tips(program.robot, s.q[rows[-1:]], tip_mm)[0]
        assert tip[2] > holder_top + 5.0, (label, tip)


def test_a_holder_lower_than_the_pen_sticks_out_is_a_scene_that_cannot_exist(tmp_path):
    src = HELD.format(profile=_profile(tmp_path, 60.0), before="pick pen", z=80, after="return pen")
    found = _errors(src, tmp_path)
    assert [(d.code, d.span.line) for d in found] == [("E0313", 5)]  # once, at the holder: not at every use
    z = int(re.search(r"to z (\d+) mm or more", found[0].help).group(1))
    assert not any(d.code == "E0313" for d in _errors(src.replace("(60, -160, 45)", f"(60, -160, {z})"), tmp_path))


def test_a_drawing_that_folds_the_arm_onto_itself_is_told_the_pen_pitch_that_does_not(tmp_path):
    # a pen 40 mm beyond the fingers at a pen pitch of -30 deg: the near corner folds the gripper onto the upper arm
    src = DRAWING.format(profile=_profile(tmp_path, 40.0), pitch="-30 deg").replace(
        "line (170, -40) -> (230, -40)", "line (170, -40) -> (230, -40) -> (230, 40)")
    found = _errors(src, tmp_path)
    assert [d.code for d in found] == ["E0409"]
    pitch = re.search(r"`pen pitch` \(in `settings`\) to (-?\d+)°", found[0].help).group(1)
    assert _errors(src.replace("pen pitch -30 deg", f"pen pitch {pitch} deg"), tmp_path) == []


def test_between_strokes_the_pens_tip_keeps_the_margin_and_the_help_names_the_lift_that_does(tmp_path):
    src = (f'robot "{_profile(tmp_path, 40.0)}"\npen holder at (60, -160, 60)\npaper at z 0 mm\n'
           'settings {\n  pen pitch -45 deg\n  pen lift 6 mm\n}\npick pen\ndraw on paper {\n'
           '  line (205, -36) -> (215, 3)\n  line (166, -37) -> (181, 25)\n}\nreturn pen\n')

    def paper_hits(text):
        return [d for d in _errors(text, tmp_path) if d.code == "E0408" and "the paper" in d.message]

    found = paper_hits(src)
    assert found and found[0].label.startswith("the pen ")  # its rounded end, 6 mm over the paper
    lift = max(int(re.search(r"`pen lift` \((\d+) mm or more\)", d.help).group(1)) for d in found)
    assert paper_hits(src.replace("pen lift 6 mm", f"pen lift {lift} mm")) == []
    assert paper_hits(src.replace("pen lift 6 mm", f"pen lift {lift - 1} mm"))
