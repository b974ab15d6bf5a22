"""The report's §3.3, end to end: play in the base joint squashes circles perpendicular to the line
from the base to their centre; the base-play compensation makes them round again. Measured on the
emulated links (what the pen really draws), while the real SDK streams the timeline."""

import threading
from importlib import resources

import numpy as np

from armscript.robot import load_robot

from conftest import run_on_emulator

CIRCLE = """robot "{profile}"
pen holder at (60, -160, 45)
paper at z 15 mm
settings {{
  speed 20 mm/s
}}
pick pen
draw on paper {{
  arc center (200, 0) radius 25 from 0 deg to 720 deg
}}
return pen
"""


def drawn_circle(profile_path, **options):
    """(width across the base-centre line, width along it), mm, of what the emulated links drew."""
    pts = drawn_on_paper(profile_path, **options)
    return float(np.ptp(pts[:, 1])), float(np.ptp(pts[:, 0]))


def drawn_on_paper(profile_path, speed=4, **options) -> np.ndarray:
    """The tool points (K, 3) mm of the emulated links (what the pen draws), sampled every
    millisecond while the real SDK streams ``CIRCLE`` (a 25 mm circle at (200, 0), twice round)
    ``speed`` times faster than real time, where the pen was on the paper."""
    robot = load_robot(profile_path)
    samples, stop, threads = [], threading.Event(), []

    def watch(chain):  # the links' positions (what the pen draws), sampled every millisecond
        def loop():
            while not stop.is_set():
                with chain.lock:
                    samples.append([chain.servos[sid].link for sid in robot.profile.servo_ids[:4]])
                stop.wait(0.001)

        threads.append(threading.Thread(target=loop, daemon=True))
        threads[-1].start()

    try:
        # the base's play alone: the arm's weight (which bends the reach, not the circle's width
        # across the base-centre line) is left out, as the compensation is not about it
        report, _, _ = run_on_emulator(CIRCLE.format(profile=profile_path), speed=speed, on_chain=watch, gravity=False,
                                       **options)
    finally:
        stop.set()
        for t in threads:
            t.join()
    assert report.completed, report.stop_reason
    tool = robot.fk(robot.ticks_to_joints(np.array(samples), check=False))[0]
    on_paper = (np.abs(tool[:, 2] - 15) < 0.7) & (np.hypot(tool[:, 0] - 200, tool[:, 1]) < 35)
    return tool[on_paper]


def test_base_play_compensation_makes_circles_round(tmp_path):
    builtin = (resources.files("armscript.robot.profiles") / "openmanipulator-x.toml").read_text()
    plain = tmp_path / "no-compensation.toml"
    plain.write_text(builtin.replace("base_play_gain = 0.03", "base_play_gain = 0.0"))
    compensated = tmp_path / "compensated.toml"
    compensated.write_text(builtin)
    # the planner's compensation on its own (the runtime's compensations off: they see the motor,
    # not the play, but they change how the base follows a slow circle)
    across_plain, along_plain = drawn_circle(str(plain), speed=8, follow=False, lead=False)
    across_comp, along_comp = drawn_circle(str(compensated), speed=8, follow=False, lead=False)
    assert across_plain < along_plain - 0.7  # an oval, squashed across the base-centre line (1.15 mm, measured)
    assert abs(across_comp - along_comp) < abs(across_plain - along_plain) / 2  # rounder by far
    # and as `arm run` draws it, with the running correction: no longer squashed, and nearer round
    # than without the compensation. (The correction's reads depend on timing, so this run's
    # width varies by a few tenths between runs and under load: the bound leaves room for that.
    # On the emulator the report's gain over-corrects slightly, by 0.3 to 0.7 mm across.)
    across_run, along_run = drawn_circle(str(compensated), speed=8)
    assert across_run > along_run - 0.3
    assert abs(across_run - along_run) < abs(across_plain - along_plain)


from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

from armscript.interpreter.language.checker import check  # noqa: E402
from armscript.interpreter.language.parser import parse  # noqa: E402
from armscript.interpreter.planning.dryrun import dry_run  # noqa: E402

ROBOT = load_robot()


def _gaps_mm(strokes: str):
    """Per segment boundary of the drawing's plan, how far the next segment starts from where the
    last one ended (mm); with the dry run's errors."""
    src = ('robot "openmanipulator-x"\npen holder at (60, -160, 45)\npaper at z 15 mm\n'
           "settings { pen pitch -60 deg }\npick pen\ndraw on paper {\n" + strokes + "}\nreturn pen\n")
    checked = check(parse(src, "c.arm").program)
    assert checked.ok, checked.diagnostics
    d = dry_run(checked.program)
    gaps = []
    for prev, seg in zip(d.plan.segments, d.plan.segments[1:]):
        if seg.space != "cartesian":
            continue
        end = ROBOT.fk(prev.q_end[None, :])[0][0]
        start = seg.path(np.array([0.0]))[0][0]
        gaps.append(float(np.linalg.norm(start - end)))
    return gaps, [x for x in d.diagnostics if x.is_error]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(start=st.integers(-360, 360), sweep=st.sampled_from([-720, -360, -180, -90, 90, 180, 360, 720]),
       radius=st.integers(10, 35), y=st.integers(-40, 40))
def test_circles_from_any_start_and_either_way_never_jump(start, sweep, radius, y):
    gaps, errors = _gaps_mm(f"  arc center (200, {y}) radius {radius} from {start} deg to {start + sweep} deg\n")
    assert errors == []
    assert max(gaps) <= 0.05


def test_joined_strokes_meet_exactly_with_the_compensation_on():
    # a letter D: a line, then a half circle from its end back to its start
    gaps, errors = _gaps_mm("  line (200, 30) -> (200, -30)\n  arc center (200, 0) radius 30 from -90 deg to 90 deg\n")
    assert errors == [] and max(gaps) <= 0.05
    # an S: two half circles, each joining the other
    gaps, errors = _gaps_mm("  arc center (200, 15) radius 15 from 90 deg to 270 deg\n"
                            "  arc center (200, -15) radius 15 from 90 deg to -90 deg\n")
    assert errors == [] and max(gaps) <= 0.05
