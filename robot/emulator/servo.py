"""One emulated XM430 servo: its control table memory, write rules and motion.

Positions are in ticks (float inside, int in registers), times in seconds from the clock.
Motion follows the e-Manual's profiles (velocity-based rectangle / triangle / trapezoid, or
time-based), limited by the motor's top speed. The realism knobs (``Realism``) add what real arms
do and a runtime must cope with: stopping a few ticks short under time-based profiles, backlash
between the motor (what the encoder reads) and the link, and stalling on a gripped object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import protocol as p
from ..servo_profile import carried_rate, carried_s, share_done, share_rate
from ..control_table import (
    DRIVE_REVERSE, DRIVE_TIME_BASED, DRIVE_TORQUE_ON_BY_GOAL, ControlTable, Item, TICKS_PER_REV, VELOCITY_UNIT_RPM,
    indirect_data_addresses,
)

#: ticks per ms of one Profile Velocity unit (0.229 rpm) and of one Profile Acceleration unit.
VELOCITY_UNIT_TICKS_MS = VELOCITY_UNIT_RPM * TICKS_PER_REV / 60_000.0
ACCELERATION_UNIT_TICKS_MS2 = 1.0 / 4096.0
MAX_SAG_TICKS = 200.0  # a load beyond what the loop can hold would drop the joint; not modelled
INDIRECT_DATA = indirect_data_addresses()  # Indirect Data address -> its Indirect Address item's address


@dataclass(frozen=True)
class Realism:
    """Imperfections of one servo. ``Realism()`` is ideal; ``Realism.typical(id)`` is a real arm's."""

    shortfall_ticks: int = 0  # a time-based move comes to rest 1..N ticks short of its goal
    backlash_ticks: float = 0.0  # play between motor and link (the encoder sees the motor)
    max_speed_rpm: float = 46.0  # no-load speed at 12 V

    @classmethod
    def typical(cls, servo_id: int, base_id: int = 11) -> "Realism":
        """The report's observations: a few ticks short, most play at the base joint."""
        return cls(shortfall_ticks=3, backlash_ticks=8.0 if servo_id == base_id else 1.0)

    @property
    def max_speed_ticks_s(self) -> float:
        return self.max_speed_rpm * TICKS_PER_REV / 60.0


@dataclass
class _Profile:
    """A planned move: from ``start`` to ``end`` ticks, accelerating for ``ta`` s, ``total`` s long,
    taken up at ``v0`` ticks/s (time-based profiles keep the speed a new goal finds: the e-Manual's
    Velocity Override; ``servo_profile.carried_s``)."""

    t0: float
    start: float
    end: float
    ta: float
    total: float
    kind: int  # Moving Status bits 5:4: 3 trapezoid, 2 triangle, 1 rectangle, 0 step
    v0: float = 0.0
    rest: float | None = None  # where the motor comes to rest, short of ``end`` (None: on it)

    def motor_target(self, target: float, motor: float) -> tuple[float, bool]:
        """(where the motor is driven, whether it is stuck there), ticks, given the trajectory's
        ``target`` and the motor's position: the trajectory, up to ``rest``."""
        if self.rest is None or (target - self.rest) * (self.end - self.start) <= 0:
            return target, False
        return (self.rest if (motor - self.rest) * (self.end - self.start) <= 0 else motor), True

    def creep_ticks(self, rest_speed: float) -> float:
        """How far (ticks) before its end this trajectory slows under ``rest_speed`` (ticks/s) in
        its last deceleration, where the speed falls linearly to 0: v^2 / 2a. 0 for a profile
        without one (a rectangle stops at its end at full speed)."""
        ta = min(self.ta, self.total / 2)
        if ta <= 0 or self.total <= ta:
            return 0.0
        # the last ramp's speed: share_rate less what the carried speed lowers the cruise by (carried_rate)
        decel = (self.end - self.start - 0.5 * ta * self.v0) / (ta * (self.total - ta))  # ticks/s^2
        if decel * (self.end - self.start) <= 0:
            return 0.0
        return rest_speed * rest_speed / (2.0 * abs(decel))

    def at(self, t: float) -> tuple[float, bool]:
        """Position at time t and whether the profile is still running."""
        dt = t - self.t0
        if dt >= self.total or self.total <= 0:
            return self.end, False
        done = share_done(dt, self.ta, self.total)
        return self.start + (self.end - self.start) * done + self.v0 * carried_s(dt, self.ta, self.total), True

    def velocity(self, t: float) -> float:
        """Profile speed at time t, ticks/s."""
        dt = t - self.t0
        rate = share_rate(dt, self.ta, self.total)
        return (self.end - self.start) * rate + self.v0 * carried_rate(dt, self.ta, self.total)


