"""Joint moves blended into each other (`move to P blend R`, no `straight`): the moves overlap in
time near each corner, so the arm passes by it without stopping, the tool within R of it, every
joint within its limits (the dry run checks every sample), each move on its own line."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from armscript.interpreter.language.checker import check
from armscript.interpreter.language.parser import parse
from armscript.interpreter.planning.dryrun import dry_run, explain

from armscript.robot import load_robot

from conftest import run_on_emulator

CORNERS = [(200, -80, 80), (220, 0, 120), (200, 80, 80)]
LAST = (180, 0, 60)


def chain(blends, corners=CORNERS, last=LAST) -> str:
    lines = ['robot "openmanipulator-x"', "settings { pitch -45 deg }"]
    for p, b in zip(corners, blends):
        lines.append(f"move to ({p[0]}, {p[1]}, {p[2]})" + (f" blend {b:g} mm" if b else ""))
    lines.append(f"move to ({last[0]}, {last[1]}, {last[2]})")
    return "\n".join(lines) + "\n"


def planned(src: str):
    checked = check(parse(src, "t.arm").program)
    assert checked.ok, checked.diagnostics
    return checked, dry_run(checked.program)


def tool(checked, d):
    return checked.program.robot.fk(d.samples.q)[0]


def test_a_blended_chain_passes_each_corner_within_r_without_stopping_and_sooner():
    blends = (20, 20, 10)
    checked, d = planned(chain(blends))
    _, plain = planned(chain((0, 0, 0)))
    assert d.ok and plain.ok, d.diagnostics
    assert d.samples.t_s[-1] < plain.samples.t_s[-1] - 0.2  # 2.1 s instead of 2.4 s
    pts = tool(checked, d)
    v = np.linalg.norm(np.diff(pts, axis=0), axis=1) / np.diff(d.samples.t_s)
    segs = d.plan.segments
    for n, (corner, radius) in enumerate(zip(CORNERS, blends)):
        rows = np.flatnonzero(d.samples.segment == n)
        cut = rows[-1]  # where move n hands over to move n + 1: the middle of their overlap
        assert np.linalg.norm(pts[cut] - corner) <= radius + 1e-6
        assert v[cut - 1] > 20 and v[cut] > 20  # mm/s: it keeps moving through the corner
        assert segs[n].span.line == n + 3 and not segs[n].settle
    assert segs[-1].settle and segs[-1].span.line == 6  # only the end of the chain settles
    assert np.linalg.norm(pts[-1] - LAST) < 0.5
    notes = "\n".join(explain(checked.program))
    assert "blended into the next within 20 mm" in notes and "overlap" in notes


def test_outside_the_overlaps_every_sample_is_the_moves_own():
    checked, d = planned(chain((15, 0, 0)))
    _, plain = planned(chain((0, 0, 0)))
    first = np.flatnonzero(d.samples.segment == 0)
    same = first[: len(first) // 2]  # the first half of move 1, before any overlap
    assert np.allclose(d.samples.q[same], plain.samples.q[same], rtol=0, atol=1e-12)
    # the unblended corners (blend 0) stop: their moves settle
    assert [s.settle for s in d.plan.segments] == [False, True, True, True]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(xs=st.lists(st.integers(150, 240), min_size=3, max_size=3),
       ys=st.lists(st.integers(-90, 90), min_size=3, max_size=3),
       zs=st.lists(st.integers(40, 110), min_size=3, max_size=3),
       blends=st.lists(st.sampled_from([0, 2, 10, 40, 200]), min_size=3, max_size=3))
def test_blending_never_breaks_a_plan_and_never_leaves_r_of_the_path(xs, ys, zs, blends):
    """Whatever the corners and radii: if the moves plan on their own, the blended chain plans
    too (its every sample within the joints' limits: the dry run says so), and every sample is
    on the moves' own path or within its corner's R of that corner."""
    corners = list(zip(xs, ys, zs))
    checked, plain = planned(chain((0, 0, 0), corners))
    if not plain.ok:
        return
    checked, d = planned(chain(blends, corners))
    assert d.ok, [x.message for x in d.diagnostics]
    pts, own = tool(checked, d), tool(checked, plain)
    near_path = np.linalg.norm(pts[:, None, :] - own[None, :, :], axis=2).min(axis=1) <= 0.5
    near_corner = np.zeros(len(pts), dtype=bool)
    for corner, radius in zip(corners, blends):
        near_corner |= np.linalg.norm(pts - np.array(corner, dtype=float), axis=1) <= radius + 1e-6
    assert np.all(near_path | near_corner)


def test_a_blended_chain_runs_on_the_emulated_arm_settling_only_at_its_end():
    report, _, t = run_on_emulator(chain((20, 20, 10)), speed=4)
    assert report.completed, report.stop_reason
    assert [s.line.rsplit(":", 1)[1] for s in report.settles] == ["6"]
    robot = load_robot()  # the reads pass by each corner
    reads = robot.fk(robot.ticks_to_joints(report.read[report.read_row >= 0, :4], check=False))[0]
    for corner, radius in zip(CORNERS, (20, 20, 10)):
        assert np.linalg.norm(reads - np.array(corner, dtype=float), axis=1).min() <= radius + 2.0


def test_a_joint_move_blends_into_home_and_a_dangling_blend_is_a_warning():
    src = 'robot "openmanipulator-x"\nsettings { pitch -45 deg }\nmove to (200, -80, 80) blend 20 mm\nhome\n'
    checked, d = planned(src)
    assert d.ok and not [x for x in d.diagnostics if x.code == "W0014"]
    assert [s.settle for s in d.plan.segments] == [False, True]
    dangling = src.replace("home\n", "grip close\nhome\n")
    _, d = planned(dangling)
    (w,) = [x for x in d.diagnostics if x.code == "W0014"]
    assert w.span.line == 3 and "not a joint move or `home`" in w.label
    assert d.plan.segments[0].settle  # it stops there, as without a blend


def test_home_blends_into_the_next_move_as_any_joint_move_does():
    """`home blend R` leaves the home pose's neighbourhood without stopping there."""
    src = ('robot "openmanipulator-x"\nsettings { pitch -45 deg }\nmove to (200, -80, 80)\nhome blend 30 mm\n'
           "move to (200, 80, 80)\n")
    checked, d = planned(src)
    assert d.ok, d.diagnostics
    segs = d.plan.segments
    assert segs[1].label == "home"
    assert not segs[1].settle and segs[2].settle
    robot = checked.program.robot
    home_mm = robot.fk(np.array([robot.profile.home_rad]))[0][0]
    pts = tool(checked, d)
    v = np.linalg.norm(np.diff(pts, axis=0), axis=1) / np.diff(d.samples.t_s)
    cut = np.flatnonzero(d.samples.segment == 1)[-1]
    assert np.linalg.norm(pts[cut] - home_mm) <= 30 + 1e-6
    assert v[cut - 1] > 20 and v[cut] > 20  # mm/s through the home pose's corner
    _, plain = planned(src.replace(" blend 30 mm", ""))
    assert d.samples.t_s[-1] < plain.samples.t_s[-1]


def test_a_chain_that_cannot_be_blended_plans_each_move_at_its_own_line():
    # the blend's next move goes nowhere, so the chain falls back to one move at a time; the first
    # move's motion (and its time, its explanation, any error of it) went to the second's line
    src = ('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 80) blend 10 mm\n'
           'move to (200, 0, 80)\nmove to (200, 60, 80) blend 10 mm\nmove to (200, 60, 80)\n')
    checked = check(parse(src, "t.arm").program)
    dry = dry_run(checked.program)
    assert dry.ok, dry.diagnostics
    moving = [(checked.program.ops[s.op_index].span.line, s.label) for s in dry.plan.segments if s.duration_s > 0]
    assert moving == [(3, "joint move"), (5, "joint move")]
    times = {line.split(" | ")[0].strip(): line for line in explain(checked.program) if " | " in line}
    assert "[0.00 s]" not in times["3"] and "[0.00 s]" in times["4"]


@pytest.mark.parametrize("first, second, says, help_says", [
    ("move to (250, 0, 120) pitch 0 deg straight blend 10 mm", "move to (200, 100, 120) straight",
     "another pitch (-45°; this one 0°)", "a straight move with the same speed, pitch and elbow"),
    ("move to (250, 0, 120) straight blend 10 mm", "move to (200, 100, 120) straight at 20 mm/s",
     "another speed (20 mm/s; this one 50 mm/s)", "a straight move"),
    ("move to (250, 0, 120) straight blend 10 mm", "move to (200, 100, 120) straight elbow down",
     "the other elbow", "a straight move"),
    ("move to (250, 0, 120) straight blend 10 mm", "move to (200, 100, 120) straight in 3 s",
     "its own time", "a straight move"),
    ("move to (250, 0, 120) straight blend 10 mm", "move to (200, 100, 120) straight pitch auto",
     "`pitch auto`", "a straight move"),
    ("home blend 20 mm", "grip open", "not a joint move or `home`", "a joint move (`move to`, `move by`) or `home`"),
])
def test_a_blend_that_cannot_join_says_what_differs_and_what_would_join(first, second, says, help_says):
    """W0014 names the one thing that keeps the next move off the blended path, with both values,
    and its help names a move of the blended one's own kind."""
    src = f'robot "openmanipulator-x"\nsettings {{ speed 50 mm/s; pitch -45 deg }}\nmove to (200, 0, 100)\n{first}\n{second}\n'
    _, d = planned(src)
    (w,) = [x for x in d.diagnostics if x.code == "W0014"]
    assert w.span.line == 4 and says in w.label, w.label
    assert help_says in w.help


def test_a_straight_blend_with_its_own_time_is_told_so_not_that_it_moves_at_a_joint_speed():
    src = ('robot "openmanipulator-x"\nsettings { pitch -45 deg }\nmove to (200, 0, 100)\n'
           "move to (250, 0, 120) straight in 2 s blend 10 mm\nmove to (200, 100, 120) straight\n")
    _, d = planned(src)
    (w,) = [x for x in d.diagnostics if x.code == "W0014"]
    assert "its own time (`in T`)" in w.label and "joint speed" not in w.label
