"""Run control at the terminal: `arm run` on a pseudo-terminal, keys typed into it, judged from the
run's log (what the runtime sent): a pause slows the arm to a stop mid-motion and holds it, resume
goes on to the program's last pose, and no goal ever jumps."""

import json
import os
import pty
import subprocess
import sys
import time

import numpy as np

from armscript.interpreter.planning import timeline as tl
from armscript.robot import load_robot

ROBOT = load_robot()
LONG_MOVE = 'robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, -80, 60)\nmove to (200, 80, 60) in 6 s\n'


def _read_until(proc, predicate, timeout=60.0):
    """Lines of the run's progress (JSON events on stdout) until one satisfies ``predicate``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            return None
        try:
            event = json.loads(line)
        except ValueError:
            continue
        if predicate(event):
            return event
    return None


def _held_still(events: int):
    """A predicate over progress events: true once ``events`` in a row report the same time."""
    seen = []

    def still(event) -> bool:
        if "t_s" not in event:
            return False
        if seen and event["t_s"] != seen[-1]:
            seen.clear()
        seen.append(event["t_s"])
        return len(seen) >= events

    return still


def test_space_pauses_mid_motion_and_resumes_to_the_end(tmp_path):
    prog = tmp_path / "long.arm"
    prog.write_text(LONG_MOVE)
    out = tmp_path / "long.npz"
    log = tmp_path / "run.npz"
    assert subprocess.run([sys.executable, "-m", "armscript.interpreter", "compile", str(prog), "-o", str(out)],
                          capture_output=True).returncode == 0
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "armscript.interpreter", "run", str(out), "--log", str(log),
                             "--progress", "json"], stdin=slave, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    os.close(slave)
    try:
        # well into the long move (line 4), pause; once the run says it has held still for a second
        # (its own progress events, 0.2 s apart on its clock, all at one time), resume: a stalled
        # host makes this later, never shorter
        assert _read_until(proc, lambda e: e.get("line", "").endswith(":4") and e["t_s"] > 3.0) is not None
        os.write(master, b" ")
        assert _read_until(proc, _held_still(events=6)) is not None
        os.write(master, b" ")
        _, err = proc.communicate(timeout=120)
    finally:
        os.close(master)
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "[paused]" in err and "[resumed at 100%]" in err
    t = tl.load(str(out))
    with np.load(log) as z:
        sent, rows, sent_t = z["sent"], z["sent_row"], z["sent_t"]
    move = int(t.segment.max())  # the long move's segment
    move_rows = np.flatnonzero(t.segment == move)
    inside = np.isin(rows, move_rows[:-1])  # strictly before its end: mid-motion
    # the pause: the same goal, mid-motion, for at least half a second of the run's clock
    same = np.all(sent[1:] == sent[:-1], axis=1) & inside[1:] & inside[:-1]
    best, run_start, k = 0.0, None, 0
    for k in range(same.size):
        if same[k]:
            run_start = k if run_start is None else run_start
            best = max(best, sent_t[k + 1] - sent_t[run_start])
        else:
            run_start = None
    assert best >= 0.5
    # no jump anywhere: a cycle's goal step stays within 1.5 of the plan's largest step (+1 tick)
    program = rows >= 0
    plan_step = np.abs(np.diff(t.ticks[:, :4].astype(int), axis=0)).max()
    steps = np.abs(np.diff(sent[program][:, :4].astype(int), axis=0)).max()
    assert steps <= 1.5 * plan_step + 1 + 24  # 24: the settle correction's aim at the first pose
    # and it went on to the end
    assert rows[-1] == len(t) - 1


def test_the_control_ramps_within_the_acceleration_limit_and_steps_a_segment():
    from armscript.robot.run_control import RunControl

    lim = ROBOT.profile.limits
    c = RunControl(override=0.5, ramp_s=lim.max_speed_rad_s / lim.max_acceleration_rad_s2)
    t = np.arange(0.0, 2.0, 0.01)
    c.share(0.0)
    assert c.key(" ") == "paused"
    shares = [c.share(x) for x in t[1:]]
    # falls no faster than 1 / ramp_s: the plan's top speed times that is the acceleration limit
    assert np.all(np.diff([0.5] + shares) >= -0.01 / c.ramp_s - 1e-12) and shares[-1] == 0.0
    assert c.key("+") == "speed 60%" and c.key(" ") == "resumed at 60%"
    assert [c.share(2.0 + x) for x in t[1:]][-1] == 0.6
    assert c.key("s") == "one segment"
    c.segment_started()  # at the next segment's start it pauses at once (segments start at rest)
    assert c.paused and c.share(4.5) == 0.0
    for _ in range(12):
        c.key("-")
    assert c.override == 0.1  # never below 10 %
    assert c.key("x") is None
