"""The collision distances against an independent implementation: python-fcl (the Flexible
Collision Library MoveIt uses) on random arm poses and random objects; the check's cost."""

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from armscript.robot import collision as col
from armscript.robot import load_robot

fcl = pytest.importorskip("fcl", reason="python-fcl (a test dependency) is not installed")

ROBOT = load_robot()
MODEL = ROBOT.profile.collision


def _rotation_to(z):
    """A rotation taking +z to the unit vector z."""
    v, c = np.cross([0.0, 0.0, 1.0], z), float(z[2])
    s = np.linalg.norm(v)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx * ((1 - c) / s ** 2)


def fcl_capsule(a, b, r):
    length = float(np.linalg.norm(b - a))
    return fcl.CollisionObject(fcl.Capsule(r, length), fcl.Transform(_rotation_to((b - a) / length), (a + b) / 2))


def fcl_distance(x, y) -> float:
    return fcl.distance(x, y, fcl.DistanceRequest(), fcl.DistanceResult())


def random_poses(rng, n):
    lim = ROBOT.profile.joint_limits_rad
    return rng.uniform(lim[:, 0], lim[:, 1], size=(n, 4))


def test_link_to_box_and_cylinder_distances_match_fcl():
    rng = np.random.default_rng(7)
    q = random_poses(rng, 60)
    opening = rng.uniform(*ROBOT.profile.gripper.opening_mm, size=60)
    a, b, radius = col.link_points(list(MODEL.links), ROBOT.frames(q), opening)
    checked = 0
    for k in range(20):
        box = col.Box("b", tuple(rng.uniform([100, -150, 0], [300, 150, 150])), tuple(rng.uniform(5, 40, 3)),
                      float(rng.uniform(-np.pi, np.pi)))
        cyl = col.Cylinder("c", tuple(rng.uniform([100, -150], [300, 150])), float(rng.uniform(5, 70)),
                           (0.0, float(rng.uniform(5, 120))))
        yaw = box.yaw_rad
        rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        f_box = fcl.CollisionObject(fcl.Box(*(2 * np.array(box.half_mm))), fcl.Transform(rz, np.array(box.center_mm)))
        h = cyl.z_mm[1] - cyl.z_mm[0]
        f_cyl = fcl.CollisionObject(fcl.Cylinder(cyl.radius_mm, h),
                                    fcl.Transform(np.array([*cyl.center_xy_mm, cyl.z_mm[0] + h / 2])))
        for shape, ref in ((box, f_box), (cyl, f_cyl)):
            ours, _ = col.capsule_object_distance(a, b, radius, shape)
            for n in range(0, 60, 7):
                for j in range(len(MODEL.links)):
                    want = fcl_distance(fcl_capsule(a[n, j], b[n, j], radius[j]), ref)
                    if want > 0.05:  # fcl reports no depth for overlaps; compare the separations
                        assert ours[n, j] == pytest.approx(want, abs=0.01), (k, n, j)
                        checked += 1
                    else:
                        assert ours[n, j] < 0.06
    assert checked > 200


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-200, 200), min_size=6, max_size=6), st.lists(st.floats(1, 80), min_size=3, max_size=3),
       st.floats(-math.pi, math.pi))
def test_the_box_lower_bound_never_exceeds_the_distance(ends, half, yaw):
    """The closed-form bound the narrow phase filters by is at most the exact segment-box
    distance (golden-section, checked against fcl above), and exact at a segment's ends when it
    is a point: a pair it drops is never one within the margin."""
    a, b = np.array(ends[:3])[None], np.array(ends[3:])[None]
    box = col.Box("b", (10.0, -20.0, 30.0), tuple(half), yaw)
    exact, _ = col.capsule_object_distance(a[:, None], b[:, None], np.zeros(1), box)
    bound = col.segment_box_lower_bound(a, b, box)
    assert bound[0] <= max(exact[0, 0], 0.0) + 1e-6
    point = col.segment_box_lower_bound(a, a, box)[0]
    assert point == pytest.approx(max(col.point_box_distance(a[0], box), 0.0), abs=1e-9)


def test_self_distances_match_fcl():
    rng = np.random.default_rng(11)
    q = random_poses(rng, 200)
    frames = ROBOT.frames(q)
    opening = np.full(200, ROBOT.profile.gripper.opening_mm[1])
    d, pairs = col.self_distances(MODEL, frames, opening)
    a, b, radius = col.link_points(list(MODEL.links), frames, opening)
    checked = 0
    for n in range(200):
        for k, (i, j) in enumerate(pairs):
            want = fcl_distance(fcl_capsule(a[n, i], b[n, i], radius[i]), fcl_capsule(a[n, j], b[n, j], radius[j]))
            if want > 0.05:
                assert d[n, k] == pytest.approx(want, abs=0.01)
                checked += 1
    assert checked > 500


def test_a_point_inside_reports_its_depth():
    box = col.Box("b", (0.0, 0.0, 0.0), (10.0, 20.0, 30.0))
    assert col.point_box_distance(np.array([0.0, 0.0, 0.0]), box) == pytest.approx(-10.0)
    cyl = col.Cylinder("c", (0.0, 0.0), 15.0, (0.0, 40.0))
    assert col.point_cylinder_distance(np.array([5.0, 0.0, 20.0]), cyl) == pytest.approx(-10.0)
    assert col.point_cylinder_distance(np.array([0.0, 0.0, 45.0]), cyl) == pytest.approx(5.0)


def test_the_collision_margin_setting_decides_how_near_is_too_near():
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning.dryrun import dry_run

    def codes(margin_line):
        src = ('robot "openmanipulator-x"\npen holder at (180, -120, 45)\nsettings {\n  pitch -60 deg\n'
               f'{margin_line}}}\nmove to (180, -120, 90)\ngrip close\nmove to (180, -120, 42) straight\n')
        checked = check(parse(src, "m.arm").program)
        assert checked.ok, checked.diagnostics
        return [d.code for d in dry_run(checked.program).diagnostics if d.is_error]

    assert codes("") == ["E0408"]  # the fingers end 3 mm above the holder: within the default 5 mm
    assert codes("  collision margin 2 mm\n") == []
    assert codes("  collision margin 10 mm\n") == ["E0408"]


