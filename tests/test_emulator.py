"""The emulator against the real, unmodified dynamixel-sdk over a pty: every instruction and
group class, the control-table rules, profile timing, realism and faults."""

import os
import signal
import subprocess
import sys
import time

import dynamixel_sdk.port_handler as sdk_port
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from dynamixel_sdk import (
    COMM_RX_TIMEOUT, COMM_SUCCESS, GroupBulkRead, GroupBulkWrite, GroupSyncRead, GroupSyncWrite, PacketHandler,
)

from armscript.robot import protocol as p
from armscript.robot.bus import EMULATOR_REPLY_MARGIN_MS, PatientPortHandler
from armscript.robot.control_table import HW_OVERLOAD, XM430_W350
from armscript.robot.emulator import Realism, ServoChain, SimClock, parse_faults
from armscript.robot.errors import UsageError

T = XM430_W350
IDS = [11, 12, 13, 14, 15]


#: Replies the test waits for: the emulator is a thread of this process, which the OS may
#: deschedule (two CPU-bound processes beside the suite must not make it fail), so a reply may be
#: late by this much. Tests that expect no reply pass a smaller margin to stay quick.
PATIENT_MS = EMULATOR_REPLY_MARGIN_MS


@pytest.fixture(autouse=True)
def short_sdk_timeouts(monkeypatch):
    # The SDK waits 2 x 16 ms of USB latency for an answer; a pty has none (reference §1), so the
    # base timeout is 22 ms and the margin above covers a busy machine.
    monkeypatch.setattr(sdk_port, "LATENCY_TIMER", 10)


def open_port(chain, margin_ms: float = PATIENT_MS):
    port = PatientPortHandler(chain.port, margin_ms)
    assert port.openPort() and port.setBaudRate(1_000_000)
    return port


@pytest.fixture
def bus():
    chain = ServoChain(IDS, ideal=True)
    chain.start()
    port = open_port(chain)
    yield chain, port, PacketHandler(2.0)
    port.closePort()
    chain.stop()


def test_ping_and_model_number(bus):
    chain, port, ph = bus
    for sid in IDS:
        model, result, error = ph.ping(port, sid)
        assert (model, result, error) == (1020, COMM_SUCCESS, 0)
    _, result, _ = ph.ping(port, 42)
    assert result == COMM_RX_TIMEOUT


def test_broadcast_ping_finds_every_servo(bus):
    chain, port, ph = bus
    found, result = ph.broadcastPing(port)
    assert result == COMM_SUCCESS
    assert sorted(found) == IDS and all(v == [1020, 48] for v in found.values())


def test_read_write_sizes_and_refusals(bus):
    chain, port, ph = bus
    assert ph.read2ByteTxRx(port, 11, T["Model_Number"].address) == (1020, COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 11, T["Return_Delay_Time"].address, 0) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 11, T["Return_Delay_Time"].address)[0] == 0
    assert ph.write2ByteTxRx(port, 11, T["Position_P_Gain"].address, 900) == (COMM_SUCCESS, 0)
    assert ph.read2ByteTxRx(port, 11, T["Position_P_Gain"].address)[0] == 900
    # read-only item, out of range, a part of an item
    assert ph.write2ByteTxRx(port, 11, T["Model_Number"].address, 1)[1] == p.ERR_ACCESS
    assert ph.write1ByteTxRx(port, 11, T["Operating_Mode"].address, 2)[1] == p.ERR_DATA_RANGE
    assert ph.write1ByteTxRx(port, 11, T["Goal_Position"].address, 1)[1] == p.ERR_DATA_LENGTH
    # an address past the table: Access error, no data (the SDK returns the CRC as data)
    _, result, error = ph.readTxRx(port, 11, 700, 4)
    assert (result, error) == (COMM_SUCCESS, p.ERR_ACCESS)


def test_eeprom_locks_while_torque_is_on_and_limits_are_enforced(bus):
    chain, port, ph = bus
    mode = T["Operating_Mode"].address
    assert ph.write1ByteTxRx(port, 12, mode, 4) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 12, mode, 3) == (COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 12, T["Max_Position_Limit"].address, 3000) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 12, T["Torque_Enable"].address, 1) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 12, mode, 4)[1] == p.ERR_ACCESS
    assert ph.write4ByteTxRx(port, 12, T["Goal_Position"].address, 3001)[1] == p.ERR_DATA_LIMIT
    assert ph.write4ByteTxRx(port, 12, T["Goal_Position"].address, 2999) == (COMM_SUCCESS, 0)
    assert ph.write2ByteTxRx(port, 12, T["Goal_Current"].address, 1194)[1] in (p.ERR_DATA_RANGE, p.ERR_DATA_LIMIT)
    goals = [e for e in chain.trace if e.kind == "goal" and e.servo_id == 12]
    assert [(e.value, e.accepted) for e in goals] == [(3001, False), (2999, True)]


def test_operating_mode_change_resets_profiles(bus):
    chain, port, ph = bus
    assert ph.write4ByteTxRx(port, 13, T["Profile_Velocity"].address, 100) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 13, T["Operating_Mode"].address, 5) == (COMM_SUCCESS, 0)
    assert ph.read4ByteTxRx(port, 13, T["Profile_Velocity"].address)[0] == 0


