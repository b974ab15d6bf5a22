import sys

import pytest

from armscript.robot import load_robot


@pytest.fixture(scope="session")
def robot():
    return load_robot("openmanipulator-x")


def run_on_emulator(program, faults="", speed=8.0, ideal=False, on_chain=None, initial_joints_rad=None, clock=None,
                    objects=True, gravity=None, **options):
    """Compile a program and run it through the real SDK on an emulated chain over a pty.

    Returns (report, chain, timeline); the chain (stopped) keeps its trace for the test to inspect.
    ``on_chain(chain)`` is called once the chain serves, before the run starts. The arm starts at
    the profile's home pose, or at ``initial_joints_rad`` (4,). ``clock`` is the stream's clock (a
    test may stall it); with ``objects`` False the plan's grips find nothing between the fingers;
    ``gravity`` False leaves the arm's weight out (default: in, unless ``ideal``).
    The bus allows the emulator's replies to come late, as a run on the built-in emulator does.
    """
    from armscript.interpreter.planning import timeline as tl
    from armscript.interpreter.cli.run import _EmulatorHooks
    from armscript.interpreter.planning.dryrun import dry_run
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.robot.bus import EMULATOR_REPLY_MARGIN_MS, DynamixelBus
    from armscript.robot.emulator import ScaledClock, ServoChain, parse_faults
    from armscript.robot.runtime import RunOptions, Runtime

    text = open(program).read() if not program.startswith("robot") else program
    parsed = parse(text, str(program)[:40])
    checked = check(parsed.program)
    assert checked.ok, checked.diagnostics
    dry = dry_run(checked.program)
    assert dry.ok, dry.diagnostics
    t = tl.compile_timeline(checked.program, dry)
    robot = checked.program.robot
    start = robot.profile.home_rad if initial_joints_rad is None else initial_joints_rad
    home = robot.joints_to_ticks([start], check=initial_joints_rad is None)[0]  # a test may start outside
    initial = {sid: float(v) for sid, v in zip(robot.profile.servo_ids, list(home) + [robot.profile.gripper.open_tick])}
    chain = ServoChain(robot.profile.servo_ids, ideal=ideal, faults=parse_faults(faults), initial_ticks=initial,
                       clock=ScaledClock(speed), gravity=gravity)
    port = chain.start()
    if on_chain is not None:
        on_chain(chain)
    # The chain shares this interpreter with the stream (so the test can read its trace): hand the
    # interpreter over quickly, as a separate servo would answer at once.
    sys.setswitchinterval(2e-4)
    try:
        bus = DynamixelBus(port, robot.profile, reply_margin_ms=EMULATOR_REPLY_MARGIN_MS)
        rt = Runtime(t, robot, bus, RunOptions(progress="none", time_scale=speed, **options),
                     hooks=_EmulatorHooks(chain, robot.profile, objects=objects), clock=clock)
        report = rt.run()
    finally:
        chain.stop()
        sys.setswitchinterval(0.005)
    return report, chain, t


def assert_no_goal_outside_limits(chain, robot):
    """Every Goal Position that reached an emulated servo was accepted and inside the profile's limits."""
    lo, hi = robot.joint_tick_limits
    bounds = list(zip(lo, hi)) + [robot.gripper_tick_limits]
    checked = 0
    for sid, (low, high) in zip(robot.profile.servo_ids, bounds):
        for _, value, accepted in chain.goals(sid):
            assert accepted, f"servo {sid} refused goal {value}"
            assert low <= value <= high, f"servo {sid} got goal {value} outside {low}..{high}"
            checked += 1
    assert checked > 0


class Terminal:
    """An ``arm`` command on a pseudo-terminal: ``type`` keys into it, ``expect`` its output (both
    stdout and stderr, as a person at the terminal sees them). Timeouts are generous: a loaded
    machine may take seconds where an idle one takes milliseconds."""

    def __init__(self, *args, cwd=None):
        import os
        import pty
        import subprocess

        self.master, slave = pty.openpty()
        self.proc = subprocess.Popen([sys.executable, "-m", "armscript.interpreter", *args], stdin=slave,
                                     stdout=slave, stderr=slave, cwd=cwd, close_fds=True)
        os.close(slave)
        self.seen = ""  # everything read so far
        self._pending = ""

    def expect(self, text: str, timeout: float = 60.0) -> str:
        """Output up to and including the next ``text``; fails (with what came) if it does not come."""
        import os
        import select
        import time

        end = time.monotonic() + timeout
        while text not in self._pending:
            left = end - time.monotonic()
            assert left > 0, f"waited {timeout:g} s for {text!r}; the terminal shows:\n{self.seen[-3000:]}"
            ready, _, _ = select.select([self.master], [], [], min(left, 0.2))
            if ready:
                try:
                    data = os.read(self.master, 65536).decode(errors="replace")
                except OSError:  # the command ended and closed the terminal
                    data = ""
                if not data and self.proc.poll() is not None:
                    assert text in self._pending, f"ended before {text!r}:\n{self.seen[-3000:]}"
                self.seen += data
                self._pending += data
        i = self._pending.index(text) + len(text)
        out, self._pending = self._pending[:i], self._pending[i:]
        return out

    def type(self, keys: str) -> None:
        import os

        os.write(self.master, keys.encode())

    def wait(self, timeout: float = 60.0) -> int:
        import os

        try:
            code = self.proc.wait(timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
            try:
                while True:  # the rest of the output
                    data = os.read(self.master, 65536).decode(errors="replace")
                    if not data:
                        break
                    self.seen += data
            except OSError:
                pass
            os.close(self.master)
        return code


def node_packages(folder, packages: list[str], what: str) -> None:
    """Make sure the npm ``packages`` of ``folder``'s package.json are installed (``npm ci``), or skip
    the test, saying why: no node, no npm, or npm could not install them. ``what``: what they test."""
    import shutil
    import subprocess
    from pathlib import Path

    if shutil.which("node") is None:
        pytest.skip(f"node is not installed: {what} under node")
    if all((Path(folder) / "node_modules" / p).is_dir() for p in packages):
        return
    npm = shutil.which("npm")
    if npm is None:
        pytest.skip(f"npm is not installed: it installs {', '.join(packages)}")
    done = subprocess.run([npm, "ci", "--ignore-scripts", "--no-audit", "--no-fund"], cwd=folder,
                          capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        pytest.skip(f"npm could not install {', '.join(packages)}: " + done.stderr[-300:])
