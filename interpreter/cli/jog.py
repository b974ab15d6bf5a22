"""``arm jog`` and ``arm teach``: move the arm from the keyboard one checked step at a time, and
record poses: printed (jog) or written into a program (teach, ``teach.ProgramRecorder``).

Every step is planned and checked before anything is sent (``planning.jog``: reach with the
present elbow, joint limits, the table, the arm itself, the program's scene for teach, reduced
speed), streamed through the runtime (stall-safe, settled with the end-of-move correction), and
refused with the reason otherwise. Keys typed while a step moves are dropped, so holding a key
down never queues steps that run on after it is let go.
"""

from __future__ import annotations

import os
import re
import sys

import numpy as np

from armscript.robot.errors import UsageError

from .args import finite_float

STEPS = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)  # mm for the tool and the gripper, deg for pitch and joints
DEFAULT_STEP = 3  # 5 mm / 5 deg
WATCH_S = 0.25  # while limp, the pose is read (and shown when it changed) this often
PAIRS = ("ws", "ad", "rf", "tg")  # + / - keys: x, y, z, pitch in tool mode; joints 1-4 in joint mode
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

HELP = """keys:
  tool mode   w/s x +/-   a/d y +/-   r/f z +/-   t/g pitch +/-
  joint mode  w/s base    a/d shoulder   r/f elbow   t/g wrist (+/-)
  j tool/joint mode   [ ] smaller/larger step   o/c gripper open/close
  l limp (torque off, move it by hand) / hold   m record a `move to` line   p record a spot (under a grasp)
  u undo the last record   ? these keys   q quit (Ctrl-C too)"""


def _add_port_options(p) -> None:
    p.add_argument("--port", metavar="DEVICE", help="the U2D2's serial port, or auto (the one U2D2 present); "
                   "default: the built-in emulator")
    p.add_argument("--robot", metavar="PROFILE", help="robot profile (a built-in name or a .toml file); default: "
                   "the program's `robot` line (teach), else openmanipulator-x")
    p.add_argument("--baud", type=int, help="baud rate (default: the profile's, 1,000,000)")
    p.add_argument("--step", type=finite_float, default=STEPS[DEFAULT_STEP], metavar="MM",
                   help=f"the first step, mm (and deg): one of {', '.join(f'{s:g}' for s in STEPS)} (default 5)")


def register(sub) -> None:
    jg = sub.add_parser("jog", help="move the arm from the keyboard, one checked step at a time",
                        description=_wrapped("Keys move the tool in x, y, z and pitch, or one joint, by a step you can change. "
                        "Every step is solved by IK and checked (limits, table, the arm itself) before it is sent, "
                        "at reduced speed; a step that fails is refused with the reason. m and p print the pose as "
                        "a `move to` line or a spot. Without --port, on the built-in emulator.") + "\n\n" + HELP,
                        formatter_class=_raw())
    _add_port_options(jg)
    jg.set_defaults(handler=run_jog, teach=None)

    tc = sub.add_parser("teach", help="record poses into a program: move the arm by hand (or jog it), press a key",
                        description=_wrapped("The joints go limp (torque off; the gripper stays held): move the arm by hand, "
                        "then m writes a `move to` line and p a named spot into the program, at --at's line (default: "
                        "the end), one after the other. The jog keys work too (they take hold). The file is written "
                        "whole to a temporary file and renamed after every record; the version before the session "
                        "is kept as PROG.arm.bak. Obstacles of the program's scene are checked on jog steps.") + "\n\n"
                        + HELP,
                        formatter_class=_raw())
    tc.add_argument("program", metavar="PROG.arm", help="the program to write into (created if missing)")
    tc.add_argument("--at", type=int, metavar="LINE", help="insert before this line (default: at the end)")
    tc.add_argument("--hold", action="store_true", help="start holding (torque on) instead of limp")
    tc.add_argument("--limp-gripper", action="store_true", help="the gripper goes limp too")
    _add_port_options(tc)
    tc.set_defaults(handler=run_teach)


def _raw():
    import argparse

    return argparse.RawDescriptionHelpFormatter


def _wrapped(text: str) -> str:
    import textwrap

    return textwrap.fill(text, 100)