STACK_IN_THE_WAY = '''robot "openmanipulator-x"
cube size 25 mm
spot A at (250, -80)
spot B at (260, 0)
spot C at (250, 80)
place cube at A
place 5 cubes at B
settings {
  clearance 10 mm
}
move cube A -> C
'''


def _dry(src):
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning.dryrun import dry_run

    checked = check(parse(src, "s.arm").program)
    assert checked.ok, checked.diagnostics
    return checked.program, dry_run(checked.program)


def test_the_planner_takes_a_transfer_around_a_stack_and_explains_why(monkeypatch):
    from armscript.interpreter.planning.dryrun import explain
    from armscript.interpreter.planning.planner import avoid

    # Five cubes at B are taller than the arm can lift the cube over at its grasp pitch: the
    # carry goes round them through a via pose, and --explain says so and why.
    checked, dry = _dry(STACK_IN_THE_WAY)
    assert dry.ok, [d.render() if hasattr(d, "render") else d for d in dry.diagnostics]
    labels = [s.label for s in dry.plan.segments]
    assert "carry (detour)" in labels
    text = "\n".join(explain(checked))
    assert "`carry` raised" in text and "into the stack at B" in text
    # without the detour the same program is refused at its line, naming the part and the stack
    monkeypatch.setattr(avoid, "_via_pose", lambda ctx, q0, q1: None)
    _, direct = _dry(STACK_IN_THE_WAY)
    hits = [d for d in direct.diagnostics if d.code == "E0408"]
    assert hits and hits[0].span.line == 11 and "stack at B" in hits[0].message


def test_the_carried_cube_is_an_obstacle_but_may_touch_what_it_stands_on():
    from armscript.interpreter.planning import collisions

    checked, dry = _dry('robot "openmanipulator-x"\ncube size 25 mm\nspot A at (200, -100)\nspot B at (200, 0)\n'
                        'place 2 cubes at A\nplace cube at B\nstack A onto B\n')
    assert dry.ok  # lifted off the cube below at A and set down on the one at B: intended contacts
    carrying = [s for s in dry.plan.segments if s.carried_mm > 0]
    assert {s.label for s in carrying} >= {"lift", "carry", "place"}
    assert all(s.carried_mm == 0 for s in dry.plan.segments if s.label in ("release", "back out", "retreat"))
    place = next(s for s in carrying if s.label == "place")
    assert place.resting_on == frozenset({("cube", "B", 0)})
    # the same samples with nothing exempt: the carried cube touches the cube it lands on
    for s in dry.plan.segments:
        s.resting_on = frozenset()
    found = collisions.check_collisions(checked, dry.plan, dry.samples)
    assert any("carried cube" in d.message for d in found)


def test_the_paper_is_an_obstacle_except_to_the_pen_while_it_draws():
    from pathlib import Path

    from armscript.interpreter.planning import collisions

    src = (Path(__file__).parent.parent / "programs" / "draw.arm").read_text()
    checked, dry = _dry(src)
    assert dry.ok
    paper = collisions.paper_object(checked)
    assert paper is not None and paper.shape.half_mm[2] * 2 == pytest.approx(checked.scene.paper_z_mm)
    drawn = dry.samples.target_mm[np.isfinite(dry.samples.target_mm[:, 0])]
    on_paper = drawn[np.abs(drawn[:, 2] - checked.scene.paper_z_mm) < 1e-6]
    assert (np.abs(on_paper[:, :2] - paper.shape.center_mm[:2]) <= np.asarray(paper.shape.half_mm[:2])).all()
    # the pen's parts touch it only because the drawing says so: without the exemption they hit it
    for seg in dry.plan.segments:
        seg.touching = seg.touching - {("paper",)}
    hits = [d for d in collisions.check_collisions(checked, dry.plan, dry.samples) if "paper" in d.message]
    assert hits and all("finger" in d.label or "gripper" in d.label for d in hits)


def test_pen_up_between_strokes_the_gripper_keeps_its_margin_and_the_help_names_the_lift_that_does():
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning.dryrun import dry_run

    def program(lift):
        return ('robot "openmanipulator-x"\npen holder at (60, -160, 45)\npaper at z 15 mm\n'
                f'settings {{ pen lift {lift} mm }}\npick pen\ndraw on paper {{\n'
                ' line (170, -20) -> (210, -20)\n line (170, 20) -> (210, 20)\n}\n')  # no return: the drawing alone

    checked = check(parse(program(5), "s.arm").program)
    hits = [d for d in dry_run(checked.program).diagnostics if d.code == "E0408"]
    # the way from stroke to stroke was exempt with the strokes, so a 5 mm lift passed the drawing
    assert hits and hits[0].span.line == 7 and "to the next stroke" in hits[0].notes[0]
    needed = int(re.search(r"`pen lift` \((\d+) mm or more\)", hits[0].help).group(1))
    for lift, ok in ((needed, True), (needed - 1, False)):
        checked = check(parse(program(lift), "s.arm").program)
        assert dry_run(checked.program).ok == ok, lift
    assert check(parse(program(0), "s.arm").program).diagnostics[0].code == "E0207"  # at the setting


def test_a_way_between_strokes_that_sags_below_the_lift_is_told_the_lift_that_clears_it():
    # the joint move from one stroke to the next dips 1 mm under the lift at its middle: the help
    # had no number there (it gave one only where the pen was at the lifted height)
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning.dryrun import dry_run

    src = ('robot "openmanipulator-x"\npen holder at (-40, -140, 45)\npaper at z 0 mm\n'
           'settings {\n  pen pitch -30 deg\n  pen lift 10 mm\n}\npick pen\ndraw on paper {\n'
           '  line (124, 99) -> (146, 97) -> (187, 66)\n  line (140, 86) -> (192, -90) -> (191, -39) -> (189, 82)\n}\n'
           'return pen\n')

    def paper_hits(text):
        diags = dry_run(check(parse(text, "s.arm").program).program).diagnostics
        return [d for d in diags if d.code == "E0408" and "paper" in d.message]

    found = paper_hits(src)
    assert found and "to the next stroke" in found[0].notes[0] and "50% of the way" in found[0].notes[0]
    lift = int(re.search(r"`pen lift` \((\d+) mm or more\)", found[0].help).group(1))
    assert paper_hits(src.replace("pen lift 10 mm", f"pen lift {lift} mm")) == []


