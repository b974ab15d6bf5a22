"""`arm jog` and `arm teach` on a pseudo-terminal against an emulated chain, through the SDK: keys
typed, judged from what the servos received (the emulator's trace) and from the program file.
The planner of the steps (``planning.jog``) is tested on its own first."""

import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import Terminal, assert_no_goal_outside_limits
from hypothesis import given, settings
from hypothesis import strategies as st

from armscript.interpreter.cli.teach import ProgramRecorder
from armscript.interpreter.language.checker import check
from armscript.interpreter.language.parser import parse
from armscript.interpreter.planning import jog
from armscript.interpreter.planning.dryrun import dry_run
from armscript.robot import load_robot
from armscript.robot.emulator import ServoChain
from armscript.robot.errors import UsageError

ROBOT = load_robot()
PROF = ROBOT.profile
HOME_Q = np.array(PROF.home_rad)
IDS = PROF.servo_ids


def _tool(q):
    pos, pitch = ROBOT.fk(np.atleast_2d(q))
    return pos[0], float(pitch[0])


def _within_jog_limits(q0, q):
    """Speeds and accelerations of a step (at rest before and after) against the jog's limits."""
    period = PROF.control_period_s
    vel = np.diff(np.vstack([q0, q, q[-1:]]), axis=0) / period
    acc = np.diff(vel, axis=0) / period
    lim = PROF.limits
    return (np.abs(vel).max() <= lim.max_speed_rad_s * jog.JOG_SPEED_SHARE * (1 + 1e-9)
            and np.abs(acc).max() <= lim.max_acceleration_rad_s2 * jog.JOG_SPEED_SHARE * (1 + 1e-9))


# -- the steps ---------------------------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(axis=st.integers(0, 3), amount=st.sampled_from([-20.0, -5.0, -1.0, 0.5, 2.0, 10.0]),
       start=st.tuples(st.floats(-1.0, 1.0), st.floats(-0.9, 0.3), st.floats(-0.3, 1.0), st.floats(-0.8, 0.8)))
def test_a_tool_step_goes_straight_to_its_target_within_the_jog_limits_or_is_refused(axis, amount, start):
    q0 = np.array(start)
    step = jog.plan_jog(ROBOT, q0, 40.0, "tool", axis, amount)
    if not step.ok:
        assert step.refused and len(step.q) == 0
        return
    p0, pitch0 = _tool(q0)
    want = np.append(p0, pitch0)
    want[axis] += amount
    got = _tool(step.q[-1])
    assert np.allclose(np.append(*got), want, atol=1e-6)
    # straight: every sample on the segment between start and target, pitch between theirs
    pos, pitch = ROBOT.fk(step.q)
    off_axis = np.delete(np.column_stack([pos, pitch]) - np.append(p0, pitch0), axis, axis=1)
    assert np.abs(off_axis).max() < 1e-6
    assert _within_jog_limits(q0, step.q)
    assert jog.check_poses(ROBOT, step.q, step.gripper_mm) is None
    assert np.all(np.diff(pos[:, axis] if axis < 3 else pitch) * np.sign(amount) >= -1e-9)  # never back


def test_refused_steps_say_why_and_how_far_it_can_go():
    far = jog.plan_jog(ROBOT, HOME_Q, 40.0, "tool", 0, 300.0)
    assert not far.ok and "beyond reach" in far.refused and "is the most that way" in far.refused
    most = float(far.refused.split("; ")[-1].split(" mm")[0])
    assert 150 < most < 220
    assert jog.plan_jog(ROBOT, HOME_Q, 40.0, "tool", 0, most).ok  # the most it says it can go, it goes
    # the table: straight down from home at pitch 0 the wrist (or the tool) meets the table first
    down = jog.plan_jog(ROBOT, np.array([0.0, 0.6, 0.3, 0.6]), 40.0, "tool", 2, -50.0)
    assert not down.ok and ("table" in down.refused or "reach" in down.refused)
    # a joint's limit
    limit = jog.plan_jog(ROBOT, np.array([0.0, 1.4, 0.0, 0.0]), 40.0, "joint", 1, 20.0)
    assert not limit.ok and "shoulder would leave its limits" in limit.refused
    # the gripper's stroke
    assert "opens 0 to 62 mm" in jog.plan_jog(ROBOT, HOME_Q, 60.0, "gripper", 0, 5.0).refused