def test_reg_write_waits_for_action(bus):
    chain, port, ph = bus
    led = T["LED"].address
    assert ph.regWriteTxRx(port, 14, led, 1, [1]) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 14, T["Registered_Instruction"].address)[0] == 1
    assert ph.read1ByteTxRx(port, 14, led)[0] == 0
    ph.action(port, 14)
    # The servo answers a unicast ACTION but the SDK does not wait for it: drain the reply before
    # the next read, or that read takes it for its own (a real-hardware pitfall too).
    assert chain.wait_processed()
    time.sleep(0.01)
    port.clearPort()
    assert ph.read1ByteTxRx(port, 14, led)[0] == 1  # the read also orders after the action
    assert ph.read1ByteTxRx(port, 14, T["Registered_Instruction"].address)[0] == 0


def test_factory_reset_and_reboot(bus):
    chain, port, ph = bus
    assert ph.write1ByteTxRx(port, 15, T["Return_Delay_Time"].address, 7) == (COMM_SUCCESS, 0)
    assert ph.factoryReset(port, 15, 0x02) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 15, T["Return_Delay_Time"].address)[0] == 250
    assert ph.ping(port, 15)[0] == 1020  # ID kept with option 0x02
    assert ph.write1ByteTxRx(port, 15, T["Torque_Enable"].address, 1) == (COMM_SUCCESS, 0)
    assert ph.reboot(port, 15) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 15, T["Torque_Enable"].address)[0] == 0


def test_group_sync_and_bulk_classes(bus):
    chain, port, ph = bus
    torque = GroupSyncWrite(port, ph, T["Torque_Enable"].address, 1)
    goal = GroupSyncWrite(port, ph, T["Goal_Position"].address, 4)
    for i, sid in enumerate(IDS):
        torque.addParam(sid, [1])
        goal.addParam(sid, list((1000 + 100 * i).to_bytes(4, "little")))
    assert torque.txPacket() == COMM_SUCCESS and goal.txPacket() == COMM_SUCCESS
    assert chain.wait_processed()  # sync writes return before the servos have seen them
    assert [chain.servo(s).get("Goal_Position") for s in IDS] == [1000, 1100, 1200, 1300, 1400]

    read = GroupSyncRead(port, ph, T["Goal_Position"].address, 4)
    for sid in IDS:
        read.addParam(sid)
    assert read.txRxPacket() == COMM_SUCCESS
    assert [read.getData(s, T["Goal_Position"].address, 4) for s in IDS] == [1000, 1100, 1200, 1300, 1400]
    assert read.fastSyncRead() == COMM_SUCCESS
    assert [read.getData(s, T["Goal_Position"].address, 4) for s in IDS] == [1000, 1100, 1200, 1300, 1400]

    bw = GroupBulkWrite(port, ph)
    bw.addParam(11, T["LED"].address, 1, [1])
    bw.addParam(12, T["Goal_Position"].address, 4, list((2500).to_bytes(4, "little")))
    assert bw.txPacket() == COMM_SUCCESS
    assert chain.wait_processed()
    br = GroupBulkRead(port, ph)
    br.addParam(11, T["LED"].address, 1)
    br.addParam(12, T["Goal_Position"].address, 4)
    assert br.txRxPacket() == COMM_SUCCESS
    assert br.getData(11, T["LED"].address, 1) == 1 and br.getData(12, T["Goal_Position"].address, 4) == 2500
    assert br.fastBulkRead() == COMM_SUCCESS
    assert br.getData(12, T["Goal_Position"].address, 4) == 2500


def test_group_read_replies_come_in_parameter_order(bus):
    chain, port, ph = bus
    read = GroupSyncRead(port, ph, T["Model_Number"].address, 2)
    for sid in reversed(IDS):  # the SDK reads each reply in addParam order and drops others
        read.addParam(sid)
    assert read.txRxPacket() == COMM_SUCCESS
    assert all(read.getData(s, 0, 2) == 1020 for s in IDS)


def test_byte_stuffing_both_ways(bus):
    chain, port, ph = bus
    addr = T["Goal_Position"].address
    assert ph.write1ByteTxRx(port, 11, T["Operating_Mode"].address, 4) == (COMM_SUCCESS, 0)  # extended range
    value = -131073  # little-endian FF FF FD FF: the header pattern inside the data
    assert list(value.to_bytes(4, "little", signed=True)) == [0xFF, 0xFF, 0xFD, 0xFF]
    assert ph.write4ByteTxRx(port, 11, addr, value & 0xFFFFFFFF) == (COMM_SUCCESS, 0)
    assert chain.servo(11).get("Goal_Position") == value
    raw, result, _ = ph.read4ByteTxRx(port, 11, addr)
    assert result == COMM_SUCCESS and raw == value & 0xFFFFFFFF


def test_corrupt_and_garbage_input_is_dropped_without_harm(bus):
    chain, port, ph = bus
    good = p.instruction_packet(11, p.PING)
    bad_crc = good[:-1] + bytes([good[-1] ^ 0xFF])
    port.writePort(list(bad_crc))
    port.writePort(list(os.urandom(300)))
    port.writePort(list(b"\xff\xff\xfd\x00\x0b\xff\xff"))  # absurd length
    assert chain.wait_processed()
    assert chain._reader.dropped >= 2
    time.sleep(0.15)  # a partial packet left by the garbage is dropped after a gap
    port.clearPort()
    assert ph.ping(port, 11)[1] == COMM_SUCCESS