def test_the_pen_lift_the_help_names_clears_the_whole_drawing_not_only_its_closest_sample():
    # two stars and their rings at an 8 mm lift: the closest sample wants 9 mm, but at 9 mm another
    # stroke's way, a tick lower, is nearest and still 0.01 mm inside the margin; the help plans it
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning.dryrun import dry_run

    def program(lift):
        return ('robot "openmanipulator-x"\npen holder at (60, -160, 45)\npaper at z 15 mm\n'
                f'settings {{ speed 40 mm/s; pen lift {lift} mm }}\n'
                'task star(c, r) {\n  line c + (r, 0) -> c + (-0.81 * r, 0.59 * r) -> c + (0.31 * r, -0.95 * r) '
                '-> c + (0.31 * r, 0.95 * r) -> c + (-0.81 * r, -0.59 * r) -> close\n}\n'
                'task ring(c, r) {\n  arc center c radius r from 0 deg to 360 deg\n}\n'
                'pick pen\ndraw on paper {\n  star((200, -50), 25 mm)\n  ring((200, -50), 30 mm)\n'
                '  star((200, 50), 20 mm)\n  repeat 3 { ring((200, 50), 10 mm) }\n}\nreturn pen\n')

    def errors(lift):
        return [d for d in dry_run(check(parse(program(lift), "s.arm").program).program).diagnostics if d.is_error]

    found = errors(8)
    helps = [int(re.search(r"`pen lift` \((\d+) mm or more\)", d.help).group(1)) for d in found]
    assert len(helps) == len(found) >= 1
    needed = max(helps)
    assert errors(needed) == []
    assert errors(needed - 1), "the help asks for more lift than the drawing needs"


def test_what_the_gripper_means_to_touch_is_exempt_only_from_where_it_reaches_for_it():
    # the way to the pen holder, to the knob and from stroke to stroke is checked against them like
    # the way anywhere else; only the reach into them (and the strokes) may touch
    from pathlib import Path

    root = Path(__file__).parent.parent / "programs"
    segments = [s for name in ("draw.arm", "sushi.arm") for s in _dry((root / name).read_text())[1].plan.segments]
    touching = {}
    for s in segments:
        touching.setdefault(s.label, set()).update(s.touching)
    for approach in ("above the pen", "above the holder", "above the knob", "to the next stroke"):
        assert touching[approach] == set(), approach
    assert ("holder",) in touching["down to the pen"] and ("holder",) in touching["pen into the holder"]
    assert ("knob",) in touching["down to the knob"] and ("knob",) in touching["drag the knob"]
    assert ("paper",) in touching["pen down"] and ("paper",) in touching["line"]
    # a cube move: the way to the cube is checked against it, from the approach on it is held
    plan = _dry((root / "cubes.arm").read_text())[1].plan
    firsts = {}
    for seg in plan.segments:
        firsts.setdefault(seg.op_index, []).append(seg)
    cube_moves = [segs for segs in firsts.values() if any(s.label == "reach in" for s in segs)]
    assert cube_moves
    for segs in cube_moves:
        first_above = next(s for s in segs if s.label.startswith("above "))
        assert first_above.touching == frozenset(), first_above.label
        assert all(any(k[0] == "cube" for k in s.touching) for s in segs if s.label in ("reach in", "lift", "carry"))


from hypothesis import example, given, settings as hsettings, strategies as hst  # noqa: E402

_coord = hst.floats(-100, 100, allow_nan=False)
_point = hst.tuples(_coord, _coord, _coord)


@hsettings(max_examples=200, deadline=None)
@given(_point, _point, _point, _point, hst.sampled_from(["free", "parallel", "point", "both points"]))
# found by CI: a segment 1.2e-7 mm long, one end on the other segment, was taken for its first point
@example((0.0, 0.0, 1.192092896e-07), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "free")
@example((0.0, 0.0, 0.0), (1e-9, 0.0, 0.0), (5.0, 1.0, 0.0), (5.0, -1.0, 0.0), "free")
# found by CI: two segments meeting at an end, 1e-6 rad from parallel, came out 1e-6 mm apart
@example((1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (62.0, 6.103515625e-05, 0.0), "free")
def test_segment_distance_in_closed_form_matches_dense_sampling(p1, q1, p2, q2, kind):
    p1, q1, p2, q2 = map(np.array, (p1, q1, p2, q2))
    if kind == "parallel":
        q2 = p2 + (q1 - p1) * 0.7
    elif kind == "point":
        q1 = p1.copy()
    elif kind == "both points":
        q1, q2 = p1.copy(), p2.copy()
    d = float(col.segment_segment_distance(p1, q1, p2, q2))
    t = np.linspace(0.0, 1.0, 801)
    a = p1 + np.outer(t, q1 - p1)
    b = p2 + np.outer(t, q2 - p2)
    dense = float(np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)))
    length = max(np.linalg.norm(q1 - p1), np.linalg.norm(q2 - p2))
    assert d <= dense + 1e-9  # never more than a sampled pair of points: it is the minimum
    assert dense - d <= length / 800 + 1e-9  # and the sampling gets as near as its spacing allows


@pytest.mark.parametrize("program", ["cubes.arm", "draw.arm", "sushi.arm", "invalid:E0408_tool_into_a_stack.arm",
                                     "invalid:E0408_carried_cube_beside_a_stack.arm"])
def test_the_decimated_sweep_finds_exactly_what_checking_every_sample_finds(program):
    from pathlib import Path

    from armscript.interpreter.planning import collisions

    root = Path(__file__).parent
    path = root / "programs" / "invalid" / program.split(":")[1] if program.startswith("invalid:") \
        else root.parent / "programs" / program
    checked, dry = _dry(path.read_text())
    s = dry.samples
    rows = np.flatnonzero(np.all(np.isfinite(s.q), axis=1) & (s.segment >= 0))
    objects = collisions.program_objects(checked, dry.plan)
    for extra in (0.0, 20.0):  # the real margin, and one wide enough to find much near
        margin = MODEL.margin_for(checked.scene.collision_margin_mm) + extra
        args = (checked.robot, objects, dry.plan.segments, s.segment[rows], s.q[rows], s.gripper_mm[rows], margin)
        every, swept = np.zeros(rows.size, dtype=bool), np.zeros(rows.size, dtype=bool)
        full = collisions.find_hits(*args, every)
        fast = collisions.sweep_hits(*args, swept)
        assert np.array_equal(every, swept)
        assert full.keys() == fast.keys() and (extra == 0 or full)
        for key in full:
            assert fast[key].distance_mm == pytest.approx(full[key].distance_mm, abs=1e-9)