def test_a_step_into_the_scene_is_refused_naming_what_it_would_hit():
    text = ('robot "openmanipulator-x"\ncube size 30 mm\nspot B at (200, 0)\nplace 3 cubes at B\n')
    checked = check(parse(text, "s.arm").program)
    assert checked.ok, checked.diagnostics
    scene = jog.scene_of(checked.program)
    # the tool above the stack (90 mm high), going down into it
    q = ROBOT.ik([[200.0, 0.0, 150.0]], pitch_deg=-70.0, elbow="up").joints[0]
    assert np.all(np.isfinite(q))
    assert jog.plan_jog(ROBOT, q, 40.0, "tool", 2, -20.0, scene).ok
    hit = jog.plan_jog(ROBOT, q, 40.0, "tool", 2, -60.0, scene)
    assert not hit.ok and "the stack at B" in hit.refused
    assert jog.plan_jog(ROBOT, q, 40.0, "tool", 2, -60.0).ok  # no scene given: only the arm and the table


def test_a_joint_step_turns_that_joint_alone():
    step = jog.plan_jog(ROBOT, HOME_Q, 40.0, "joint", 0, 10.0)
    assert step.ok and np.allclose(step.q[-1], HOME_Q + [math.radians(10), 0, 0, 0])
    assert np.allclose(step.q[:, 1:], HOME_Q[1:]) and _within_jog_limits(HOME_Q, step.q)


# -- the program file --------------------------------------------------------------------------------
def test_the_recorder_inserts_at_the_cursor_with_the_blocks_indent_and_keeps_a_backup(tmp_path):
    prog = tmp_path / "p.arm"
    original = 'robot "openmanipulator-x"\r\ntask visit() {\r\n    home\r\n}\r\nvisit()\r\n'
    prog.write_bytes(original.encode())
    rec = ProgramRecorder(str(prog), at_line=3)
    assert rec.insert("move to (200, 0, 100)").endswith("p.arm:3: move to (200, 0, 100)")
    rec.insert("move to (210, 0, 100)")
    assert prog.read_bytes().decode() == ('robot "openmanipulator-x"\r\ntask visit() {\r\n    move to (200, 0, 100)\r\n'
                                          '    move to (210, 0, 100)\r\n    home\r\n}\r\nvisit()\r\n')
    assert (tmp_path / "p.arm.bak").read_bytes().decode() == original  # the version from before, untouched
    assert rec.undo().startswith("removed") and "210" not in prog.read_text()
    rec.insert("spot Q at (100, 50)")
    assert rec.spot_names() == ["Q"]
    with pytest.raises(UsageError):
        ProgramRecorder(str(prog), at_line=99)
    new = ProgramRecorder(str(tmp_path / "new.arm"))
    assert not (tmp_path / "new.arm").exists()  # nothing recorded, nothing written
    new.insert("move to (200, 0, 100)")
    assert (tmp_path / "new.arm").read_text() == 'robot "openmanipulator-x"\nmove to (200, 0, 100)\n'
    assert not (tmp_path / "new.arm.bak").exists()


def test_spots_are_recorded_under_the_grasp():
    from armscript.interpreter.cli.jog import spot_line

    assert spot_line("A", 200.0, 10.0, 15.4, 30.0) == "spot A at (200, 10)"  # a cube's middle on the table
    assert spot_line("A", 200.0, 10.0, 55.0, 30.0) == "spot A at (200, 10, 40)"  # on a shelf 40 mm up
    assert spot_line("A", 200.0, 10.0, 3.0, None) == "spot A at (200, 10)"  # never below the table


# -- on the terminal ---------------------------------------------------------------------------------
def _chain_at(q_rad, gripper_tick=None):
    ticks = list(ROBOT.joints_to_ticks([q_rad])[0]) + [gripper_tick or PROF.gripper.open_tick]
    chain = ServoChain(IDS, initial_ticks={sid: float(t) for sid, t in zip(IDS, ticks)})
    return chain, chain.start()


def _goal_steps_within_jog_speed(chain):
    """No goal a joint received is further from the one before than the jog's speed allows in a
    period and a half (the runtime's stall-safe stepping) plus a tick; the settle's corrections
    are small (at most the runtime's correction bound)."""
    per_rad = PROF.servo.ticks_per_rev / (2 * math.pi)
    bound = PROF.limits.max_speed_rad_s * jog.JOG_SPEED_SHARE * PROF.control_period_s * 1.5 * per_rad + 1
    from armscript.robot.runtime import SETTLE_MAX_CORRECTION_TICKS

    for sid in IDS[:4]:
        values = np.array([v for _, v, _ in chain.goals(sid)], dtype=float)
        assert np.abs(np.diff(values)).max(initial=0) <= max(bound, SETTLE_MAX_CORRECTION_TICKS + 1), sid