def test_status_return_level(bus):
    chain, port, ph = bus
    srl = T["Status_Return_Level"].address
    assert ph.write1ByteTxRx(port, 11, srl, 1) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 11, T["LED"].address, 1)[0] == COMM_RX_TIMEOUT  # writes: silent
    assert ph.read1ByteTxRx(port, 11, T["LED"].address)[:2] == (1, COMM_SUCCESS)  # reads: answered
    ph.write1ByteTxOnly(port, 11, srl, 0)
    assert ph.read1ByteTxRx(port, 11, T["LED"].address)[1] == COMM_RX_TIMEOUT
    assert ph.ping(port, 11)[1] == COMM_SUCCESS  # PING always answers


def _sim_servo(realism=Realism()):
    clock = SimClock()
    chain = ServoChain([11], clock=clock, realism={11: realism})
    return clock, chain, chain.servo(11)


def _write(chain, servo, name, value):
    item = T[name]
    return servo.write(chain.clock.now(), item.address, int(value).to_bytes(item.size, "little", signed=item.signed))


def test_time_based_profile_of_1000_ms_takes_1000_ms():
    clock, chain, s = _sim_servo()
    _write(chain, s, "Drive_Mode", 4)
    _write(chain, s, "Profile_Velocity", 1000)
    _write(chain, s, "Profile_Acceleration", 250)
    _write(chain, s, "Torque_Enable", 1)
    assert _write(chain, s, "Goal_Position", 3048) == 0
    clock.advance(0.5)
    s.read(clock.now(), 0, 147)
    assert s.get("Moving") == 1 and s.get("Present_Position") == pytest.approx(2548, abs=1)
    assert (s.get("Moving_Status") >> 4) == 3  # trapezoid
    clock.advance(0.49)
    s.read(clock.now(), 0, 147)
    assert s.get("Moving") == 1
    clock.advance(0.02)
    s.read(clock.now(), 0, 147)
    assert s.get("Moving") == 0 and s.get("Present_Position") == 3048 and s.get("Moving_Status") & 1


def test_a_time_based_goal_taken_up_while_moving_keeps_the_speed_and_ends_on_time():
    """Velocity Override (e-Manual, Profile Velocity): a new goal while moving re-plans from the
    present speed, not from rest, and the servo is still at the goal one profile later."""
    clock, chain, s = _sim_servo()
    _write(chain, s, "Drive_Mode", 4)
    _write(chain, s, "Profile_Velocity", 200)
    _write(chain, s, "Profile_Acceleration", 100)
    _write(chain, s, "Torque_Enable", 1)
    _write(chain, s, "Goal_Position", 2348)  # 300 ticks in 200 ms: cruising at 3 ticks/ms by 100 ms
    clock.advance(0.1)
    s.read(clock.now(), 0, 147)
    before = s.get("Velocity_Trajectory")
    assert before > 100  # 0.229 rpm units: 3 ticks/ms is about 196
    _write(chain, s, "Goal_Position", 2548)
    clock.advance(0.001)
    s.read(clock.now(), 0, 147)
    assert s.get("Velocity_Trajectory") == pytest.approx(before, rel=0.05)  # no drop to rest
    clock.advance(0.199)
    s.read(clock.now(), 0, 147)
    assert s.get("Present_Position") == 2548 and s.get("Moving") == 0


def test_velocity_based_trapezoid_timing():
    clock, chain, s = _sim_servo()
    _write(chain, s, "Profile_Velocity", 100)  # 1.563 ticks/ms
    _write(chain, s, "Profile_Acceleration", 50)  # 50/4096 ticks/ms^2
    _write(chain, s, "Torque_Enable", 1)
    _write(chain, s, "Goal_Position", 3048)
    v, a = 100 * 0.229 * 4096 / 60000, 50 / 4096
    total_s = (v / a + 1000 / v) / 1000
    clock.advance(total_s - 0.01)
    s.update(clock.now())
    assert s.moving(clock.now()) and s.motor < 3048
    clock.advance(0.011)
    s.update(clock.now())
    assert not s.moving(clock.now()) and s.motor == pytest.approx(3048)


def test_motion_is_limited_by_the_motor_speed():
    clock, chain, s = _sim_servo()
    _write(chain, s, "Drive_Mode", 4)
    _write(chain, s, "Profile_Velocity", 100)  # asks for 2000 ticks in 0.1 s: faster than 46 rpm
    _write(chain, s, "Torque_Enable", 1)
    _write(chain, s, "Goal_Position", 48)
    clock.advance(0.1)
    s.update(clock.now())
    assert 2048 - s.motor == pytest.approx(46 / 60 * 4096 * 0.1, rel=1e-6)


def test_realism_stops_short_and_the_base_has_play():
    clock, chain, s = _sim_servo(Realism.typical(11))
    _write(chain, s, "Drive_Mode", 4)
    _write(chain, s, "Profile_Velocity", 500)
    _write(chain, s, "Profile_Acceleration", 150)
    _write(chain, s, "Torque_Enable", 1)
    _write(chain, s, "Goal_Position", 2548)
    clock.advance(1.0)
    s.read(clock.now(), 0, 147)
    short = 2548 - s.get("Present_Position")
    assert 1 <= short <= 3 and s.get("Moving") == 0
    assert s.motor - s.link == pytest.approx(4.0)  # the link trails the motor by half the play
    _write(chain, s, "Goal_Position", 2548 + short)  # the runtime's correction: aim beyond
    clock.advance(1.0)
    s.update(clock.now())
    assert abs(s.motor - 2548) <= 3


