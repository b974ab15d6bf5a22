"""Nothing the user wrote is ever lost, and every signal gets an answer.

Writes go to a temporary file renamed into place: a full disk (simulated with RLIMIT_FSIZE), an
output that is the input (the same file, through a symlink or a hard link) and a log over the
timeline leave every file whole. A run stopped by any signal, or by Ctrl-C twice, holds the arm
(judged by the emulated servos' own registers afterwards), prints its summary and writes its log."""

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler

from armscript.robot import load_robot
from armscript.robot.bus import EMULATOR_REPLY_MARGIN_MS, PatientPortHandler
from armscript.robot.control_table import XM430_W350 as T

ROOT = Path(__file__).parent.parent
ROBOT = load_robot()
ARM = [sys.executable, "-m", "armscript.interpreter"]
LONG = ('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nrepeat 30 {\n  move to (200, 0, 60)\n'
        '  move to (180, 80, 80)\n}\n')


def arm(*args, **kw):
    proc = subprocess.run([*ARM, *map(str, args)], capture_output=True, text=True, timeout=120, **kw)
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr, proc.stderr
    return proc


def test_fmt_on_a_full_disk_leaves_the_program_whole(tmp_path):
    prog = tmp_path / "messy.arm"
    body = "".join(f"move   to (200,{i % 50},  60)\n" for i in range(400))  # > 4 KiB once formatted
    original = 'robot "openmanipulator-x"\nsettings { pitch -60 deg }\n' + body
    prog.write_text(original)

    def small_disk():  # writes past 4 KiB fail as on a full disk (EFBIG instead of ENOSPC)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    proc = subprocess.run([*ARM, "fmt", str(prog)], capture_output=True, text=True, preexec_fn=small_disk,
                          timeout=60)
    assert proc.returncode == 2 and "cannot write" in proc.stderr and "Traceback" not in proc.stderr
    assert prog.read_text() == original
    assert [p.name for p in tmp_path.iterdir()] == ["messy.arm"]  # no temporary file left behind
    assert arm("fmt", prog).returncode == 0 and prog.read_text() != original


@pytest.mark.parametrize("how", ["same path", "symlink", "hard link"])
def test_an_output_that_is_the_input_is_refused(tmp_path, how):
    prog = tmp_path / "p.json"  # a program may have any name
    text = 'robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 60)\n'
    prog.write_text(text)
    out = {"same path": prog, "symlink": tmp_path / "out.json", "hard link": tmp_path / "out2.json"}[how]
    if how == "symlink":
        out.symlink_to(prog)
    elif how == "hard link":
        os.link(prog, out)
    proc = arm("compile", prog, "-o", out)
    assert proc.returncode == 2 and "overwrite its input" in proc.stderr
    assert prog.read_text() == text


def test_a_log_over_the_timeline_is_refused(tmp_path):
    prog = tmp_path / "s.arm"
    prog.write_text('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 60)\n')
    t = tmp_path / "t.npz"
    assert arm("compile", prog, "-o", t).returncode == 0
    before = t.read_bytes()
    proc = arm("run", t, "--log", t, "--quiet")
    assert proc.returncode == 2 and "overwrite its input" in proc.stderr
    assert t.read_bytes() == before
    proc = arm("plot", prog, "-o", t, "--log", t)  # a picture over its own log
    assert proc.returncode == 2 and t.read_bytes() == before


@pytest.mark.parametrize("where", ["no folder", "a folder"])
@pytest.mark.parametrize("command", ["run --log", "run --emulator-exact-reads", "compile", "compile ros2",
                                     "calibrate", "teach", "plot"])