def test_jog_keys_move_the_tool_and_joints_as_said_and_refuse_what_would_fail():
    chain, port = _chain_at(HOME_Q)
    term = Terminal("jog", "--port", port)
    try:
        term.expect("step 5\r\n")  # the first pose line
        term.type("w")
        assert "moved x +5 mm" in term.expect("step 5\r\n")
        term.type("rrrr")  # typed at once: the first is done, the rest dropped (no run-on after a key is let go)
        assert term.expect("step 5\r\n").count("moved") == 1
        term.type("j")
        term.expect("joint mode")
        term.type("w")
        assert "moved base +5°" in term.expect("step 5\r\n")
        term.type("j]]]")  # tool mode, step 50
        term.expect("step 50 mm")
        for _ in range(6):  # out along x until the reach ends it
            term.type("w")
            said = term.expect("\r\n")
            if said.startswith("refused"):
                break
            term.expect("step 50\r\n")
        assert said.startswith("refused x +50 mm") and "beyond reach" in said and "is the most that way" in said
        refused_at = len(chain.goals(IDS[0]))
        term.type("m")
        line = term.expect("\r\n").strip()
        assert line.startswith("recorded: move to (")
        term.type("q")
        assert term.wait() == 0
    finally:
        chain.stop()
    assert "the arm holds its pose" in term.seen
    assert len(chain.goals(IDS[0])) == refused_at  # a refused step sends nothing
    # where the arm went (the pose read after each step): home, x +5, z +5, base +5 degrees, x +50 mm
    p0, pitch0 = _tool(HOME_Q)
    expect = p0 + [5.0, 0.0, 5.0]
    r, a = math.hypot(*expect[:2]), math.radians(5)
    expect = np.array([r * math.cos(a), r * math.sin(a), expect[2]])
    poses = [np.array([float(v) for v in ln.split("(")[1].split(")")[0].split(",")])
             for ln in term.seen.splitlines() if ln.startswith("pose (")]
    assert np.linalg.norm(poses[3] - expect) < 1.0  # within the settle's tolerance and a tick
    assert np.linalg.norm(poses[4] - expect - [50.0, 0, 0]) < 1.0
    assert_no_goal_outside_limits(chain, ROBOT)
    _goal_steps_within_jog_speed(chain)
    # the recorded line, as a program, ends at the last pose shown
    checked = check(parse(f'robot "openmanipulator-x"\n{line.removeprefix("recorded: ")}\n', "j.arm").program)
    dry = dry_run(checked.program)
    assert dry.ok and np.linalg.norm(_tool(dry.samples.q[-1])[0] - poses[-1]) < 0.2


def test_teach_goes_limp_records_the_pose_moved_by_hand_and_writes_the_program(tmp_path):
    prog = tmp_path / "taught.arm"
    before = 'robot "openmanipulator-x"\ncube size 30 mm\nspot B at (200, 50)\nplace cube at B\n\nhome\n'
    prog.write_text(before)
    chain, port = _chain_at(HOME_Q)
    term = Terminal("teach", str(prog), "--at", "6", "--port", port)
    try:
        term.expect("step 5\r\n")
        limp = [chain.servo(sid).torque_on for sid in IDS]
        assert limp == [False, False, False, False, True]  # the joints limp, the gripper holds
        # a hand moves the arm (the emulator refuses while torque is on: here it is off)
        target_ticks = ROBOT.joints_to_ticks([np.radians([20.0, 10.0, -20.0, 60.0])])[0]
        target_q = ROBOT.ticks_to_joints(target_ticks[None, :])[0]
        for sid, tick in zip(IDS, target_ticks):
            assert chain.move_by_hand(sid, float(tick))
        term.expect("limp, tool mode")  # the pose is shown as it changes
        term.type("m")
        term.expect("taught.arm:6: move to")
        term.type("p")
        term.expect("spot name [P1]: ")
        term.type("A\r")
        term.expect("taught.arm:4: spot A at")  # with the scene: a spot comes before the first command
        term.type("p")
        term.expect("spot name")
        term.type("B\r")
        assert "already has a spot B" in term.expect("\r\n") + term.expect("\r\n")
        term.type("mu")
        term.expect("removed")
        term.type("q")
        assert term.wait() == 0
    finally:
        chain.stop()
    assert (tmp_path / "taught.arm.bak").read_text() == before
    lines = prog.read_text().splitlines()
    b = before.splitlines()
    assert lines[:3] + lines[4:6] == b[:5] and lines[-1] == "home" and len(lines) == 8
    spot, move = lines[3], lines[6]
    tool, pitch = _tool(target_q)
    assert move.startswith("move to (") and "elbow up" in move and f"pitch {round(pitch):g} deg" in move
    assert spot.startswith("spot A at (")
    x, y, z = (float(v) for v in spot.split("(")[1].rstrip(")").split(","))
    assert np.allclose([x, y, z], tool - [0, 0, 15.0], atol=0.11)  # half the program's 30 mm cube below the tool
    # the program checks, and its move ends where the hand put the arm
    checked = check(parse(prog.read_text(), str(prog)).program)
    assert checked.ok, checked.diagnostics
    dry = dry_run(checked.program)
    assert dry.ok, dry.diagnostics
    move_op = next(k for k, op in enumerate(checked.program.ops) if op.span.line == 7)
    moved = [k for k, seg in enumerate(dry.plan.segments) if seg.op_index == move_op]
    rows = np.flatnonzero(dry.samples.segment == moved[-1])
    assert np.allclose(dry.samples.q[rows[-1]], target_q, atol=math.radians(0.3))


