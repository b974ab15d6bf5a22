"""``arm emulator``: serve an emulated servo chain on a pty until Ctrl-C or SIGTERM."""

from __future__ import annotations

import math
import re
import signal
import sys
import threading

from armscript.robot.errors import UsageError

from .args import finite_float


def register(sub) -> None:
    em = sub.add_parser("emulator", help="serve an emulated Dynamixel servo chain on a pseudo-terminal",
                        description="Prints 'port: /dev/pts/N' first, then serves until Ctrl-C or SIGTERM. "
                        "Any Dynamixel program can open that path like a U2D2.")
    em.add_argument("--ideal", action="store_true", help="no imperfections (no shortfall, no backlash)")
    em.add_argument("--faults", metavar="SPEC", help="e.g. drop=0.05,silence=12@3,overload=11@5,unplug@9,seed=1")
    em.add_argument("--servos", default="11-15", metavar="IDS", help="IDs: 11-15 or 11,12,15 (default 11-15)")
    em.add_argument("--initial", metavar="TICKS", help="start positions, one per servo: 2048,1396,2700,2048,3159")
    em.add_argument("--speed", type=finite_float, default=1.0, metavar="N", help="run N times faster than real time")
    em.add_argument("--factory", action="store_true",
                    help="start at the servos' factory settings (57,600 bps) instead of the OpenManipulator-X's "
                         "1 Mbps; the IDs are still --servos")
    em.add_argument("--offsets", metavar="ID:TICKS,...",
                    help="servos mounted off the profile's zero (an arm to calibrate), e.g. 12:+30,14:-17: each "
                         "reads that many ticks more at every pose; without --initial the chain starts at the zero "
                         "pose")
    em.add_argument("--control", action="store_true",
                    help="read commands from standard input, one JSON object a line: "
                         '{"grip": [ID, TICK, -1|1]} puts an object between the fingers, {"release": ID} takes it, '
                         '{"hand": [ID, TICK]} turns a servo whose torque is off by hand')
    em.add_argument("--exact-reads", metavar="FILE.npz",
                    help="when it stops, write the exact positions behind every read of Present Position: what "
                         "the encoder's whole ticks round, and the output shaft after the backlash "
                         "(docs/emulator.md; `python bench/follow.py` uses them)")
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


def parse_offsets(text: str | None, ids: list[int]) -> dict[int, float]:
    """``--offsets 12:+30,14:-17``: ticks per servo ID, for IDs of the chain, within a quarter turn."""
    out: dict[int, float] = {}
    for part in (text or "").split(","):
        if not part.strip():
            continue
        m = re.fullmatch(r"\s*(\d{1,3})\s*:\s*([+-]?\d+(?:\.\d*)?)\s*", part)
        if not m:
            raise UsageError(f"bad --offsets {text!r}", help="write ID:TICKS pairs, e.g. 12:+30,14:-17")
        sid, ticks = int(m.group(1)), float(m.group(2))
        if sid not in ids:
            raise UsageError(f"--offsets names servo {sid}, which the chain does not have",
                             help=f"the chain's servos are {', '.join(map(str, ids))}")
        if abs(ticks) > 1024:
            raise UsageError(f"--offsets {sid}:{m.group(2)} is more than a quarter turn (1024 ticks)")
        out[sid] = ticks
    return out


def run_emulator(args) -> int:
    from armscript.robot.emulator import ScaledClock, ServoChain, parse_faults

    ids = parse_ids(args.servos)
    initial = None
    if args.initial:
        try:
            ticks = [float(v) for v in args.initial.split(",")]
        except ValueError:
            raise UsageError(f"bad --initial {args.initial!r}", help="give one tick per servo: 2048,2048,...") from None
        if len(ticks) != len(ids):
            raise UsageError(f"--initial gives {len(ticks)} positions for {len(ids)} servos")
        bad = [v for v in ticks if not math.isfinite(v) or not -1_048_575 <= v <= 1_048_575]
        if bad:
            raise UsageError(f"bad --initial position {bad[0]!r}",
                             help="give a finite tick per servo, e.g. 2048 (the middle of a turn)")
        initial = dict(zip(ids, ticks))
    if not 0.1 <= args.speed <= 20:
        raise UsageError("--speed takes 0.1 to 20")
    if args.exact_reads is not None:
        from armscript.robot.files import check_output_place

        check_output_place(args.exact_reads, "exact reads")  # before serving, not when it stops
    chain = ServoChain(ids, ideal=args.ideal, faults=parse_faults(args.faults, ids), initial_ticks=initial,
                       clock=ScaledClock(args.speed), mount_offsets_ticks=parse_offsets(args.offsets, ids))
    if args.factory:
        chain.factory_settings()
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if args.exact_reads:
        chain.keep_exact_reads()
    port = chain.start()
    print(f"port: {port}", flush=True)
    kind = "ideal" if args.ideal else "realistic"
    rate = "57,600 bps (factory)" if args.factory else "1 Mbps"
    sys.stderr.write(f"emulating {kind} XM430-W350 servos {args.servos} at {port}, {rate}; Ctrl-C to stop\n")
    if args.control:
        threading.Thread(target=_read_control, args=(chain, stop), daemon=True).start()
    try:
        while not stop.wait(0.05):
            if chain.unplugged:
                sys.stderr.write("the emulated port was unplugged (fault spec); stopping\n")
                break
    finally:
        chain.stop()
        if args.exact_reads:
            count = chain.save_exact_reads(args.exact_reads)
            sys.stderr.write(f"wrote {count:,} exact reads to {args.exact_reads}\n")
    return 0


def _read_control(chain, stop: threading.Event) -> None:
    """Commands from standard input (``--control``); the end of input stops the emulator."""
    import json

    for line in sys.stdin:
        try:
            cmd = json.loads(line)
            if "grip" in cmd:
                sid, tick, closing = cmd["grip"]
                chain.grip_object(int(sid), float(tick), int(closing))
            elif "release" in cmd:
                chain.release_object(int(cmd["release"]))
            elif "hand" in cmd:
                sid, tick = cmd["hand"]
                if not chain.move_by_hand(int(sid), float(tick)):
                    sys.stderr.write(f"emulator: servo {int(sid)} holds its goal (torque on): the hand cannot turn it\n")
        except (ValueError, KeyError, TypeError) as exc:
            sys.stderr.write(f"emulator: ignored a bad control line ({exc})\n")
    stop.set()
