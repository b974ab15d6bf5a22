"""`arm run` end to end: the real SDK streaming to the emulator over a pty, faults, Ctrl-C,
tampered timelines, and the emulator's trace proving no goal outside the limits reached a servo."""

import json
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from armscript.robot import load_robot
from armscript.robot.errors import UsageError

from conftest import assert_no_goal_outside_limits, run_on_emulator

ROOT = Path(__file__).parent.parent
PROGRAMS = sorted((ROOT / "programs").glob("*.arm"))
ROBOT = load_robot()


@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: p.stem)
def test_every_example_program_runs_to_the_end(program):
    report, chain, timeline = run_on_emulator(str(program), speed=8)
    assert report.completed, report.stop_reason
    # the stream went through the whole timeline in order, stopping exactly at every settle row
    rows = report.sent_row[report.sent_row >= 0]
    assert rows[0] == 0 and rows[-1] == len(timeline) - 1 and np.all(np.diff(rows) >= 0)
    settle_rows = {int(np.flatnonzero(timeline.segment == i)[-1]) for i, s in enumerate(timeline.segments)
                   if s["settle"]}
    assert settle_rows <= set(rows.tolist())
    assert report.settles and max(abs(s.error_ticks).max() for s in report.settles) <= 1  # the settle tolerance
    assert_no_goal_outside_limits(chain, ROBOT)
    # the emulated arm ends where the plan ends
    final = np.array([chain.positions()[sid] for sid in ROBOT.profile.servo_ids[:4]])
    assert np.abs(final - timeline.ticks[-1, :4]).max() <= 3


SHORT = 'robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 60)\nmove to (180, 80, 80)\nhome\n'


def test_the_approach_from_afar_is_not_counted_as_deviation_from_the_plan():
    # An arm switched on far from the program's first pose: the base turned 70 degrees away.
    start = np.array(ROBOT.profile.home_rad) + [np.radians(70), 0, 0, 0]
    report, chain, timeline = run_on_emulator(SHORT, speed=8, initial_joints_rad=start)
    assert report.completed, report.stop_reason
    approach = report.read_row == -1
    assert approach.any() and (report.sent_row == -1).any()
    far_mm = np.linalg.norm(ROBOT.fk(ROBOT.ticks_to_joints(report.read[approach][:1, :4]))[0]
                            - ROBOT.fk(ROBOT.ticks_to_joints(timeline.ticks[:1, :4]))[0])
    assert far_mm > 100  # the approach really started far away
    assert report.max_deviation_mm < 5  # and the program itself followed its plan
    assert_no_goal_outside_limits(chain, ROBOT)


def test_dropped_packets_are_retried_and_the_run_completes():
    report, chain, _ = run_on_emulator(SHORT, faults="drop=0.05,seed=4", speed=4)
    assert report.completed, report.stop_reason
    assert_no_goal_outside_limits(chain, ROBOT)


def arm_run(*args, timeout=120):
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "run", *args], capture_output=True,
                          text=True, timeout=timeout)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


@pytest.fixture
def short_program(tmp_path):
    p = tmp_path / "short.arm"
    p.write_text(SHORT)
    return p


@pytest.mark.parametrize("fault, words", [
    ("silence=12@2", "no answer from servo 12 "),
    ("overload=11@2", "servo 11 reports a hardware error: overload"),
    ("unplug@2", "went away"),
])
def test_faults_stop_safely_naming_the_servo_and_line(short_program, fault, words):
    proc = arm_run(str(short_program), "--emulator-faults", fault, "--quiet")
    assert proc.returncode == 1, proc.stderr
    assert words in proc.stderr, proc.stderr
    assert "the run stopped at" in proc.stderr and "short.arm:" in proc.stderr, proc.stderr


def test_fault_runs_send_no_goal_outside_limits():
    # The faults come 2 s into the emulator's clock (1 s of wall time at speed 2): after the first
    # goals even on a loaded machine, whose setup can take longer than a fault at 0.3 s allowed.
    for fault in ("silence=13@2", "overload=14@2", "unplug@2"):
        report, chain, _ = run_on_emulator(SHORT, faults=fault, speed=2)
        assert not report.completed
        assert_no_goal_outside_limits(chain, ROBOT)