def test_jog_and_teach_need_a_terminal():
    for args in (["jog"], ["teach", "/tmp/never-written.arm"]):
        proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", *args], stdin=subprocess.DEVNULL,
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2 and "terminal" in proc.stderr and "Traceback" not in proc.stderr


def test_a_second_session_on_an_arm_that_holds_does_not_drop_its_torque():
    """Setting up the bus writes the EEPROM modes only when they differ, so an arm already set up
    and holding (after `arm run`, or a first jog) keeps its torque: it never sags to the table."""
    from armscript.robot.bus import DynamixelBus

    chain, port = _chain_at(HOME_Q)
    try:
        for session in range(2):
            with DynamixelBus(port, PROF, reply_margin_ms=500.0) as bus:
                bus.ping_all()
                bus.setup(PROF.control_period_s)
                if session == 0:
                    bus.torque(True)
        # WRITE instructions to Torque Enable (address 64) with 0: the parameters 40 00 00
        offs = [e for e in chain.trace if e.kind == "rx" and e.instruction == "WRITE" and e.detail == "400000"]
        assert len(offs) == len(IDS)  # the first set-up only
        assert all(chain.servo(sid).torque_on for sid in IDS)
    finally:
        chain.stop()


def test_ctrl_c_during_a_step_stops_it_there_and_the_arm_holds():
    import signal
    import time

    chain, port = _chain_at(HOME_Q)
    term = Terminal("jog", "--port", port, "--step", "50")
    try:
        term.expect("step 50\r\n")
        before = len(chain.goals(IDS[1]))
        term.type("f")  # 50 mm down: about two seconds at jog speed
        deadline = time.monotonic() + 60
        while len(chain.goals(IDS[1])) < before + 20 and time.monotonic() < deadline:
            time.sleep(0.02)
        term.proc.send_signal(signal.SIGINT)
        assert term.wait() == 0
    finally:
        chain.stop()
    assert "the arm holds its pose" in term.seen and "moved z -50 mm" not in term.seen
    goals = np.array([[v for _, v, _ in chain.goals(sid)] for sid in IDS[:4]]).T
    step = jog.plan_jog(ROBOT, ROBOT.ticks_to_joints(goals[:1])[0], 62.0, "tool", 2, -50.0)
    full = len(step.q)
    sent = len(goals) - before
    assert 20 <= sent < full  # stopped part of the way
    assert torque_all_on(chain)


def torque_all_on(chain):
    return all(chain.servo(sid).torque_on for sid in IDS)


def test_with_the_play_in_the_profile_a_jog_leads_the_motors_so_the_links_are_where_it_says(tmp_path):
    from test_backlash import EMULATED_PLAY_DEG, profile_with_play

    profile = profile_with_play(tmp_path, EMULATED_PLAY_DEG)  # the emulated servos' own play
    chain, port = _chain_at(HOME_Q)
    term = Terminal("jog", "--port", port, "--robot", profile)
    shown, links = [], []
    try:
        term.expect("step 5\r\n")
        term.type("j")
        term.expect("joint mode")
        for key in "wws":  # the base +5°, +5°, then back -5°: its motor turns back across the play
            term.type(key)
            said = term.expect("step 5\r\n")
            assert "moved base" in said, said
            shown.append(float(said.split("joints ")[1].split()[0]))
            links.append(chain.servo(IDS[0]).exact_position()[1])
        term.type("q")
        assert term.wait() == 0
    finally:
        chain.stop()
    per_deg = PROF.servo.ticks_per_rev / 360
    link_deg = [(t - ROBOT.joints_to_ticks([HOME_Q])[0][0]) / per_deg + np.degrees(HOME_Q[0]) for t in links]
    # the pose shown is the links', and the links are there: within a tick and a half, where
    # motors without the lead would leave them half the play (4 ticks, 0.35°) short, each way
    assert np.allclose(shown, [5.0, 10.0, 5.0], atol=0.1), shown
    assert np.allclose(link_deg, shown, atol=1.5 / per_deg), (link_deg, shown)
    assert_no_goal_outside_limits(chain, ROBOT)
