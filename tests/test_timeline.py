"""Timelines: deterministic, the three formats, reload and validation, the reference timelines."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from armscript.interpreter.planning import timeline as tl
from armscript.interpreter.cli import main
from armscript.robot import load_robot

ROOT = Path(__file__).parent.parent
REFERENCE = Path(__file__).parent / "programs" / "timelines.npz"


def compile_to(tmp_path, program, name):
    out = tmp_path / name
    assert main(["compile", str(program), "-o", str(out)]) == 0
    return out


def test_same_program_gives_byte_identical_files(tmp_path):
    for ext in ("npz", "json", "csv"):
        a = compile_to(tmp_path, ROOT / "programs" / "draw.arm", f"a.{ext}")
        b = compile_to(tmp_path, ROOT / "programs" / "draw.arm", f"b.{ext}")
        assert a.read_bytes() == b.read_bytes(), ext


def test_csv_header_and_rows(tmp_path):
    out = compile_to(tmp_path, ROOT / "programs" / "squares.arm", "s.csv")
    rows = list(csv.reader(line for line in out.open() if not line.startswith("#")))
    assert rows[0] == ["t_s", "j1", "j2", "j3", "j4", "gripper", "goal_current", "segment"]
    t = np.array([float(r[0]) for r in rows[1:]])
    assert np.allclose(np.diff(t), 0.01)
    assert all(len(r) == 8 and all(v.lstrip("-").isdigit() for v in r[1:]) for r in rows[1:])


def test_npz_and_json_reload_to_the_same_validated_timeline(tmp_path):
    a = tl.load(str(compile_to(tmp_path, ROOT / "programs" / "cubes.arm", "c.npz")))
    b = tl.load(str(compile_to(tmp_path, ROOT / "programs" / "cubes.arm", "c.json")))
    assert a.digest == b.digest == a.compute_digest()
    tl.validate(a, load_robot())
    assert a.ticks.shape == (len(a), 5) and a.segment.min() == -1
    assert a.meta["robot"] == "openmanipulator-x" and a.meta["control_period_s"] == 0.01
    settle = [s for s in a.segments if s["settle"]]
    assert settle and all(s["file"].endswith("cubes.arm") for s in a.segments)
    grips = [s for s in a.segments if s["expect_object_mm"]]
    assert grips and {g["expect_object_mm"] for g in grips} == {25.0}


def test_unknown_extension_is_a_usage_error(tmp_path):
    assert main(["compile", str(ROOT / "programs" / "draw.arm"), "-o", str(tmp_path / "x.txt")]) == 2
    (tmp_path / "x.txt").write_text("t_s\n")
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "run", str(tmp_path / "x.txt")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "not a timeline" in proc.stderr


def test_a_program_with_errors_compiles_to_nothing(tmp_path):
    bad = tmp_path / "bad.arm"
    bad.write_text('robot "openmanipulator-x"\nmove to (500, 0, 0)\n')
    assert main(["compile", str(bad), "-o", str(tmp_path / "bad.npz")]) == 1
    assert not (tmp_path / "bad.npz").exists()


def test_the_example_programs_compile_to_their_reference_timelines(tmp_path, monkeypatch):
    """Any change to planning shows up here; update with tests/programs/update_expected.py.

    The same samples and segments, and every goal within one tick of the reference: not the same
    digest, because numpy's trigonometry can differ in the last bit between CPUs (its SIMD code
    paths), and a joint angle that close to half a tick rounds the other way. cubes.arm compiled to
    another digest on another machine of this workplace; with every sin, cos, arctan2, arccos and
    hypot nudged by up to one ulp at random, the shipped programs move 0-2.2% of their goals, each
    by one tick, and no sample or segment changes.
    """
    monkeypatch.chdir(ROOT)
    with np.load(REFERENCE) as ref:
        stored = {key: ref[key] for key in ref.files}
    programs = sorted((ROOT / "programs").glob("*.arm"))
    assert sorted(f"{p.stem}.dticks" for p in programs) == sorted(k for k in stored if k.endswith(".dticks"))
    for program in programs:
        t = tl.load(str(compile_to(tmp_path, program.relative_to(ROOT), program.stem + ".npz")))
        name = program.stem
        ticks = np.cumsum(stored[f"{name}.dticks"].astype(np.int64), axis=0)
        assert t.ticks.shape == ticks.shape, name
        assert np.array_equal(t.segment, stored[f"{name}.segment"]), name
        assert np.array_equal(t.goal_current, stored[f"{name}.goal_current"]), name
        assert json.loads(str(stored[f"{name}.segments"])) == t.segments, name
        off = np.abs(t.ticks - ticks)
        assert off.max() <= 1, f"{name}: {int((off > 0).sum())} goals moved, by up to {off.max()} ticks"
        assert (off > 0).mean() < 0.05, f"{name}: {int((off > 0).sum())} goals moved by a tick"


def test_the_rounding_beside_the_checks_gives_the_ticks_of_the_rounding_alone():
    """`arm compile` rounds in a thread while the dry run checks (dry_run(round_ahead=True)): the
    ticks are those of rounding.path_ticks called after the checks, and a program with errors
    still checks in full."""
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning.dryrun import dry_run
    from armscript.robot import rounding

    for program in sorted((ROOT / "programs").glob("*.arm")):
        checked = check(parse(program.read_text(), str(program)).program).program
        ahead = dry_run(checked, round_ahead=True)
        assert ahead.rounded is not None
        s = ahead.samples
        assert np.array_equal(ahead.joint_ticks(checked.robot),
                              rounding.path_ticks(checked.robot, s.q, s.target_mm, s.pitch_rad, s.t_s)), program.name
    bad = check(parse('robot "openmanipulator-x"\nmove to (500, 0, 0)\n', "bad.arm").program)
    d = dry_run(bad.program, round_ahead=True)
    assert [x.code for x in d.diagnostics if x.is_error] == ["E0401"]


def test_a_row_from_a_task_is_named_with_the_program_line_that_calls_it(tmp_path):
    # a run's summary ("largest deviation at ...", "stalled at ...", "planned from ...") names rows
    # this way: a task's own line alone does not say which of its calls it was
    prog = tmp_path / "t.arm"
    prog.write_text('robot "openmanipulator-x"\nsettings { pitch -60 deg }\ntask a(p) {\n  move to p\n}\n'
                    'task b(p) {\n  a(p)\n}\nmove to (180, 0, 80)\nb((200, 0, 60))\nb((200, 40, 60))\n')
    t = tl.load(str(compile_to(tmp_path, prog, "t.npz")))
    named = {t.line_of(int(np.flatnonzero(t.segment == k)[-1])) for k in range(len(t.segments))}
    assert named == {f"{prog}:9", f"{prog}:4, called at {prog}:10", f"{prog}:4, called at {prog}:11"}
