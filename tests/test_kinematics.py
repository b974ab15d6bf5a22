"""Kinematics: the zero pose, round trips (hypothesis), reasons and reachable pitch intervals."""

import dataclasses
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from armscript.robot import IKStatus, load_robot
from armscript.robot import kinematics as kin
from armscript.robot.errors import UsageError

ROBOT = load_robot()
LIMITS = ROBOT.joint_limits_rad  # joint limits within the servo's tick range
ALPHA0 = math.atan2(128, 24)


def test_zero_pose_is_the_robotis_zero():
    pos, pitch = ROBOT.fk(ticks=[[2048, 2048, 2048, 2048]])
    np.testing.assert_allclose(pos[0], [274.0, 0.0, 204.5], atol=1e-9)
    assert pitch[0] == pytest.approx(0.0)


def test_frames_of_the_zero_pose():
    frames = ROBOT.frames(np.zeros((1, 4)))[0]
    positions = frames[:, :3, 3]
    np.testing.assert_allclose(positions, [[0, 0, 17], [0, 0, 76.5], [24, 0, 204.5], [148, 0, 204.5],
                                           [274, 0, 204.5]], atol=1e-9)
    for f in frames:  # each rotation is orthonormal with det +1
        np.testing.assert_allclose(f[:3, :3] @ f[:3, :3].T, np.eye(3), atol=1e-12)
        assert np.linalg.det(f[:3, :3]) == pytest.approx(1.0)


def test_positive_joint_angles_tilt_down_and_turn_left():
    pos, pitch = ROBOT.fk([[0.0, 0.0, 0.0, 0.3]])
    assert pos[0, 2] < 204.5 and pitch[0] == pytest.approx(-math.degrees(0.3))
    pos, _ = ROBOT.fk([[0.3, 0.0, 0.0, 0.0]])
    assert pos[0, 1] > 0  # +z rotation turns the arm towards +y


def _in_limit_joints(n_draws=None):
    lo, hi = LIMITS[:, 0], LIMITS[:, 1]
    return st.tuples(*[st.floats(float(lo[i]), float(hi[i])) for i in range(4)])


@settings(max_examples=300, deadline=None)
@given(_in_limit_joints())
def test_ik_of_fk_gives_back_the_joints(q):
    q = np.array([q])
    beta = -ALPHA0 - q[0, 2]
    pos, pitch = ROBOT.fk(q)
    # The solver faces the target (base angle atan2(y, x)), so it gives back poses whose tool is in
    # front of the base axis in the arm's plane; straight elbows are on both branches.
    r_in_plane = pos[0, 0] * math.cos(q[0, 0]) + pos[0, 1] * math.sin(q[0, 0])
    if abs(beta) < 1e-3 or r_in_plane < 1e-3:
        return
    res = ROBOT.ik(pos, pitch_deg=pitch, elbow="up" if beta < 0 else "down")
    assert res.reachable[0], res.reason(0)
    np.testing.assert_allclose(res.joints[0], q[0], atol=1e-6)


@settings(max_examples=300, deadline=None)
@given(st.floats(-380, 380), st.floats(-380, 380), st.floats(-150, 450), st.floats(-180, 180),
       st.sampled_from(["up", "down"]))
def test_fk_of_ik_gives_back_the_target(x, y, z, pitch, elbow):
    res = ROBOT.ik([[x, y, z]], pitch_deg=pitch, elbow=elbow)
    if not res.reachable[0]:
        assert res.reason(0)  # every failure says why
        return
    q = res.joints
    assert np.all(q >= LIMITS[:, 0] - 1e-9) and np.all(q <= LIMITS[:, 1] + 1e-9)
    pos, got_pitch = ROBOT.fk(q)
    np.testing.assert_allclose(pos[0], [x, y, z], atol=1e-6)
    assert math.remainder(got_pitch[0] - pitch, 360) == pytest.approx(0, abs=1e-6)


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, (5, 4), elements=st.floats(-1.5, 1.5)))
def test_ticks_and_radians_round_trip_within_half_a_tick(q):
    q = np.clip(q, LIMITS[:, 0], LIMITS[:, 1])
    ticks = ROBOT.joints_to_ticks(q)
    back = ROBOT.ticks_to_joints(ticks)
    assert np.all(np.abs(back - q) <= 0.5 * 2 * math.pi / 4096 + 1e-12)


def test_vectorized_matches_one_at_a_time():
    rng = np.random.default_rng(7)
    targets = rng.uniform([-300, -300, -50], [300, 300, 350], size=(200, 3))
    pitch = rng.uniform(-120, 60, size=200)
    batch = ROBOT.ik(targets, pitch_deg=pitch)
    for i in range(0, 200, 17):
        single = ROBOT.ik(targets[i:i + 1], pitch_deg=pitch[i])
        assert single.status[0] == batch.status[i]
        np.testing.assert_array_equal(single.ticks[0], batch.ticks[i])


