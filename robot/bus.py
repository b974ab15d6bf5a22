"""The Dynamixel bus: the only module that imports ``dynamixel_sdk``.

Opens the port, pings every servo of the profile and checks its model number, sets the servos up
(return delay, operating modes, drive mode and profiles, the gripper's goal current, torque on),
then streams goals with sync writes and reads state with (fast) sync reads. Addresses come from
the control table (``control_table.py``). Every call retries a bounded number of times; a final
failure names the servo IDs, the register, the number of tries and what to check.
"""

from __future__ import annotations

import errno
import glob
import os
import select
import stat
import time
from dataclasses import dataclass

import numpy as np
from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler

from .control_table import (
    DRIVE_TIME_BASED, HW_ERROR_NAMES, XM430_W350, ControlTable, hardware_error_text,
)
from .errors import ArmError
from .profile import RobotProfile

ERROR_TEXT = {1: "result fail", 2: "instruction error", 3: "CRC error", 4: "data out of range",
              5: "data length error", 6: "data beyond a limit", 7: "access error"}


class BusError(ArmError):
    """A bus failure after retries, or a servo reporting an error; names the servos and register."""

    def __init__(self, message: str, help: str | None = None, servo_ids=(), register: str = "", hardware: int = 0):
        super().__init__(message, help)
        self.servo_ids = tuple(servo_ids)
        self.register = register
        self.hardware = hardware


CHECK_HELP = "is the U2D2 powered and plugged in? are the servos powered (12 V)? is the baud rate 1,000,000?"

#: Extra reply time for a peer that the OS can deschedule (the emulator is a process; a real servo
#: answers in hardware while the host sleeps and its reply waits in the adapter's buffer). Runs on
#: the built-in emulator and the tests use it; a real port keeps the SDK's own timeouts.
EMULATOR_REPLY_MARGIN_MS = 500.0
#: The longest one read of the port waits for its first byte (``PatientPortHandler.readPort``): a
#: tenth of a control period, so a read loop that is not waiting for a reply is never held up long.
READ_WAIT_S = 0.001


class PatientPortHandler(PortHandler):
    """The SDK's ``PortHandler`` with ``margin_ms`` added to every reply timeout it sets."""

    def __init__(self, port_name: str, margin_ms: float = 0.0):
        super().__init__(port_name)
        self.margin_ms = float(margin_ms)

    def setPacketTimeout(self, packet_length):  # noqa: N802 - the SDK's name
        super().setPacketTimeout(packet_length)
        self.packet_timeout += self.margin_ms

    def setPacketTimeoutMillis(self, msec):  # noqa: N802 - the SDK's name
        super().setPacketTimeoutMillis(msec + self.margin_ms)

    def readPort(self, length):  # noqa: N802 - the SDK's name
        """The SDK's read of up to ``length`` bytes, which first waits for a byte to arrive (at most
        ``READ_WAIT_S``, never past the packet's timeout) instead of answering at once with none.
        The SDK's reply loops call it until the packet is whole or its time is up, so a read that
        answers at once makes them spin: a core taken from the runtime's own loop, and with an
        emulator in the same interpreter (the tests) the interpreter it needs to answer. The
        bytes, their order and every timeout are the SDK's own; the wait ends as a byte comes."""
        ser = self.ser
        if not ser.in_waiting:
            left_s = (self.packet_timeout - self.getTimeSinceStart()) / 1000.0
            if left_s > 0:
                select.select([ser.fileno()], [], [], min(READ_WAIT_S, left_s))
        return ser.read(length)


def is_pseudo_terminal(path: str) -> bool:
    """Whether ``path`` is a pseudo-terminal (Linux's Unix98 ptys, /dev/pts/N: majors 136-143): a
    software peer such as `arm emulator` in another terminal, or a bridge to a remote port, which
    the OS can deschedule like any process. A U2D2 is a USB serial device (ttyUSB, ttyACM)."""
    try:
        info = os.stat(path)
    except OSError:
        return False
    return stat.S_ISCHR(info.st_mode) and 136 <= os.major(info.st_rdev) <= 143


