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


def drawn_circle(profile_path):
    """(width across the base-centre line, width along it), mm, of what the emulated links drew."""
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
        report, _, _ = run_on_emulator(CIRCLE.format(profile=profile_path), speed=4, on_chain=watch)
    finally:
        stop.set()
        for t in threads:
            t.join()
    assert report.completed, report.stop_reason
    tool = robot.fk(robot.ticks_to_joints(np.array(samples), check=False))[0]
    on_paper = (np.abs(tool[:, 2] - 15) < 0.7) & (np.hypot(tool[:, 0] - 200, tool[:, 1]) < 35)
    pts = tool[on_paper]
    return float(np.ptp(pts[:, 1])), float(np.ptp(pts[:, 0]))


def test_base_play_compensation_makes_circles_round(tmp_path):
    builtin = (resources.files("armscript.robot.profiles") / "openmanipulator-x.toml").read_text()
    plain = tmp_path / "no-compensation.toml"
    plain.write_text(builtin.replace("base_play_gain = 0.03", "base_play_gain = 0.0"))
    compensated = tmp_path / "compensated.toml"
    compensated.write_text(builtin)
    across_plain, along_plain = drawn_circle(str(plain))
    across_comp, along_comp = drawn_circle(str(compensated))
    assert across_plain < along_plain - 1.0  # an oval, squashed across the base-centre line
    assert abs(across_comp - along_comp) < abs(across_plain - along_plain) / 2  # rounder by far