def test_pitch_wraps_around():
    a = ROBOT.ik([[200, 0, 50]], pitch_deg=-90)
    b = ROBOT.ik([[200, 0, 50]], pitch_deg=270)
    np.testing.assert_allclose(a.joints, b.joints)


def test_pitch_per_target_wraps_around_by_any_number_of_turns():
    targets = [[200, 0, 50], [180, 60, 120], [150, -40, 20]]
    base = ROBOT.ik(targets, pitch_deg=[-90, -30, -70])
    for turns in (-3, -1, 1, 2, 5):
        turned = ROBOT.ik(targets, pitch_deg=np.array([-90, -30, -70]) + 360 * turns)
        assert turned.reachable.all()
        np.testing.assert_allclose(turned.joints, base.joints, atol=1e-9)


WIDE = kin.ArmGeometry.from_profile(ROBOT.profile, limits_rad=[[-math.pi, math.pi]] * 4)


@settings(max_examples=300, deadline=None)
@given(st.tuples(*[st.floats(-math.pi + 1e-6, math.pi - 1e-6)] * 4))
def test_ik_of_fk_with_limits_of_a_full_turn(q):
    # Every joint may take any angle, so every wrap of the closed form matters (joint 3 beyond
    # pi - alpha0 included, which the stock limits make unreachable).
    q = np.array([q])
    pos, pitch = kin.forward(WIDE, q)
    beta = -ALPHA0 - q[0, 2]
    r_in_plane = pos[0, 0] * math.cos(q[0, 0]) + pos[0, 1] * math.sin(q[0, 0])
    if abs(math.remainder(beta, 2 * math.pi)) < 1e-3 or r_in_plane < 1e-3:
        return
    raw = kin.inverse(WIDE, pos, pitch, elbow_up=math.sin(beta) < 0)
    assert raw.status[0] == IKStatus.OK
    np.testing.assert_allclose(np.remainder(raw.q[0] - q[0] + math.pi, 2 * math.pi) - math.pi, 0, atol=1e-6)
    assert np.all(np.abs(raw.q[0]) <= math.pi)


def test_elbow_text_is_checked_element_by_element():
    ok = ROBOT.ik([[200, 0, 100]] * 3, pitch_deg=-60, elbow=np.array(["up", "down", "up"]))
    assert ok.elbow_up.tolist() == [True, False, True]
    as_bytes = ROBOT.ik([[200, 0, 100]] * 2, pitch_deg=-60, elbow=np.array([b"down", b"up"]))
    assert as_bytes.elbow_up.tolist() == [False, True]
    for bad in (np.array(["up", "dow"]), np.array(["up", "upx"]), np.array(["UP"]), ["up", "left"]):
        with pytest.raises(UsageError, match="elbow must be 'up' or 'down'"):
            ROBOT.ik([[200, 0, 100]] * len(bad), elbow=bad)


def test_pitch_and_elbow_are_one_value_or_one_per_target():
    with pytest.raises(UsageError, match="pitch_deg must be one value or one per target"):
        ROBOT.ik([[200, 0, 100]] * 3, pitch_deg=[[-60], [-50], [-40]])
    with pytest.raises(UsageError, match="elbow must be one value or one per target"):
        ROBOT.ik([[200, 0, 100]] * 3, elbow=["up", "down"])
    assert ROBOT.ik([[200, 0, 100]] * 3, pitch_deg=[-60, -50, -40], elbow="down").pitch_deg.shape == (3,)


def test_ticks_are_the_servo_mapping_of_the_joints():
    rng = np.random.default_rng(11)
    targets = rng.uniform([-300, -300, -50], [300, 300, 350], size=(500, 3))
    res = ROBOT.ik(targets, pitch_deg=rng.uniform(-120, 60, size=500), elbow=rng.random(500) < 0.5)
    ok = res.reachable
    assert 0 < ok.sum() < 500
    np.testing.assert_array_equal(res.ticks[ok], ROBOT.joints_to_ticks(res.joints[ok]))
    assert (res.ticks[~ok] == -1).all() and res.ticks.dtype == np.int64


def test_targets_on_the_base_axis_and_at_x_zero():
    on_axis = ROBOT.ik([[0, 0, 330]], pitch_deg=90)  # straight up
    assert on_axis.reachable[0] and on_axis.joints[0, 0] == 0.0
    side = ROBOT.ik([[0, 200, 60]], pitch_deg=-45)
    assert side.reachable[0]
    assert side.joints[0, 0] == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(ROBOT.fk(side.joints)[0][0], [0, 200, 60], atol=1e-6)