class JogSession:
    """The keys' meaning, against one runtime (open, set up bus). ``recorder`` takes the
    recorded lines (``teach.ProgramRecorder``); without one they are printed only."""

    def __init__(self, robot, runtime, scene, out=sys.stdout, recorder=None, limp_gripper: bool = False,
                 step: float = STEPS[DEFAULT_STEP], read_line=None):
        from armscript.robot import servo_map

        self.robot, self.runtime, self.scene, self.out = robot, runtime, scene, out
        self.recorder = recorder
        self.limp_gripper = limp_gripper
        self.step_index = min(range(len(STEPS)), key=lambda k: abs(STEPS[k] - step))
        self.mode = "tool"
        self.limp = False
        self.ticks = np.zeros(5, dtype=np.int64)  # the pose held (goals), or the last read while limp
        self.q = np.zeros(4)  # the joints (rad) held, unrounded: steps start here, so rounding never adds up
        self.side = np.zeros(4)  # the side each motor leads its link on (the profile's play), 0: none known
        self.lead = np.zeros(4)  # that lead (4,) float ticks: the motors' ticks less it are the links'
        self.opening_mm = 0.0
        self.fd: int | None = None  # the terminal the keys come from (``loop``)
        self.read_line = read_line or (lambda prompt: input(prompt))
        self._map = servo_map
        self._spots = 0

    # -- state ------------------------------------------------------------------------------------
    def say(self, text: str) -> None:
        self.out.write(text + "\n")
        self.out.flush()

    def present(self) -> np.ndarray:
        return self.runtime.bus.read_state().position.astype(np.int64)

    def links(self, ticks) -> np.ndarray:
        """The links' ticks (5,) for the motors' ``ticks``: less the lead the jog gave them (the
        profile's play; none while limp or before the first step, when no side is known)."""
        out = np.asarray(ticks, dtype=np.int64).copy()
        out[:4] -= np.rint(self.lead).astype(np.int64)
        return out

    def show(self, ticks=None) -> dict:
        from .where import pose_report

        report = pose_report(self.robot, self.links(self.present() if ticks is None else ticks))
        x, y, z = report["tool_mm"]
        joints = " ".join(f"{d:.1f}" for d in report["joints_deg"])
        step = STEPS[self.step_index]
        self.say(f"pose ({x:g}, {y:g}, {z:g}) mm pitch {report['pitch_deg']:g}° elbow {report['elbow']}, gripper "
                 f"{report['gripper_mm']:g} mm; joints {joints}°; {'limp' if self.limp else 'holding'}, "
                 f"{self.mode} mode, step {step:g}")
        return report

    def start(self, limp: bool) -> None:
        from armscript.robot import servo_map

        bus = self.runtime.bus
        self._held(self.runtime.take_hold())
        g = self.robot.profile.gripper
        bus.write_gripper_current(int(servo_map.force_percent_to_current_units(g, np.array(g.default_force_percent))))
        if limp:
            self.go_limp()
        self.show()

    def go_limp(self) -> None:
        ids = self.robot.profile.servo_ids
        for sid in list(ids[:4]) + (list(ids[4:]) if self.limp_gripper else []):
            self.runtime.bus.write(sid, "Torque_Enable", 0)
        self.limp = True
        self.side, self.lead = np.zeros(4), np.zeros(4)  # moved by hand: no side known for the play

    def take_hold(self) -> None:
        self._held(self.runtime.take_hold())
        self.limp = False

    def _held(self, ticks) -> None:
        """The arm now holds ``ticks`` (5,): steps start from there, with no side known for the
        play (the links are taken where the motors are)."""
        self.ticks = np.asarray(ticks, dtype=np.int64).copy()
        self.side, self.lead = np.zeros(4), np.zeros(4)
        self.q = self.robot.ticks_to_joints(self.ticks[None, :4], check=False)[0]
        self.opening_mm = float(self._map.gripper_ticks_to_mm(self.robot.profile.gripper, self.ticks[4]))

    # -- keys -------------------------------------------------------------------------------------
    def key(self, ch: str) -> bool:
        """Do what key ``ch`` means; False to quit."""
        if ch in ("q", "\x04"):
            return False
        for index, pair in enumerate(PAIRS):
            if ch in pair:
                sign = 1.0 if ch == pair[0] else -1.0
                self.move("tool" if self.mode == "tool" else "joint", index, sign * STEPS[self.step_index])
                return True
        if ch in "oc":
            self.move("gripper", 0, (1.0 if ch == "o" else -1.0) * STEPS[self.step_index])
        elif ch == "j":
            self.mode = "joint" if self.mode == "tool" else "tool"
            self.say(f"{self.mode} mode: " + ("w/s a/d r/f t/g turn base, shoulder, elbow, wrist" if self.mode == "joint"
                                            else "w/s a/d r/f t/g move x, y, z, pitch"))
        elif ch in "[]":
            self.step_index = max(0, min(len(STEPS) - 1, self.step_index + (1 if ch == "]" else -1)))
            self.say(f"step {STEPS[self.step_index]:g} mm / {STEPS[self.step_index]:g}°")
        elif ch == "l":
            if self.limp:
                self.take_hold()
                self.say("holding (torque on)")
            else:
                self.go_limp()
                self.say("limp (torque off" + (", the gripper too" if self.limp_gripper else "; the gripper holds")
                         + "): move the arm by hand")
        elif ch == "m":
            self.record_move()
        elif ch == "p":
            self.record_spot()
        elif ch == "u":
            if self.recorder is None:
                self.say("nothing to undo: arm jog only prints what it records")
            else:
                self.say(self.recorder.undo())
        elif ch in "?h":
            self.say(HELP)
        elif ch in "\r\n ":
            self.show()
        return True

    def move(self, kind: str, index: int, amount: float) -> None:
        from ..planning.jog import plan_jog

        if self.limp:
            self.take_hold()
            self.say("holding (torque on) for the jog")
        robot = self.robot
        step = plan_jog(robot, self.q, self.opening_mm, kind, index, amount, self.scene)
        if not step.ok:
            self.say(f"refused {step.what}: {step.refused}")
            return
        path, side, lead = step.goal_ticks_with_play(robot, self.q, self.side)  # the motors lead by the play
        self.runtime.play(path)
        self.drop_typed()
        self.ticks, self.q, self.opening_mm = path[-1].copy(), step.q[-1].copy(), float(step.gripper_mm[-1])
        self.side, self.lead = side, lead
        if self.runtime.stop_event.is_set():
            return
        self.say(f"moved {step.what}")
        self.show()

    def drop_typed(self) -> None:
        """Keys typed while the arm moved are dropped (before the pose is shown): no step runs on
        after a key is let go."""
        if self.fd is None:
            return
        import termios

        try:
            termios.tcflush(self.fd, termios.TCIFLUSH)
        except termios.error:
            pass

    # -- records ----------------------------------------------------------------------------------
    def _pose_now(self) -> dict:
        from .where import pose_report

        ticks = self.present()
        if self.limp:
            self._held(ticks)
        return pose_report(self.robot, self.links(ticks))

    def record_move(self) -> None:
        report = self._pose_now()
        if report["outside_limits"]:
            self.say(f"not recorded: the {', '.join(report['outside_limits'])} is outside the profile's limits")
            return
        self._record(report["line"])

    def record_spot(self) -> None:
        report = self._pose_now()
        taken = set(self.recorder.spot_names()) if self.recorder is not None else set()
        self._spots += 1
        default = next(f"P{k}" for k in range(self._spots, self._spots + len(taken) + 2) if f"P{k}" not in taken)
        try:
            name = self.read_line(f"spot name [{default}]: ").strip() or default
        except EOFError:
            name = default
        if name == "\x1b":
            self.say("not recorded (cancelled)")
            return
        from ..language.hints import keywords

        if not NAME.fullmatch(name) or name in keywords():
            self.say(f"not recorded: {name!r} is not a name (letters, digits and _, not a keyword)")
            return
        if name in taken:
            self.say(f"not recorded: the program already has a spot {name}")
            return
        x, y, z = report["tool_mm"]
        line = spot_line(name, x, y, z, self.scene.cube_size_mm)
        self.say(f"recorded: {line}" if self.recorder is None else self.recorder.insert_spot(line))

    def _record(self, line: str) -> None:
        if self.recorder is None:
            self.say(f"recorded: {line}")
        else:
            self.say(self.recorder.insert(line))

    # -- the loop ---------------------------------------------------------------------------------
    def loop(self, fd: int) -> None:
        """Read keys from terminal ``fd`` (in cbreak mode) until q, Ctrl-D or a stop signal."""
        import select

        self.fd = fd
        last = self.ticks.copy()
        while not self.runtime.stop_event.is_set():
            try:
                ready, _, _ = select.select([fd], [], [], WATCH_S)
            except InterruptedError:
                continue
            if not ready:
                if self.limp:  # moved by hand: show the pose when it changed
                    now = self.present()
                    if np.abs(now - last).max() >= 2:
                        self.show(now)
                        last = now
                continue
            data = os.read(fd, 1)
            if not data:
                return
            if not self.key(data.decode(errors="replace")):
                return
            last = self.ticks.copy()


