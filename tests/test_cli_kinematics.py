"""`arm fk` / `arm ik` as a user runs them: output, JSON, exit codes, CSV batches."""

import csv
import json
import math
import subprocess
import sys

import pytest


from armscript.interpreter.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_fk_json_zero_pose(capsys):
    code, out, _ = run(capsys, "fk", "2048", "2048", "2048", "2048", "--json")
    data = json.loads(out)
    assert code == 0
    assert (data["x"], data["y"], data["z"], data["pitch_deg"]) == (274.0, 0.0, 204.5, 0.0)
    assert set(data["frames"]) == {"base", "shoulder", "elbow", "wrist", "tool"}
    assert data["frames"]["shoulder"]["position_mm"] == [0.0, 0.0, 76.5]


def test_fk_refuses_out_of_range(capsys):
    code, _, err = run(capsys, "fk", "2048", "2048", "5000", "2048")
    assert code == 1 and "joint 3" in err and "0..4095" in err
    code, _, err = run(capsys, "fk", "0", "0", "2", "0", "--rad")
    assert code == 1 and "outside its limits" in err


def test_fk_takes_degrees_with_deg_and_says_so_when_degrees_were_read_as_ticks(capsys):
    code, out, _ = run(capsys, "fk", "--deg", "0", "0", "0", "0", "--json")
    assert code == 0 and json.loads(out)["ticks"] == [2048] * 4  # the zero pose
    code, out, _ = run(capsys, "fk", "--deg", "10", "-20", "30", "40", "--json")
    from_deg = json.loads(out)
    code, out, _ = run(capsys, "fk", "--rad", *(str(math.radians(v)) for v in (10, -20, 30, 40)), "--json")
    assert (from_deg["x"], from_deg["z"], from_deg["pitch_deg"]) == pytest.approx(
        (json.loads(out)["x"], json.loads(out)["z"], json.loads(out)["pitch_deg"]))
    code, _, err = run(capsys, "fk", "0", "0", "0", "0")  # meant as degrees, read as ticks (-180°)
    assert code == 1 and "give --deg for degrees" in err
    assert "(row" not in err  # one pose has no rows


def test_an_absurd_target_is_told_in_few_digits(capsys):
    code, _, err = run(capsys, "ik", "1e308", "0", "0")
    assert code == 1 and "1e+308 mm beyond reach" in err and max(map(len, err.split())) < 40


def test_ik_round_trips_through_fk(capsys):
    code, out, _ = run(capsys, "ik", "200", "-50", "80", "--pitch", "-60", "--json")
    data = json.loads(out)
    assert code == 0 and data["reachable"]
    code, out, _ = run(capsys, "fk", *map(str, data["ticks"]), "--json")
    back = json.loads(out)
    assert abs(back["x"] - 200) < 1 and abs(back["y"] + 50) < 1 and abs(back["z"] - 80) < 1


def test_ik_unreachable_gives_reason_and_interval(capsys):
    code, _, err = run(capsys, "ik", "372", "0", "0", "--pitch", "0")
    assert code == 1
    assert "mm beyond reach at pitch 0°" in err
    assert "reachable with pitch -16°…-9°" in err or "reachable with pitch -15°…-9°" in err


def test_ik_unreachable_everywhere(capsys):
    code, _, err = run(capsys, "ik", "600", "0", "0")
    assert code == 1 and "no pitch and no elbow" in err


def test_ik_batch(tmp_path, capsys):
    src = tmp_path / "in.csv"
    src.write_text("x,y,z,pitch_deg,elbow\n200,0,100,-60,up\n600,0,0,0,up\n150,80,30,-90,up\n")
    dst = tmp_path / "out.csv"
    code, _, err = run(capsys, "ik", "--batch", str(src), "-o", str(dst))
    rows = list(csv.DictReader(dst.open()))
    assert code == 1 and "1 of 3 targets" in err
    assert [r["reachable"] for r in rows] == ["1", "0", "1"]
    assert "beyond reach" in rows[1]["reason"] and rows[0]["t1"] == "2048"


