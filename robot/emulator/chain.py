"""A chain of emulated XM430 servos behind a pseudo-terminal.

The unmodified ``dynamixel-sdk`` (or any program written for a U2D2) opens ``chain.port`` and
cannot tell it from real servos: Protocol 2.0 bytes in, status packets out, in the order and with
the silences of real hardware (``shared/reference/dynamixel.md``).

    with ServoChain([11, 12, 13, 14, 15]) as chain:
        port = PortHandler(chain.port)
        ...
        chain.wait_processed()        # barrier: everything sent so far has been handled
        chain.servo(11).get("Goal_Position")
"""

from __future__ import annotations

import os
import select
import struct
import termios
import threading
import time
import tty
from dataclasses import dataclass

import numpy as np

from .. import protocol as p
from ..control_table import HW_OVERHEATING, HW_OVERLOAD, XM430_W350, ControlTable
from .clock import RealClock
from .faults import FaultSpec
from .servo import EmulatedServo, Realism

#: An inter-byte gap longer than this drops a partial packet (the e-Manual says 1.5 ms on a real
#: bus; a pty between threads can stall longer, so we wait more before giving up on a packet).
PARTIAL_PACKET_TIMEOUT_S = 0.1
MAX_TRACE = 2_000_000


@dataclass(frozen=True)
class TraceEvent:
    """One thing the chain saw or did. ``kind``: "rx" (an instruction), "drop" (one ignored by the
    drop fault), "goal" (a Goal Position write reaching a servo, ``accepted`` or refused), "fault"
    (an injected fault firing), "late" (a reply the late fault held back)."""

    t_s: float
    kind: str
    servo_id: int
    instruction: str = ""
    value: int = 0
    accepted: bool = True
    detail: str = ""


