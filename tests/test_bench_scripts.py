"""The benchmark scripts still run (small sizes): they are not part of `make test`'s timing, but a
script that no longer runs is found here rather than at the next `make bench`. Nothing is timed."""

import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).parent.parent / "bench"


@pytest.mark.parametrize("script, args, expect", [
    # Without the optional roboticstoolbox (`make bench` installs it) the IK script says so.
    ("ik.py", ["--targets", "3000", "--rtb-targets", "20", "--rounds", "1"],
     ("ratio to ETS.ik_LM, pitch per target", "roboticstoolbox-python is not installed")),
    ("compile.py", ["--lines", "500"], ("ratio compile / start-up: ",)),
    ("runtime.py", ["--cycles", "100", "--repeats", "1"], ("software / bus time: ",)),
    ("lsp.py", ["--edits", "2"], ("ratio server / in-process check: ",)),
], ids=["ik", "compile", "runtime", "lsp"])
def test_bench_script_runs(script, args, expect):
    proc = subprocess.run([sys.executable, str(BENCH / script), *args], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert any(line in proc.stdout for line in expect), proc.stdout


def test_the_follow_bench_runs_a_program_with_and_without_compensation(tmp_path):
    program = tmp_path / "short.arm"
    program.write_text('robot "openmanipulator-x"\nsettings { pitch -45 deg }\nmove to (180, -30, 80)\n'
                       "line (180, -30, 80) -> (220, -30, 80)\n")
    proc = subprocess.run([sys.executable, str(BENCH / "follow.py"), "--program", str(program), "--emulator-speed", "4"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    # a loaded host may leave every read just after a stall ("(none)" counted): the line is there
    lines = [line for line in proc.stdout.splitlines() if "whole run: " in line and "reads after stalls" in line]
    assert [line.split()[0] for line in lines] == ["all", "none"], proc.stdout
    # every run is also judged by the emulator's exact reads: unrounded, and by the links
    assert sum("exact (unrounded) positions" in line for line in proc.stdout.splitlines()) == 2, proc.stdout
    assert sum("ink (the links, after the backlash)" in line for line in proc.stdout.splitlines()) == 2
    played = subprocess.run([sys.executable, str(BENCH / "follow.py"), "--program", str(program), "--emulator-speed",
                             "4", "--only", "all", "--emulated-play"], capture_output=True, text=True, timeout=120)
    assert played.returncode == 0, played.stderr[-2000:]
    assert "with the emulator's play in the profile" in played.stdout and "ink (the links" in played.stdout