ON_TABLE_MM = 2.0  # a spot recorded this near z = 0 is on the table


def spot_line(name: str, x_mm: float, y_mm: float, tool_z_mm: float, cube_size_mm: float | None) -> str:
    """The spot under a grasp with the tool at (x, y, z) mm: where a cube stands whose middle is
    between the fingers, half a cube below the tool (never below the table); within
    ``ON_TABLE_MM`` of the table it is on the table, written without z."""
    from ..language.checker.core import DEFAULT_CUBE_SIZE_MM

    z = max(0.0, tool_z_mm - (cube_size_mm or DEFAULT_CUBE_SIZE_MM) / 2)
    if z < ON_TABLE_MM:
        return f"spot {name} at ({x_mm:g}, {y_mm:g})"
    return f"spot {name} at ({x_mm:g}, {y_mm:g}, {round(z, 1) + 0.0:g})"


def _terminal_fd() -> int:
    if sys.stdin is None or not sys.stdin.isatty():
        raise UsageError("this command reads keys from a terminal, and standard input is not one",
                         help="run it in a terminal window (not with input from a file or a pipe)")
    return sys.stdin.fileno()


def run_jog(args) -> int:
    from ..planning.jog import JogScene

    return _run_session(args, load=lambda: (_robot(args.robot), JogScene()), recorder=None)


