"""Robot profiles: the built-in one loads; malformed ones are refused naming the file and key."""

import math
from importlib import resources

import pytest

from armscript.robot import ProfileError, builtin_profiles, load_profile

BUILTIN = (resources.files("armscript.robot.profiles") / "openmanipulator-x.toml").read_text()


def test_builtin_profile_has_the_openmanipulator_facts():
    p = load_profile("openmanipulator-x")
    assert "openmanipulator-x" in builtin_profiles()
    assert p.servo_ids == (11, 12, 13, 14, 15)
    assert p.baud_rate == 1_000_000 and p.model_number == 1020
    assert p.joint_limits_rad[1].tolist() == [-2.05, math.pi / 2]
    assert p.limits.max_speed_rad_s == pytest.approx(46 * 2 * math.pi / 60, rel=1e-3)
    assert p.control_period_s == 0.010
    assert len(p.digest) == 64


def test_profile_by_path_is_the_same(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text(BUILTIN)
    assert load_profile(f).digest == load_profile("openmanipulator-x").digest


def _write(tmp_path, text):
    f = tmp_path / "arm.toml"
    f.write_text(text)
    return f


@pytest.mark.parametrize("edit, key, words", [
    (lambda t: t.replace("baud_rate = 1000000\n", ""), "bus.baud_rate", "missing key"),
    (lambda t: t.replace("[-2.05, 1.5707963267948966]", "[1.5707963267948966, -2.05]"),
     "joints[1].limits_rad", "out of order"),
    (lambda t: t.replace("[-2.05, 1.5707963267948966]", "[-117.0, 90.0]"), "joints[1].limits_rad", "degrees"),
    (lambda t: t.replace("max_speed_deg_s = 276.0", 'max_speed_deg_s = "fast"'), "limits.max_speed_deg_s",
     "expected a number"),
    (lambda t: t.replace("direction = [1, 1, 1, 1]", "direction = [1, 2, 1, 1]"), "servo.direction", "1 or -1"),
    (lambda t: t.replace("servo_id = 14", "servo_id = 13"), "joints.servo_id", "repeat"),
    (lambda t: t.replace('axis = "z"', 'axis = "y"'), "joints[0].axis", "must turn about z"),
    (lambda t: t.replace("opening_mm = [0.0, 62.0]", "opening_mm = [62.0, 0.0]"), "gripper.opening_mm",
     "out of order"),
    (lambda t: t.replace("format = 1", "format = 9"), "format", "unsupported"),
    (lambda t: t.replace("backlash_deg = [0.0, 0.0, 0.0, 0.0]", "backlash_deg = [0.7, -0.1, 0.0, 0.0]"),
     "servo.backlash_deg", "0 to 5°"),
    (lambda t: t.replace("backlash_deg = [0.0, 0.0, 0.0, 0.0]", "backlash_deg = [0.7, 0.1]"),
     "servo.backlash_deg", "a list of 4 numbers"),
])
def test_malformed_profiles_name_file_and_key(tmp_path, edit, key, words):
    f = _write(tmp_path, edit(BUILTIN))
    with pytest.raises(ProfileError) as info:
        load_profile(f)
    text = info.value.render()
    assert str(f) in text and key in text and words in text


def test_unknown_name_and_bad_toml(tmp_path):
    with pytest.raises(ProfileError, match="unknown robot profile"):
        load_profile("no-such-arm")
    with pytest.raises(ProfileError, match="not valid TOML"):
        load_profile(_write(tmp_path, "format = = 1"))
    f = tmp_path / "bin.toml"
    f.write_bytes(b"\xff\xfe")
    with pytest.raises(ProfileError, match="not UTF-8"):
        load_profile(f)
    # `robot ""` and `robot "."` said "no such profile file" (the name empty, or the folder there)
    with pytest.raises(ProfileError, match="the robot's name is empty"):
        load_profile("")
    with pytest.raises(ProfileError, match="is a folder, not a profile file"):
        load_profile(tmp_path)


def test_calibration_offset_and_direction_move_the_ticks(tmp_path):
    from armscript.robot import Robot

    text = BUILTIN.replace("offset_deg = [0.0, 0.0, 0.0, 0.0]", "offset_deg = [0.0, 10.0, 0.0, 0.0]")
    text = text.replace("direction = [1, 1, 1, 1]", "direction = [1, 1, -1, 1]")
    robot = Robot(load_profile(_write(tmp_path, text)))
    ticks = robot.joints_to_ticks([[0.0, 0.0, 0.1, 0.0]])
    assert ticks[0].tolist() == [2048, 2048 + round(10 / 360 * 4096), 2048 - round(0.1 * 4096 / (2 * math.pi)), 2048]
    back = robot.ticks_to_joints(ticks)
    assert abs(back[0, 2] - 0.1) < math.pi / 4096


def test_a_shared_robot_is_reused_until_its_file_changes(tmp_path):
    """The language server checks program after program with one Robot per profile (the planner's
    caches live on it), but never with a stale one: a rewrite of the same size is seen."""
    from importlib import resources

    from armscript.robot import load_robot_shared

    text = (resources.files("armscript.robot.profiles") / "openmanipulator-x.toml").read_text()
    path = tmp_path / "arm.toml"
    path.write_text(text)
    first = load_robot_shared(str(path))
    assert load_robot_shared(str(path)) is first
    path.write_text(text.replace("base_play_gain = 0.03", "base_play_gain = 0.05"))  # same size, same second
    second = load_robot_shared(str(path))
    assert second is not first and second.profile.base_play_gain == 0.05
    assert load_robot_shared("openmanipulator-x") is load_robot_shared("openmanipulator-x")


def test_the_play_is_optional_and_in_radians_inside(tmp_path):
    assert load_profile("openmanipulator-x").servo.backlash_rad == (0.0, 0.0, 0.0, 0.0)
    without = load_profile(_write(tmp_path, BUILTIN.replace("backlash_deg = [0.0, 0.0, 0.0, 0.0]\n", "")))
    assert without.servo.backlash_rad == (0.0, 0.0, 0.0, 0.0)
    with_play = load_profile(_write(tmp_path, BUILTIN.replace("backlash_deg = [0.0, 0.0, 0.0, 0.0]",
                                                              "backlash_deg = [0.7, 0.25, 0.25, 0.25]")))
    assert with_play.servo.backlash_rad == pytest.approx(tuple(math.radians(v) for v in (0.7, 0.25, 0.25, 0.25)))