def test_fingers_setting_a_cube_down_come_near_what_it_stands_on_but_not_into_it():
    # a 12 mm cube held at its middle has the fingers' tips 2 mm above the cube it is set on: nearer
    # than the 5 mm margin, which the check allows there, and only there, and never into it
    from armscript.interpreter.planning import collisions

    src = ('robot "openmanipulator-x"\ncube size 12 mm\nspot A at (150, -100)\nspot B at (200, 60)\n'
           'place 2 cubes at A\nplace cube at B\nstack A onto B\n')
    checked, dry = _dry(src)
    assert dry.ok
    segs = dry.plan.segments
    place = next(i for i, s in enumerate(segs) if s.label == "place" and s.resting_on)
    worlds = [segs[place]]
    row = np.flatnonzero(dry.samples.segment == place)[-1]  # the cube set down
    q, grip = dry.samples.q[row:row + 1], dry.samples.gripper_mm[row:row + 1]
    below = next(o for o in collisions.program_objects(checked, dry.plan) if o.key in segs[place].resting_on)
    tool = ROBOT.fk(q)[0][0]

    def hits(raise_mm, resting):
        box = below.shape
        moved = col.Box(box.name, tuple(np.add(box.center_mm, (0.0, 0.0, raise_mm))), box.half_mm, box.yaw_rad)
        world = type(worlds[0])(**{**worlds[0].__dict__, "resting_on": resting, "carried_mm": 0.0})
        obj = collisions.SceneObject(below.key, moved, below.words)
        return collisions.find_hits(ROBOT, [obj], [world], np.zeros(1, dtype=int), q, grip, 5.0)

    top = below.shape.center_mm[2] + below.shape.half_mm[2]
    tip = tool[2] - MODEL.finger_tip_mm
    assert tip - top == pytest.approx(2.0, abs=0.05)
    assert hits(0.0, segs[place].resting_on) == {}  # 2 mm above it: near, allowed
    assert hits(0.0, frozenset())  # the same anywhere else: within the margin
    into = hits(3.0, segs[place].resting_on)  # raised 3 mm, the tips would be 1 mm into it
    assert into and next(iter(into.values())).distance_mm == pytest.approx(-1.0, abs=0.05)


def test_a_collision_help_names_what_the_command_lets_the_program_change(monkeypatch):
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning.dryrun import dry_run

    def hit(z):
        src = ('robot "openmanipulator-x"\nplate center (214, -54, 29) radius 77 knob height 34\n'
               f'move to (173, -104, {z:g})\n')
        found = [d for d in dry_run(check(parse(src, "p.arm").program).program).diagnostics if d.is_error]
        return found[0] if found else None

    # a move's own target over the plate: `clearance` has nothing to do with it; the target does
    d = hit(33)
    assert d.code == "E0408" and "touches the plate" in d.label  # 0.02 mm in is not "0.0 mm into"
    assert "clearance" not in d.help and "its target is too near the plate" in d.help
    further = float(re.search(r"target ([\d.]+) mm or more further", d.help).group(1))
    assert hit(33 + further) is None and hit(33 + further - 0.5) is not None
    # a cube move chooses its own elbow: its help does not offer one (with no detour round the stack)
    from armscript.interpreter.planning.planner import avoid

    monkeypatch.setattr(avoid, "_via_pose", lambda ctx, q0, q1: None)
    _, dry = _dry(STACK_IN_THE_WAY)
    helps = [d.help for d in dry.diagnostics if d.code == "E0408"]
    assert helps and all("`clearance`" in h and "elbow" not in h for h in helps)


@pytest.mark.parametrize("obj, decl", [("plate", "plate center (230, 45, 30) radius 40 knob height 20"),
                                       ("pen holder", "pen holder at (215, 25, 45)")])
def test_paper_under_the_plate_or_the_holder_is_refused_and_the_help_says_how_far_to_draw(obj, decl):
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning import collisions

    def scene_errors(shift_mm):
        line = " -> ".join(f"({x}, {y - shift_mm:g})" for x, y in ((160, -40), (200, -40), (200, 0)))
        holder = "" if obj == "pen holder" else "pen holder at (60, -160, 45)\n"
        src = (f'robot "openmanipulator-x"\n{holder}{decl}\npaper at z 5 mm\npick pen\n'
               f"draw on paper {{\n  line {line}\n}}\nreturn pen\n")
        checked = check(parse(src, "p.arm").program)
        assert checked.ok, checked.diagnostics
        return collisions.declaration_diagnostics(checked.program)

    found = scene_errors(0)
    assert [d.message for d in found] == [f"the paper lies under the {obj}"]
    assert found[0].span.line == (3 if obj == "pen holder" else 4)  # at the paper, the object related
    far = int(re.search(r"draw at least (\d+) mm further", found[0].help).group(1))
    assert scene_errors(far) == [] and scene_errors(far - 2)


def test_a_neighbour_in_the_fingers_way_at_the_cube_level_is_not_told_to_raise_the_clearance():
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot a at (150, -100)\nspot b at (140, 160)\n'
           'spot c at (145, 110)\nplace 2 cubes at a\nplace cube at c\nmove cube a -> b flip toward\n')
    _, dry = _dry(src)
    (hit,) = [d for d in dry.diagnostics if d.code == "E0408"]
    assert "back out" in hit.notes[0]  # the fingers leave the flipped cube sideways, past the stack at c
    assert "clearance" in hit.help and "does not lift them" in hit.help
    assert "spot `c` at least 10 mm further from `b`" in hit.help  # how far: tested to cure below
    assert "open only 35 mm round the 25 mm cube" in hit.help  # the least they open: it was tried
    assert "without a flip" in hit.help
    assert _dry(src.replace(" flip toward", ""))[1].ok  # as the help says
    assert _dry(src.replace("spot c at (145, 110)", "spot c at (170, 80)"))[1].ok