def test_an_output_that_cannot_be_written_is_refused_before_the_work_it_would_hold(tmp_path, command, where):
    # a run's log, a calibration or taught poses written only at the end would be lost: the place
    # is checked first, as bad usage, before the arm moves (the emulator's line is not printed) or
    # the program is checked (this one has an error, which would be exit 1)
    prog = tmp_path / "s.arm"
    prog.write_text('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 60)\nmove to q\n')
    good = tmp_path / "good.arm"
    good.write_text('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 60)\n')
    (tmp_path / "d").mkdir()
    suffix = {"compile ros2": ".ros2.yaml", "calibrate": ".toml", "teach": ".arm", "plot": ".png"}.get(command, ".npz")
    out = tmp_path / ("missing/out" + suffix if where == "no folder" else "d")
    if where == "a folder" and command in ("compile ros2", "calibrate", "teach", "plot"):
        out = tmp_path / ("d" + suffix)
        out.mkdir()
    args = {"run --log": ["run", good, "--log", out, "--quiet"],
            "run --emulator-exact-reads": ["run", good, "--emulator-exact-reads", out, "--quiet"],
            "compile": ["compile", prog, "-o", out], "compile ros2": ["compile", prog, "-o", out],
            "calibrate": ["calibrate", "-o", out], "teach": ["teach", out], "plot": ["plot", prog, "-o", out]}[command]
    proc = arm(*args, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2, proc.stderr
    assert ("no folder" in proc.stderr) if where == "no folder" else ("is a folder" in proc.stderr), proc.stderr
    assert "emulator" not in proc.stderr and "error[" not in proc.stderr, proc.stderr


def test_writing_through_a_symlink_replaces_the_link_not_its_target(tmp_path):
    prog = tmp_path / "s.arm"
    prog.write_text('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 60)\n')
    keep = tmp_path / "keep.npz"
    keep.write_bytes(b"precious")
    link = tmp_path / "out.npz"
    link.symlink_to(keep)
    assert arm("compile", prog, "-o", link).returncode == 0
    assert keep.read_bytes() == b"precious" and not link.is_symlink()


@pytest.fixture
def emulator():
    proc = subprocess.Popen([*ARM, "emulator", "--ideal"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True)
    port = proc.stdout.readline().split(":", 1)[1].strip()
    yield port
    proc.terminate()
    proc.wait(timeout=5)


def servos_hold(port) -> bool:
    """Read the emulated servos' own registers: torque on, not moving, the goal where they are."""
    ph, pt = PacketHandler(2.0), PatientPortHandler(port, EMULATOR_REPLY_MARGIN_MS)
    assert pt.openPort() and pt.setBaudRate(1_000_000)
    try:
        time.sleep(0.2)  # any last goal reached
        for sid in ROBOT.profile.servo_ids[:4]:
            torque, r1, _ = ph.read1ByteTxRx(pt, sid, T["Torque_Enable"].address)
            moving, r2, _ = ph.read1ByteTxRx(pt, sid, T["Moving"].address)
            goal, r3, _ = ph.read4ByteTxRx(pt, sid, T["Goal_Position"].address)
            present, r4, _ = ph.read4ByteTxRx(pt, sid, T["Present_Position"].address)
            assert {r1, r2, r3, r4} == {COMM_SUCCESS}
            if torque != 1 or moving or abs(goal - present) > 3:
                return False
        return True
    finally:
        pt.closePort()


def start_run(tmp_path, port):
    prog = tmp_path / "long.arm"
    prog.write_text(LONG)
    log = tmp_path / "run.npz"
    proc = subprocess.Popen([*ARM, "run", str(prog), "--port", port, "--progress", "json", "--log", str(log)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in proc.stdout:  # wait until it streams
        if json.loads(line).get("event") == "progress" and json.loads(line)["t_s"] > 0.3:
            break
    return proc, log


@pytest.mark.parametrize("signals", [["SIGINT"], ["SIGINT", "SIGINT"], ["SIGTERM"], ["SIGHUP"], ["SIGQUIT"]],
                         ids=lambda s: "+".join(s))
def test_every_stop_signal_holds_the_arm_and_keeps_the_summary_and_log(tmp_path, emulator, signals):
    proc, log = start_run(tmp_path, emulator)
    try:
        for name in signals:
            proc.send_signal(getattr(signal, name))
            time.sleep(0.05)
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 1, err
    assert "Traceback" not in err and "holds where it is" in err and "long.arm:" in err
    assert "ran:" in err  # the summary
    with np.load(log) as z:
        assert len(z["sent"]) > 10 and len(z["read"]) > 10
    assert servos_hold(emulator)


def test_ctrl_c_while_the_command_loads_is_interrupted_not_a_traceback():
    for delay in (0.12, 0.18, 0.25):
        p = subprocess.Popen([*ARM, "check", str(ROOT / "programs" / "cubes.arm")], stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        err = p.communicate(timeout=30)[1]
        # Finished first, or "interrupted". On a busy machine the signal may still come while Python
        # itself starts (site, runpy), before any armscript code runs: Python's own message then,
        # which names no file of armscript's code (the editable install's finder, which `site`
        # loads, is the installer's: "Fatal Python error: init_import_site" was told through it).
        # Once armscript's code runs, nothing but "interrupted".
        ours = [str(ROOT / folder) + os.sep for folder in ("interpreter", "robot", "grammar")]
        pythons_own = not any(folder in err for folder in ours) and p.returncode in (
            -signal.SIGINT, -signal.SIGABRT, 1, 120)
        assert p.returncode in (0, 1) or pythons_own, err
        assert "Traceback" not in err or pythons_own, err


def _ctrl_c_inside_set_name():
    """What Python 3.11 raises for a Ctrl-C inside a class's ``__set_name__`` while a module loads
    (``platform.uname_result`` under numpy): a RuntimeError caused by the KeyboardInterrupt."""
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt as interrupt:
        raise RuntimeError("Error calling __set_name__ on 'cached_property' instance") from interrupt


@pytest.mark.parametrize("stage", ["loading", "running"])
def test_a_ctrl_c_python_wrapped_in_another_error_is_still_interrupted(monkeypatch, capsys, stage):
    from armscript.interpreter import cli
    from armscript.interpreter.cli import app

    if stage == "loading":  # while ``main`` imports the commands
        monkeypatch.setattr(app, "main", lambda argv=None: _ctrl_c_inside_set_name())
        code = cli.main(["check", "x.arm"])
    else:  # while a command runs: the last line of defence would have called it a bug
        monkeypatch.setattr(app, "build_parser", lambda: _Parser())
        code = app.main(["check", "x.arm"])
    err = capsys.readouterr().err
    assert (code, err) == (1, "interrupted\n")


class _Parser:
    def parse_args(self, argv):
        class Args:
            handler = staticmethod(lambda args: _ctrl_c_inside_set_name())
        return Args()


def test_a_closed_standard_output_still_gives_the_exit_code():
    for args, code in (((ROOT / "programs" / "draw.arm",), 0), (("/nonexistent.arm",), 2)):
        proc = subprocess.run([*ARM, "check", *map(str, args)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True, close_fds=True, preexec_fn=lambda: os.close(1))
        assert proc.returncode == code and "Traceback" not in proc.stderr


@pytest.mark.parametrize("command", ["check", "fmt", "run"])
def test_a_fifo_or_a_device_as_the_program_is_refused_without_hanging(tmp_path, command):
    fifo = tmp_path / "p.arm"
    os.mkfifo(fifo)
    proc = arm(command, fifo)
    assert proc.returncode == 2 and "not a regular file" in proc.stderr
    zero = tmp_path / "z.arm"
    zero.symlink_to("/dev/zero")
    proc = arm(command, zero)
    assert proc.returncode == 2 and "not a regular file" in proc.stderr


def test_a_path_too_long_for_the_system_is_bad_usage():
    proc = arm("check", "x" * 5000 + ".arm")
    assert proc.returncode == 2 and "characters long" in proc.stderr