def test_usage_errors_exit_2(tmp_path, capsys):
    assert run(capsys, "ik", "1", "2")[0] == 2
    assert run(capsys, "nonsense")[0] == 2
    assert run(capsys, "ik", "--batch", str(tmp_path / "missing.csv"))[0] == 2
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,z\n1,two,3\n")
    code, _, err = run(capsys, "ik", "--batch", str(bad))
    assert code == 2 and "bad.csv:2" in err
    code, _, err = run(capsys, "fk", "1", "2", "3", "4", "--robot", "nope")
    assert code == 2 and "unknown robot profile" in err


def test_a_batch_output_never_costs_the_input_or_an_old_file(tmp_path, capsys):
    src = tmp_path / "in.csv"
    text = "x,y,z\n200,0,100\n"
    src.write_text(text)
    code, _, err = run(capsys, "ik", "--batch", str(src), "-o", str(src))  # the input itself
    assert code == 2 and "would overwrite its input" in err and src.read_text() == text
    code, out, err = run(capsys, "ik", "--batch", str(src), "-o", "")  # an empty path is no "stdout"
    assert code == 2 and "bad output path" in err and out == ""
    code, _, err = run(capsys, "ik", "--batch", str(src), "-o", str(tmp_path / "no-such-folder" / "out.csv"))
    assert code == 2 and "cannot write" in err and "internal error" not in err
    old = tmp_path / "old.csv"
    old.write_text("kept\n")
    assert run(capsys, "ik", "--batch", str(src), "-o", str(old))[0] == 0
    assert old.read_text().startswith("x,y,z,pitch_deg") and list(tmp_path.glob(".old.csv.*")) == []
    assert run(capsys, "ik", "200", "0", "100", "-o", "")[0] == 2  # -o without --batch, even empty


def test_installed_entry_point_version_and_help():
    out = subprocess.run([sys.executable, "-m", "armscript.interpreter", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("armscript ")
    helped = subprocess.run([sys.executable, "-m", "armscript.interpreter", "--help"], capture_output=True, text=True)
    assert helped.returncode == 0 and "fk" in helped.stdout and "ik" in helped.stdout


@pytest.mark.parametrize("argv, option", [
    (["fk", "0", "0", "0", "1e400"], "argument J"),
    (["ik", "nan", "0", "0"], "argument X Y Z"),
    (["ik", "200", "0", "100", "--pitch", "inf"], "argument --pitch"),
    (["reach", "--z", "nan", "--pitch", "-60"], "argument --z"),
    (["run", "programs/draw.arm", "--emulator-speed", "nan"], "argument --emulator-speed"),
    (["animate", "programs/draw.arm", "--fps", "inf"], "argument --fps"),
])
def test_a_number_that_is_not_finite_is_bad_usage_at_its_option(capsys, argv, option):
    # nan and inf reached the kinematics (a base "at nan°") or drew an empty picture
    code, out, err = run(capsys, *argv)
    assert code == 2 and option in err and "not a finite number" in err and not out


@pytest.mark.parametrize("argv", [["ik", "200", "0", "100", "--pitch", "720"],
                                  ["reach", "--z", "50", "--pitch", "-400"]])
def test_a_pitch_beyond_half_a_turn_is_bad_usage_that_names_the_same_pitch(capsys, argv):
    # it was taken modulo a turn, unsaid: `--pitch 720` solved for 0°
    code, out, err = run(capsys, *argv)
    same = {"720": "0", "-400": "-40"}[argv[-1]]
    assert code == 2 and "argument --pitch" in err and f"the same pitch is {same})" in err and not out


@pytest.mark.parametrize("row, told", [("200,nan,100,0", "not a finite number"),
                                       ("200,0,100,-600", "a pitch is -180 to 180"),
                                       ("200,0,,0", "not a number")])
def test_a_batch_row_that_is_not_a_finite_target_is_bad_usage_at_its_line(capsys, tmp_path, row, told):
    batch = tmp_path / "in.csv"
    batch.write_text(f"x,y,z,pitch_deg\n200,0,100,-60\n{row}\n")
    code, out, err = run(capsys, "ik", "--batch", str(batch))
    assert code == 2 and f"in.csv:3: {told}" in err and not out


def test_an_argument_too_many_is_told_with_its_commands_usage(capsys):
    code, out, err = run(capsys, "fk", "0", "0", "0", "0", "0")
    assert code == 2 and err.startswith("usage: arm fk ") and "unrecognized arguments: 0" in err
    assert "run 'arm fk --help'" in err and not out
