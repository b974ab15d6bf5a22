"""Tick-aware rounding (robot/rounding.py): compiled lines and arcs within 0.30 mm of their path,
judged by a forward kinematics of its own written here from the profile (a chain of homogeneous
transforms, not the planner's closed form); no joint ever steps against its own motion; every tick
within one of the exact value and inside the limits."""

import glob
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from armscript.interpreter.language.checker import check
from armscript.interpreter.language.parser import parse
from armscript.interpreter.planning import timeline as tl
from armscript.interpreter.planning.dryrun import dry_run
from armscript.robot import kinematics as kin
from armscript.robot import load_robot, rounding, servo_map

ROBOT = load_robot()
PROFILE = ROBOT.profile
BOUND_MM = 0.30
ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(glob.glob(str(ROOT / "programs" / "*.arm")))
PROGRAMS = SHIPPED + sorted(glob.glob(str(ROOT / "tests" / "programs" / "valid" / "*.arm")))


def chain_fk(profile, ticks) -> np.ndarray:
    """Tool points (N, 3) mm of servo ticks (N, 4): the profile's joints as a chain of 4 x 4
    transforms (translate to the joint's origin, turn about its axis), then the tool's offset."""
    s = profile.servo
    q = (np.asarray(ticks, dtype=float) - s.zero_tick) / np.asarray(s.direction) * 2 * math.pi / s.ticks_per_rev
    q -= np.asarray(s.offset_rad)
    n = len(q)
    m = np.repeat(np.eye(4)[None], n, axis=0)
    for j, joint in enumerate(profile.joints):
        move = np.eye(4)
        move[:3, 3] = joint.origin_mm
        c, sn = np.cos(q[:, j]), np.sin(q[:, j])
        turn = np.repeat(np.eye(4)[None], n, axis=0)
        if joint.axis == "z":
            turn[:, 0, 0], turn[:, 0, 1], turn[:, 1, 0], turn[:, 1, 1] = c, -sn, sn, c
        else:  # about +y
            turn[:, 0, 0], turn[:, 0, 2], turn[:, 2, 0], turn[:, 2, 2] = c, sn, -sn, c
        m = m @ move @ turn
    tool = np.append(np.asarray(profile.tool_mm, dtype=float), 1.0)
    return (m @ tool)[:, :3]


def test_the_reference_kinematics_agrees_with_the_robots():
    ticks = np.random.default_rng(0).integers(1200, 2900, size=(200, 4))
    assert np.allclose(chain_fk(PROFILE, ticks), ROBOT.fk(ticks=ticks)[0], atol=1e-9)


@pytest.mark.parametrize("path", PROGRAMS)
def test_every_compiled_line_and_arc_sample_is_within_the_bound(path):
    checked = check(parse(open(path, encoding="utf-8").read(), path).program)
    dry = dry_run(checked.program)
    assert dry.ok, dry.diagnostics
    t = tl.compile_timeline(checked.program, dry)
    s = dry.samples
    kinds = np.array([seg.label.split()[0] for seg in dry.plan.segments] + [""])
    strokes = np.isin(kinds[s.segment], ["line", "arc"]) & np.all(np.isfinite(s.target_mm), axis=1)
    if not strokes.any():
        pytest.skip(f"{path} draws no line or arc")
    err = np.linalg.norm(chain_fk(PROFILE, t.ticks[strokes, :4]) - s.target_mm[strokes], axis=1)
    assert err.max() <= BOUND_MM, f"{path}: {err.max():.3f} mm at sample {np.flatnonzero(strokes)[err.argmax()]}"
    # and better than rounding each joint to its nearest tick
    nearest = servo_map.joints_to_ticks(PROFILE, s.q[strokes])
    worst_nearest = np.linalg.norm(chain_fk(PROFILE, nearest) - s.target_mm[strokes], axis=1).max()
    assert err.max() <= worst_nearest + 1e-9


def _exact_ticks(q):
    gain, zero = servo_map.tick_gain_and_zero(PROFILE)
    return np.asarray(q) * gain + zero


def _assert_rule(exact, ticks):
    """Within one tick of the exact values, and never a step against the exact motion."""
    assert np.all(np.abs(ticks - exact) < 1.0 + 1e-9)
    de, dt = np.diff(exact, axis=0), np.diff(ticks, axis=0)
    still = np.abs(de) < 1e-9
    assert not np.any((de > 1e-9) & (dt < 0)), "a joint stepped back while rising"
    assert not np.any((de < -1e-9) & (dt > 0)), "a joint stepped back while falling"
    assert not np.any(still & (dt != 0)), "a still joint moved"


@settings(max_examples=40, deadline=None)
@given(start=st.tuples(st.floats(-1.0, 1.0), st.floats(-0.8, 0.4), st.floats(-0.2, 0.9), st.floats(-0.6, 0.6)),
       turn=st.tuples(*[st.floats(-0.02, 0.02)] * 4), wobble=st.floats(0.0, 0.004), n=st.integers(2, 400),
       pause=st.integers(0, 50))