def run_teach(args) -> int:
    from .teach import ProgramRecorder, teach_scene

    def load():
        robot, scene, robot_name = teach_scene(args.program, args.robot)
        return robot, scene

    recorder = ProgramRecorder(args.program, args.at, robot_name=args.robot)
    return _run_session(args, load=load, recorder=recorder)


def _robot(name):
    from armscript.robot import load_robot

    return load_robot(name or "openmanipulator-x")


def _run_session(args, load, recorder) -> int:
    import termios
    import tty

    from armscript.robot.runtime import RunOptions, Runtime, ignore_stop_signals, install_interrupt

    from .run import check_baud, open_bus

    check_baud(args.baud)
    if not STEPS[0] <= args.step <= STEPS[-1]:
        raise UsageError(f"--step {args.step:g} is outside {STEPS[0]:g}..{STEPS[-1]:g}")
    fd = _terminal_fd()
    robot, scene = load()
    bus, chain = open_bus(robot, args.port, args.baud, "no --port: the built-in emulator at {port}, the arm at its "
                          "home pose (no hand can move it: the jog keys can)")
    runtime = Runtime(None, robot, bus, RunOptions())
    session = JogSession(robot, runtime, scene, recorder=recorder, limp_gripper=getattr(args, "limp_gripper", False),
                         step=args.step, read_line=lambda prompt: _read_line(fd, prompt))
    install_interrupt(runtime)
    saved = termios.tcgetattr(fd)
    try:
        bus.open()
        bus.ping_all()
        bus.setup(robot.profile.control_period_s)
        tty.setcbreak(fd)
        sys.stderr.write(HELP + "\n")
        session.start(limp=recorder is not None and not args.hold)
        session.loop(fd)  # the arm holds the last goal sent: a stopped step's, or a settled one's
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        bus.close()
        if chain is not None:
            chain.stop()
    if recorder is not None:
        sys.stdout.write(recorder.summary() + "\n")
    sys.stdout.write("the arm " + ("is limp (torque off)" if session.limp else "holds its pose") + "\n")
    ignore_stop_signals()
    return 0


def _read_line(fd: int, prompt: str) -> str:
    """A line typed at the terminal in cbreak mode (echoed here; backspace works; Esc cancels)."""
    sys.stdout.write(prompt)
    sys.stdout.flush()
    chars: list[str] = []
    while True:
        data = os.read(fd, 1)
        if not data:
            raise EOFError
        ch = data.decode(errors="replace")
        if ch in "\r\n":
            sys.stdout.write("\n")
            return "".join(chars)
        if ch == "\x1b":
            sys.stdout.write("\n")
            return "\x1b"
        if ch in "\x7f\b":
            if chars:
                chars.pop()
                sys.stdout.write("\b \b")
        elif ch.isprintable():
            chars.append(ch)
            sys.stdout.write(ch)
        sys.stdout.flush()