@pytest.mark.parametrize("spots, opened, why", [
    # a neighbour beside the cube taken: the open fingers would pass into it
    ("spot a at (200, 0)\nspot b at (200, 45)\nspot c at (150, -120)\nplace cube at a\nplace cube at b\n"
     "move cube a -> c", "to take the cube (a -> c)", "passes 2.8 mm into the stack at b"),
    # beside the place it is set down (with a flip: the fingers leave it sideways)
    ("spot a at (150, -100)\nspot b at (140, 160)\nspot c at (150, 100)\nplace 2 cubes at a\nplace cube at c\n"
     "move cube a -> b flip toward", "to let the cube go (a -> b)", "within 2.7 mm of the stack at c"),
])
def test_the_fingers_open_less_where_a_neighbour_is_in_their_way(spots, opened, why):
    # the second way to a cube with a neighbour close beside it: open the fingers only as wide as
    # clears the neighbour (at least 5 mm a side), not the usual 25 mm wider than the cube
    from armscript.interpreter.planning.dryrun import explain

    src = f'robot "openmanipulator-x"\ncube size 25 mm\n{spots}\n'
    checked, dry = _dry(src)
    assert dry.ok, [d.message for d in dry.diagnostics]
    said = next(line for line in explain(checked) if "the fingers open" in line)
    assert opened in said and f"opened wider, the {'left' if 'take' in opened else 'right'} finger" in said
    assert why in said
    widths = [seg.gripper_end_mm for seg in dry.plan.segments if seg.gripper_end_mm != seg.gripper_start_mm]
    assert min(w for w in widths if w > 25) < 25 + 25 - 1  # a narrower opening was planned
    assert all(w >= 25 + 10 - 1e-6 or w < 25 for w in widths)  # and never under 5 mm a side



PLATE_WITH_A_CUBE = '''robot "openmanipulator-x"
cube size 20 mm
plate center (240, -12, 43) radius 82 knob height 10
spot off at (247, -52, 43)
place cube at off
rotate_plate by -270 deg
rotate_plate by -90 deg
'''


def test_cubes_on_the_plate_are_checked_where_its_turns_took_them():
    # after a quarter turn the cube on `off` is a quarter turn round the centre: the fingers opening
    # at the knob went "into" it at its spot, where it no longer stands (and would miss it where it is)
    checked, dry = _dry(PLATE_WITH_A_CUBE)
    assert dry.ok, [(d.message, d.label) for d in dry.diagnostics if d.is_error]
    turns = {round(math.degrees(t)) for s in dry.plan.segments for t in s.spot_turns.values()}
    # three drags of -90°: -270° is +90°; -90° more brings it back
    assert {abs(t) if abs(t) == 180 else t for t in turns} == {-90, 180, 90}
    assert dry.plan.segments[-1].spot_turns == {}
    cube_boxes = [o for o in collisions_program_objects(checked, dry.plan) if o.key == ("cube", "off", 0)]
    centres = {tuple(np.round(o.shape.center_mm[:2])) for o in cube_boxes}
    assert {(247.0, -52.0), (280.0, -5.0)} <= centres  # at the spot, and a quarter turn on: (240+40, -12+7)
    # the fingers at the knob, 10 mm high, are 1 mm above the plate: near it, as at a cube's level
    assert any(s.resting_on == frozenset({("plate",)}) for s in dry.plan.segments if s.label == "grip the knob")


def collisions_program_objects(checked, plan):
    from armscript.interpreter.planning import collisions

    return collisions.program_objects(checked, plan)


def test_a_cube_near_the_knob_is_told_to_stand_nearer_the_plates_centre():
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nplate center (228, -77, 23) radius 59 knob height 25\n'
           'spot off at (200, -53, 23)\nplace cube at off\nrotate_plate by 45 deg\nrotate_plate by -90 deg\n')
    _, dry = _dry(src)
    hits = [d for d in dry.diagnostics if d.code == "E0408"]
    assert hits and all("knob" in d.notes[0] for d in hits)
    assert all("nearer its centre" in d.help and "`clearance` does not lift them" in d.help for d in hits)
    assert _dry(src.replace("spot off at (200, -53, 23)", "spot off at (228, -77, 23)"))[1].ok  # at the centre


# from the pen holder to the first stroke the pen passes a stack three cubes high (it went into the
# stack, E0408 at the line); with a 10 mm clearance the straight joint line to above the knob
# passed through the knob itself: both detour over what is in the way like the planner's other travel
TRAVEL_IN_THE_WAY = [
    ('robot "openmanipulator-x"\ncube size 25 mm\nspot a at (150, -100)\nplace 3 cubes at a\n'
     'pen holder at (60, -160, 45)\npaper at z 10 mm\npick pen\ndraw on paper {\n'
     '  line (160, -30) -> (220, -30) -> (220, 30)\n}\nreturn pen\n', "to the next stroke (detour)"),
    ('robot "openmanipulator-x"\ncube size 25 mm\nspot a at (160, -60)\nplace 4 cubes at a\n'
     'plate center (240, 60, 30) radius 50 knob height 20\nsettings {\n  clearance 10 mm\n}\n'
     'move to (150, -150, 40)\nrotate_plate by 90 deg\n', "above the knob (detour)"),
]


@pytest.mark.parametrize("src, detour", TRAVEL_IN_THE_WAY, ids=["to a stroke", "to the knob"])
def test_the_way_to_a_stroke_or_the_knob_goes_round_what_is_in_its_way(src, detour):
    _, dry = _dry(src)
    assert dry.ok, [d.message for d in dry.diagnostics if d.is_error]
    assert detour in [s.label for s in dry.plan.segments]


NEIGHBOUR_IN_THE_WAY = ('robot "openmanipulator-x"\ncube size 30 mm\nspot A at (150, 98)\nspot B at (153, 59)\n'
                        'spot C at (150, -120)\nplace 2 cubes at A\nplace 2 cubes at B\nplace cube at C\n')