# found under load: a still joint on a whole tick whose IK digits crossed it stepped a tick
@example(start=(0.0, 0.0, 0.125, 0.0), turn=(0.0, 0.0, 0.0, 0.0), wobble=4.647901820812462e-14, n=3, pause=0)
def test_slow_paths_round_without_chatter(start, turn, wobble, n, pause):
    """Slow moves (a few ticks over hundreds of samples, with a turn and a pause) are where the
    best combination would flip a joint back and forth: it never does."""
    tau = np.linspace(0.0, 1.0, n)[:, None]
    q = np.array(start) + np.array(turn) * tau + wobble * np.sin(7 * tau)
    q = np.vstack([q[: n // 2]] + [q[n // 2: n // 2 + 1]] * pause + [q[n // 2:]])  # a hold in the middle
    q[:, 2] = q[0, 2]  # one joint still throughout
    target, pitch = ROBOT.fk(q)
    ticks = rounding.path_ticks(ROBOT, q, target, np.radians(pitch))
    _assert_rule(_exact_ticks(q), ticks)
    lo, hi = ROBOT.joint_tick_limits
    assert np.all((ticks >= lo) & (ticks <= hi))
    # joint-space rows (no target) are the nearest ticks
    assert np.array_equal(rounding.path_ticks(ROBOT, q), servo_map.joints_to_ticks(PROFILE, q))


def test_the_shipped_programs_compile_without_chatter():
    for path in SHIPPED:
        checked = check(parse(open(path, encoding="utf-8").read(), path).program)
        dry = dry_run(checked.program)
        t = tl.compile_timeline(checked.program, dry)
        _assert_rule(_exact_ticks(dry.samples.q), t.ticks[:, :4])


def test_the_closed_form_jacobian_matches_finite_differences():
    q = np.random.default_rng(1).uniform([-2, -1.5, -1.2, -1.5], [2, 1.2, 1.2, 1.5], size=(100, 4))
    pos, pitch, jac, dpitch = kin.tool_jacobian(ROBOT.geometry, q)
    h = 1e-6
    for j in range(4):
        dq = np.zeros(4)
        dq[j] = h
        p1, a1 = kin.forward(ROBOT.geometry, q + dq)
        p0, a0 = kin.forward(ROBOT.geometry, q - dq)
        assert np.allclose((p1 - p0) / (2 * h), jac[:, j], atol=1e-4)
        assert np.allclose((a1 - a0) / (2 * h), dpitch[j], atol=1e-6)
    assert np.allclose(pos, kin.forward(ROBOT.geometry, q)[0]) and np.allclose(pitch, kin.forward(ROBOT.geometry, q)[1])


def _brute_chain(cost, motion, link):
    """The least total cost of bits keeping the rule, by trying every sequence (small chains)."""
    import itertools

    best = math.inf
    for bits in itertools.product((0, 1), repeat=len(cost)):
        if all(not link[k] or (motion[k] > 0 and bits[k] >= bits[k - 1]) or (motion[k] < 0 and bits[k] <= bits[k - 1])
               or (motion[k] == 0 and bits[k] == bits[k - 1]) for k in range(1, len(cost))):
            best = min(best, sum(cost[k, b] for k, b in enumerate(bits)))
    return best


@settings(max_examples=300, deadline=None)
@given(n=st.integers(1, 9), seed=st.integers(0, 2**31 - 1))
def test_the_chain_solvers_are_exact(n, seed):
    """Both ways of solving one joint's floor/ceiling sequence (switch points, and the min-plus scan
    for runs that turn) keep the rule and reach the least cost that any sequence keeping it has."""
    rng = np.random.default_rng(seed)
    cost = rng.random((n, 2))
    motion = rng.choice([-1, 0, 1], size=n)
    link = rng.random(n) < 0.8
    link[0] = False
    best = _brute_chain(cost, motion, link)
    for bits in (rounding._chain_best(cost, motion, link, np.zeros(n, dtype=np.int64)),
                 rounding._scan_best(cost, motion, link)):
        if bits is None:  # a tie the scan declines to read off
            continue
        total = cost[np.arange(n), bits].sum()
        assert abs(total - best) < 1e-9
        for k in range(1, n):
            if link[k]:
                step = bits[k] - bits[k - 1]
                assert (motion[k] > 0 and step >= 0) or (motion[k] < 0 and step <= 0) or (motion[k] == 0 and step == 0)


def _dp_chain(cost, motion, link):
    """The least total cost keeping the rule, by dynamic programming sample after sample (a
    reference for long chains: written as a loop, plainly)."""
    best = [cost[0, 0], cost[0, 1]]
    total = 0.0
    for k in range(1, len(cost)):
        if not link[k]:
            total += min(best)
            best = [cost[k, 0], cost[k, 1]]
            continue
        b0, b1 = best
        if motion[k] > 0:
            best = [b0 + cost[k, 0], min(b0, b1) + cost[k, 1]]
        elif motion[k] < 0:
            best = [min(b0, b1) + cost[k, 0], b1 + cost[k, 1]]
        else:
            best = [b0 + cost[k, 0], b1 + cost[k, 1]]
    return total + min(best)


@settings(max_examples=150, deadline=None)
@given(n=st.integers(10, 600), turns=st.floats(0.0, 0.5), seed=st.integers(0, 2**31 - 1))
def test_the_scan_is_exact_on_long_runs_that_turn_often(n, turns, seed):
    """Long runs whose joint turns within the tick many times (a wobble on a slow move) are cut
    into many pieces: the scan still reaches the least cost, keeping the rule."""
    rng = np.random.default_rng(seed)
    cost = rng.random((n, 2)) ** 4
    motion = np.ones(n, dtype=np.int64)
    flips = rng.random(n) < turns
    motion = motion * np.where(np.cumsum(flips) % 2 == 0, 1, -1)
    motion[rng.random(n) < 0.1] = 0
    link = rng.random(n) < 0.97
    link[0] = False
    bits = rounding._scan_best(cost, motion, link)
    if bits is None:  # a tie the scan declines to read off
        return
    assert abs(cost[np.arange(n), bits].sum() - _dp_chain(cost, motion, link)) < 1e-9
    step = np.diff(bits)
    m = motion[1:]
    bound = link[1:]
    assert not np.any(bound & (((m > 0) & (step < 0)) | ((m < 0) & (step > 0)) | ((m == 0) & (step != 0))))
