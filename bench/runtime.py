"""The streaming loop's cost against the bus it drives, and its lateness at 100 Hz, in one run.

1. Software time: cycles of [sync write of 5 goals + (fast) sync read of the state] back to back
   against `arm emulator --ideal` in its own process (answering at once, return delay 0), against
   the time the same bytes take on a 1 Mbps bus. Target: software <= 10 % of the bus time.
2. Lateness against the machine: `arm run --port` of a program against the same emulator, at the
   real 100 Hz, and, just before and just after it, a bare Python loop in its own process that
   only sleeps to the same 10 ms deadlines (the same sleep and the same restart-after-a-stall
   rule). The machine's own stalls show in both; what armscript adds is the difference.
   Target: p99 lateness added by armscript <= 1 ms.

    python bench/runtime.py [--cycles 2000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

PROGRAM = """robot "openmanipulator-x"
settings { pitch -60 deg }
repeat REPEATS {
  move to (200, 0, 60)
  move to (180, 80, 80)
  move to (160, -80, 100)
}
home
"""


def bus_bytes(n_servos: int, goal_len: int = 4, state_len: int = 14, fast: bool = True) -> int:
    """Bytes on the wire for one cycle (Protocol 2.0, before stuffing)."""
    sync_write = 10 + 4 + n_servos * (1 + goal_len)  # header..inst, addr, len, [id data], crc
    read_request = 10 + 4 + n_servos
    if fast:
        reply = 8 + n_servos * (state_len + 4)  # header, id, len, inst; [err id data crc] each
    else:
        reply = n_servos * (11 + state_len)
    return sync_write + read_request + reply


class InstantPort:
    """A stand-in for the serial port that answers every read request at once with the bytes the
    emulator answered it with (recorded in the same run): what is left is pure software."""

    def __init__(self, real, replies: dict):
        self.real, self.replies, self.pending = real, replies, b""

    def __getattr__(self, name):
        return getattr(self.real, name)

    def clearPort(self):
        self.pending = b""

    def writePort(self, packet):
        self.pending = self.replies.get(bytes(packet[7:8]), b"")
        return len(packet)

    def readPort(self, length):
        out, self.pending = self.pending[:length], self.pending[length:]
        return out

    def getBytesAvailable(self):
        return len(self.pending)


def record_replies(port_path: str) -> dict:
    """The emulator's reply to each kind of read the loop sends, by instruction byte."""
    import os
    import select

    from armscript.robot import protocol as p

    fd = os.open(port_path, os.O_RDWR | os.O_NOCTTY)
    replies = {}
    try:
        import tty

        tty.setraw(fd)
        start, length = 122, 14
        ids = bytes([11, 12, 13, 14, 15])
        for inst in (p.FAST_SYNC_READ, p.SYNC_READ):
            os.write(fd, p.instruction_packet(p.BROADCAST_ID, inst, bytes([start, 0, length, 0]) + ids))
            data, deadline = b"", time.monotonic() + 0.5
            while time.monotonic() < deadline:
                if select.select([fd], [], [], 0.05)[0]:
                    data += os.read(fd, 4096)
            replies[bytes([inst])] = data
    finally:
        os.close(fd)
    return replies


def software_only(bus, replies: dict, cycles: int) -> float:
    """Median cycle time with the instant port: the SDK's and armscript's own work."""
    real = bus.port
    bus.port = InstantPort(real, replies)
    for attr in ("_goal_writer", "_current_writer", "_state_reader", "_error_reader"):
        getattr(bus, attr).port = bus.port
    goals = np.full(5, 2048)
    times = []
    for _ in range(cycles):
        t0 = time.perf_counter()
        bus.write_goals(goals)
        bus.read_state()
        times.append(time.perf_counter() - t0)
    bus.port = real
    for attr in ("_goal_writer", "_current_writer", "_state_reader", "_error_reader"):
        getattr(bus, attr).port = real
    return float(np.median(times))


def bare_loop(cycles: int, period_s: float) -> list[float]:
    """Lateness (s) of each cycle of a loop that does nothing but sleep to deadlines ``period_s``
    apart, with the runtime's own sleep and its rule of restarting the schedule after a stall."""
    from armscript.robot.runtime import HostClock

    clock = HostClock()
    late = []
    deadline = clock.now()
    for _ in range(cycles):
        now = clock.now()
        late.append(max(0.0, now - deadline))
        if now - deadline > period_s:
            deadline = now
        deadline += period_s
        clock.sleep_until(deadline)
    return late