def _stream(chain, s, goals, period_s=0.010, profile_ms=(20, 10), step_s=0.001):
    """Send ``goals`` one a period with a time-based profile (the runtime's streaming one by
    default: 20 ms, 10 ms ramps) and return, at every millisecond, (motor ticks, the trajectory's
    ticks, the trajectory's speed ticks/s)."""
    _write(chain, s, "Drive_Mode", 4)
    _write(chain, s, "Profile_Velocity", profile_ms[0])
    _write(chain, s, "Profile_Acceleration", profile_ms[1])
    _write(chain, s, "Torque_Enable", 1)
    track = []
    for goal in goals:
        _write(chain, s, "Goal_Position", goal)
        for _ in range(round(period_s / step_s)):
            chain.clock.advance(step_s)
            s.update(chain.clock.now())
            now = chain.clock.now()
            track.append((s.motor, s.profile.at(now)[0], s.profile.velocity(now)))
    return np.array(track)


#: the Moving Threshold's default (10 units of 0.229 rpm), ticks/s: under it a servo counts as at rest
REST_SPEED = 10 * 0.229 * 4096 / 60


@pytest.mark.parametrize("seed", range(5))
def test_a_servo_stops_short_only_where_it_creeps_to_rest(seed):
    """The report saw time-based servos stop before the goal (its §3.2): static friction holds a
    motor that creeps into its goal. A long move (a second, a third of it ramps) ends 1-3 ticks
    short, and the motor stopped only once its trajectory slowed under the Moving Threshold; a
    stream of goals (8 ticks a period, each 12 ahead, taken over by the next while it still runs
    fast) is followed on its trajectory all the way."""
    clock, chain, s = _sim_servo(Realism.typical(12))
    s.rng = np.random.default_rng(seed)
    track = _stream(chain, s, [2548], period_s=1.2, profile_ms=(1000, 333))
    stuck = np.flatnonzero(track[:, 0] != track[:, 1])
    assert 1 <= 2548 - track[-1, 0] <= 3 and track[-1, 1] == 2548
    assert np.abs(track[stuck, 2]).max() <= REST_SPEED  # it stuck creeping, not at speed
    s.read(clock.now(), 0, 147)
    assert s.get("Moving") == 0 and 1 <= 2548 - s.get("Present_Position") <= 3
    goals = [2048 + 12 + 8 * k for k in range(40)]
    clock, chain, s = _sim_servo(Realism.typical(12))
    s.rng = np.random.default_rng(seed)
    streamed = _stream(chain, s, goals)
    clock, chain, ideal = _sim_servo()
    assert np.abs(streamed[:, 0] - _stream(chain, ideal, goals)[:, 0]).max() < 0.2  # as an ideal servo


@settings(max_examples=200, deadline=None)
@given(st.floats(0.02, 2.0), st.floats(0.1, 0.5), st.floats(-2000, 2000).filter(lambda d: abs(d) > 7),
       st.floats(-0.5, 0.5), st.floats(50, 400))
def test_the_creep_is_where_the_last_deceleration_falls_under_the_rest_speed(total, ramp, delta, carried, rest):
    """``_Profile.creep_ticks``: the trajectory is that far before its end just where its speed
    falls to ``rest`` ticks/s (checked against the profile's own positions and speeds), whatever
    speed it was taken up at (Velocity Override)."""
    from armscript.robot.emulator.servo import _Profile

    ta = ramp * total
    v0 = carried * abs(delta) / total * np.sign(delta)  # up to half the mean speed, either way
    prof = _Profile(0.0, 0.0, delta, ta, total, 3, v0)
    d = prof.creep_ticks(rest)
    ts = np.linspace(total - ta, total, 4001)[:-1]  # the last deceleration
    speeds = np.array([abs(prof.velocity(t)) for t in ts])
    assert d > 0.0 and np.all(np.diff(speeds) <= 1e-6)  # it slows all the way in
    k = int(np.argmin(np.abs(speeds - rest)))
    if not (speeds[0] > rest > speeds[-1]):
        return  # it creeps all its last ramp: only the draw says where it stops
    assert abs(delta - prof.at(ts[k])[0]) == pytest.approx(d, rel=0.02, abs=0.02)


def test_a_servo_stuck_short_breaks_free_onto_the_trajectory_when_a_goal_comes():
    """A goal that comes while the servo is stuck short and its trajectory still creeps on: the
    new trajectory starts where the old one is, and the servo is back on it at once, so the miss
    does not last into the moves after."""
    clock, chain, s = _sim_servo(Realism(shortfall_ticks=3))
    s.rng = np.random.default_rng(1)
    track = _stream(chain, s, [2248], period_s=0.99, profile_ms=(1000, 333))
    assert s.stuck and 1 <= 2248 - s.motor <= 3
    assert track[-1, 1] - track[-1, 0] > 0.5  # the trajectory went on, the motor did not
    track = _stream(chain, s, [2250, 2252, 2254], profile_ms=(20, 10))
    assert np.abs(track[:, 0] - track[:, 1]).max() < 1e-9 and not s.stuck
    clock.advance(0.05)
    s.update(clock.now())
    assert s.motor == pytest.approx(2254.0, abs=1e-6)  # goals under 7 ticks away are reached


