"""``arm run`` and ``arm ports``: make the arm do a program, on hardware or on the emulator."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

from armscript.robot.errors import ArmError, UsageError
from armscript.robot.files import check_path, refuse_overwriting

from ..wording import counted
from .args import finite_float, settle_tolerance_ticks

#: The baud rates both the XM430 (Baud Rate register) and the SDK's PortHandler accept.
BAUD_RATES = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)


def register(sub) -> None:
    rn = sub.add_parser("run", help="run a program (or a compiled timeline) on the arm or the built-in emulator",
                        description="Check and compile a program (or load a .npz timeline), validate it against "
                        "the robot profile, then stream it to the servos. With no --port it runs on the built-in "
                        "emulator of the servo chain. Ctrl-C stops and holds the arm where it is.")
    rn.add_argument("program", metavar="PROG.arm|TIMELINE.npz")
    rn.add_argument("--port", help="serial port of the U2D2 (see `arm ports`), or auto (the one U2D2 present); "
                    "default: the built-in emulator")
    rn.add_argument("--baud", type=int, help="baud rate (default: the profile's, 1,000,000)")
    rn.add_argument("--robot", metavar="PROFILE",
                    help="robot profile (a built-in name or a .toml file) to check and run with; for a program it "
                    "replaces the `robot` line, for a timeline it must be the one it was compiled for "
                    "(default: the program's `robot` line, or openmanipulator-x for a timeline)")
    rn.add_argument("--emulator-faults", metavar="SPEC", help="faults for the built-in emulator, e.g. drop=0.05")
    rn.add_argument("--ideal-emulator", action="store_true", help="an emulator without imperfections")
    rn.add_argument("--emulator-without-objects", action="store_true",
                    help="the built-in emulator's grips find nothing (to see the grip check stop the run)")
    rn.add_argument("--emulator-exact-reads", metavar="FILE.npz",
                    help="the built-in emulator writes the exact positions behind every read (`arm emulator "
                         "--exact-reads`): with --log, what the servos and the tool did between the ticks")
    rn.add_argument("--emulator-speed", type=finite_float, default=1.0, metavar="N",
                    help="run the built-in emulator and the stream N times faster than real time")
    rn.add_argument("--log", metavar="RUN.npz", help="save every goal sent and every position read")
    rn.add_argument("--release", action="store_true", help="turn torque off at the end (default: hold)")
    rn.add_argument("--no-follow", action="store_true",
                    help="no running correction: what the load leaves is corrected only at the end of a move "
                         "(to compare; docs/runtime.md)")
    rn.add_argument("--no-lead", action="store_true",
                    help="send each goal at its own time, not early by the servos' streaming lag (to compare)")
    rn.add_argument("--no-feedback", action="store_true",
                    help="lead from where the plan is, not from where the servos were read (to compare)")
    rn.add_argument("--no-load-model", action="store_true",
                    help="no feed-forward of the arm's weight from the profile's [load]; the running correction "
                         "alone follows the load (to compare)")
    rn.add_argument("--settle-tolerance", type=settle_tolerance_ticks, default=1, metavar="TICKS",
                    help="the end-of-move correction goes on until every joint reads within TICKS of its "
                         "target, or 1 s (default 1; a tick is 0.088 deg, 0.3-0.5 mm at the tool)")
    rn.add_argument("--from", dest="from_line", metavar="LINE",
                    help="start at this source line of the program (LINE or FILE:LINE): the arm approaches the "
                         "pose the program has there; the world is as the program has made it by then")
    rn.add_argument("--speed", default="100%", metavar="PERCENT",
                    help="speed override, 10%%..100%% (default 100%%): the whole program plays this much slower; "
                         "25%% is the advised first run on a real arm")
    rn.add_argument("--progress", choices=["auto", "line", "json", "none"], default="auto")
    rn.add_argument("--quiet", action="store_true", help="no progress, only errors and the summary")
    rn.add_argument("--json", action="store_true", help="print the closing summary as JSON on stdout")
    rn.set_defaults(handler=run_run)

    ps = sub.add_parser("ports", help="list the serial ports, marking likely U2D2 adapters")
    ps.add_argument("--json", action="store_true")
    ps.set_defaults(handler=run_ports)


def _timeline_for(path: str, robot_name: str | None):
    """(timeline, robot) for a program or a timeline file, with the robot profile the user chose:
    ``--robot``, else the program's ``robot`` line, else the default profile. A timeline is never
    trusted to pick its own profile (validation refuses one compiled for another)."""
    from armscript.robot import load_robot

    from ..language.checker.core import DEFAULT_ROBOT
    from ..planning import timeline as tl
    from .program import build

    from ..language.source import STDIN

    if path == STDIN:  # (check and fmt read the standard input; a run reads the keys there)
        raise UsageError("arm run reads a program or a timeline from a file, not the standard input",
                         help="save it first, or compile it: `arm compile - -o prog.npz`, then `arm run prog.npz`")
    check_path(path, "program or timeline")
    robot = load_robot(robot_name) if robot_name else None
    if Path(path).suffix.lower() == ".arm":
        built = build(path, robot, compiling=True)
        if built is None:
            return None, None
        checked, dry = built
        return tl.compile_timeline(checked, dry), checked.robot
    t = tl.load(path)
    return t, robot or load_robot(DEFAULT_ROBOT)


class _EmulatorHooks:
    """Puts the object the plan grips between the emulated fingers (``chain`` is a ServoChain or
    an ``_EmulatorProcess``: both take grip_object and release_object)."""

    def __init__(self, chain, profile, objects: bool = True):
        self.chain, self.profile, self.objects = chain, profile, objects

    def on_grip(self, width_mm: float) -> None:
        from armscript.robot import servo_map

        if not self.objects:
            return  # nothing between the fingers: the grip closes on air
        g = self.profile.gripper
        tick = float(servo_map.gripper_mm_to_ticks(g, width_mm))
        closing = -1 if g.closed_tick < g.open_tick else 1
        self.chain.grip_object(g.servo_id, tick, closing)

    def on_release(self) -> None:
        self.chain.release_object(self.profile.gripper.servo_id)


class _EmulatorProcess:
    """`arm emulator --control` in its own process: a servo chain that does not share this
    interpreter, as real servos do not."""

    def __init__(self, robot, ideal: bool, faults: str | None, speed: float, at_zero: bool = False,
                 offsets: str | None = None, exact_reads: str | None = None):
        """At the profile's home pose; ``at_zero``: at the zero pose (every servo at 2048), with
        ``offsets`` (``arm emulator --offsets``: servos mounted off zero) added; ``exact_reads``:
        the file its exact reads go to when it stops (``arm emulator --exact-reads``)."""
        import subprocess

        home = robot.joints_to_ticks([robot.profile.home_rad])[0]
        initial = list(home) + [robot.profile.gripper.open_tick]
        ids = ",".join(str(i) for i in robot.profile.servo_ids)
        cmd = [sys.executable, "-m", "armscript.interpreter", "emulator", "--control", "--servos", ids,
               "--speed", repr(speed)]
        if at_zero:
            cmd += ["--offsets", offsets] if offsets else []
        else:
            cmd += ["--initial", ",".join(str(int(t)) for t in initial)]
        if ideal:
            cmd.append("--ideal")
        if faults:
            cmd += ["--faults", faults]
        if exact_reads:
            cmd += ["--exact-reads", exact_reads]
        self.exact_reads = exact_reads
        # its own session: a Ctrl-C at the terminal reaches the runtime (which stops and holds), not
        # the servos, as with real hardware
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, start_new_session=True)
        first = self.proc.stdout.readline()
        if not first.startswith("port: "):
            err = self.proc.stderr.read()
            raise UsageError(f"the built-in emulator did not start: {err.strip() or first.strip()}")
        self.port = first.split(":", 1)[1].strip()

    def _send(self, obj) -> None:
        try:
            self.proc.stdin.write(json.dumps(obj) + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            pass  # the emulator is gone (an unplug fault): the runtime finds out on the bus

    def grip_object(self, servo_id: int, tick: float, closing: int) -> None:
        self._send({"grip": [servo_id, tick, closing]})

    def release_object(self, servo_id: int) -> None:
        self._send({"release": servo_id})

    def move_by_hand(self, servo_id: int, tick: float) -> None:
        self._send({"hand": [servo_id, tick]})

    def stop(self) -> str | None:
        """Stop the process (its exact reads written first); returns what went wrong writing them,
        if anything."""
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout=60 if self.exact_reads else 3)
        except Exception:  # noqa: BLE001
            self.proc.kill()
            return "the emulator did not stop in time" if self.exact_reads else None
        if self.exact_reads and self.proc.returncode != 0:
            lines = [ln.strip() for ln in self.proc.stderr.read().splitlines() if ln.strip()]
            errors = [k for k, ln in enumerate(lines) if ln.startswith("error: ")]
            if not errors:
                return lines[-1] if lines else f"the emulator ended with exit code {self.proc.returncode}"
            said = lines[errors[-1]].removeprefix("error: ")  # the error, with its help after it
            helps = [ln.removeprefix("help: ") for ln in lines[errors[-1] + 1:] if ln.startswith("help: ")]
            return said + (f" ({helps[0]})" if helps else "")
        return None


class _KeyReader:
    """On a terminal, during a run: space pauses and resumes, + and - change the speed override by
    10 %, s plays one segment and pauses (``robot.run_control``). The terminal is put in cbreak
    mode (keys come without Enter; Ctrl-C still interrupts) and restored at the end."""

    HINT = "keys: space pause/resume, + / - speed, s one segment, Ctrl-C stop"

    def __init__(self, control):
        import threading

        self.control = control
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._saved = None

    def start(self) -> None:
        import termios
        import tty

        fd = sys.stdin.fileno()
        try:
            self._saved = termios.tcgetattr(fd)
            tty.setcbreak(fd)
        except (termios.error, OSError):
            self._saved = None
            return
        sys.stderr.write(self.HINT + "\n")
        self._thread.start()

    def _read(self) -> None:
        import select

        fd = sys.stdin.fileno()
        while not self._done.is_set():
            try:
                ready, _, _ = select.select([fd], [], [], 0.1)
                if not ready:
                    continue
                ch = os.read(fd, 1).decode(errors="replace")
            except OSError:
                return
            if not ch:
                return
            said = self.control.key(ch)
            if said:
                sys.stderr.write(f"\n[{said}]\n")
                sys.stderr.flush()

    def stop(self) -> None:
        import termios

        self._done.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1)
        if self._saved is not None:
            try:
                termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, self._saved)
            except (termios.error, OSError):
                pass


def first_row_of_line(timeline, spec: str) -> int:
    """``--from LINE`` (or ``FILE:LINE``): the row the first command at or after that line of the
    program starts from (a task's commands count at the line that calls the task); bad usage if
    there is none."""
    import numpy as np

    file, _, line_text = str(spec).rpartition(":")
    try:
        line = int(line_text)
    except ValueError:
        raise UsageError(f"--from {spec}: not a line number", help="give the program's line, e.g. --from 12") from None
    lines = []
    for k, seg in enumerate(timeline.segments):
        where = seg["calls"][0] if seg["calls"] else f"{seg['file']}:{seg['line']}"  # in the program itself
        seg_file, _, seg_line = where.rpartition(":")
        lines.append(int(seg_line))
        if (not file or Path(seg_file).name == Path(file).name) and int(seg_line) >= line:
            rows = np.flatnonzero(timeline.segment == k)
            if rows.size:
                return int(max(rows[0] - 1, 0))  # the row before its first: where the command starts from
    program = {Path(seg["file"]).name for seg in timeline.segments}
    if file and Path(file).name not in program:
        raise UsageError(f"--from {spec}: {file} is not the program ({', '.join(sorted(program))})",
                         help=f"give a line of it, e.g. --from {min(lines, default=1)}")
    raise UsageError(f"--from {spec}: no command of the program at or after that line",
                     help=f"its commands are on lines {min(lines, default=0)} to {max(lines, default=0)}")


def check_baud(baud: int | None) -> None:
    """``--baud``: None (the profile's) or a rate both the XM430 and the SDK take; else bad usage."""
    if baud is not None and baud not in BAUD_RATES:
        raise UsageError(f"--baud {baud} is not a Dynamixel baud rate",
                         help="use one of " + ", ".join(f"{b:,}" for b in BAUD_RATES) + " (the OpenManipulator-X "
                         "uses 1,000,000)")


def speed_override(text: str) -> float:
    """``--speed 25%`` (or ``25``) as a share of the planned speed, 0.1..1; else bad usage."""
    raw = str(text).strip().removesuffix("%").strip()
    try:
        percent = float(raw)
    except ValueError:
        percent = float("nan")
    if not 10.0 <= percent <= 100.0:  # False for NaN too
        raise UsageError(f"--speed {text}: the speed override takes 10% to 100%",
                         help="for example --speed 25% for a first, careful run on a real arm")
    return percent / 100.0


def resolve_port(port: str | None) -> str | None:
    """``--port``: a device path, ``auto`` (the one U2D2 present, said on stderr), or None (the
    built-in emulator)."""
    if port != "auto":
        return port
    from armscript.robot.bus import auto_port

    device = auto_port()
    sys.stderr.write(f"--port auto: the U2D2 at {device}\n")
    return device


def open_bus(robot, port_arg: str | None, baud: int | None, emulator_note: str, **emulator):
    """(bus, chain): a bus (not yet open) on ``--port`` (``auto`` resolved), or, with none, on a
    built-in emulator started with ``emulator`` (``_EmulatorProcess``'s options; ``chain`` is it,
    else None), said on stderr as ``emulator_note`` with ``{port}`` filled in. An emulated servo is
    a process the OS can deschedule: its bus gives it room to answer late, as it does to any
    ``--port`` that is a pseudo-terminal (`arm emulator` in another terminal, a bridge); a real
    port keeps the SDK's timeouts, and its latency timer is checked."""
    from armscript.robot.bus import EMULATOR_REPLY_MARGIN_MS, DynamixelBus, is_pseudo_terminal, latency_timer_warnings

    chain = None
    port = resolve_port(port_arg)
    software = port is not None and is_pseudo_terminal(port)
    if port is None:
        emulator.setdefault("ideal", False)
        emulator.setdefault("faults", None)
        emulator.setdefault("speed", 1.0)
        chain = _EmulatorProcess(robot, **emulator)
        port = chain.port
        sys.stderr.write(emulator_note.format(port=port) + "\n")
        software = True
    elif not software:
        for w in latency_timer_warnings():
            sys.stderr.write(f"warning: {w}\n")
    bus = DynamixelBus(port, robot.profile, baud=baud, reply_margin_ms=EMULATOR_REPLY_MARGIN_MS if software else 0.0)
    return bus, chain


def run_run(args) -> int:
    from armscript.robot.runtime import (
        STALL_WARNING_S, RunOptions, Runtime, ignore_stop_signals, install_interrupt,
    )

    from ..planning import timeline as tl

    if args.port and (args.emulator_faults or args.ideal_emulator or args.emulator_speed != 1.0
                      or args.emulator_without_objects or args.emulator_exact_reads is not None):
        raise UsageError("--emulator-faults, --ideal-emulator, --emulator-speed, --emulator-without-objects and "
                         "--emulator-exact-reads are for the built-in emulator, not --port")
    check_baud(args.baud)
    if not 0.1 <= args.emulator_speed <= 20:
        raise UsageError("--emulator-speed takes 0.1 to 20")
    share = args.speed_share = speed_override(args.speed)
    from armscript.robot.emulator import parse_faults

    if args.emulator_faults:
        parse_faults(args.emulator_faults)  # a bad spec is bad usage, before anything runs
    if args.log is not None:  # an empty path is bad usage, not no log
        refuse_overwriting(args.log, [args.program], "log")
    if args.emulator_exact_reads is not None:
        refuse_overwriting(args.emulator_exact_reads, [args.program, args.log], "exact reads")
    timeline, robot = _timeline_for(args.program, args.robot)
    if args.emulator_faults:  # now that the chain's servos are known
        parse_faults(args.emulator_faults, list(robot.profile.servo_ids))
    if timeline is None:
        return 1
    tl.validate(timeline, robot, args.program)
    start_row = args.start_row = first_row_of_line(timeline, args.from_line) if args.from_line else 0
    kind = "ideal" if args.ideal_emulator else "realistic"
    # on the built-in emulator its exact positions are always kept, for the summary's figure
    # between the ticks; in a scratch folder unless --emulator-exact-reads names a file
    scratch = tempfile.TemporaryDirectory(prefix="arm-run-") if not args.port and not args.emulator_exact_reads else None
    exact_path = args.emulator_exact_reads or (os.path.join(scratch.name, "exact.npz") if scratch else None)
    bus, chain = open_bus(robot, args.port, args.baud,
                          f"no --port: running on the built-in emulator ({kind} XM430 chain at {{port}})",
                          ideal=args.ideal_emulator, faults=args.emulator_faults, speed=args.emulator_speed,
                          exact_reads=exact_path)
    port = bus.port_path
    args.time_scale = args.emulator_speed if chain is not None else 1.0  # (the summary says it)
    options = RunOptions(release=args.release, progress="none" if args.quiet else args.progress,
                         time_scale=args.time_scale, speed_share=share,
                         start_row=start_row, follow=not args.no_follow, lead=not args.no_lead,
                         load_model=not args.no_load_model, feedback=not args.no_feedback,
                         settle_tolerance_ticks=args.settle_tolerance)
    hooks = _EmulatorHooks(chain, robot.profile, objects=not args.emulator_without_objects) if chain else None
    runtime = Runtime(timeline, robot, bus, options, hooks=hooks)
    # Ctrl-C, SIGTERM, SIGHUP and SIGQUIT stop the stream and hold. They stay caught to the end of
    # the command (a late one only says the stop is under way), so a second Ctrl-C can cut neither
    # the safe stop, nor the log, nor the summary short.
    install_interrupt(runtime)
    keys = _KeyReader(runtime.control) if sys.stdin is not None and sys.stdin.isatty() else None
    try:
        if keys is not None:
            keys.start()
        report = runtime.run()
    finally:
        if keys is not None:
            keys.stop()
        if chain is not None:
            problem = chain.stop()
            if problem and not scratch:
                sys.stderr.write(f"warning: could not write the exact reads: {problem}\n")
    if chain is not None and exact_path:
        from armscript.robot.emulator.exact_reads import largest_deviation_mm

        args.exact_deviation_mm = largest_deviation_mm(exact_path, robot, timeline, report)
    if scratch is not None:
        scratch.cleanup()
    if args.log:
        try:
            report.save_log(args.log, {"program": args.program, "timeline_digest": timeline.digest,
                                       "motion_digest": timeline.motion_digest(),
                                       "port": port, "emulator": chain is not None})
        except ArmError as exc:
            sys.stderr.write(f"warning: could not write the log: {exc.message}\n")
    if chain is None and report.longest_stall_s > STALL_WARNING_S:
        report.warnings.append(f"the computer stalled for {report.longest_stall_s * 1000:.0f} ms at "
                               f"{report.longest_stall_at}: the arm paused there and went on later (no jump); "
                               "close other programs, or use a less busy computer for the arm")
    if chain is None and report.longest_bus_wait_s > STALL_WARNING_S:
        report.warnings.append(f"servo answers went missing: the run waited {report.longest_bus_wait_s * 1000:.0f} ms "
                               f"for them at {report.longest_bus_wait_at} (the arm paused there and went on later, no "
                               "jump); check the cables, the U2D2 and the power supply")
    _print_summary(args, timeline, report)
    ignore_stop_signals()  # the run is over and the arm holds: a late Ctrl-C must not kill the exit
    return report.exit_code


def _compensation(args) -> dict[str, bool]:
    """Which of the runtime's compensations the run had on (docs/runtime.md, "In time")."""
    off = {flag: bool(getattr(args, flag, False)) for flag in ("no_lead", "no_feedback", "no_follow", "no_load_model")}
    return {"lead": not off["no_lead"], "feedback": not (off["no_feedback"] or off["no_lead"] or off["no_follow"]),
            "follow": not off["no_follow"], "load_model": not (off["no_load_model"] or off["no_follow"])}


def _print_summary(args, timeline, report) -> None:
    exact_mm = getattr(args, "exact_deviation_mm", None)  # on the built-in emulator (run_run)
    worst_settle = max(report.settles, key=lambda s: abs(s.error_ticks).max(), default=None)
    summary = {
        "completed": report.completed, "stopped_at": report.stopped_at or None, "reason": report.stop_reason or None,
        "planned_s": round(timeline.duration_s, 3), "speed_share": getattr(args, "speed_share", 1.0),
        "run_s": round(report.duration_s, 3), "cycles": report.cycles,
        "lateness_p99_ms": round(report.lateness_ms(99), 3), "lateness_max_ms": round(report.lateness_ms(100), 3),
        "settle_points": len(report.settles),
        "settle_worst_ticks": int(abs(worst_settle.error_ticks).max()) if worst_settle else 0,
        "settle_worst_mm": round(worst_settle.error_mm, 3) if worst_settle else 0.0,
        "max_deviation_mm": round(report.max_deviation_mm, 3), "max_deviation_at": report.max_deviation_at or None,
        "deviation_after_stalls_mm": round(report.deviation_after_stalls_mm, 3),
        "deviation_reads": report.deviation_reads,  # the reads max_deviation_mm is over (0: not measured)
        # the same by the built-in emulator's exact positions (None on a real arm: an encoder reads whole ticks)
        "max_exact_deviation_mm": None if exact_mm is None else round(exact_mm, 3),
        "compensation": _compensation(args),
        "settles": [{"line": st.line, "error_ticks": [int(v) for v in st.error_ticks], "error_mm": round(st.error_mm, 3),
                     "corrections": st.tries} for st in report.settles],
        "missed_reads": report.missed_reads, "reads_asked_again": report.reads_asked_again,
        "slip_s": round(report.slip_s, 3), "stalls": report.stalls,
        "longest_stall_ms": round(report.longest_stall_s * 1000, 1), "longest_stall_at": report.longest_stall_at or None,
        "bus_waits": report.bus_waits, "longest_bus_wait_ms": round(report.longest_bus_wait_s * 1000, 1),
        "longest_bus_wait_at": report.longest_bus_wait_at or None,
        "warnings": list(report.warnings),
    }
    if args.json:
        print(json.dumps(summary))
    if not report.completed:
        where = f" at {report.stopped_at}" if report.stopped_at else ""
        if report.stop_reason == "interrupted":
            sys.stderr.write(f"stopped{where}: interrupted; the arm holds where it is\n")
        elif not len(report.sent_t):  # no goal went out: the arm never moved
            sys.stderr.write(f"error: the run could not start: {report.stop_reason}\n")
        else:
            sys.stderr.write(f"error: the run stopped{where}: {report.stop_reason}\n")
    if args.json:
        return
    out = sys.stdout if report.completed else sys.stderr
    share = getattr(args, "speed_share", 1.0)
    start = getattr(args, "start_row", 0)
    left_s = timeline.duration_s - float(timeline.t_s[start])  # from --from's line on
    planned = (f"{left_s:.1f} s planned" if share == 1.0 else
               f"{left_s / share:.1f} s planned at {share:.0%} speed, {left_s:.1f} s at 100%")
    if start:
        planned += f" from {timeline.line_of(start + 1)}"
    fast = getattr(args, "time_scale", 1.0)  # the built-in emulator's clock, --emulator-speed
    if fast != 1.0:
        planned += f"; {left_s / share / fast:.1f} s at the emulator's {fast:g}×"
    if not report.cycles:  # stopped before the program's first cycle: no figures of it to give
        moved = "the approach to its first pose moved the arm" if len(report.sent_t) else "the arm did not move"
        out.write(f"ran: none of the program ({planned}); {moved}\n")
        for w in report.warnings:
            sys.stderr.write(f"warning: {w}\n")
        return
    out.write(f"{'done' if report.completed else 'ran'}: {report.duration_s:.1f} s ({planned}), "
              f"{counted(report.cycles, 'cycle')}; lateness p99 {summary['lateness_p99_ms']:.2f} ms, worst "
              f"{summary['lateness_max_ms']:.2f} ms\n")
    if report.settles:
        worst = summary["settle_worst_ticks"]
        corrected = sum(1 for s in report.settles if s.tries)
        out.write(f"settled {counted(len(report.settles), 'point')} ({corrected} needed the correction), worst "
                  f"{counted(worst, 'tick')} ({summary['settle_worst_mm']:.2f} mm at the tool) at "
                  f"{worst_settle.line}\n")
    if report.slip_s >= 0.01:
        held = []  # what held the run up: the host, the bus's wait for answers that did not come in time, or both
        if report.stalls:
            held.append(f"the host stalled {counted(report.stalls, 'time')} (longest {summary['longest_stall_ms']:.0f} "
                        f"ms at {report.longest_stall_at})")
        if report.bus_waits:
            held.append(f"the bus waited for answers that did not come in time {counted(report.bus_waits, 'time')} (longest "
                        f"{summary['longest_bus_wait_ms']:.0f} ms at {report.longest_bus_wait_at})")
        out.write(f"{'; '.join(held) or 'the host was late'}; the program ran {report.slip_s:.2f} s later than "
                  "planned, at its planned speed\n")
    at = f" at {report.max_deviation_at}" if report.max_deviation_at else ""
    held_up = "the host stalled" if not report.bus_waits else \
        "the bus waited" if not report.stalls else "the host stalled or the bus waited"
    stalled = (f" ({report.deviation_after_stalls_mm:.1f} mm just after {held_up})"
               if report.deviation_after_stalls_mm > report.max_deviation_mm else "")
    if not report.deviation_reads and report.read_deviation_mm.size:  # every read after a stall: not "0.00 mm"
        slower = "; a slower --emulator-speed leaves the host time" if getattr(args, "time_scale", 1.0) > 1 else ""
        out.write("largest tool deviation from the plan at its moment: not measured, every read came just after "
                  f"{held_up} ({report.deviation_after_stalls_mm:.1f} mm at most){slower}\n")
    else:
        between = f"; {exact_mm:.2f} mm by the emulated servos' exact positions, between the ticks" \
            if exact_mm is not None else ""
        out.write(f"largest tool deviation from the plan at its moment: {report.max_deviation_mm:.2f} mm{at}{stalled}"
                  f"{between}\n")
    for w in report.warnings:
        sys.stderr.write(f"warning: {w}\n")


def run_ports(args) -> int:
    from armscript.robot.bus import latency_timer_warnings, list_ports

    ports = list_ports()
    if args.json:
        print(json.dumps(ports, indent=2))
        return 0
    if not ports:
        print("no serial ports found (is the U2D2 plugged in?)")
    for p in ports:
        mark = "  <- likely a U2D2" if p["likely_u2d2"] else ""
        ids = f" [{p['vid']:04x}:{p['pid']:04x}]" if p["vid"] is not None else ""
        about = p["description"] if p["description"] not in (None, "", "n/a") else (
            "(no description)" if p["vid"] is not None else "(no description: not a USB adapter)")
        print(f"{p['device']}  {about}{ids}{mark}")
    for w in latency_timer_warnings():
        print(f"warning: {w}")
    return 0