def bare_loop_p99_ms(cycles: int, period_s: float) -> tuple[float, float]:
    """(p99, worst) lateness in ms of ``bare_loop`` run in a fresh process, as `arm run` runs."""
    out = subprocess.run([sys.executable, __file__, "--bare-loop", str(cycles), "--period", repr(period_s)],
                         capture_output=True, text=True, check=True)
    late = np.array(json.loads(out.stdout))
    return float(np.percentile(late, 99) * 1000), float(late.max() * 1000)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cycles", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3, help="rounds of the streamed program (about 3 s each)")
    ap.add_argument("--bare-loop", type=int, metavar="N", help=argparse.SUPPRESS)
    ap.add_argument("--period", type=float, default=0.01, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.bare_loop:
        print(json.dumps(bare_loop(args.bare_loop, args.period)))
        return

    from armscript.robot import load_robot
    from armscript.robot.bus import DynamixelBus

    emu = subprocess.Popen([sys.executable, "-m", "armscript.interpreter", "emulator", "--ideal"],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        port = emu.stdout.readline().split(":", 1)[1].strip()
        robot = load_robot()
        bus = DynamixelBus(port, robot.profile)
        bus.open()
        bus.ping_all()
        bus.setup(robot.profile.control_period_s)
        goals = np.full(5, 2048)
        for _ in range(50):  # warm up
            bus.write_goals(goals)
            bus.read_state()
        per_cycle = []
        for _ in range(args.cycles):
            t0 = time.perf_counter()
            bus.write_goals(goals)
            bus.read_state()
            per_cycle.append(time.perf_counter() - t0)
        with_emulator = float(np.median(per_cycle))
        replies = record_replies(port)
        software = software_only(bus, replies, args.cycles)
        bus.close()
        wire = bus_bytes(5, fast=bus.fast_read) * 10 / robot.profile.baud_rate
        print(f"one cycle (sync write + {'fast ' if bus.fast_read else ''}sync read, 5 servos):")
        print(f"  through the pty to the emulator in its own process: median {with_emulator * 1e6:.0f} us, "
              f"p99 {np.percentile(per_cycle, 99) * 1e6:.0f} us")
        print(f"  software alone (the SDK and armscript, replies at once): median {software * 1e6:.0f} us")
        print(f"  the same bytes on a 1 Mbps bus: {wire * 1e6:.0f} us ({bus_bytes(5, fast=bus.fast_read)} bytes)")
        ratio = software / wire
        print(f"  software / bus time: {ratio:.0%} (target <= 10%: {'met' if ratio <= 0.10 else 'NOT met'})")

        with tempfile.TemporaryDirectory() as tmp:
            prog = Path(tmp) / "bench.arm"
            prog.write_text(PROGRAM.replace("REPEATS", str(args.repeats)))
            period = robot.profile.control_period_s
            before = bare_loop_p99_ms(300 * args.repeats, period)
            out = subprocess.run([sys.executable, "-m", "armscript.interpreter", "run", str(prog), "--port", port,
                                  "--json", "--quiet"], capture_output=True, text=True)
            after = bare_loop_p99_ms(300 * args.repeats, period)
        summary = json.loads(out.stdout.strip().splitlines()[-1])
        bare_p99 = (before[0] + after[0]) / 2
        added = summary["lateness_p99_ms"] - bare_p99
        print(f"a bare sleep loop at 100 Hz on this machine, before and after: lateness p99 {before[0]:.2f} / "
              f"{after[0]:.2f} ms, worst {before[1]:.2f} / {after[1]:.2f} ms")
        print(f"streaming at 100 Hz ({summary['cycles']} cycles): lateness p99 {summary['lateness_p99_ms']:.2f} ms, "
              f"worst {summary['lateness_max_ms']:.2f} ms; the host stalled {summary['stalls']} times, "
              f"{summary['slip_s']:.2f} s of slip")
        print(f"  p99 lateness added by armscript: {added:+.2f} ms (target <= 1 ms: "
              f"{'met' if added <= 1.0 else 'NOT met'})")
    finally:
        emu.terminate()
        emu.wait(timeout=5)


if __name__ == "__main__":
    main()