@dataclass
class EmulatedServo:
    """State of one servo. All methods take the current time ``now`` in seconds."""

    servo_id: int
    table: ControlTable
    realism: Realism = field(default_factory=Realism)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    initial_tick: float = 2048.0

    def __post_init__(self):
        self.memory = bytearray(self.table.size)
        self._reset_memory(keep_id=False, keep_baud=False)
        self._set("ID", self.servo_id)
        self._set("Baud_Rate", 3)  # the OpenManipulator-X runs its bus at 1 Mbps
        self.motor = float(self.initial_tick)  # encoder side, ticks (without Homing Offset)
        self.link = self.motor  # output side, after backlash
        self.profile: _Profile | None = None
        self.velocity_ticks_s = 0.0
        self.last_update = 0.0
        self.registered: tuple[int, bytes] | None = None
        self.obstacle: tuple[float, int] | None = None  # (tick, direction that is blocked: -1 or +1)
        self.stalled = False
        self.stuck = False  # come to rest short of the goal (Realism.shortfall_ticks)
        self.silenced = False
        self.goal_log: list[tuple[float, int, int]] = []  # (time, goal tick, accepted 1/0)
        # the load (the arm's weight): the PWM it pushes with (+tick direction), what the position
        # loop's integral term holds of it, and how far the servo sits off its profile because of it
        self.gravity_pwm = 0.0
        self.integral_pwm = 0.0
        self.sag = 0.0

    # -- memory -----------------------------------------------------------------------------------
    def _reset_memory(self, keep_id: bool, keep_baud: bool) -> None:
        sid = self.get("ID") if keep_id else None
        baud = self.get("Baud_Rate") if keep_baud else None
        self.memory[:] = bytes(len(self.memory))
        for item in self.table.items:
            self._set(item.name, item.default)
        self._set("Model_Number", self.table.model_number)
        self._set("Firmware_Version", self.table.firmware_version)
        if sid is not None:
            self._set("ID", sid)
        if baud is not None:
            self._set("Baud_Rate", baud)

    def get(self, name: str) -> int:
        address, end, signed = self.table.layout[name]
        return int.from_bytes(self.memory[address:end], "little", signed=signed)

    def _set(self, name: str, value: int) -> None:
        item = self.table[name]
        self._store(item, int(value))

    def _store(self, item: Item, value: int) -> None:
        lo = -(1 << (8 * item.size - 1)) if item.signed else 0
        hi = (1 << (8 * item.size - 1)) - 1 if item.signed else (1 << 8 * item.size) - 1
        value = min(max(value, lo), hi)
        self.memory[item.address:item.address + item.size] = value.to_bytes(item.size, "little", signed=item.signed)

    @property
    def torque_on(self) -> bool:
        return self.get("Torque_Enable") == 1

    @property
    def hardware_error(self) -> int:
        return self.get("Hardware_Error_Status")

    def error_byte(self, error: int = 0) -> int:
        return error | (p.ERR_ALERT if self.hardware_error else 0)

    # -- reads ------------------------------------------------------------------------------------
    def read(self, now: float, address: int, length: int) -> tuple[int, bytes]:
        """(error number, data). Reading past the table's end is an Access error with no data.
        An Indirect Data byte reads the byte its Indirect Address names."""
        if length <= 0 or address < 0 or address + length > self.table.size:
            return p.ERR_ACCESS, b""
        self.update(now)
        self._refresh_status_registers(now)
        data = bytearray(self.memory[address:address + length])
        for offset in range(length):
            target = self._indirect_target(address + offset)
            if target is not None:
                data[offset] = self.memory[target]
        return 0, bytes(data)

    def _indirect_target(self, address: int) -> int | None:
        """The address an Indirect Data byte stands for (None: not indirect data)."""
        pointer = INDIRECT_DATA.get(address)
        if pointer is None:
            return None
        return int.from_bytes(self.memory[pointer:pointer + 2], "little")

    def _translate(self, address: int, data: bytes) -> list[tuple[int, bytes]]:
        """A write as the writes it makes: Indirect Data bytes go to the addresses they name, and
        runs of consecutive addresses are joined (four Indirect Data bytes naming Goal Position
        are one 4-byte Goal Position write)."""
        pieces: list[tuple[int, bytearray]] = []
        for offset, byte in enumerate(data):
            target = self._indirect_target(address + offset)
            where = address + offset if target is None else target
            if pieces and pieces[-1][0] + len(pieces[-1][1]) == where:
                pieces[-1][1].append(byte)
            else:
                pieces.append((where, bytearray([byte])))
        return [(a, bytes(b)) for a, b in pieces]

    # -- writes -----------------------------------------------------------------------------------
    def check_write(self, address: int, data: bytes) -> int:
        """The error number a write would get (0 if accepted), without applying it."""
        items = self.table.items_in(address, len(data))
        if not items:
            return p.ERR_ACCESS
        for item in items:
            if item.address < address or item.address + item.size > address + len(data):
                return p.ERR_DATA_LENGTH  # the write covers part of an item
            if not item.writable:
                return p.ERR_ACCESS
            if item.eeprom and self.torque_on:
                return p.ERR_ACCESS  # EEPROM is locked while torque is on
            value = self._decode(item, address, data)
            if value < item.low or value > item.high or (item.choices and value not in item.choices):
                return p.ERR_DATA_RANGE
            if self._beyond_limit(item, value, address, data):
                return p.ERR_DATA_LIMIT
            if item.name == "Torque_Enable" and value == 1 and self.hardware_error:
                return p.ERR_RESULT_FAIL  # only REBOOT turns torque back on after a hardware error
        return 0

    def write(self, now: float, address: int, data: bytes) -> int:
        """Apply a write if it is accepted; returns the error number (0 = applied). A write through
        Indirect Data is applied to the addresses it names, all of it or none."""
        self.update(now)
        if any(a in INDIRECT_DATA for a in range(address, address + len(data))):
            pieces = self._translate(address, data)
            error = next((e for e in (self.check_write(a, d) for a, d in pieces) if e), 0)
            if error:
                return error
            for a, d in pieces:
                self._apply(now, a, d)
            return 0
        return self._apply(now, address, data)

    def _apply(self, now: float, address: int, data: bytes) -> int:
        error = self.check_write(address, data)
        goal_item = self.table["Goal_Position"]
        if goal_item.address >= address and goal_item.address + 4 <= address + len(data):
            self.goal_log.append((now, self._decode(goal_item, address, data), int(error == 0)))
        if error:
            return error
        for item in self.table.items_in(address, len(data)):
            old = self.get(item.name)
            value = self._decode(item, address, data)
            self._store(item, value)
            self._after_write(now, item, old, value)
        return 0

    @staticmethod
    def _decode(item: Item, address: int, data: bytes) -> int:
        off = item.address - address
        return int.from_bytes(data[off:off + item.size], "little", signed=item.signed)

    def _limit_value(self, name: str, address: int, data: bytes) -> int:
        """A limit item's value, taking the same write's new value if it sets that item too."""
        item = self.table[name]
        if item.address >= address and item.address + item.size <= address + len(data):
            return self._decode(item, address, data)
        return self.get(name)

    def _beyond_limit(self, item: Item, value: int, address: int, data: bytes) -> bool:
        if not item.limit_items:
            return False
        if item.name == "Goal_Position" and self.get("Operating_Mode") != 3:
            return False  # extended and current-based position modes take the full range
        low_name, high_name = item.limit_items
        high = self._limit_value(high_name, address, data)
        low = -self._limit_value(low_name[1:], address, data) if low_name.startswith("-") else \
            self._limit_value(low_name, address, data)
        return not low <= value <= high

    def _after_write(self, now: float, item: Item, old: int, value: int) -> None:
        name = item.name
        if name == "Torque_Enable" and value != old:
            if value:
                if self.get("Operating_Mode") == 3:  # re-base into one revolution
                    self.motor = self.motor % TICKS_PER_REV
                    self.link = self.motor
                self._store(self.table["Goal_Position"], round(self._present_register()))
                self.profile = None
            else:
                self.profile = None
                self.velocity_ticks_s = 0.0
        elif name == "Operating_Mode" and value != old:
            for reset in ("Profile_Velocity", "Profile_Acceleration", "Velocity_I_Gain", "Velocity_P_Gain",
                          "Position_D_Gain", "Position_I_Gain", "Position_P_Gain"):
                self._set(reset, self.table[reset].default)
            if value == 3:
                self.motor = self.motor % TICKS_PER_REV
                self.link = self.motor
        elif name == "Goal_Position":
            if not self.torque_on and self.get("Drive_Mode") & DRIVE_TORQUE_ON_BY_GOAL:
                self._set("Torque_Enable", 1)
            if self.torque_on and not self.hardware_error:
                self._plan(now, value)

    # -- motion -----------------------------------------------------------------------------------
    def _to_internal(self, register_value: float) -> float:
        """Goal/Present register value -> motor ticks (Homing Offset, Reverse mode)."""
        v = register_value - self.get("Homing_Offset")
        return (TICKS_PER_REV - v) if self.get("Drive_Mode") & DRIVE_REVERSE else v

    def move_to(self, register_value: float) -> None:
        """Put the output shaft where Present Position reads ``register_value`` (a hand turning a
        limp servo): no profile, no motion left."""
        self.motor = self.link = self._to_internal(register_value)
        self.profile = None
        self.velocity_ticks_s = 0.0
        self.sag = 0.0

    def _present_register(self) -> float:
        return self._register_of(self.motor + self.sag)  # off the profile by what the load bends the loop

    def _register_of(self, internal: float) -> float:
        """Motor ticks -> the register's frame (Reverse mode, Homing Offset), unrounded."""
        v = (TICKS_PER_REV - internal) if self.get("Drive_Mode") & DRIVE_REVERSE else internal
        return v + self.get("Homing_Offset")

    def exact_position(self) -> tuple[float, float]:
        """(what Present Position reads before it is rounded to a tick, where the output shaft is
        after the backlash), both in the register's ticks, as of the last update: what the
        encoder's whole ticks hide, and what the link (the tool) does."""
        return self._present_register(), self._register_of(self.link)

    def _plan(self, now: float, goal_register: int) -> None:
        start, speed = self.motor, self.velocity_ticks_s  # 0 at rest, with no profile and with torque off
        if self.stuck and self.profile is not None:
            trajectory, running = self.profile.at(now)
            if running:  # stuck short while its trajectory still ran: it breaks free, back onto it
                start, speed = trajectory, self.profile.velocity(now)
        end = self._to_internal(goal_register)
        delta = abs(end - start)
        pv, pa = self.get("Profile_Velocity"), self.get("Profile_Acceleration")
        v0, draw = 0.0, None
        if self.get("Drive_Mode") & DRIVE_TIME_BASED:
            # a goal that finds the servo moving starts from its present speed (Velocity Override)
            v0 = speed
            short = self.realism.shortfall_ticks
            if short and delta > 2 * short:
                draw = int(self.rng.integers(1, short + 1))  # the static friction's, for this goal
            total = pv / 1000.0
            ta = min(pa / 1000.0, total / 2)
            kind = 0 if total <= 0 else (2 if ta * 2 >= total and ta > 0 else (3 if ta > 0 else 1))
        else:
            vmax = self.realism.max_speed_ticks_s / 1000.0  # ticks/ms
            v = pv * VELOCITY_UNIT_TICKS_MS if pv else vmax
            a = pa * ACCELERATION_UNIT_TICKS_MS2
            if a <= 0:
                ta_ms, total_ms, kind = 0.0, delta / v, 1
            elif v * v / a >= delta:  # triangle
                ta_ms = math.sqrt(delta / a)
                total_ms, kind = 2 * ta_ms, 2
            else:
                ta_ms = v / a
                total_ms, kind = ta_ms + delta / v, 3
            ta, total = ta_ms / 1000.0, total_ms / 1000.0
            if not pv:
                kind = 0
        self.profile = _Profile(now, start, end, ta, total, kind, v0)  # a rectangle carries none (carried_s)
        if draw is not None:
            # the trajectory reaches the goal; the motor, creeping into it slower than the Moving
            # Threshold, sticks short of it by the draw, or where it began to creep if that is nearer
            rest_speed = self.get("Moving_Threshold") * VELOCITY_UNIT_TICKS_MS * 1000.0  # ticks/s
            short = min(draw, self.profile.creep_ticks(rest_speed))
            self.profile.rest = end - math.copysign(short, end - start) if short > 0 else None

    def update(self, now: float) -> None:
        """Advance the motion to ``now``: follow the profile, no faster than the motor can."""
        dt = now - self.last_update
        if dt <= 0:
            return
        self.last_update = now
        if self.silenced:
            return
        speed = 0.0
        if self.profile is not None and self.torque_on:
            target, running = self.profile.at(now)
            target, self.stuck = self.profile.motor_target(target, self.motor)
            step = self.realism.max_speed_ticks_s * dt
            if abs(target - self.motor) <= step:  # tracking the profile
                self.motor = target
                speed = 0.0 if self.stuck else self.profile.velocity(now)
            else:  # lagging behind: the motor runs flat out, towards the target
                direction = 1.0 if target > self.motor else -1.0
                self.motor += direction * step
                speed = self.realism.max_speed_ticks_s * direction
        if self.obstacle is not None:
            tick, blocked = self.obstacle
            if (self.motor - tick) * blocked > 0:
                self.motor = tick
                self.stalled = True
                speed = 0.0
            else:
                self.stalled = self.stalled and abs(self.motor - tick) < 0.5
        self.velocity_ticks_s = speed
        self._carry_load(dt)
        play = self.realism.backlash_ticks / 2
        held = self.motor + self.sag
        self.link = min(max(self.link, held - play), held + play)

    def _carry_load(self, dt: float) -> None:
        """The position loop under load, at standstill of the loop (quasi-static: it settles far
        faster than the control period): PWM = K_P e + K_I integral of e, with K_P = P gain / 128
        and K_I = I gain / 65536 per ms (e-Manual's position controller), balances the load, so
        the servo sits (load + integral) / K_P off its goal. The integral term drifts towards the
        whole load with time constant K_P / K_I: with I = 0 the error stays. (D gain acts on
        motion only and changes nothing here.)"""
        if not self.torque_on:
            self.sag = self.integral_pwm = 0.0
            return
        kp = self.get("Position_P_Gain") / 128.0
        ki = self.get("Position_I_Gain") / 65536.0 * 1000.0  # per second
        if kp <= 0:
            self.sag = 0.0
            return
        if ki > 0:
            self.integral_pwm = -self.gravity_pwm + (self.integral_pwm + self.gravity_pwm) * math.exp(-dt * ki / kp)
        self.sag = max(-MAX_SAG_TICKS, min(MAX_SAG_TICKS, (self.gravity_pwm + self.integral_pwm) / kp))

    def moving(self, now: float) -> bool:
        if self.profile is None or not self.torque_on:
            return False
        _, running = self.profile.at(now)
        return running or (abs(self.motor - self.profile.end) > 0.5 and not self.stuck)

    def _refresh_status_registers(self, now: float) -> None:
        present = self._present_register()
        self._set("Present_Position", round(present))
        vel = self.velocity_ticks_s / 1000.0 / VELOCITY_UNIT_TICKS_MS
        self._set("Present_Velocity", round(-vel if self.get("Drive_Mode") & DRIVE_REVERSE else vel))
        moving = self.moving(now)
        self._set("Moving", int(moving or abs(vel) > self.get("Moving_Threshold")))
        kind = self.profile.kind if self.profile is not None and moving else 0
        in_position = self.torque_on and abs(self.get("Goal_Position") - present) <= 1.0
        self._set("Moving_Status", (kind << 4) | (2 if moving else 0) | int(in_position and not moving))
        if self.profile is not None and self.torque_on:
            traj, _ = self.profile.at(now)
            self._set("Position_Trajectory", round(traj + self.get("Homing_Offset")))
            planned = self.profile.velocity(now) / 1000.0 / VELOCITY_UNIT_TICKS_MS
            self._set("Velocity_Trajectory", round(-planned if self.get("Drive_Mode") & DRIVE_REVERSE else planned))
        else:
            self._set("Velocity_Trajectory", 0)
        # PWM: a model (the duty the speed needs at no load, up to PWM Limit), not a measurement
        duty = self.velocity_ticks_s / self.realism.max_speed_ticks_s * self.get("PWM_Limit") if self.torque_on else 0.0
        self._set("Present_PWM", round(-duty if self.get("Drive_Mode") & DRIVE_REVERSE else duty))
        if self.stalled and self.torque_on:
            goal_current = self.get("Goal_Current") if self.get("Operating_Mode") == 5 else self.get("Current_Limit")
            self._set("Present_Current", goal_current)
        else:
            self._set("Present_Current", round(min(abs(vel) * 0.2, 40)) if moving else 0)
        self._set("Realtime_Tick", int(now * 1000) % 32768)

    # -- instructions -----------------------------------------------------------------------------
    def reg_write(self, address: int, data: bytes) -> int:
        error = self.check_write(address, data)
        if not error:
            self.registered = (address, data)
            self._set("Registered_Instruction", 1)
        return error

    def action(self, now: float) -> int:
        if self.registered is None:
            return p.ERR_INSTRUCTION
        address, data = self.registered
        self.registered = None
        self._set("Registered_Instruction", 0)
        return self.write(now, address, data)

    def reboot(self, now: float) -> None:
        """Clear hardware errors and RAM; EEPROM (ID, modes, limits) stays; torque off."""
        self.update(now)
        eeprom = {i.name: self.get(i.name) for i in self.table.items if i.eeprom}
        self._reset_memory(keep_id=True, keep_baud=True)
        for name, value in eeprom.items():
            self._set(name, value)
        self.profile = None
        self.registered = None
        self.stalled = False
        if self.get("Operating_Mode") == 3:
            self.motor = self.motor % TICKS_PER_REV
            self.link = self.motor

    FACTORY_RESET_OPTIONS = (0x01, 0x02, 0xFF)  # all but ID, all but ID and baud, all

    def factory_reset(self, now: float, option: int) -> int:
        if option not in self.FACTORY_RESET_OPTIONS:
            return p.ERR_DATA_RANGE
        self.update(now)
        self._reset_memory(keep_id=option in (0x01, 0x02), keep_baud=option == 0x02)
        self.profile = None
        return 0

    def clear_multi_turn(self, now: float) -> int:
        """Re-base the position into one revolution (Result Fail while moving). The state is
        brought up to date first, and the goal is re-based with it, so the servo stays put."""
        self.update(now)
        if self.moving(now):
            return p.ERR_RESULT_FAIL
        turns = math.floor(self.motor / TICKS_PER_REV) * TICKS_PER_REV
        self.motor -= turns
        self.link -= turns
        self.profile = None
        self._store(self.table["Goal_Position"], round(self._present_register()))
        return 0

    def hardware_fault(self, now: float, bits: int) -> None:
        """Raise hardware error bits; a bit listed in Shutdown drops torque."""
        self.update(now)
        self._set("Hardware_Error_Status", self.hardware_error | bits)
        if self.get("Shutdown") & bits:
            self._set("Torque_Enable", 0)
            self.profile = None
            self.velocity_ticks_s = 0.0