def test_ctrl_c_stops_within_a_second(tmp_path):
    prog = tmp_path / "long.arm"
    prog.write_text('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nrepeat 20 {\n  move to (200, 0, 60)\n'
                    '  move to (180, 80, 80)\n}\n')
    proc = subprocess.Popen([sys.executable, "-m", "armscript.interpreter", "run", str(prog), "--progress", "json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:  # wait until it streams
            event = json.loads(line)
            if event.get("event") == "progress" and event["line"].startswith(str(prog)):
                # the progress names the program line and the time left
                assert 0 < event["left_s"] <= event["total_s"]
                break
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        sent = time.monotonic()
        proc.wait(timeout=5)
        stopped_after = time.monotonic() - sent
    finally:
        proc.kill()
    err = proc.stderr.read()
    assert proc.returncode == 1 and "Traceback" not in err
    assert "stopped at" in err and "long.arm:" in err and "holds where it is" in err
    assert stopped_after < 1.0


def test_tampered_or_mismatched_timelines_are_refused(tmp_path, short_program):
    out = tmp_path / "t.npz"
    assert subprocess.run([sys.executable, "-m", "armscript.interpreter", "compile", str(short_program), "-o", str(out)],
                          capture_output=True).returncode == 0
    with np.load(out) as z:
        arrays = {k: z[k] for k in z.files}

    def write(path, **changes):
        with zipfile.ZipFile(path, "w") as zf:
            for k, v in {**arrays, **changes}.items():
                with zf.open(f"{k}.npy", "w") as f:
                    np.lib.format.write_array(f, v)
        return str(path)

    ticks = arrays["ticks"].copy()
    ticks[40, 1] += 5
    proc = arm_run(write(tmp_path / "edited.npz", ticks=ticks), "--quiet")
    assert proc.returncode == 1 and "digest does not match" in proc.stderr

    meta = json.loads(bytes(arrays["meta_json"]))
    meta["profile_digest"] = "0" * 64
    from armscript.interpreter.planning.timeline import Timeline

    retagged = Timeline(arrays["t_s"], arrays["ticks"], arrays["goal_current"], arrays["segment"],
                        json.loads(bytes(arrays["segments_json"])), {k: v for k, v in meta.items() if k != "digest"})
    meta["digest"] = retagged.digest
    proc = arm_run(write(tmp_path / "other.npz", meta_json=np.frombuffer(json.dumps(meta).encode(), np.uint8)), "--quiet")
    assert proc.returncode == 1 and "compiled for robot profile" in proc.stderr

    # a goal beyond a limit with a digest made to match is still refused, before anything moves
    far = arrays["ticks"].copy()
    far[10, 0] = 5000
    meta = json.loads(bytes(arrays["meta_json"]))
    forged = Timeline(arrays["t_s"], far, arrays["goal_current"], arrays["segment"],
                      json.loads(bytes(arrays["segments_json"])), {k: v for k, v in meta.items() if k != "digest"})
    meta["digest"] = forged.digest
    proc = arm_run(write(tmp_path / "forged.npz", ticks=far, meta_json=np.frombuffer(json.dumps(meta).encode(),
                                                                                     np.uint8)), "--quiet")
    assert proc.returncode == 1 and "outside" in proc.stderr and "joint 1" in proc.stderr

    shutil.copy(out, tmp_path / "good.npz")
    proc = arm_run(str(tmp_path / "good.npz"), "--quiet", "--emulator-speed", "4")
    assert proc.returncode == 0, proc.stderr


def test_run_log_and_summary(tmp_path, short_program):
    from armscript.robot.emulator import exact_reads
    from armscript.robot.runtime import tool_deviation_mm

    log, exact = tmp_path / "run.npz", tmp_path / "exact.npz"
    proc = arm_run(str(short_program), "--quiet", "--emulator-speed", "4", "--log", str(log), "--json",
                   "--emulator-exact-reads", str(exact))
    assert proc.returncode == 0, proc.stderr
    assert "warning" not in proc.stderr, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["completed"] and summary["settle_points"] >= 3 and summary["cycles"] > 100
    assert len(summary["settles"]) == summary["settle_points"]
    assert all(len(s["error_ticks"]) == 4 and s["line"].startswith(str(short_program)) for s in summary["settles"])
    with np.load(log) as z:
        assert z["sent"].shape[1] == 5 and z["read"].shape[1] == 5 and len(z["read_t"]) == len(z["read_row"])
        read, pos = z["read"], z["read_pos"]
    # the emulator's exact positions pair with the log read for read, each the read unrounded
    e = exact_reads.load(str(exact))
    assert list(e.ids) == list(ROBOT.profile.servo_ids)
    at = exact_reads.match(read, e.present)
    assert at is not None and len(at) == len(read)
    present = e.present[at]
    assert np.all(np.abs(present - read) <= 0.5 + 1e-9)
    # without the encoder's rounding the deviation from the plan differs from the summary's by
    # what half a tick on each joint moves the tool (under a millimetre on this arm), and no more
    from armscript.interpreter import pipeline
    from armscript.interpreter.planning import timeline as tl

    _, checked, _, dry = pipeline.check_file(str(short_program))
    t = tl.compile_timeline(checked.program, dry)
    own = ~np.isnan(pos)
    periods = np.rint(t.t_s / ROBOT.profile.control_period_s)
    by_read = tool_deviation_mm(ROBOT, read[own, :4], pos[own], t.ticks, periods)
    by_exact = tool_deviation_mm(ROBOT, present[own, :4], pos[own], t.ticks, periods)
    rounding_mm = np.linalg.norm(ROBOT.fk(ROBOT.ticks_to_joints(read[own, :4], check=False))[0]
                                 - ROBOT.fk(ROBOT.ticks_to_joints(present[own, :4], check=False))[0], axis=1)
    assert rounding_mm.max() < 1.0 and rounding_mm.max() > 0.01
    assert np.all(np.abs(by_read - by_exact) <= rounding_mm + 1e-9)
    # the realistic emulator's base has play: its link is off the motor by up to half of it
    play = np.abs(e.link[at][:, 0] - present[:, 0])
    assert play.max() <= 4.0 + 1e-9 and play.max() > 1.0
    # the summary gives the largest by the exact positions too, over the reads its own figure is over
    with np.load(log) as z:
        counted = ~z["read_after_stall"][own]
    assert summary["max_deviation_mm"] == pytest.approx(by_read[counted].max(), abs=1e-3)
    assert summary["max_exact_deviation_mm"] == pytest.approx(by_exact[counted].max(), abs=1e-3)


def test_the_summary_says_the_deviation_between_the_ticks_on_the_emulator(short_program):
    """Without --emulator-exact-reads the built-in emulator's exact positions are still kept, for
    the summary's figure between the ticks, and nothing is left behind."""
    import tempfile

    before = set(Path(tempfile.gettempdir()).glob("arm-run-*"))
    proc = arm_run(str(short_program), "--emulator-speed", "4", "--progress", "none")
    assert proc.returncode == 0, proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("largest tool deviation"))
    said = re.fullmatch(r"largest tool deviation from the plan at its moment: ([0-9.]+) mm at \S+"
                        r"(?: \([^)]*\))?; ([0-9.]+) mm by the emulated servos' exact positions, between the ticks", line)
    assert said, line
    read_mm, exact_mm = float(said[1]), float(said[2])
    assert 0 < exact_mm and abs(read_mm - exact_mm) < 1.0, line  # within what the ticks' rounding moves the tool
    assert set(Path(tempfile.gettempdir()).glob("arm-run-*")) == before


def test_exact_reads_that_cannot_be_written_are_a_warning_and_the_run_still_completes(tmp_path, short_program):
    # a place that cannot take them is refused before the run (test_files_and_signals); a disk
    # that fills while the run goes on costs the file, not the run
    def small_disk():  # writes past 4 KiB fail as on a full disk (EFBIG instead of ENOSPC)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    exact = tmp_path / "exact.npz"
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "run", str(short_program), "--quiet",
                           "--emulator-speed", "8", "--emulator-exact-reads", str(exact)],
                          capture_output=True, text=True, timeout=120, preexec_fn=small_disk)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 0, proc.stderr
    assert "warning: could not write the exact reads" in proc.stderr and "exact.npz" in proc.stderr
    assert not exact.exists() and not list(tmp_path.glob(".exact*"))  # no half file, no temporary one left