def test_gripper_stalls_on_an_object_with_the_goal_current():
    clock, chain, s = _sim_servo()
    _write(chain, s, "Operating_Mode", 5)
    _write(chain, s, "Goal_Current", 300)
    _write(chain, s, "Torque_Enable", 1)
    chain.grip_object(11, 1800, closing=-1)
    _write(chain, s, "Goal_Position", 1400)
    clock.advance(1.0)
    s.read(clock.now(), 0, 147)
    assert s.get("Present_Position") == 1800 and s.get("Present_Current") == 300


def test_fault_spec_parsing():
    f = parse_faults("drop=0.05,corrupt=0.01,late=0.02,silence=12@1.5,overload=11@2,unplug@3,seed=7")
    assert (f.drop, f.corrupt, f.late, f.silence, f.overload, f.unplug_at, f.seed) == (
        0.05, 0.01, 0.02, ((12, 1.5),), ((11, 2.0),), 3.0, 7)
    for bad in ["drop=2", "late=1.5", "late=0.1,late=0.2", "silence=12", "fly=1", "unplug@soon", "overload=999@1"]:
        with pytest.raises(UsageError):
            parse_faults(bad)


def test_faults_drop_and_corrupt_are_seeded():
    def lost(spec):
        with ServoChain([11], ideal=True, faults=parse_faults(spec)) as chain:
            port = open_port(chain, margin_ms=30)  # most of these pings are meant to go unanswered
            ph = PacketHandler(2.0)
            results = [ph.ping(port, 11)[1] for _ in range(40)]
            port.closePort()
            decisions = [e.kind for e in chain.trace if e.kind in ("rx", "drop")]
        return results, decisions

    (a, drops_a), (_, drops_b) = lost("drop=0.3,seed=3"), lost("drop=0.3,seed=3")
    assert drops_a == drops_b  # the same seed drops the same packets
    assert 0 < drops_a.count("drop") < 40 and a.count(COMM_RX_TIMEOUT) >= drops_a.count("drop")
    corrupt, _ = lost("corrupt=1")
    assert COMM_SUCCESS not in corrupt


def test_faults_silence_overload_unplug():
    # the unplug comes after the checks before it: a silent servo's ping waits out its timeout, and
    # on a busy host the checks took more than the 0.6 s this once allowed
    spec = parse_faults("silence=12@0,overload=11@0,unplug@2")
    with ServoChain(IDS, ideal=True, faults=spec) as chain:
        port = open_port(chain)
        ph = PacketHandler(2.0)
        time.sleep(0.05)
        assert ph.ping(port, 12)[1] == COMM_RX_TIMEOUT
        for _ in range(3):  # as the bus does: a loaded host once left an answer later than the margin
            hw, result, error = ph.read1ByteTxRx(port, 11, T["Hardware_Error_Status"].address)
            if result != COMM_RX_TIMEOUT:
                break
        assert result == COMM_SUCCESS and hw & HW_OVERLOAD and error & p.ERR_ALERT
        assert ph.read1ByteTxRx(port, 11, T["Torque_Enable"].address)[0] == 0
        assert ph.reboot(port, 11)[0] == COMM_SUCCESS
        assert ph.read1ByteTxRx(port, 11, T["Hardware_Error_Status"].address)[:3] == (0, COMM_SUCCESS, 0)
        assert not chain.unplugged, "the checks before the unplug took more than its 2 s"
        deadline = time.monotonic() + 10
        while not chain.unplugged and time.monotonic() < deadline:
            time.sleep(0.05)
        with pytest.raises(Exception):  # the port is gone: pyserial reports the disconnect
            for _ in range(3):
                if ph.ping(port, 13)[1] != COMM_SUCCESS:
                    raise OSError("no answer")
        assert any(e.kind == "fault" and e.detail == "unplug" for e in chain.trace)


