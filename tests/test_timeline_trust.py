"""Nothing forged: a timeline cannot widen the limits, pick its own profile, or fail once the arm
moves. Every field of a timeline is tampered with in turn; each tampered file is refused by
`load`/`validate` (what `arm run` does before the first goal) with a message, never a traceback."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from armscript.interpreter.cli import main
from armscript.interpreter.planning import timeline as tl
from armscript.robot import load_robot
from armscript.robot.errors import ArmError

ROOT = Path(__file__).parent.parent
ROBOT = load_robot()
SHORT = 'robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 60)\ngrip close\nhome\n'


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    d = tmp_path_factory.mktemp("tl")
    prog = d / "short.arm"
    prog.write_text(SHORT)
    out = {}
    for ext in ("npz", "json", "csv"):
        assert main(["compile", str(prog), "-o", str(d / f"short.{ext}")]) == 0
        out[ext] = d / f"short.{ext}"
    return out


def arm_run(*args):
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "run", *map(str, args)],
                          capture_output=True, text=True, timeout=120)
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr, proc.stderr
    return proc


@pytest.mark.parametrize("ext", ["npz", "json", "csv"])
def test_every_format_round_trips_through_arm_run(compiled, ext):
    original = tl.load(str(compiled["npz"]))
    again = tl.load(str(compiled[ext]))
    assert again.digest == original.digest == again.compute_digest()
    assert np.array_equal(again.ticks, original.ticks) and np.array_equal(again.t_s, original.t_s)
    proc = arm_run(compiled[ext], "--quiet", "--emulator-speed", "4")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("done:")
    # the run's time is the wall clock's: against the plan's, say what the emulator's 4x makes of it
    planned = original.duration_s
    assert f"{planned:.1f} s planned; {planned / 4:.1f} s at the emulator's 4×)" in proc.stdout, proc.stdout


def tampered(compiled, tmp_path, change, name="t.json"):
    doc = json.loads(compiled["json"].read_text())
    change(doc)
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def refused(path, robot=ROBOT):
    with pytest.raises(ArmError) as info:
        tl.validate(tl.load(str(path)), robot, str(path))
    return info.value.message


def resign(doc):
    """Make the digest match the tampered content, as a forger who read the format would."""
    meta = {k: v for k, v in doc["meta"].items() if k != "digest"}
    t = tl.Timeline(np.array(doc["t_s"], dtype=float), np.array(doc["ticks"]), np.array(doc["goal_current"]),
                    np.array(doc["segment"]), doc["segments"], meta)
    doc["meta"]["digest"] = t.digest


@pytest.mark.parametrize("value", [None, "", 0, False, "abc", "0" * 63 + "g"])
def test_a_timeline_without_a_valid_digest_is_refused(compiled, tmp_path, value):
    def change(doc):
        doc["ticks"][5][1] += 3
        if value is None:
            del doc["meta"]["digest"]
        else:
            doc["meta"]["digest"] = value

    assert "no valid digest" in refused(tampered(compiled, tmp_path, change))


def test_a_timeline_cannot_choose_a_profile_with_wider_limits(compiled, tmp_path):
    # a sibling profile with the shoulder's limits widened, named by the timeline itself
    from importlib import resources

    evil = tmp_path / "evil.toml"
    evil.write_text((resources.files("armscript.robot.profiles") / "openmanipulator-x.toml").read_text())

    def change(doc):
        doc["meta"]["robot"] = str(evil)
        doc["ticks"][3][1] = 423
        resign(doc)

    path = tampered(compiled, tmp_path, change)
    message = refused(path)
    assert "compiled for robot profile" in message and "evil.toml" in message
    # however long the path the file names, the message keeps its file name (and stays short)
    deep = tmp_path / ("d" * 120) / "evil.toml"

    def change_deep(doc):
        doc["meta"]["robot"] = str(deep)
        resign(doc)

    message = refused(tampered(compiled, tmp_path, change_deep))
    assert "evil.toml'" in message and str(deep) not in message and "…" in message
    proc = arm_run(path, "--quiet")
    assert proc.returncode == 1 and "evil.toml" in proc.stderr


FIELD_TAMPERS = {
    "t_s NaN": lambda d: d["t_s"].__setitem__(4, float("nan")),
    "t_s not increasing": lambda d: d["t_s"].__setitem__(4, d["t_s"][3]),
    "t_s off the period": lambda d: d["t_s"].__setitem__(4, d["t_s"][4] + 0.004),
    "t_s not from 0": lambda d: d.__setitem__("t_s", [v + 1 for v in d["t_s"]]),
    "t_s skips periods in a motion": lambda d: d.__setitem__("t_s", d["t_s"][:6] + [v + 0.5 for v in d["t_s"][6:]]),
    "ticks beyond a limit": lambda d: d["ticks"][7].__setitem__(1, 423),
    "ticks a jump": lambda d: d["ticks"][7].__setitem__(0, d["ticks"][7][0] + 300),
    "gripper beyond its stroke": lambda d: d["ticks"][7].__setitem__(4, 0),
    "goal current too high": lambda d: d["goal_current"].__setitem__(7, 30000),
    "segment index too large": lambda d: d["segment"].__setitem__(-1, 99),
    "segment index below -1": lambda d: d["segment"].__setitem__(3, -7),
    "segments out of order": lambda d: d["segment"].__setitem__(1, d["segment"][-1]),
    "segment without a line": lambda d: d["segments"][0].pop("line"),
    "segment line a string": lambda d: d["segments"][0].__setitem__("line", "3"),
    "segment settle not a bool": lambda d: d["segments"][0].__setitem__("settle", "yes"),
    "expect_object_mm negative": lambda d: d["segments"][-2].__setitem__("expect_object_mm", -4),
    "expect_object_mm text": lambda d: d["segments"][-2].__setitem__("expect_object_mm", "wide"),
    "calls not a list": lambda d: d["segments"][0].__setitem__("calls", "x.arm:1"),
    "control period": lambda d: d["meta"].__setitem__("control_period_s", 0.001),
    "format version": lambda d: d["meta"].__setitem__("format", 99),
    "profile digest": lambda d: d["meta"].__setitem__("profile_digest", "0" * 64),
    "robot name": lambda d: d["meta"].__setitem__("robot", "another-arm"),
    "rows of unequal length": lambda d: d["goal_current"].pop(),
}


@pytest.mark.parametrize("name", sorted(FIELD_TAMPERS))
def test_every_field_is_validated_before_anything_moves(compiled, tmp_path, name):
    def change(doc):
        FIELD_TAMPERS[name](doc)
        resign(doc)  # even with a matching digest

    assert refused(tampered(compiled, tmp_path, change))


@pytest.mark.parametrize("name, text", [
    ("meta a list", '{"meta": [], "segments": [], "t_s": [0], "ticks": [[0,0,0,0,0]], "goal_current": [0], '
                    '"segment": [-1]}'),
    ("meta null", '{"meta": null, "segments": [], "t_s": [0], "ticks": [[0,0,0,0,0]], "goal_current": [0], '
                  '"segment": [-1]}'),
    ("a list", "[1, 2, 3]"),
    ("deep nesting", "[" * 100_000 + "]" * 100_000),
    ("a huge tick", '{"meta": {"digest": "' + "0" * 64 + '"}, "segments": [], "t_s": [0], '
                    '"ticks": [[1000000000000000000000000000000,0,0,0,0]], "goal_current": [0], "segment": [-1]}'),
    ("ticks of text", '{"meta": {"digest": "' + "0" * 64 + '"}, "segments": [], "t_s": [0], '
                      '"ticks": [["a",0,0,0,0]], "goal_current": [0], "segment": [-1]}'),
    ("not json", "{"),
])
def test_damaged_json_timelines_are_errors_not_crashes(tmp_path, name, text):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(ArmError):
        tl.validate(tl.load(str(path)), ROBOT)
    proc = arm_run(path, "--quiet")
    assert proc.returncode == 1


@pytest.mark.parametrize("name, write, told", [
    ("not a zip", lambda p: p.write_bytes(b"garbage, or a pickle: never unpickled"), "it is not a zip archive"),
    ("arrays missing", lambda p: np.savez(p, t_s=np.zeros(3)), "it has no ticks, goal_current, segment, "
                                                               "segments_json, meta_json arrays"),
])
def test_a_damaged_npz_timeline_says_what_is_wrong_with_it(tmp_path, name, write, told):
    """numpy takes a file that is not a zip for a pickle and says "if you trust the file you can
    load it unsafely": the error says what is wrong instead, and to compile again."""
    path = tmp_path / "bad.npz"
    write(path)
    proc = arm_run(path, "--quiet")
    assert proc.returncode == 1 and f"bad.npz: not a readable timeline (ValueError: {told}" in proc.stderr
    assert "pickle" not in proc.stderr and "Traceback" not in proc.stderr and "arm compile" in proc.stderr