def test_usage_errors_of_run(short_program):
    proc = arm_run(str(short_program), "--port", "/dev/nonexistent-u2d2")
    assert proc.returncode == 1 and "no serial port" in proc.stderr and "arm ports" in proc.stderr
    # a run that never started says so, and gives no figures of a run (no deviation of 0.00 mm)
    assert "could not start" in proc.stderr and "the arm did not move" in proc.stderr
    assert "deviation" not in proc.stderr + proc.stdout and "lateness" not in proc.stderr + proc.stdout
    proc = arm_run(str(short_program), "--emulator-faults", "explode=1")
    assert proc.returncode == 2 and "unknown fault" in proc.stderr
    proc = arm_run(str(short_program), "--port", "/dev/null", "--emulator-faults", "drop=0.1")
    assert proc.returncode == 2
    proc = arm_run(str(short_program), "--port", "/dev/null", "--emulator-exact-reads", "exact.npz")
    assert proc.returncode == 2 and "--emulator-exact-reads" in proc.stderr
    proc = arm_run("")
    assert proc.returncode == 2 and "bad program or timeline path" in proc.stderr
    for flag in ("--log", "--emulator-exact-reads"):  # an empty path is bad usage, not "none"
        proc = arm_run(str(short_program), flag, "")
        assert proc.returncode == 2 and "bad" in proc.stderr and "path" in proc.stderr, (flag, proc.stderr)


def test_arm_ports_lists_without_failing():
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "ports", "--json"], capture_output=True,
                          text=True)
    assert proc.returncode == 0 and isinstance(json.loads(proc.stdout), list)