def test_arm_emulator_command_serves_until_sigterm():
    proc = subprocess.Popen([sys.executable, "-m", "armscript.interpreter", "emulator", "--ideal", "--servos", "11-12"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = proc.stdout.readline()
        assert first.startswith("port: /dev/pts/")
        port = PatientPortHandler(first.split(":", 1)[1].strip(), PATIENT_MS)
        assert port.openPort()
        ph = PacketHandler(2.0)
        assert ph.ping(port, 12)[:2] == (1020, COMM_SUCCESS)
        assert ph.ping(port, 13)[1] == COMM_RX_TIMEOUT
        port.closePort()
    finally:
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=5)
    assert proc.returncode == 0 and "Traceback" not in err


def test_arm_emulator_control_channel_puts_an_object_between_the_fingers():
    proc = subprocess.Popen([sys.executable, "-m", "armscript.interpreter", "emulator", "--ideal", "--servos", "15",
                             "--initial", "3000", "--control"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        port = PatientPortHandler(proc.stdout.readline().split(":", 1)[1].strip(), PATIENT_MS)
        assert port.openPort()
        ph = PacketHandler(2.0)
        assert ph.read4ByteTxRx(port, 15, T["Present_Position"].address)[:2] == (3000, COMM_SUCCESS)
        assert ph.write1ByteTxRx(port, 15, T["Operating_Mode"].address, 5) == (COMM_SUCCESS, 0)
        assert ph.write2ByteTxRx(port, 15, T["Goal_Current"].address, 200) == (COMM_SUCCESS, 0)
        assert ph.write1ByteTxRx(port, 15, T["Torque_Enable"].address, 1) == (COMM_SUCCESS, 0)
        proc.stdin.write('{"grip": [15, 2500, -1]}\n')
        proc.stdin.flush()
        time.sleep(0.1)
        assert ph.write4ByteTxRx(port, 15, T["Goal_Position"].address, 1500) == (COMM_SUCCESS, 0)
        time.sleep(1.0)
        assert ph.read4ByteTxRx(port, 15, T["Present_Position"].address)[0] == 2500
        assert ph.read2ByteTxRx(port, 15, T["Present_Current"].address)[0] == 200
        port.closePort()
        proc.stdin.close()  # the end of its input stops it
        assert proc.wait(timeout=5) == 0
    finally:
        proc.kill()


def test_a_client_that_never_reads_replies_cannot_stall_the_chain():
    # 64 KB of PINGs written without reading a reply: a real bus drops what the host does not take
    # in; the emulator must drop replies, not block, and answer the next client normally
    with ServoChain(IDS, ideal=True) as chain:
        fd = os.open(chain.port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            ping = p.instruction_packet(11, p.PING, b"")
            sent, deadline = 0, time.monotonic() + 20
            while sent < 64 * 1024:
                assert time.monotonic() < deadline, "the chain stopped reading: it is stuck writing replies"
                try:
                    sent += os.write(fd, ping * 64)
                except BlockingIOError:
                    time.sleep(0.001)
            assert chain.wait_processed(timeout=10)
            assert chain.dropped_replies > 0
        finally:
            os.close(fd)
        port = open_port(chain)
        port.clearPort()
        # tried three times, as the bus tries: on a loaded host the pty can still hand the chain
        # the flood's last PINGs after the quiet wait, whose replies fill the buffer again and
        # drop the first answer (a loaded `make test-loaded` once timed it out, probably so)
        answers = [PacketHandler(2.0).ping(port, 12)[1] for _ in range(3)]
        assert COMM_SUCCESS in answers, answers
        port.closePort()
        assert not chain.errors


@pytest.mark.parametrize("initial", ["nan,2048", "inf,2048", "1e30,2048", "2048"])
def test_arm_emulator_refuses_bad_initial_positions(initial):
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "emulator", "--servos", "11-12",
                           "--initial", initial], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2 and "--initial" in proc.stderr and "Traceback" not in proc.stderr


def test_indirect_addressing_reads_and_writes_what_it_names(bus):
    chain, port, ph = bus
    present, goal = T["Present_Position"].address, T["Goal_Position"].address
    # Indirect Address 1-4 -> Present Position, 5-8 -> Goal Position (each names one byte)
    for k in range(4):
        assert ph.write2ByteTxRx(port, 12, T[f"Indirect_Address_{k + 1}"].address, present + k) == (COMM_SUCCESS, 0)
        assert ph.write2ByteTxRx(port, 12, T[f"Indirect_Address_{k + 5}"].address, goal + k) == (COMM_SUCCESS, 0)
    data1 = T["Indirect_Data_1"].address
    value, result, error = ph.read4ByteTxRx(port, 12, data1)
    assert (result, error) == (COMM_SUCCESS, 0) and value == ph.read4ByteTxRx(port, 12, present)[0]
    # a 4-byte write through Indirect Data 5-8 is one Goal Position write, checked as one
    assert ph.write1ByteTxRx(port, 12, T["Torque_Enable"].address, 1) == (COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 12, T["Indirect_Data_5"].address, 2100) == (COMM_SUCCESS, 0)
    assert ph.read4ByteTxRx(port, 12, goal)[0] == 2100
    assert ph.write4ByteTxRx(port, 12, T["Indirect_Data_5"].address, 5000)[1] == p.ERR_DATA_LIMIT  # past Max Position
    assert ph.read4ByteTxRx(port, 12, goal)[0] == 2100
    # the second block (29-56), and a group read of indirect data, as ROBOTIS's example does
    volts = T["Present_Input_Voltage"].address
    assert ph.write2ByteTxRx(port, 13, T["Indirect_Address_29"].address, volts) == (COMM_SUCCESS, 0)
    assert ph.write2ByteTxRx(port, 13, T["Indirect_Address_30"].address, volts + 1) == (COMM_SUCCESS, 0)
    assert ph.read2ByteTxRx(port, 13, T["Indirect_Data_29"].address)[:2] == (120, COMM_SUCCESS)
    # only addresses 64-661 can be named (the EEPROM area cannot)
    assert ph.write2ByteTxRx(port, 13, T["Indirect_Address_31"].address, T["Model_Number"].address)[1] == \
        p.ERR_DATA_RANGE
    assert ph.write1ByteTxRx(port, 12, T["Torque_Enable"].address, 0) == (COMM_SUCCESS, 0)  # hold still
    group = GroupSyncRead(port, ph, data1, 4)
    assert group.addParam(12) and group.txRxPacket() == COMM_SUCCESS
    assert group.getData(12, data1, 4) == ph.read4ByteTxRx(port, 12, present)[0]


def test_writing_the_id_moves_the_servo_and_factory_reset_options(bus):
    chain, port, ph = bus
    assert ph.write1ByteTxRx(port, 11, T["ID"].address, 21) == (COMM_SUCCESS, 0)  # answered at the old ID
    assert ph.ping(port, 21)[:2] == (1020, COMM_SUCCESS)
    port.margin_ms = 50  # expecting silence: no need to wait long
    assert ph.ping(port, 11)[1] == COMM_RX_TIMEOUT
    port.margin_ms = PATIENT_MS
    found, result = ph.broadcastPing(port)
    assert result == COMM_SUCCESS and 21 in found and 11 not in found
    # 0x01 keeps the ID, 0xFF resets it to 1; an undefined option is refused and resets nothing
    assert ph.write1ByteTxRx(port, 21, T["Return_Delay_Time"].address, 7) == (COMM_SUCCESS, 0)
    assert ph.factoryReset(port, 21, 0x07)[1] == p.ERR_DATA_RANGE
    assert ph.read1ByteTxRx(port, 21, T["Return_Delay_Time"].address)[0] == 7
    assert ph.factoryReset(port, 21, 0x01) == (COMM_SUCCESS, 0)  # all but the ID: the baud goes back to 57,600
    port.margin_ms = 50
    assert ph.ping(port, 21)[1] == COMM_RX_TIMEOUT
    port.margin_ms = PATIENT_MS
    assert port.setBaudRate(57_600)
    assert ph.read1ByteTxRx(port, 21, T["Return_Delay_Time"].address)[:2] == (250, COMM_SUCCESS)
    assert ph.factoryReset(port, 21, 0xFF) == (COMM_SUCCESS, 0)  # everything: the ID is 1 now
    assert ph.ping(port, 1)[:2] == (1020, COMM_SUCCESS)
    assert ph.read1ByteTxRx(port, 1, T["Baud_Rate"].address)[0] == 1


def test_a_servo_answers_only_at_its_own_baud_rate(bus):
    chain, port, ph = bus
    # the write's status packet goes out at the old rate; the new one holds from then on
    assert ph.write1ByteTxRx(port, 13, T["Baud_Rate"].address, 1) == (COMM_SUCCESS, 0)
    port.margin_ms = 50
    assert ph.ping(port, 13)[1] == COMM_RX_TIMEOUT
    port.margin_ms = PATIENT_MS
    assert ph.ping(port, 12)[:2] == (1020, COMM_SUCCESS)  # the others are still at 1 Mbps
    for rate, answers in ((57_600, {13}), (4_000_000, set()), (1_000_000, {11, 12, 14, 15})):
        assert port.setBaudRate(rate)
        found, _ = ph.broadcastPing(port)
        assert set(found) == answers, rate


def test_torque_stays_off_after_a_hardware_error_until_reboot():
    spec = parse_faults("overload=11@0")
    with ServoChain(IDS, ideal=True, faults=spec) as chain:
        port = open_port(chain)
        ph = PacketHandler(2.0)
        time.sleep(0.05)
        result, error = ph.write1ByteTxRx(port, 11, T["Torque_Enable"].address, 1)
        assert result == COMM_SUCCESS and error & 0x7F == p.ERR_RESULT_FAIL and error & p.ERR_ALERT
        assert ph.read1ByteTxRx(port, 11, T["Torque_Enable"].address)[0] == 0
        assert ph.reboot(port, 11)[0] == COMM_SUCCESS
        assert ph.write1ByteTxRx(port, 11, T["Torque_Enable"].address, 1) == (COMM_SUCCESS, 0)
        port.closePort()


def test_velocity_pwm_and_trajectory_registers_follow_a_full_speed_move():
    clock, chain, s = _sim_servo()
    _write(chain, s, "Drive_Mode", 4)
    _write(chain, s, "Profile_Velocity", 100)  # faster than the motor: it runs flat out
    _write(chain, s, "Torque_Enable", 1)
    _write(chain, s, "Goal_Position", 48)
    velocities, pwms, trajectory = [], [], []
    for _ in range(20):
        clock.advance(0.004)
        now = clock.now()
        s.read(now, 0, 1)  # brings the status registers up to date
        velocities.append(s.get("Present_Velocity"))
        pwms.append(s.get("Present_PWM"))
        trajectory.append(s.get("Velocity_Trajectory"))
    assert all(v < 0 for v in velocities)  # towards the goal, every time: no sign flips
    assert all(w < 0 for w in pwms) and min(pwms) >= -s.get("PWM_Limit")
    assert all(t != 0 for t in trajectory[:10])


def test_clear_multi_turn_after_a_move_re_bases_the_goal_too():
    clock, chain, s = _sim_servo()
    _write(chain, s, "Operating_Mode", 4)  # extended position: more than a turn
    _write(chain, s, "Drive_Mode", 4)
    _write(chain, s, "Profile_Velocity", 500)
    _write(chain, s, "Torque_Enable", 1)
    assert _write(chain, s, "Goal_Position", 6000) == 0
    clock.advance(0.3)
    assert s.clear_multi_turn(clock.now()) == p.ERR_RESULT_FAIL  # still on its way
    clock.advance(2.0)  # it stopped long ago; Clear brings its state up to date before checking
    assert s.clear_multi_turn(clock.now()) == 0
    s.read(clock.now(), 0, 1)
    present = s.get("Present_Position")
    assert 0 <= present < 4096 and present == 6000 - 4096
    assert s.get("Goal_Position") == present  # so it does not drive a turn back to the old goal
    clock.advance(1.0)
    s.read(clock.now(), 0, 1)
    assert s.get("Present_Position") == present


def test_arm_emulator_factory_starts_at_57600_bps():
    proc = subprocess.Popen([sys.executable, "-m", "armscript.interpreter", "emulator", "--ideal", "--servos", "11",
                             "--factory"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = PatientPortHandler(proc.stdout.readline().split(":", 1)[1].strip(), 50)
        assert port.openPort() and port.setBaudRate(1_000_000)
        ph = PacketHandler(2.0)
        assert ph.ping(port, 11)[1] == COMM_RX_TIMEOUT  # the OpenManipulator-X's rate: not a factory servo's
        port.margin_ms = PATIENT_MS
        assert port.setBaudRate(57_600)
        assert ph.ping(port, 11)[:2] == (1020, COMM_SUCCESS)
        assert ph.read1ByteTxRx(port, 11, T["Baud_Rate"].address)[:2] == (1, COMM_SUCCESS)
        port.closePort()
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=5)
    assert proc.returncode == 0 and "57,600" in err


def test_secondary_id_takes_writes_without_answering(bus):
    chain, port, ph = bus
    for sid in (12, 13):
        assert ph.write1ByteTxRx(port, sid, T["Secondary_ID"].address, 100) == (COMM_SUCCESS, 0)
    # a write to 100 reaches both; neither answers (the SDK waits for a status packet in vain)
    port.margin_ms = 50
    assert ph.write1ByteTxRx(port, 100, T["LED"].address, 1)[0] == COMM_RX_TIMEOUT
    port.margin_ms = PATIENT_MS
    assert [ph.read1ByteTxRx(port, sid, T["LED"].address)[0] for sid in (11, 12, 13)] == [0, 1, 1]


def test_a_servo_switched_to_protocol_1_no_longer_hears_protocol_2(bus):
    chain, port, ph = bus
    assert ph.write1ByteTxRx(port, 14, T["Protocol_Type"].address, 1) == (COMM_SUCCESS, 0)  # answered in 2.0
    port.margin_ms = 50
    assert ph.ping(port, 14)[1] == COMM_RX_TIMEOUT
    port.margin_ms = PATIENT_MS
    assert ph.ping(port, 15)[:2] == (1020, COMM_SUCCESS)


def test_exact_reads_are_what_present_position_rounds_and_the_link_after_the_play(tmp_path):
    from armscript.robot.emulator import exact_reads

    chain = ServoChain(IDS, realism={sid: Realism(backlash_ticks=8.0) for sid in IDS}, gravity=False)
    chain.start()
    port = open_port(chain)
    ph = PacketHandler(2.0)
    try:
        assert chain.exact_reads is None  # kept only when asked: a long-serving emulator does not fill up
        chain.keep_exact_reads()
        for sid in IDS:
            ph.write1ByteTxRx(port, sid, T["Torque_Enable"].address, 1)
        goal = GroupSyncWrite(port, ph, T["Goal_Position"].address, 4)
        for sid in IDS:
            goal.addParam(sid, list((2048 + 400).to_bytes(4, "little")))
        assert goal.txPacket() == COMM_SUCCESS
        read = GroupSyncRead(port, ph, T["Moving"].address, T["Present_Position"].address + 4 - T["Moving"].address)
        for sid in IDS:
            read.addParam(sid)
        logged = []
        for _ in range(30):  # while the servos move (a velocity-based move of 400 ticks at full speed)
            assert read.txRxPacket() == COMM_SUCCESS
            logged.append([read.getData(sid, T["Present_Position"].address, 4) for sid in IDS])
        # a read of another register is no read of the position
        assert ph.read1ByteTxRx(port, IDS[0], T["LED"].address)[1] == COMM_SUCCESS
    finally:
        port.closePort()
        chain.stop()
    path = tmp_path / "exact.npz"
    assert chain.save_exact_reads(str(path)) == len(logged)
    e = exact_reads.load(str(path))
    assert list(e.ids) == sorted(IDS) and np.all(np.diff(e.t_s) > 0)
    logged = np.array(logged, dtype=float)
    at = exact_reads.match(logged, e.present)
    assert at is not None and list(at) == list(range(len(logged)))
    assert np.array_equal(np.rint(e.present), logged)  # a read is the exact value rounded
    moved = np.abs(np.diff(e.present, axis=0)).max()
    assert moved > 1 and np.any(np.abs(e.present - logged) > 0.05)  # the servos moved between the ticks
    assert np.all(np.abs(e.link - e.present) <= 4.0 + 1e-9)  # the link trails by at most half the play
    assert np.abs(e.link - e.present).max() == pytest.approx(4.0)
    # a log of another run does not match
    assert exact_reads.match(logged + 7, e.present) is None


def test_an_exact_reads_file_that_is_not_one_is_refused(tmp_path):
    from armscript.robot.emulator import exact_reads

    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(UsageError, match="not an emulator's exact reads"):
        exact_reads.load(str(bad))
    np.savez(tmp_path / "odd.npz", t_s=np.zeros(2), ids=np.arange(5), present=np.zeros((2, 5)), link=np.zeros((3, 5)))
    with pytest.raises(UsageError, match="do not agree"):
        exact_reads.load(str(tmp_path / "odd.npz"))