def test_what_is_not_a_regular_file_is_refused_unread(tmp_path):
    fifo = tmp_path / "t.npz"
    os.mkfifo(fifo)
    proc = arm_run(fifo)  # a FIFO nobody writes to would hang a reader
    assert proc.returncode == 2 and "not a regular file" in proc.stderr
    zero = tmp_path / "zero.npz"
    zero.symlink_to("/dev/zero")  # endless bytes
    proc = arm_run(zero)
    assert proc.returncode == 2 and "not a regular file" in proc.stderr


def test_a_csv_timeline_is_still_a_plain_table_after_its_comment_lines(compiled):
    lines = compiled["csv"].read_text().splitlines()
    assert lines[0] == f"{tl.CSV_MAGIC} {tl.FORMAT_VERSION}" and lines[1].startswith("# meta {")
    assert lines[3] == ",".join(tl.CSV_HEADER)
    t = [float(r.split(",")[0]) for r in lines[4:]]
    assert np.allclose(np.diff(t), 0.01) and math.isclose(t[0], 0.0)


def test_robot_option_is_honoured_or_refused(compiled, tmp_path):
    prog = tmp_path / "p.arm"
    prog.write_text(SHORT)
    proc = arm_run(prog, "--robot", "no-such-arm", "--quiet")
    assert proc.returncode == 2 and "no-such-arm" in proc.stderr
    proc = arm_run(compiled["npz"], "--robot", "openmanipulator-x", "--quiet", "--emulator-speed", "4")
    assert proc.returncode == 0, proc.stderr
    # a profile with another calibration: the timeline compiled for the stock one is refused ...
    from importlib import resources

    text = (resources.files("armscript.robot.profiles") / "openmanipulator-x.toml").read_text()
    other = tmp_path / "my-arm.toml"
    other.write_text(text.replace("openmanipulator-x", "my-arm", 1))
    proc = arm_run(compiled["npz"], "--robot", other, "--quiet")
    assert proc.returncode == 1 and "compiled for robot profile" in proc.stderr
    # ... and the program itself runs with it (--robot replaces its `robot` line)
    proc = arm_run(prog, "--robot", other, "--quiet", "--emulator-speed", "4")
    assert proc.returncode == 0, proc.stderr