@pytest.mark.parametrize("commands, lines", [
    ("stack A onto C\n", [9]),  # its two cube moves hit B: one error, at the first
    ("repeat 2 {\n  move cube A -> C\n  move cube C -> A\n}\n", [10, 11]),  # each run of each: one a line
])
def test_a_collision_in_every_run_of_a_statement_is_one_error(commands, lines):
    # as for every other error of a motion: a repeat's runs, a stack's cube moves, are one
    # statement, told once, at the first run that hits (its note names it)
    _, dry = _dry(NEIGHBOUR_IN_THE_WAY + commands)
    hits = [d for d in dry.diagnostics if d.code == "E0408"]
    assert [d.span.line for d in hits] == lines, [(d.span.line, d.label) for d in hits]
    if "repeat" in commands:
        assert all(any("in repetition 1 of 2" in n for n in d.notes) for d in hits)


def test_the_help_names_the_part_at_the_cube_s_level_and_spots_apart_only_where_they_are_not():
    # a flip grips from the side: the gripper itself, not the fingers, is in the neighbour's way
    _, dry = _dry('robot "openmanipulator-x"\ncube size 30 mm\nspot A at (144, 69)\nspot B at (106, 73)\n'
                  'spot C at (150, 120)\nplace 2 cubes at A\nplace 2 cubes at B\nplace cube at C\n'
                  'move cube C -> A flip away\n')
    (hit,) = [d for d in dry.diagnostics if d.code == "E0408"]
    assert hit.label.startswith("the gripper ") and hit.help.startswith("the gripper is at the cube's own level")
    assert "does not lift it" in hit.help
    # the carried cube hits a stack 38 mm away: spots 35 mm apart would not help; a higher
    # clearance carries it over (followed, that hit is gone)
    carried = ('robot "openmanipulator-x"\ncube size 30 mm\nspot A at (216, 129)\nspot B at (209, 91)\n'
               'spot C at (230, 0)\nplace 1 cubes at A\nplace 2 cubes at B\nplace cube at C\n{}move cube A -> C\n')
    (hit,) = [d for d in _dry(carried.format(""))[1].diagnostics if d.code == "E0408"]
    assert hit.message == "the carried cube would hit the stack at B"
    assert hit.help.startswith("a higher `clearance`, so that it is carried over the stack at B")
    after = _dry(carried.format("settings { clearance 50 mm }\n"))[1].diagnostics
    assert not [d for d in after if d.message.startswith("the carried cube")]


def test_a_drawing_whose_strokes_come_from_task_calls_is_one_error_as_any_drawing():
    # the pen lift is too low for every way between strokes: one error for the drawing, whatever
    # task its strokes come from (a statement of the program is the `draw`, as without tasks)
    src = ('robot "openmanipulator-x"\npen holder at (60, -160, 45)\npaper at z 10 mm\n'
           'settings {\n  pen pitch -60 deg\n  pen lift 8 mm\n}\n'
           'task bar(x, y) {\n  line (x, y) -> (x + 30, y)\n  line (x, y + 20) -> (x + 30, y + 20)\n}\n'
           'pick pen\ndraw on paper {\n  bar(170, -60)\n  bar(170, 0)\n  line (240, 40) -> (250, 40)\n}\n')
    _, dry = _dry(src)
    inside = [d for d in dry.diagnostics if d.code == "E0408" and d.span.line in (9, 10, 17)]
    assert len(inside) == 1, [(d.span.line, d.notes) for d in inside]


def test_a_failing_task_that_changes_the_world_is_kept_for_what_follows():
    # the pen's way back to its holder hits the paper (too low a lift); the `home` after it starts
    # from the holder, as the program says, not from the paper (where it would start were the
    # `return pen` left out, as a failing move is): no second error, at `home`
    src = ('robot "openmanipulator-x"\npen holder at (60, -160, 45)\npaper at z 10 mm\n'
           'settings {\n  pen pitch -60 deg\n  pen lift 8 mm\n}\npick pen\n'
           'draw on paper {\n  line (170, -60) -> (200, -60)\n  line (240, 40) -> (250, 40)\n}\nreturn pen\nhome\n')
    _, dry = _dry(src)
    lines = sorted(d.span.line for d in dry.diagnostics if d.is_error)
    assert 13 in lines and 14 not in lines, [(d.span.line, d.message) for d in dry.diagnostics]


@pytest.mark.parametrize("scene, command", [
    ("spot A at (200, 0)\nspot B at (200, 32)\nspot C at (150, -120)\nplace cube at A\nplace cube at B\n",
     "move cube A -> C"),  # beside the cube taken
    ("spot a at (150, -100)\nspot b at (140, 160)\nspot c at (145, 110)\nplace 2 cubes at a\nplace cube at c\n",
     "move cube a -> b flip toward"),  # beside the place it is set down, with a flip
])
def test_a_neighbour_in_the_way_is_told_how_far_to_move_and_that_far_clears(scene, command):
    src = f'robot "openmanipulator-x"\ncube size 25 mm\n{scene}{command}\n'
    _, dry = _dry(src)
    (hit,) = [d for d in dry.diagnostics if d.code == "E0408"]
    told = re.search(r"put spot `(\w+)` at least (\d+) mm further from `(\w+)` \(to \((-?\d+), (-?\d+)\)\)", hit.help)
    assert told, hit.help
    name, _, _, x, y = told.groups()
    moved = re.sub(rf"spot {name} at \([^)]*\)", f"spot {name} at ({x}, {y})", src)
    assert moved != src
    assert _dry(moved)[1].ok, [d.message for d in _dry(moved)[1].diagnostics]  # the help, followed, cures