class ServoChain:
    """Emulated servos on one bus. Start with ``start()`` (or ``with``); ``port`` is the pty path."""

    def __init__(
        self,
        servo_ids=(11, 12, 13, 14, 15),
        table: ControlTable = XM430_W350,
        ideal: bool = False,
        faults: FaultSpec | None = None,
        clock=None,
        initial_ticks: dict[int, float] | None = None,
        realism: dict[int, Realism] | None = None,
        gravity: bool | None = None,
        mount_offsets_ticks: dict[int, float] | None = None,
    ):
        """``gravity`` (default: on unless ``ideal``): the OpenManipulator-X's weight loads the
        first four servos (sorted IDs: joints 1-4), as ``gravity.GravityLoad`` models it.

        ``mount_offsets_ticks``: servos mounted off the profile's zero, as on an arm that needs
        calibrating: servo ID reads the profile's tick plus this at every pose (the weight acts at
        the true pose). Without ``initial_ticks`` such a chain starts at the zero pose, reading
        2048 plus its offsets."""
        self.mount_offsets = {int(k): float(v) for k, v in (mount_offsets_ticks or {}).items()}
        initial_ticks = dict(initial_ticks or {sid: 2048.0 + self.mount_offsets.get(sid, 0.0) for sid in servo_ids})
        self.table = table
        self._rate_now: int | None = None  # the client's baud rate, read as each instruction comes
        self.clock = clock or RealClock()
        self.faults = faults or FaultSpec()
        self.rng = np.random.default_rng(self.faults.seed)
        base_id = min(servo_ids) if servo_ids else 0
        self.servos: dict[int, EmulatedServo] = {}
        for sid in servo_ids:
            r = (realism or {}).get(sid) or (Realism() if ideal else Realism.typical(sid, base_id))
            self.servos[sid] = EmulatedServo(sid, table, r, np.random.default_rng([self.faults.seed, sid]),
                                             (initial_ticks or {}).get(sid, 2048.0))
        self.gravity = None
        if (not ideal if gravity is None else gravity) and len(self.servos) >= 5:
            from .gravity import GravityLoad

            self.gravity = GravityLoad()
        self.trace: list[TraceEvent] = []
        # with ``keep_exact_reads()``, every read of Present Position, exact: (time s since the
        # start, {servo ID: (present, link) unrounded ticks})
        self.exact_reads: list[tuple[float, dict[int, tuple[float, float]]]] | None = None
        self.errors: list[str] = []  # exceptions inside the emulator (a bug if any)
        self.lock = threading.RLock()
        self._reader = p.PacketReader()
        self._processed = 0
        self._received_bytes = 0
        self._handled_bytes = 0
        self._cond = threading.Condition(self.lock)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._master = self._slave = -1
        self.port = ""
        self.unplugged = False
        self.dropped_replies = 0  # replies the host never read, dropped when the pty was full
        self._held: list[bytes] = []  # replies the ``late`` fault holds back
        self._pending_faults = sorted(
            [(t, "silence", sid) for sid, t in self.faults.silence]
            + [(t, "overload", sid) for sid, t in self.faults.overload]
            + [(t, "overheat", sid) for sid, t in self.faults.overheat]
            + ([(self.faults.unplug_at, "unplug", -1)] if self.faults.unplug_at is not None else []))

    # -- lifecycle --------------------------------------------------------------------------------
    def start(self) -> str:
        """Open the pty and serve in a daemon thread; returns the port path."""
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # raw before anyone opens it; we keep this fd open (see reference §1)
        tty.setraw(self._master)
        os.set_blocking(self._master, False)  # a reply nobody reads is dropped, never waited on
        self.port = os.ttyname(self._slave)
        self._t_start = self.clock.now()
        self._thread = threading.Thread(target=self._serve, name="servo-chain", daemon=True)
        self._thread.start()
        return self.port

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
            self._thread = None
        self._close_fds()

    def __enter__(self) -> "ServoChain":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def _close_fds(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = -1

    # -- test API ---------------------------------------------------------------------------------
    def factory_settings(self) -> None:
        """Every servo at its factory settings but its ID: Baud Rate 1 (57,600 bps), not the
        OpenManipulator-X's 3 (1 Mbps) the chain starts at."""
        with self.lock:
            for servo in self.servos.values():
                servo.factory_reset(self.clock.now(), 0x01)

    def servo(self, servo_id: int) -> EmulatedServo:
        return self.servos[servo_id]

    def now(self) -> float:
        return self.clock.now()

    def wait_processed(self, timeout: float = 2.0, quiet_s: float = 0.05) -> bool:
        """Block until every byte written to the port so far has been read and handled.

        A pty hands bytes to the other side asynchronously (the kernel moves them in a worker of its
        own, which a busy host delays by milliseconds: 3 ms was too short beside four CPU-bound
        processes), so the port must also have been quiet for ``quiet_s`` (and that long since this
        call) before it counts as drained. A read through the SDK after the writes is a barrier
        that needs no wait: the chain answers in order.
        """
        start = time.monotonic()
        deadline = start + timeout
        while time.monotonic() < deadline:
            with self._cond:
                now = time.monotonic()
                drained = not self._pending_input() and self._handled_bytes == self._received_bytes
                if drained and now - start >= quiet_s and now - self._last_rx >= quiet_s:
                    return True
                self._cond.wait(0.001)
        return False

    def _pending_input(self) -> int:
        if self._master < 0:
            return 0
        try:
            import fcntl

            buf = fcntl.ioctl(self._master, termios.FIONREAD, b"\0\0\0\0")
            return struct.unpack("i", buf)[0]
        except OSError:
            return 0

    def grip_object(self, servo_id: int, tick: float, closing: int = -1) -> None:
        """Put an object between the fingers: the servo stalls at ``tick`` moving in ``closing``."""
        with self.lock:
            self.servos[servo_id].obstacle = (float(tick), closing)

    def release_object(self, servo_id: int) -> None:
        with self.lock:
            self.servos[servo_id].obstacle = None
            self.servos[servo_id].stalled = False

    def move_by_hand(self, servo_id: int, tick: float) -> bool:
        """A hand turns servo ``servo_id`` until Present Position reads ``tick``: only while its
        torque is off (a servo with torque on holds its goal against the hand). Returns whether
        it moved."""
        with self.lock:
            servo = self.servos[servo_id]
            servo.update(self.clock.now())
            if servo.torque_on:
                return False
            servo.move_to(float(tick))
            return True

    def goals(self, servo_id: int) -> list[tuple[float, int, int]]:
        """(time s, goal tick, accepted) for every Goal Position write that reached the servo."""
        with self.lock:
            return list(self.servos[servo_id].goal_log)

    def positions(self) -> dict[int, float]:
        """Present (motor) positions in ticks, brought up to now."""
        with self.lock:
            now = self.clock.now()
            for s in self.servos.values():
                s.update(now)
            return {sid: s.motor for sid, s in self.servos.items()}

    # -- serving ----------------------------------------------------------------------------------
    def _serve(self) -> None:
        while not self._stop.is_set():
            self._fire_faults()
            if self.unplugged:
                return
            try:
                ready, _, _ = select.select([self._master], [], [], 0.01)
            except (OSError, ValueError):
                return
            if not ready:
                if self._reader.buffer and time.monotonic() - self._last_rx > PARTIAL_PACKET_TIMEOUT_S:
                    with self._cond:
                        self._reader.discard()
                        self._cond.notify_all()
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:
                continue  # EIO while no slave is open: wait for the next open
            if not data:
                continue
            self._last_rx = time.monotonic()
            with self._cond:
                self._received_bytes += len(data)
                for inst in self._reader.feed(data):
                    if self._held:
                        self._release_held()
                    try:
                        self._handle(inst)
                    except Exception as exc:  # noqa: BLE001 - a bug must not kill the chain silently
                        self.errors.append(f"{inst.name} to {inst.id}: {type(exc).__name__}: {exc}")
                self._handled_bytes = self._received_bytes
                self._cond.notify_all()

    _last_rx = 0.0

    def _fire_faults(self) -> None:
        if not self._pending_faults:
            return
        now = self.clock.now() - self._t_start
        while self._pending_faults and self._pending_faults[0][0] <= now:
            _, kind, sid = self._pending_faults.pop(0)
            with self.lock:
                self.trace.append(TraceEvent(self.clock.now(), "fault", sid, detail=kind))
                if kind == "unplug":
                    self.unplugged = True
                    self._close_fds()
                    return
                servo = self.servos.get(sid)
                if servo is None:
                    continue
                if kind == "silence":
                    servo.silenced = True
                elif kind == "overload":
                    servo.hardware_fault(self.clock.now(), HW_OVERLOAD)
                elif kind == "overheat":
                    servo.hardware_fault(self.clock.now(), HW_OVERHEATING)

    def _send(self, packet: bytes) -> None:
        if self.faults.corrupt and self.rng.random() < self.faults.corrupt:
            i = int(self.rng.integers(0, len(packet)))
            packet = packet[:i] + bytes([packet[i] ^ (1 << int(self.rng.integers(0, 8)))]) + packet[i + 1:]
        if self.faults.late and self.rng.random() < self.faults.late:
            self._held.append(packet)  # sent when the next instruction comes (_release_held)
            self.trace.append(TraceEvent(self.clock.now(), "late", packet[4] if len(packet) > 4 else -1))
            return
        self._put(packet)

    def _release_held(self) -> None:
        """The replies ``late`` held back go out now, after the host's next instruction: it finds
        them before the answer to that one."""
        held, self._held = self._held, []
        for packet in held:
            self._put(packet)

    def _put(self, packet: bytes) -> None:
        try:
            os.write(self._master, packet)  # the master is non-blocking: see start()
        except BlockingIOError:
            # nobody reads the replies and the pty's buffer is full: a real bus drops what the host
            # does not take in, and the chain must keep serving (never block on a reader)
            self.dropped_replies += 1
        except OSError:
            pass

    def _reply(self, servo: EmulatedServo, error: int, params: bytes = b"", level: int = 2,
               as_id: int | None = None) -> None:
        """Send a status packet unless the Status Return Level says not to (PING always answers);
        from ``as_id`` (the ID it was asked at, when the instruction changed it), else its ID."""
        if servo.get("Status_Return_Level") < level:
            return
        delay = servo.get("Return_Delay_Time") * 2e-6
        if delay:
            time.sleep(delay)
        self._send(p.status_packet(servo.get("ID") if as_id is None else as_id, servo.error_byte(error), params))

    def _port_baud(self) -> int | None:
        """The baud rate the client set its end of the pty to (a pty pair shares one termios), or
        None when it is not a standard rate this chain can tell (then every servo hears it)."""
        try:
            return _TERMIOS_BAUD.get(termios.tcgetattr(self._master)[5])
        except (termios.error, OSError, ValueError):
            return None

    def _hears(self, servo: EmulatedServo) -> bool:
        """A servo hears (and answers) only at its own Baud Rate, as a UART at another rate sees noise,
        and only while it speaks Protocol 2.0 (Protocol Type 2), the only one this chain speaks."""
        rate = self._rate_now
        if servo.get("Protocol_Type") != 2:
            return False
        return rate is None or BAUD_RATES.get(servo.get("Baud_Rate")) == rate

    def _live(self, servo_id: int) -> EmulatedServo | None:
        """The servo that answers to ``servo_id`` now: by its ID register (a write of ID, or a
        factory reset, moves it), not by the ID it was made with; at its own baud rate."""
        servo = self.servos.get(servo_id)
        if servo is None or servo.get("ID") != servo_id:
            servo = next((s for s in self.servos.values() if s.get("ID") == servo_id), None)
        return None if servo is None or servo.silenced or not self._hears(servo) else servo

    def _handle(self, inst: p.Instruction) -> None:
        now = self.clock.now()
        self._rate_now = self._port_baud()  # the rate this instruction came at
        if len(self.trace) < MAX_TRACE:
            self.trace.append(TraceEvent(now, "rx", inst.id, inst.name, detail=inst.params.hex()))
        if self.faults.drop and self.rng.random() < self.faults.drop:
            self.trace.append(TraceEvent(now, "drop", inst.id, inst.name))
            return
        if self.gravity is not None:
            self._load(now)
        handler = _HANDLERS.get(inst.instruction)
        if handler is None:
            servo = self._live(inst.id)
            if servo is not None:
                self._reply(servo, p.ERR_INSTRUCTION)
            return
        handler(self, inst, now)

    def _load(self, now: float) -> None:
        """Bring the joints up to date and give each the load of the arm's present pose."""
        joints = [self.servos[sid] for sid in sorted(self.servos)[:4]]
        for servo in joints:
            servo.update(now)
        ticks = np.array([[s._present_register() - self.mount_offsets.get(s.servo_id, 0.0)
                           for s in joints]])  # what Present Position reads, less the mounting's offset
        q = self.gravity.robot.ticks_to_joints(ticks, check=False)[0]
        for servo, pwm in zip(joints, self.gravity.pwm(q)):
            servo.gravity_pwm = float(pwm)

    def _targets(self, servo_id: int) -> list[EmulatedServo]:
        if servo_id == p.BROADCAST_ID:
            return [s for _, s in sorted(self.servos.items()) if not s.silenced and self._hears(s)]
        s = self._live(servo_id)
        return [s] if s is not None else []

    def _secondary(self, servo_id: int) -> list[EmulatedServo]:
        """Servos whose Secondary ID is ``servo_id`` (0-252) and whose own ID is not: they carry out
        a write addressed to it but send no status packet (e-Manual, Secondary ID)."""
        if servo_id > 252:
            return []
        return [s for _, s in sorted(self.servos.items()) if s.get("Secondary_ID") == servo_id
                and s.get("ID") != servo_id and not s.silenced and self._hears(s)]

    def _trace_goal(self, servo: EmulatedServo, before: int) -> None:
        for t, value, accepted in servo.goal_log[before:]:
            if len(self.trace) < MAX_TRACE:
                self.trace.append(TraceEvent(t, "goal", servo.servo_id, "Goal_Position", value, bool(accepted)))

    def _write(self, servo: EmulatedServo, now: float, address: int, data: bytes) -> int:
        before = len(servo.goal_log)
        error = servo.write(now, address, data)
        self._trace_goal(servo, before)
        return error

    # -- instructions -----------------------------------------------------------------------------
    def _ping(self, inst, now):
        for servo in self._targets(inst.id):
            model = servo.get("Model_Number")
            self._reply(servo, 0, bytes([model & 0xFF, model >> 8, servo.get("Firmware_Version")]), level=0)

    def _read(self, inst, now):
        if inst.id == p.BROADCAST_ID or len(inst.params) != 4:
            return
        servo = self._live(inst.id)
        if servo is None:
            return
        address, length = struct.unpack("<HH", inst.params)
        error, data = servo.read(now, address, length)
        self._note_exact(now, [(servo, address, length, error)])
        self._reply(servo, error, data, level=1)

    def _write_inst(self, inst, now):
        if len(inst.params) < 3:
            return
        address = inst.params[0] | (inst.params[1] << 8)
        for servo in self._targets(inst.id):
            level = servo.get("Status_Return_Level")  # a write of the level itself answers at the old one
            error = self._write(servo, now, address, inst.params[2:])
            if inst.id != p.BROADCAST_ID and level >= 2:
                self._reply(servo, error, level=0, as_id=inst.id)  # a write of ID answers at the old one
        for servo in self._secondary(inst.id):
            self._write(servo, now, address, inst.params[2:])

    def _reg_write(self, inst, now):
        if len(inst.params) < 3:
            return
        address = inst.params[0] | (inst.params[1] << 8)
        for servo in self._targets(inst.id):
            error = servo.reg_write(address, inst.params[2:])
            if inst.id != p.BROADCAST_ID:
                self._reply(servo, error)

    def _action(self, inst, now):
        for servo in self._targets(inst.id):
            before = len(servo.goal_log)
            error = servo.action(now)
            self._trace_goal(servo, before)
            if inst.id != p.BROADCAST_ID:
                self._reply(servo, error)

    def _factory_reset(self, inst, now):
        option = inst.params[0] if inst.params else 0xFF
        if inst.id == p.BROADCAST_ID and option == 0xFF:
            return  # ignored, as the e-Manual says
        for servo in self._targets(inst.id):
            if option not in servo.FACTORY_RESET_OPTIONS:  # refused, and nothing is reset
                if inst.id != p.BROADCAST_ID:
                    self._reply(servo, p.ERR_DATA_RANGE)
                continue
            if inst.id != p.BROADCAST_ID:
                self._reply(servo, 0, as_id=inst.id)  # the status packet goes out before the reset
            servo.factory_reset(now, option)

    def _reboot(self, inst, now):
        for servo in self._targets(inst.id):
            if inst.id != p.BROADCAST_ID:
                self._reply(servo, 0)
            servo.reboot(now)

    def _clear(self, inst, now):
        if inst.params != b"\x01\x44\x58\x4c\x22":
            for servo in self._targets(inst.id):
                if inst.id != p.BROADCAST_ID:
                    self._reply(servo, p.ERR_DATA_RANGE)
            return
        for servo in self._targets(inst.id):
            error = servo.clear_multi_turn(now)
            if inst.id != p.BROADCAST_ID:
                self._reply(servo, error)

    def _sync_read(self, inst, now):
        if inst.id != p.BROADCAST_ID or len(inst.params) < 5:
            return
        address, length = struct.unpack("<HH", inst.params[:4])
        ids = list(inst.params[4:])
        fast = inst.instruction == p.FAST_SYNC_READ
        self._group_read([(sid, address, length) for sid in ids], fast, now)

    def _bulk_read(self, inst, now):
        if inst.id != p.BROADCAST_ID or len(inst.params) % 5 or not inst.params:
            return
        entries = [struct.unpack("<BHH", inst.params[i:i + 5]) for i in range(0, len(inst.params), 5)]
        self._group_read(entries, inst.instruction == p.FAST_BULK_READ, now)

    def _group_read(self, entries, fast: bool, now: float) -> None:
        """Replies in parameter order; a fast read sends them in one packet; absent IDs are skipped."""
        segments, answered = [], []
        for sid, address, length in entries:
            servo = self._live(sid)
            if servo is None:
                if fast:
                    return  # a missing device leaves the fast reply incomplete: the master times out
                continue
            if fast and servo.get("Firmware_Version") < 45:
                return
            error, data = servo.read(now, address, length)
            answered.append((servo, address, length, error))
            if fast:
                segments.append((servo.error_byte(error), sid, data if not error else bytes(length)))
            else:
                self._reply(servo, error, data, level=1)
        self._note_exact(now, answered)
        if fast and segments:
            self._send(p.fast_status_packet(segments))

    def _note_exact(self, now: float, reads) -> None:
        """Keep the exact positions behind one read instruction's answers (``reads``: (servo,
        address, length, error) of each servo answering), if it read Present Position."""
        if self.exact_reads is None:
            return
        item = self.table["Present_Position"]
        exact = {servo.servo_id: servo.exact_position() for servo, address, length, error in reads
                 if not error and address <= item.address and address + length >= item.address + item.size}
        if exact and len(self.exact_reads) < MAX_TRACE:
            self.exact_reads.append((now - self._t_start, exact))

    def keep_exact_reads(self) -> None:
        """From now on, keep the exact positions behind every read of Present Position (what the
        encoder's whole ticks round, and the link after the backlash), for ``save_exact_reads``."""
        with self.lock:
            if self.exact_reads is None:
                self.exact_reads = []

    def exact_read_table(self):
        """``exact_reads`` as arrays (``exact_reads.ExactReads``): a row per read instruction, a
        column per servo (sorted IDs), NaN where a servo did not answer."""
        from .exact_reads import ExactReads

        with self.lock:
            reads = list(self.exact_reads or [])
        ids = sorted(self.servos)
        present = np.full((len(reads), len(ids)), np.nan)
        link = np.full_like(present, np.nan)
        for k, (_, exact) in enumerate(reads):
            for c, sid in enumerate(ids):
                if sid in exact:
                    present[k, c], link[k, c] = exact[sid]
        return ExactReads(np.array([t for t, _ in reads]), np.array(ids), present, link)

    def save_exact_reads(self, path: str) -> int:
        """Write ``exact_read_table()`` to ``path`` (.npz; see docs/emulator.md): ``t_s`` (K,) s since
        the chain started, ``ids`` (n,), ``present`` and ``link`` (K, n) unrounded ticks in the
        register's frame, NaN where a servo did not answer. Returns K."""
        from armscript.robot.files import atomic_output

        table = self.exact_read_table()
        with atomic_output(path, "exact reads") as tmp:
            np.savez_compressed(tmp, t_s=table.t_s, ids=table.ids, present=table.present, link=table.link)
        return len(table.t_s)

    def _sync_write(self, inst, now):
        if inst.id != p.BROADCAST_ID or len(inst.params) < 4:
            return
        address, length = struct.unpack("<HH", inst.params[:4])
        body = inst.params[4:]
        if length == 0 or len(body) % (length + 1):
            return
        for i in range(0, len(body), length + 1):
            servo = self._live(body[i])
            if servo is not None:
                self._write(servo, now, address, body[i + 1:i + 1 + length])

    def _bulk_write(self, inst, now):
        if inst.id != p.BROADCAST_ID:
            return
        body, i = inst.params, 0
        while i + 5 <= len(body):
            sid, address, length = struct.unpack("<BHH", body[i:i + 5])
            data = body[i + 5:i + 5 + length]
            i += 5 + length
            servo = self._live(sid)
            if servo is not None and len(data) == length:
                self._write(servo, now, address, data)


#: Baud Rate register value -> bits per second (XM430 e-Manual).
BAUD_RATES = {0: 9_600, 1: 57_600, 2: 115_200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000, 6: 4_000_000,
              7: 4_500_000}
_TERMIOS_BAUD = {getattr(termios, f"B{rate}"): rate for rate in BAUD_RATES.values() if hasattr(termios, f"B{rate}")}

_HANDLERS = {
    p.PING: ServoChain._ping, p.READ: ServoChain._read, p.WRITE: ServoChain._write_inst,
    p.REG_WRITE: ServoChain._reg_write, p.ACTION: ServoChain._action,
    p.FACTORY_RESET: ServoChain._factory_reset, p.REBOOT: ServoChain._reboot, p.CLEAR: ServoChain._clear,
    p.SYNC_READ: ServoChain._sync_read, p.FAST_SYNC_READ: ServoChain._sync_read,
    p.BULK_READ: ServoChain._bulk_read, p.FAST_BULK_READ: ServoChain._bulk_read,
    p.SYNC_WRITE: ServoChain._sync_write, p.BULK_WRITE: ServoChain._bulk_write,
}