def test_beyond_reach_says_by_how_much():
    # Along the horizontal through the shoulder: full stretch reaches 130.23 + 124 + 126 mm.
    full = math.hypot(24, 128) + 124 + 126
    res = ROBOT.ik([[full + 41, 0, 76.5]], pitch_deg=0)
    assert res.status[0] == IKStatus.BEYOND_REACH
    assert res.excess[0] == pytest.approx(41, abs=1e-6)
    assert res.reason(0) == "41.0 mm beyond reach at pitch 0°"


def test_too_close_and_not_finite():
    res = ROBOT.ik([[0, 0, 76.5 + 126], [np.nan, 0, 0]], pitch_deg=[90, 0])  # wrist on the shoulder
    assert res.status.tolist() == [IKStatus.TOO_CLOSE, IKStatus.NOT_FINITE]
    assert "too close" in res.reason(0) and "not a finite number" in res.reason(1)


def test_absurd_inputs_get_a_reason_and_no_numpy_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow or NaN warning would reach the user's terminal
        res = ROBOT.ik([[1e300, 1e300, 0], [np.inf, 0, 0], [200, 0, 100], [-0.0, 0.0, 76.5 + 126]],
                       pitch_deg=[0, 0, np.nan, 90 + 360 * 1e9], elbow=[True, False, True, False])
        ticks = res.ticks
    assert res.status.tolist() == [IKStatus.BEYOND_REACH, IKStatus.NOT_FINITE, IKStatus.NOT_FINITE,
                                   IKStatus.TOO_CLOSE]
    assert all(res.reason(i) for i in range(4)) and (ticks == -1).all()


def test_joint_limit_names_the_joint_and_degrees():
    # Elbow down folds joint 3 below its lower limit for this near target.
    res = ROBOT.ik([[150, 0, 50]], pitch_deg=-90, elbow="down")
    assert res.status[0] == IKStatus.JOINT_LIMIT
    assert res.limit_joint[0] == 2
    assert res.reason(0).startswith("joint 3 (elbow)") and "past its limit" in res.reason(0)
    assert res.excess[0] > 0


@pytest.mark.parametrize("target", [[200, 0, 100], [250, -80, 30], [120, 120, 200], [330, 0, 40]])
def test_pitch_intervals_are_exact_at_their_ends(target):
    intervals = ROBOT.pitch_intervals([target])[0]
    assert intervals, "these points are reachable at some pitch"
    for lo, hi in intervals:
        inside = np.linspace(lo, hi, 25)
        assert ROBOT.ik([target] * 25, pitch_deg=inside).reachable.all()
        if lo > -180:
            assert not ROBOT.ik([target], pitch_deg=lo - 0.01).reachable[0]
        if hi < 180:
            assert not ROBOT.ik([target], pitch_deg=hi + 0.01).reachable[0]


def test_unreachable_point_has_no_interval():
    assert ROBOT.pitch_intervals([[500, 0, 0]]) == [[]]
    res = ROBOT.ik([[500, 0, 0]])
    assert res.pitch_intervals_deg == [[]]


def test_far_point_unreachable_at_horizontal_but_reachable_pointing_down():
    res = ROBOT.ik([[372, 0, 0]], pitch_deg=0)
    assert not res.reachable[0]
    ((lo, hi),) = res.pitch_intervals_deg[0]
    assert lo < hi < 0  # reachable only pointing down


def test_a_small_solve_asked_again_is_the_same_answer_and_a_copy():
    """A small solve is remembered by its inputs (a planner asks the same path for every help it
    tries, an editor at every check): asked again it gives the same joints, the caller may write
    into what it was given, and another geometry with the same inputs gets its own answer."""
    geo = ROBOT.geometry
    targets = np.array([[200.0, 0.0, 60.0], [220.0, 30.0, 80.0], [600.0, 0.0, 0.0]])
    pitch = np.radians([-60.0, -30.0, 0.0])
    first = kin.inverse(geo, targets, pitch, True, 0.0)
    first.q[:] = 0.0  # the caller's own copy
    again = kin.inverse(geo, targets.copy(), pitch.copy(), True, 0.0)
    kin._SOLVED.clear()
    fresh = kin.inverse(geo, targets, pitch, True, 0.0)
    np.testing.assert_array_equal(again.q, fresh.q)
    np.testing.assert_array_equal(again.status, fresh.status)
    assert again.status[2] == IKStatus.BEYOND_REACH and np.isfinite(again.q[:2]).all()
    longer = dataclasses.replace(geo, forearm_mm=geo.forearm_mm + 30.0)
    other = kin.inverse(longer, targets, pitch, True, 0.0)
    assert not np.allclose(other.q[:2], fresh.q[:2])
    assert kin.inverse(geo, targets, pitch, False, 0.0).q[0, 2] != fresh.q[0, 2]  # the elbow is in the key
