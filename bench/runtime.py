"""The streaming loop's cost against the bus it drives, and its lateness at 100 Hz, in one run.

1. Software time: cycles of [sync write of 5 goals + (fast) sync read of the state] back to back
   against `arm emulator --ideal` in its own process (answering at once, return delay 0), against
   the time the same bytes take on a 1 Mbps bus. Target: software <= 10 % of the bus time.
2. Lateness: `arm run --port` of a 10 s program against the same emulator, at the real 100 Hz.
   Target: p99 lateness <= 1 ms.

    python bench/runtime.py [--cycles 2000]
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
repeat 3 {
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cycles", type=int, default=2000)
    args = ap.parse_args()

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
        bus.close()
        software = float(np.median(per_cycle))
        wire = bus_bytes(5, fast=bus.fast_read) * 10 / robot.profile.baud_rate
        print(f"one cycle (sync write + {'fast ' if bus.fast_read else ''}sync read, 5 servos):")
        print(f"  software with an emulator answering at once: median {software * 1e6:.0f} us, "
              f"p99 {np.percentile(per_cycle, 99) * 1e6:.0f} us")
        print(f"  the same bytes on a 1 Mbps bus: {wire * 1e6:.0f} us ({bus_bytes(5, fast=bus.fast_read)} bytes)")
        ratio = software / wire
        print(f"  software / bus time: {ratio:.0%} (target <= 10%: {'met' if ratio <= 0.10 else 'NOT met'})")

        with tempfile.TemporaryDirectory() as tmp:
            prog = Path(tmp) / "bench.arm"
            prog.write_text(PROGRAM)
            out = subprocess.run([sys.executable, "-m", "armscript.interpreter", "run", str(prog), "--port", port,
                                  "--json", "--quiet"], capture_output=True, text=True)
        summary = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"streaming at 100 Hz ({summary['cycles']} cycles): lateness p99 {summary['lateness_p99_ms']:.2f} ms, "
              f"worst {summary['lateness_max_ms']:.2f} ms (target p99 <= 1 ms: "
              f"{'met' if summary['lateness_p99_ms'] <= 1.0 else 'NOT met'})")
    finally:
        emu.terminate()
        emu.wait(timeout=5)


if __name__ == "__main__":
    main()
