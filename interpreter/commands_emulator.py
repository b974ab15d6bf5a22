"""``arm emulator``: serve an emulated servo chain on a pty until Ctrl-C or SIGTERM."""

from __future__ import annotations

import re
import signal
import sys
import threading

from armscript.robot.errors import UsageError


def register(sub) -> None:
    em = sub.add_parser("emulator", help="serve an emulated Dynamixel servo chain on a pseudo-terminal",
                        description="Prints 'port: /dev/pts/N' first, then serves until Ctrl-C or SIGTERM. "
                        "Any Dynamixel program can open that path like a U2D2.")
    em.add_argument("--ideal", action="store_true", help="no imperfections (no shortfall, no backlash)")
    em.add_argument("--faults", metavar="SPEC", help="e.g. drop=0.05,silence=12@3,overload=11@5,unplug@9,seed=1")
    em.add_argument("--servos", default="11-15", metavar="IDS", help="IDs: 11-15 or 11,12,15 (default 11-15)")
    em.set_defaults(handler=run_emulator)


def parse_ids(text: str) -> list[int]:
    ids: list[int] = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d{1,3})\s*(?:-\s*(\d{1,3})\s*)?", part)
        if not m:
            raise UsageError(f"bad servo IDs {text!r}", help="write a range 11-15 or a list 11,12,15")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if lo > hi or hi > 252:
            raise UsageError(f"bad servo IDs {text!r}", help="IDs go from 0 to 252, ranges low-high")
        ids.extend(range(lo, hi + 1))
    if len(set(ids)) != len(ids):
        raise UsageError(f"servo IDs repeat in {text!r}")
    return ids


def run_emulator(args) -> int:
    from armscript.robot.emulator import ServoChain, parse_faults

    chain = ServoChain(parse_ids(args.servos), ideal=args.ideal, faults=parse_faults(args.faults))
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    port = chain.start()
    print(f"port: {port}", flush=True)
    kind = "ideal" if args.ideal else "realistic"
    sys.stderr.write(f"emulating {kind} XM430-W350 servos {args.servos} at {port}; Ctrl-C to stop\n")
    try:
        while not stop.wait(0.2):
            if chain.unplugged:
                sys.stderr.write("the emulated port was unplugged (fault spec); stopping\n")
                break
    finally:
        chain.stop()
    return 0