def no_answer_help(silent: list[int], ids: list[int]) -> str:
    """What to check when ``silent`` of the chain ``ids`` (in wiring order) do not answer."""
    if not silent or len(silent) == len(ids):
        return CHECK_HELP
    first = ids.index(silent[0])
    if silent == ids[first:]:  # everything from one servo on: the cable into it
        before = f"servo {ids[first - 1]}" if first else "the U2D2"
        return (f"the servos from {silent[0]} on are silent while the ones before answer: check the cable from "
                f"{before} to servo {silent[0]}")
    names = ", ".join(map(str, silent))
    one = len(silent) == 1
    return (f"servo{'' if one else 's'} {names} do{'es' if one else ''} not answer while the others do: check "
            f"{'that servo' if one else 'those servos'}' power and connectors, and "
            f"{'its' if one else 'their'} ID and baud rate (Dynamixel Wizard)")


@dataclass
class ServoState:
    """One sync read: present positions (ticks), moving flags and present currents, per servo."""

    t_s: float
    position: np.ndarray  # (n,) int
    moving: np.ndarray  # (n,) bool
    current: np.ndarray  # (n,) int, 2.69 mA units


class DynamixelBus:
    """The servos of one robot profile on one port, through the official SDK."""

    def __init__(self, port: str, profile: RobotProfile, baud: int | None = None, retries: int = 3,
                 table: ControlTable = XM430_W350, reply_margin_ms: float = 0.0):
        self.port_path = port
        self.profile = profile
        self.baud = baud or profile.baud_rate
        self.retries = retries
        self.reply_margin_ms = reply_margin_ms
        self.table = table
        self.ids = list(profile.servo_ids)
        self.joint_ids = self.ids[:4]
        self.gripper_id = profile.gripper.servo_id
        self.port: PortHandler | None = None
        self.ph = PacketHandler(profile.protocol)
        self.fast_read = False
        self.stream_profile_ms = (20, 10)
        self.position_gains: list[tuple[int, int]] = []  # (P, I) per joint, read by setup()
        self._goal_writer = None
        self._current_writer = None
        self._state_reader = None
        self._error_reader = None
        self.tx_bytes = 0
        self.asked_again = 0  # reads asked once more after a miss: their first answer may have been stale
        self.misses = 0  # tries that got no valid answer (each cost a reply timeout, or a damaged packet)

    # -- lifecycle --------------------------------------------------------------------------------
    def open(self) -> None:
        if not os.path.exists(self.port_path):
            raise BusError(f"no serial port at {self.port_path}", help="run `arm ports` to see the ports present")
        self.port = PatientPortHandler(self.port_path, self.reply_margin_ms)
        try:
            opened = self.port.openPort()
        except Exception as exc:  # pyserial's SerialException, OSError
            if "Inappropriate ioctl" in str(exc) or getattr(exc, "errno", None) == errno.ENOTTY:
                raise BusError(f"{self.port_path} is not a serial port (it takes no baud rate)",
                               help="give the U2D2's device, such as /dev/ttyUSB0: run `arm ports` to see the ports"
                               ) from None
            raise BusError(f"could not open {self.port_path}: {exc}",
                           help="is another program using the port? run `arm ports` to see the ports") from None
        if not opened or not self.port.setBaudRate(self.baud):
            raise BusError(f"could not set {self.port_path} to {self.baud} baud",
                           help="the SDK takes 9600 .. 4,000,000 baud; the OpenManipulator-X uses 1,000,000")

    def close(self) -> None:
        if self.port is not None:
            try:
                self.port.closePort()
            except Exception:  # noqa: BLE001 - closing a port that went away
                pass
            self.port = None

    def __enter__(self) -> "DynamixelBus":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- one register, with retries -----------------------------------------------------------------
    def _call(self, what: str, ids, register: str, fn, answer_matters: bool = False):
        """Run ``fn()`` returning (value..., comm, error) until it succeeds or ``retries`` tries fail.
        With ``answer_matters`` (a read of a value that changes), an answer that follows a try that
        got none is not taken: it may be that try's own answer, come late (see ``_asks``)."""
        last, failure = None, None
        for result in self._asks(fn, what, ids, register, answer_matters):
            if isinstance(result, Exception):
                failure = result
                continue
            comm, err = result[-2], result[-1]
            if comm == COMM_SUCCESS:
                if err & 0x7F:
                    raise BusError(f"servo {ids[0]} refused {register}: {ERROR_TEXT.get(err & 0x7F, err)}",
                                   servo_ids=ids, register=register)
                if err & 0x80:
                    self._raise_hardware(ids[0])
                return result[:-2]
            last = comm
        if last is None and failure is not None:
            raise BusError(f"the port {self.port_path} failed while {what}: {type(failure).__name__}: {failure}",
                           help=CHECK_HELP, servo_ids=ids, register=register)
        # which servos are silent tells what to check (not while pinging: ping_all sums that up itself)
        silent = self.silent_servos() if register != "PING" else []
        help = no_answer_help(silent, self.ids) if silent else CHECK_HELP
        raise BusError(f"no answer from servo{'s' if len(ids) > 1 else ''} {', '.join(map(str, ids))} "
                       f"{what} ({register}) after {self.retries} tries ({self.ph.getTxRxResult(last)})",
                       help=help, servo_ids=ids, register=register)

    def _asks(self, fn, what: str, ids, register: str, answer_matters: bool):
        """Yield what each try of ``fn()`` gives (the SDK's result, or the exception one transfer
        raised) until the caller stops or ``retries`` tries have failed; a port that is gone raises
        BusError. A result is a success when ``_succeeded`` says so.

        An answer can come after the SDK gave up waiting for it (a servo process the OS held, an
        adapter that held the bytes), and the SDK then finds it as the answer to the next try: it
        checks the ID and the length, not when the question was asked. With ``answer_matters`` a
        success after a failed try is therefore asked once more (``asked_again`` counts it), and that
        answer is the one yielded: the late one was taken by the try before, and the port is
        cleared before each question. A read after a miss is so never older than one try."""
        failures, after_a_miss = 0, False
        while failures < self.retries:
            try:
                result = fn()
            except Exception as exc:  # noqa: BLE001 - pyserial's SerialException, OSError, the SDK's IndexError
                self._raise_if_gone(exc, what, ids, register)
                self._clear_busy()
                failures, after_a_miss = failures + 1, True
                self.misses += 1
                yield exc
                continue
            if self._succeeded(result):
                if after_a_miss and answer_matters:
                    after_a_miss = False
                    self.asked_again += 1
                    continue
            else:
                self._clear_busy()
                failures, after_a_miss = failures + 1, True
                self.misses += 1
            yield result

    @staticmethod
    def _succeeded(result) -> bool:
        """Whether one try's result (a group's comm, or (value..., comm, error)) is COMM_SUCCESS."""
        return (result[-2] if isinstance(result, tuple) else result) == COMM_SUCCESS

    def _raise_if_gone(self, exc: Exception, what: str, ids, register: str) -> None:
        """A port whose device node vanished (or that says it has no device) is unplugged; any
        other failure of one transfer (a late or damaged packet) costs a retry, not the run."""
        if self._port_gone(exc):
            raise BusError(f"the port {self.port_path} went away while {what} ({type(exc).__name__})",
                           help="is the USB cable plugged in?", servo_ids=ids, register=register) from None

    def _port_gone(self, exc: Exception) -> bool:
        """Whether ``exc``, raised by one transfer, says the port's device is gone (unplugged)."""
        return not os.path.exists(self.port_path) or getattr(exc, "errno", None) in (errno.ENODEV, errno.ENXIO)

    def _clear_busy(self) -> None:
        if self.port is not None:
            self.port.is_using = False  # the SDK leaves it set if an exception escaped (reference §1)

    def write(self, servo_id: int, name: str, value: int) -> None:
        item = self.table[name]
        fn = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx, 4: self.ph.write4ByteTxRx}[item.size]
        raw = int(value) & ((1 << (8 * item.size)) - 1)
        self._call(f"writing {name}", [servo_id], name, lambda: fn(self.port, servo_id, item.address, raw))

    def read(self, servo_id: int, name: str) -> int:
        item = self.table[name]
        fn = {1: self.ph.read1ByteTxRx, 2: self.ph.read2ByteTxRx, 4: self.ph.read4ByteTxRx}[item.size]
        (value,) = self._call(f"reading {name}", [servo_id], name, lambda: fn(self.port, servo_id, item.address),
                              answer_matters=True)
        if item.signed and value >= 1 << (8 * item.size - 1):
            value -= 1 << (8 * item.size)
        return value

    def _raise_hardware(self, servo_id: int) -> None:
        bits = self.ph.read1ByteTxRx(self.port, servo_id, self.table["Hardware_Error_Status"].address)[0]
        raise BusError(f"servo {servo_id} reports a hardware error: {hardware_error_text(bits)}",
                       help="the servo dropped its torque; find the cause (a blocked joint, heat), then power-cycle "
                            "or reboot it", servo_ids=[servo_id], register="Hardware_Error_Status", hardware=bits)

    # -- setup ------------------------------------------------------------------------------------
    def ping_all(self) -> dict[int, int]:
        """Model number of every servo; refuses missing servos (naming all of them) or a wrong model."""
        models, silent = {}, []
        for sid in self.ids:
            try:
                (model,) = self._call("answering PING", [sid], "PING", lambda sid=sid: self.ph.ping(self.port, sid))
            except BusError as exc:
                if exc.register != "PING" or "no answer" not in exc.message:
                    raise
                silent.append(sid)
                continue
            if model != self.profile.model_number:
                raise BusError(f"servo {sid} is model {model}, the profile expects {self.profile.model_number}",
                               help="check the servo IDs and the robot profile", servo_ids=[sid], register="Model_Number")
            models[sid] = model
        if silent:
            raise BusError(f"no answer from servo{'s' if len(silent) > 1 else ''} {', '.join(map(str, silent))} "
                           f"to PING after {self.retries} tries", help=no_answer_help(silent, self.ids),
                           servo_ids=silent, register="PING")
        firmware = [self.read(sid, "Firmware_Version") for sid in self.ids]
        self.fast_read = min(firmware) >= 45
        return models

    def setup(self, period_s: float) -> None:
        """Return delay 0, joints in position mode and the gripper in current-based position mode,
        time-based profiles two periods long, the gripper's current limit. Those three are EEPROM
        registers, written only with torque off: a servo already set up keeps its torque (an arm
        that holds its pose does not drop), one that is not is set up with its torque off."""
        ms = max(1, int(round(period_s * 1000)))
        self.stream_profile_ms = (2 * ms, ms)
        for sid in self.ids:
            wanted = {"Return_Delay_Time": 0, "Operating_Mode": 5 if sid == self.gripper_id else 3,
                      "Drive_Mode": DRIVE_TIME_BASED}
            if all(self.read(sid, name) == value for name, value in wanted.items()):
                continue
            self.write(sid, "Torque_Enable", 0)
            for name, value in wanted.items():
                self.write(sid, name, value)
        self.set_profile_ms(*self.stream_profile_ms)
        #: the joints' position loop gains, read back (the runtime's load feed-forward needs them)
        self.position_gains = [(self.read(sid, "Position_P_Gain"), self.read(sid, "Position_I_Gain"))
                               for sid in self.ids if sid != self.gripper_id]
        self.write(self.gripper_id, "Goal_Current", 0)
        self._goal_writer = GroupSyncWrite(self.port, self.ph, self.table["Goal_Position"].address, 4)
        self._current_writer = GroupSyncWrite(self.port, self.ph, self.table["Goal_Current"].address, 2)
        start, end = self.table["Moving"].address, self.table["Present_Position"].address + 4
        self._state_reader = GroupSyncRead(self.port, self.ph, start, end - start)
        self._error_reader = GroupSyncRead(self.port, self.ph, self.table["Hardware_Error_Status"].address, 1)
        for sid in self.ids:
            self._state_reader.addParam(sid)
            self._error_reader.addParam(sid)

    def set_profile_ms(self, total_ms: int, accel_ms: int) -> None:
        """The time-based profile of every servo: a goal is reached ``total_ms`` after it is sent,
        accelerating for ``accel_ms`` (Profile_Velocity and Profile_Acceleration in time-based mode)."""
        accel_ms = min(int(accel_ms), int(total_ms) // 2)
        for sid in self.ids:
            self.write(sid, "Profile_Velocity", int(total_ms))
            self.write(sid, "Profile_Acceleration", accel_ms)

    def torque(self, on: bool) -> None:
        for sid in self.ids:
            self.write(sid, "Torque_Enable", 1 if on else 0)

    # -- streaming --------------------------------------------------------------------------------
    def write_goals(self, ticks) -> None:
        """One sync write of Goal Position to every servo (no reply)."""
        w = self._goal_writer
        w.clearParam()
        for sid, value in zip(self.ids, ticks):
            v = int(value) & 0xFFFFFFFF
            w.addParam(sid, [v & 0xFF, (v >> 8) & 0xFF, (v >> 16) & 0xFF, (v >> 24) & 0xFF])
        self._tx("writing Goal_Position", self.ids, "Goal_Position", w.txPacket)

    def write_gripper_current(self, units: int) -> None:
        w = self._current_writer
        w.clearParam()
        v = int(units) & 0xFFFF
        w.addParam(self.gripper_id, [v & 0xFF, v >> 8])
        self._tx("writing Goal_Current", [self.gripper_id], "Goal_Current", w.txPacket)

    def _group(self, fn, what: str, ids, register: str, answer_matters: bool = False) -> bool:
        """Run a group packet (``fn()`` returns the SDK's comm) until it succeeds (True) or
        ``retries`` tries fail (False); a port that is gone raises BusError. ``answer_matters``: as
        in ``_asks``, for a read."""
        return any(not isinstance(r, Exception) and r == COMM_SUCCESS
                   for r in self._asks(fn, what, ids, register, answer_matters))

    def _tx(self, what, ids, register, fn) -> None:
        if not self._group(fn, what, ids, register):
            raise BusError(f"could not send {register} to servos {', '.join(map(str, ids))} after {self.retries} "
                           "tries", help=CHECK_HELP, servo_ids=ids, register=register)

    def read_state(self) -> ServoState:
        """Present position, moving and current of every servo in one (fast) sync read."""
        r = self._state_reader
        fn = r.fastSyncRead if self.fast_read else r.txRxPacket
        if not self._group(fn, "reading Present_Position", self.ids, "Present_Position", answer_matters=True):
            raise self._no_answer("reading", "Present_Position")
        pos = np.empty(len(self.ids), dtype=np.int64)
        moving = np.empty(len(self.ids), dtype=bool)
        current = np.empty(len(self.ids), dtype=np.int64)
        a_pos, a_mov, a_cur = (self.table[n].address for n in ("Present_Position", "Moving", "Present_Current"))
        for i, sid in enumerate(self.ids):
            p = r.getData(sid, a_pos, 4)
            pos[i] = p - (1 << 32) if p >= 1 << 31 else p
            moving[i] = bool(r.getData(sid, a_mov, 1))
            c = r.getData(sid, a_cur, 2)
            current[i] = c - (1 << 16) if c >= 1 << 15 else c
        return ServoState(time.perf_counter(), pos, moving, current)

    def _no_answer(self, verb: str, register: str) -> BusError:
        """The error for a group read that failed every try: which servos are silent (each is
        pinged), and what to check for that pattern."""
        silent = self.silent_servos()
        if not silent:  # every servo answers a ping: the replies were lost or damaged on the way
            return BusError(f"no complete answer {verb} {register} after {self.retries} tries, though every servo "
                            "answers a ping", help="a noisy or overloaded bus: check the connectors, keep the cables "
                            "short, and make sure no other program uses the port", servo_ids=self.ids,
                            register=register)
        return BusError(f"no answer from servo{'s' if len(silent) != 1 else ''} {', '.join(map(str, silent))} "
                        f"{verb} {register} after {self.retries} tries", help=no_answer_help(silent, self.ids),
                        servo_ids=silent, register=register)

    def silent_servos(self) -> list[int]:
        """The servos that do not answer a PING in ``retries`` tries (after a group read failed:
        which one is it?). A lost or damaged reply is tried again, so a servo that answers is not
        blamed."""
        silent = []
        for sid in self.ids:
            for _ in range(self.retries):
                try:
                    _, comm, _ = self.ph.ping(self.port, sid)
                except Exception as exc:  # noqa: BLE001 - as in _call: a port that is gone says so
                    if self._port_gone(exc):
                        return list(self.ids)
                    comm = None  # one damaged or late reply (the SDK can raise on one): a try, not the servo
                if comm == COMM_SUCCESS:
                    break
                self._clear_busy()
            else:
                silent.append(sid)
        return silent

    def hardware_errors(self) -> dict[int, int]:
        """Hardware Error Status of every servo that reports one."""
        r = self._error_reader
        fn = r.fastSyncRead if self.fast_read else r.txRxPacket  # one reply packet: one chance to be damaged
        if not self._group(fn, "reading Hardware_Error_Status", self.ids, "Hardware_Error_Status",
                           answer_matters=True):
            raise self._no_answer("reading", "Hardware_Error_Status")
        addr = self.table["Hardware_Error_Status"].address
        return {sid: bits for sid in self.ids if (bits := r.getData(sid, addr, 1))}


def latency_timer_warnings(devices: str = "/sys/bus/usb-serial/devices") -> list[str]:
    """FTDI adapters (the U2D2) default to a 16 ms USB latency timer, far too slow for 100 Hz."""
    out = []
    for path in sorted(glob.glob(os.path.join(devices, "*", "latency_timer"))):
        try:
            value = int(open(path).read().strip())
        except (OSError, ValueError):
            continue
        if value > 1:
            dev = path.split("/")[-2]
            out.append(f"the USB latency timer of {dev} is {value} ms; for 100 Hz control set it to 1 ms: "
                       f"echo 1 | sudo tee {path}")
    return out


def auto_port(ports: list[dict] | None = None) -> str:
    """`--port auto`: the one U2D2 (FTDI 0403:6014) present; none or several is a UsageError that
    lists what was found (``ports``: ``list_ports()``'s entries, read when not given)."""
    from .errors import UsageError

    ports = list_ports() if ports is None else ports
    u2d2 = [p for p in ports if p["likely_u2d2"]]
    if len(u2d2) == 1:
        return u2d2[0]["device"]
    found = "; ".join(f"{p['device']} ({p['description'] or 'no description'})" for p in ports) or "no serial ports"
    if not u2d2:
        raise UsageError(f"--port auto: no U2D2 (FTDI 0403:6014) is connected; found: {found}",
                         help="plug the U2D2 in (and power the arm), or name the port with --port")
    raise UsageError(f"--port auto: {len(u2d2)} U2D2 adapters are connected: "
                     + ", ".join(p["device"] for p in u2d2), help="name the one the arm is on with --port")


def list_ports() -> list[dict]:
    """The serial ports present, marking likely U2D2 adapters (FTDI 0403:6014)."""
    from serial.tools import list_ports as lp

    out = []
    for p in sorted(lp.comports(), key=lambda p: p.device):
        u2d2 = p.vid == 0x0403 and p.pid == 0x6014
        out.append({"device": p.device, "description": p.description or "", "vid": p.vid, "pid": p.pid,
                    "serial": p.serial_number, "likely_u2d2": u2d2})
    return out


__all__ = ["EMULATOR_REPLY_MARGIN_MS", "BusError", "DynamixelBus", "PatientPortHandler", "ServoState",
           "is_pseudo_terminal", "latency_timer_warnings", "list_ports", "auto_port", "no_answer_help",
           "HW_ERROR_NAMES"]