@pytest.mark.parametrize("spot, draw", [
    # the fingers setting the bottom cube down beside the paper of a drawing that comes later
    ("spot tower at (230, 40)", "line (180, -40) -> (220, -40) -> (220, 0)\n  arc center (260, -20) radius 20 "
                                "from 0 deg to 360 deg"),
])
def test_a_cube_set_down_beside_the_paper_is_told_how_far_to_move_its_spot_and_that_far_clears(spot, draw):
    """At the cube's own level `clearance` lifts nothing: the help moves the command's own spot
    away from the paper, tried with the paper of the whole program (its drawing comes after the
    cube move, and a trial plans only up to the command: before, it saw no paper and told 5 mm)."""
    src = (f'robot "openmanipulator-x"\ncube size 25 mm\nspot src at (180, -120)\n{spot}\nplace 3 cubes at src\n'
           f'pen holder at (60, -160, 45)\npaper at z 5 mm\nstack src onto tower\npick pen\ndraw on paper {{\n'
           f'  {draw}\n}}\nreturn pen\n')
    _, dry = _dry(src)
    (hit,) = [d for d in dry.diagnostics if d.is_error]
    assert hit.code == "E0408" and hit.message == "the arm would hit the paper"
    told = re.search(r"at the cube's own level here, where `clearance` does not lift them: put spot `tower` at least "
                     r"(\d+) mm further from the paper \(to \((-?\d+), (-?\d+)\)\)", hit.help)
    assert told, hit.help
    moved = src.replace(spot, f"spot tower at ({told.group(2)}, {told.group(3)})")
    assert _dry(moved)[1].ok, [d.message for d in _dry(moved)[1].diagnostics]  # the help, followed, cures


@pytest.mark.parametrize("dst, where", [
    ("(95, -155)", "are at the cube's own level here, where `clearance` does not lift them"),  # setting it down
    ("(90, -160)", "rise straight up from the spot here, where `clearance` does not move them aside"),  # after
])
def test_a_cube_set_down_beside_the_pen_holder_is_told_how_far_to_move_its_spot_not_a_higher_clearance(dst, where):
    src = (f'robot "openmanipulator-x"\ncube size 25 mm\nspot src at (180, -60)\nspot dst at {dst}\n'
           'place cube at src\npen holder at (60, -160, 45)\nmove cube src -> dst\n')
    _, dry = _dry(src)
    (hit,) = [d for d in dry.diagnostics if d.is_error]
    assert hit.message == "the arm would hit the pen holder" and "clearance`," not in hit.help
    told = re.search(re.escape(where) + r": put spot `dst` at least (\d+) mm further from the pen holder "
                     r"\(to \((-?\d+), (-?\d+)\)\)", hit.help)
    assert told, hit.help
    moved = src.replace(f"spot dst at {dst}", f"spot dst at ({told.group(2)}, {told.group(3)})")
    assert _dry(moved)[1].ok, [d.message for d in _dry(moved)[1].diagnostics]


def test_a_pen_pitch_told_for_taking_the_pen_is_tried_on_the_drawing_it_is_taken_for():
    """Taking the pen at -12° folds the gripper onto the base (E0409). -17° keeps it clear, but
    then the drawing's first stroke starts 0.1 mm beyond reach: the help named -17° when its
    trial planned the taking alone, and following it traded one error for the other. The trial
    now plans the pen's whole session with the pitch (the taking, the drawing, the return)."""
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot a at (150, -100)\nplace 3 cubes at a\n'
           'pen holder at (60, -160, 45)\npaper at z 10 mm\nsettings { pitch -66 deg }\npick pen\n'
           'settings { pen pitch -12 deg }\ndraw on paper {\n  line (317, 55) -> (346, 104)\n'
           '  arc center (317, 55) radius 52 from 0 deg to 180 deg\n}\nreturn pen\n')
    _, dry = _dry(src)
    hits = [d for d in dry.diagnostics if d.code == "E0409"]
    assert hits and all(d.span.line in (8, 14) for d in hits)
    for d in hits:
        told = re.search(r"set `pen pitch` \(in `settings`\) to (-?\d+)°", d.help)
        if told:  # a pitch told must cure the taking and leave the drawing in reach
            fixed = src.replace("pen pitch -12 deg", f"pen pitch {told.group(1)} deg")
            assert _dry(fixed)[1].ok, [x.message for x in _dry(fixed)[1].diagnostics]


def test_the_commands_that_start_where_a_collision_left_the_arm_have_its_error_not_their_own():
    """The second run of the `move by` ends folded into itself (E0409 at 100% of the way); `home`
    and the moves after start there, in the same collision: before, each was an E0409 of its own
    (four errors, and their pitch helps cured nothing). One mistake, one error."""
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot a at (150, -100)\nplace 3 cubes at a\n'
           "repeat 2 {\n  move by (-19, 10, -55)\n}\nhome\nmove to (76, -233, 101) pitch auto\n"
           "move by (52, 59, -31)\n")
    _, dry = _dry(src)
    assert [(d.code, d.span.line) for d in dry.diagnostics if d.is_error] == [("E0401", 6), ("E0409", 6)]


# -- what a failing command leaves, and what stands where the arm cannot keep off it ----------------------


def test_a_cube_move_that_cannot_be_planned_still_moves_the_cube_for_the_commands_after_it():
    # the checker's world has the cube at `far` (so the next move takes the 4th cube of A): the
    # planner's must too, or the cube it lifts passes through the 5th, still standing in its way
    src = ('robot "openmanipulator-x"\ncube size 25 mm\nspot A at (150, -100)\nspot far at (400, 0)\n'
           'spot B at (150, 100)\nplace 5 cubes at A\nmove cube A -> far\nmove cube A -> B\n')
    _, dry = _dry(src)
    assert [(d.code, d.span.line) for d in dry.diagnostics if d.is_error] == [("E0402", 7)]
    later = [s for s in dry.plan.segments if s.op_index == 1]
    assert later and all(s.stacks["A"] == 4 and s.stacks["far"] == 1 for s in later)


def test_a_turn_of_the_plate_that_cannot_be_planned_still_turns_it_for_the_commands_after_it():
    import math

    src = ('robot "openmanipulator-x"\ncube size 20 mm\nspot s at (360, 40, 30)\n'
           'plate center (380, 0, 30) radius 70 knob height 20\nplace cube at s\nrotate_plate by 90 deg\n'
           'move to (200, 0, 100) pitch -60 deg\n')
    _, dry = _dry(src)
    errors = [d for d in dry.diagnostics if d.is_error]
    assert [(d.code, d.span.line) for d in errors] == [("E0401", 6)]
    # the point out of reach is beyond the arm's reach: the plate must come nearer, not go further
    assert "put the plate nearer the robot" in errors[0].help
    later = [s for s in dry.plan.segments if s.op_index == 1]
    assert later and all(math.isclose(s.plate_angle_rad, math.pi / 2) for s in later)
    assert all(math.isclose(s.spot_turns["s"], math.pi / 2) for s in later)  # its cube went round with it