def test_release_turns_torque_off_at_the_end_and_the_default_holds():
    for release, torque in ((True, 0), (False, 1)):
        report, chain, _ = run_on_emulator(SHORT, speed=4, release=release)
        assert report.completed
        assert {chain.servo(sid).get("Torque_Enable") for sid in ROBOT.profile.servo_ids} == {torque}


def test_latency_timer_warning_names_the_fix(tmp_path):
    from armscript.robot.bus import latency_timer_warnings

    for dev, value in (("ttyUSB0", "16"), ("ttyUSB1", "1")):
        (tmp_path / dev).mkdir()
        (tmp_path / dev / "latency_timer").write_text(value + "\n")
    (warning,) = latency_timer_warnings(str(tmp_path))
    assert "ttyUSB0" in warning and "16 ms" in warning and "echo 1 | sudo tee" in warning


def test_a_speed_override_plays_the_program_slower_and_never_faster():
    half, chain, t = run_on_emulator(SHORT, speed=8, speed_share=0.5)
    assert half.completed, half.stop_reason
    rows = half.sent_row >= 0
    program_rows = int(t.segment.size)
    # a cycle moves the timeline at most 0.75 rows at 50% (1.5 rows after a stall, halved), so the
    # program takes at least 4/3 as many cycles as it has rows (at 100%: as few as 2/3 as many)
    assert rows.sum() >= program_rows / 0.75
    # and every row is played: the stream goes through them in order to the last
    played = half.sent_row[rows]
    assert played[-1] == program_rows - 1 and np.all(np.diff(played) >= 0)
    final = np.array([chain.positions()[sid] for sid in ROBOT.profile.servo_ids[:4]])
    assert np.abs(final - t.ticks[-1, :4]).max() <= 3
    assert_no_goal_outside_limits(chain, ROBOT)


def test_speed_override_usage(short_program):
    for bad in ("5%", "150%", "fast", "nan"):
        proc = arm_run(str(short_program), "--speed", bad, "--quiet")
        assert proc.returncode == 2 and "10% to 100%" in proc.stderr


def test_from_a_line_the_arm_approaches_that_pose_and_plays_only_what_follows(tmp_path):
    from armscript.interpreter.cli.run import first_row_of_line

    three = SHORT.replace("home\n", "move to (150, 0, 100)\n")
    prog = tmp_path / "three.arm"
    prog.write_text(three)
    _, _, t = run_on_emulator(three, speed=8, ideal=True)
    start = first_row_of_line(t, "4")  # the second move
    assert t.line_of(start + 1).endswith(":4") and not t.line_of(start).endswith(":4")
    report, chain, t = run_on_emulator(three, speed=8, start_row=start)
    assert report.completed, report.stop_reason
    # the reads the deviation is over: the program's own, not just after a stall
    assert report.deviation_reads == int((~np.isnan(report.read_pos) & ~report.read_after_stall).sum())
    program = report.sent_row >= 0
    assert report.sent_row[program].min() == start and report.sent_row[program][-1] == len(t) - 1
    # the approach ended at the pose the program has there, not at its first pose
    approach_end = report.sent[~program][-1][:4]
    assert np.abs(approach_end - t.ticks[start, :4]).max() <= 24  # the settle's aim (24 at most)
    final = np.array([chain.positions()[sid] for sid in ROBOT.profile.servo_ids[:4]])
    assert np.abs(final - t.ticks[-1, :4]).max() <= 3
    proc = arm_run(str(prog), "--from", "99", "--quiet")
    assert proc.returncode == 2 and "no command of the program at or after that line" in proc.stderr
    with pytest.raises(UsageError, match=r"other\.arm is not the program \("):
        first_row_of_line(t, "other.arm:4")  # a line of another file was "no command at or after that line"
    proc = arm_run(str(prog), "--from", f"{prog.name}:99", "--quiet")  # its own name with a line: as the line
    assert proc.returncode == 2 and "no command of the program at or after that line" in proc.stderr


@pytest.mark.parametrize("tolerance", [0, 3])
def test_the_settle_tolerance_is_the_users_to_set(short_program, tolerance):
    """`--settle-tolerance TICKS`: every settle point ends within it (the emulated servos reach a
    correction's few ticks exactly, so 0 is met too); outside 0..12 it is bad usage."""
    proc = arm_run(str(short_program), "--quiet", "--emulator-speed", "4", "--json",
                   "--settle-tolerance", str(tolerance))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["completed"] and summary["settles"]
    assert max(max(abs(e) for e in s["error_ticks"]) for s in summary["settles"]) <= tolerance


@pytest.mark.parametrize("bad", ["-1", "13", "1.5", "tight"])
def test_a_settle_tolerance_outside_whole_ticks_0_to_12_is_bad_usage(short_program, bad):
    proc = arm_run(str(short_program), "--settle-tolerance", bad)
    assert proc.returncode == 2 and "--settle-tolerance" in proc.stderr and "Traceback" not in proc.stderr