def _base_errors(src):
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning.dryrun import dry_run

    checked = check(parse(src, "s.arm").program)
    assert checked.ok, checked.diagnostics
    return [d for d in dry_run(checked.program).diagnostics if d.code == "E0408" and "the base " in d.label]


@pytest.mark.parametrize("scene, moved", [
    # a stack beside the base: the next command, whatever it is, passes it
    ('cube size 25 mm\nspot A at (150, -100)\nspot near at (-28, -28)\nplace 2 cubes at A\n'
     'move cube A -> near\nhome\n', r"spot `near` at least (\d+) mm .* \(at \((-?\d+), (-?\d+)\)\)"),
    # the pen holder beside it: every command with the pen passes it, and it is one error
    ('pen holder at (0, -42, 45)\npaper at z 0 mm\nsettings { pen pitch -30 deg }\npick pen\n'
     'draw on paper {\n  line (180, -20) -> (220, -20)\n}\nreturn pen\n',
     r"the pen holder at least (\d+) mm .* \(at \((-?\d+), (-?\d+)\)\)"),
    # the plate's knob beside it
    ('plate center (104, 0, 30) radius 70 knob height 20\nrotate_plate by 90 deg\n',
     r"the plate's centre at least (\d+) mm .* \(at \((-?\d+), (-?\d+)\)\)"),
])
def test_what_stands_too_near_the_robots_base_is_told_where_to_go_and_once(scene, moved):
    # the base turns on its axis and stays where it is: no clearance, pitch or pose helps
    src = 'robot "openmanipulator-x"\n' + scene
    found = _base_errors(src)
    assert len(found) == 1, [str(d) for d in found]
    assert "clearance`" not in found[0].help.split(":")[-1]
    m = re.search(moved, found[0].help)
    assert m, found[0].help
    needed, x, y = (int(g) for g in m.groups())
    assert math.hypot(x, y) >= needed
    old = re.search(r"(?:spot near at|pen holder at|plate center) \((-?\d+), (-?\d+)", src)
    cured = src[:old.start(1)] + f"{x}, {y}" + src[old.end(2):]
    assert _base_errors(cured) == []


def test_an_object_where_the_arm_starts_is_told_to_move_not_a_higher_clearance():
    # a plate on a 140 mm pedestal whose knob stands where the gripper is at the home pose
    src = 'robot "openmanipulator-x"\nplate center (104, 0, 140) radius 70 knob height 20\nrotate_plate by 90 deg\n'
    _, dry = _dry(src)
    hits = [d for d in dry.diagnostics if d.code == "E0408"]
    assert hits and "at its start" in hits[0].help and "move the plate away" in hits[0].help
    assert "clearance" not in hits[0].help


def test_a_statement_that_hits_itself_in_a_repeat_is_told_a_pitch_that_keeps_every_run_clear():
    """`down 35 mm` three times from a folded pose: the first run hits itself, the later ones go
    lower. The pitch told is tried on every run (it is written once, for them all): before, the
    first run's own, -5°, with which the second run was out of reach."""
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning.dryrun import dry_run

    def errors(text):
        checked = check(parse(text, "s.arm").program)
        assert checked.ok, checked.diagnostics
        return [d for d in dry_run(checked.program).diagnostics if d.is_error]

    src = 'robot "openmanipulator-x"\nmove to (140, 0, 150) pitch 0 deg\nrepeat 3 {\n  down 35 mm\n}\n'
    (hit,) = [d for d in errors(src) if d.code == "E0409"]
    pitch = re.search(r"give it `pitch (-?\d+) deg`", hit.help).group(1)
    assert errors(src.replace("down 35 mm", f"down 35 mm pitch {pitch} deg")) == []


@pytest.mark.parametrize("src", [
    # a target near the base at a pitch that folds the gripper onto the upper arm
    'robot "openmanipulator-x"\nmove to (40, 40, 60) pitch -45 deg\nhome\n',
    # the pen taken from a holder beside the base at a pen pitch that folds it as far
    'robot "openmanipulator-x"\npen holder at (0, -45, 45)\npaper at z 0 mm\n'
    'pick pen\ndraw on paper {\n  line (180, -20) -> (220, -20)\n}\nreturn pen\n',
    # the same with a `pitch` setting of its own: the pen's commands are the pen pitch's, not that
    'robot "openmanipulator-x"\npen holder at (0, -45, 45)\npaper at z 0 mm\nsettings { pitch -30 deg }\n'
    'pick pen\ndraw on paper {\n  line (180, -20) -> (220, -20)\n}\nreturn pen\n',
])
def test_a_command_that_hits_itself_is_told_a_pitch_that_keeps_it_clear_and_it_does(src):
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning.dryrun import dry_run

    def errors(text):
        checked = check(parse(text, "s.arm").program)
        assert checked.ok, checked.diagnostics
        return [d for d in dry_run(checked.program).diagnostics if d.is_error]

    found = errors(src)
    assert found and found[0].code == "E0409"
    line = src.split("\n")[found[0].span.line - 1]
    if "pen pitch" in found[0].help:
        pitch = re.search(r"`pen pitch` \(in `settings`\) to (-?\d+)°", found[0].help).group(1)
        cured = src.replace("pick pen", f"settings {{ pen pitch {pitch} deg }}\npick pen")  # the default's
    else:
        pitch = re.search(r"`pitch (-?\d+) deg`", found[0].help).group(1)
        cured = src.replace(line, re.sub(r"pitch -?\d+ deg", f"pitch {pitch} deg", line))
    assert cured != src
    assert errors(cured) == []


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-400, 400), min_size=3, max_size=3), st.floats(-math.pi, math.pi),
       st.lists(st.floats(-300, 300), min_size=3, max_size=3))
def test_a_point_in_a_boxs_own_axes_goes_back_where_it_was(center, yaw, point):
    box = col.Box("b", tuple(center), (20.0, 10.0, 5.0), yaw_rad=yaw)
    p = np.array(point)
    local = col.box_local(p, box)
    assert np.allclose(col.box_world(local, box), p, atol=1e-9)
    assert np.linalg.norm(local) == pytest.approx(np.linalg.norm(p - np.array(center)), abs=1e-9)  # a turn
