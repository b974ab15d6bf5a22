"""`arm view`: one self-contained HTML page of the plan. What the page holds is checked against the
kinematics; the page itself is opened in a real browser (Debian's headless Chromium, driven by
playwright-core under node): it starts without errors or network, the scrubber moves the arm to
the pose of that moment, play advances, and a screenshot is written for a person to look at."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import node_packages

pytest.importorskip("plotly", reason="arm view needs the `view` extra (plotly carries plotly.js)")

from armscript.interpreter.cli import main  # noqa: E402
from armscript.interpreter.cli.program import build  # noqa: E402
from armscript.interpreter.views import web  # noqa: E402
from armscript.robot import collision as col  # noqa: E402

ROOT = Path(__file__).parent.parent
BROWSER = ROOT / "tests" / "browser"
SCREENSHOTS = ROOT / "out"
FAILING = """robot "openmanipulator-x"
spot A at (150, -100)
spot B at (225, 0)
place cube at A
move cube A -> B
move to (420, 0, 60)
home
"""


def page_json(html: str) -> dict:
    m = re.search(r'<script id="plan-data" type="application/json">(.*?)</script>', html, re.S)
    return json.loads(m.group(1).replace("<\\/", "</"))


def link_points_at(checked, dry, row: int) -> np.ndarray:
    """(links, 2, 3) mm: each part's ends at a sample, from the kinematics and the collision model."""
    robot = checked.robot
    frames = robot.frames(np.nan_to_num(dry.samples.q[row:row + 1]))
    a, b, _ = col.link_points(list(robot.profile.collision.links), frames, dry.samples.gripper_mm[row:row + 1])
    return np.stack([a[0], b[0]], axis=1)


@pytest.fixture(scope="module")
def cubes_page(tmp_path_factory):
    out = tmp_path_factory.mktemp("view") / "cubes.html"
    assert main(["view", "programs/cubes.arm", "-o", str(out)]) == 0
    return out


def test_the_page_is_self_contained_and_within_budget(cubes_page):
    html = cubes_page.read_text()
    assert len(html.encode()) < 5_000_000  # the size budget for cubes.arm
    # nothing is fetched: no script or style from elsewhere, plotly.js is inside
    assert not re.search(r'<(script|link)[^>]+(src|href)=', html)
    assert "http://" not in html.split('<script id="plotly-gzip"')[0]
    import base64
    import gzip

    b64 = re.search(r'<script id="plotly-gzip" type="application/octet-stream">(.*?)</script>', html, re.S).group(1)
    assert gzip.decompress(base64.b64decode(b64)).decode().lstrip().startswith("/**")  # plotly.js itself


def test_every_frame_is_the_arm_at_that_moment(cubes_page):
    data = page_json(cubes_page.read_text())
    checked, dry = build("programs/cubes.arm")
    frames = data["frames"]
    n, links = len(frames["t"]), len(data["links"])
    assert n > 1000 and frames["t"][-1] == pytest.approx(dry.samples.t_s[-1], abs=1e-3)
    a = np.array(frames["a"]).reshape(n, links, 3)
    b = np.array(frames["b"]).reshape(n, links, 3)
    for k in (0, n // 3, n // 2, n - 1):
        row = frames["row"][k]
        assert dry.samples.t_s[row] <= frames["t"][k] + 1e-9  # the sample in force at that moment
        expect = link_points_at(checked, dry, row)
        assert np.abs(np.stack([a[k], b[k]], axis=1) - expect).max() <= 0.051  # rounded to 0.1 mm
        seg = dry.plan.segments[dry.samples.segment[row]] if dry.samples.segment[row] >= 0 else None
        assert frames["line"][k] == (seg.span.line if seg else 0)
    # the cubes: three at the start (two on A, one on C), and one in the gripper while carrying
    first = data["worlds"][frames["world"][0]]
    assert len(first["box"]) == 3
    # no cube is ever shown twice or lost: on its spot, in the gripper, or where it was put down
    shown = [len(data["worlds"][frames["world"][k]]["box"]) + (frames["carried_mm"][k] > 0) for k in range(n)]
    assert set(shown) == {3}
    carrying = [k for k in range(n) if frames["carried_mm"][k] > 0]
    assert carrying and all(frames["kind"][k] == "carrying a cube" for k in carrying[:: max(1, len(carrying) // 20)])
    assert set(data["paths"]) == {"travel", "carry"}


def test_the_path_is_coloured_by_what_the_tool_does():
    checked, dry = build("programs/draw.arm")
    data = web.page_data(checked, dry, "draw.arm")
    assert {"pen", "travel"} <= set(data["paths"])
    pen = np.array([v if v is not None else np.nan for v in data["paths"]["pen"]["z"]], dtype=float)
    assert np.nanmax(np.abs(pen - checked.scene.paper_z_mm)) < 0.6  # the pen path lies on the paper
    checked, dry = build("programs/sushi.arm")
    assert "knob" in web.page_data(checked, dry, "sushi.arm")["paths"]


def test_a_failing_program_is_shown_up_to_its_failing_command(tmp_path, capsys):
    prog = tmp_path / "fails.arm"
    prog.write_text(FAILING)
    out = tmp_path / "fails.html"
    assert main(["view", str(prog), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "E0401" in err
    data = page_json(out.read_text())
    assert data["failing"]["line"] == 6 and "E0401" in data["failing"]["message"]
    lines = data["frames"]["line"]
    assert 5 in lines and max(lines) <= 6  # the moves before it, nothing after the failing command


def test_with_a_run_log_the_executed_path_and_the_deviation(tmp_path):
    prog = tmp_path / "short.arm"
    prog.write_text('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 60)\nhome\n')
    log = tmp_path / "run.npz"
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "run", str(prog), "--quiet", "--log",
                           str(log), "--emulator-speed", "4"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "with-log.html"
    done = subprocess.run([sys.executable, "-m", "armscript.interpreter", "view", str(prog), "--log", str(log),
                           "-o", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "the executed path deviates up to" in done.stdout
    data = page_json(out.read_text())
    assert len(data["executed"]["x"]) > 50
    dev = [d for d in data["deviation_mm"] if d is not None]
    assert dev and max(dev) < 10.0  # the emulated arm follows its plan
    with np.load(log) as z:
        assert len(data["executed"]["x"]) == int((np.asarray(z["read_row"]) >= 0).sum())


def test_bad_usage_exits_2(tmp_path, capsys):
    assert main(["view", "programs/cubes.arm", "-o", str(tmp_path / "x.png")]) == 2
    assert main(["view", "programs/cubes.arm", "-o", "programs/cubes.arm"]) == 2  # never over its input
    assert main(["view", "programs/cubes.arm", "--every", "0", "-o", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err


@pytest.fixture(scope="module")
def browser_tools():
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("Chromium is not installed (Debian's `chromium` package; .ci/run installs it)")
    node_packages(BROWSER, ["playwright-core"], "the page is tested in Chromium through playwright-core")
    return chromium


def test_the_page_works_in_a_real_browser(browser_tools, cubes_page, tmp_path):
    failing = tmp_path / "fails.arm"
    failing.write_text(FAILING)
    failing_page = tmp_path / "fails.html"
    assert main(["view", str(failing), "-o", str(failing_page)]) == 1
    SCREENSHOTS.mkdir(exist_ok=True)
    shots = [SCREENSHOTS / "view-cubes.png", SCREENSHOTS / "view-failing.png"]
    done = subprocess.run(["node", str(BROWSER / "view_check.js"), str(cubes_page), str(shots[0]), str(failing_page),
                           str(shots[1])], capture_output=True, text=True, timeout=600,
                          env={"CHROMIUM": browser_tools, "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr[-2000:]
    results = json.loads(done.stdout)
    page = results[str(cubes_page)]
    assert page["console_errors"] == [] and page["page_errors"] == [] and page["requests"] == []
    data = page_json(cubes_page.read_text())
    n, links = len(data["frames"]["t"]), len(data["links"])
    assert page["frames"] == n and page["start"]["frame"] == 0
    # the scrubber moved the arm: the plot's own data now holds the pose of that frame
    target = page["target"]
    assert page["scrubbed"]["frame"] == target
    a = np.array(data["frames"]["a"]).reshape(n, links, 3)[target]
    b = np.array(data["frames"]["b"]).reshape(n, links, 3)[target]
    shown = np.array(page["scrubbed"]["arm"])  # (links, 3 axes, 2 ends)
    assert np.allclose(shown[:, :, 0], a) and np.allclose(shown[:, :, 1], b)
    assert not np.allclose(np.array(page["start"]["arm"]), shown)
    line = data["frames"]["line"][target]
    assert page["scrubbed"]["highlighted"] == f"L{line}" and page["scrubbed"]["line"].startswith(f"{line}: ")
    assert page["played"]["frame"] > target  # play advanced the arm
    assert (page["right"], page["left"], page["end"], page["home"]) == (target + 1, target, n - 1, 0)  # the keys
    # the failing program: marked, and its last frame is the failing command's
    bad = results[str(failing_page)]
    assert bad["page_errors"] == [] and "stops at line 6" in bad["failing"] and "E0401" in bad["failing"]
    for shot in shots:
        assert shot.stat().st_size > 20_000  # a real picture, for a person to look at


def test_the_views_deviation_is_the_runs_own_measure(tmp_path):
    """`arm plot --log` and `arm view --log` measure a read against the ticks the run was sent,
    as the run's summary does: over the reads it counts, the same largest deviation."""
    from armscript.interpreter import pipeline
    from armscript.interpreter.planning import timeline as tl
    from armscript.interpreter.views import plotting
    from armscript.robot.runtime import tool_deviation_mm

    prog = tmp_path / "short.arm"
    prog.write_text('robot "openmanipulator-x"\nsettings { pitch -45 deg }\nmove to (180, -30, 80)\n'
                    "line (180, -30, 80) -> (230, -30, 80) -> (230, 20, 80)\n")
    log = tmp_path / "run.npz"
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "run", str(prog), "--quiet", "--json",
                           "--log", str(log), "--emulator-speed", "4"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    _, checked, _, dry = pipeline.check_file(str(prog))
    with np.load(log) as z:
        read, rows, pos, after = z["read"], z["read_row"], z["read_pos"], z["read_after_stall"]
    own = ~np.isnan(pos)
    robot = checked.program.robot
    dev = plotting.log_deviation_mm(robot, dry, read[own], rows[own], pos[own])
    counted = ~after[own]
    assert own.any()
    # the reads the summary counts and those just after a stall (under load, at 4x, they may be
    # all of them) each give the summary's own figure
    if counted.any():
        assert float(dev[counted].max()) == pytest.approx(summary["max_deviation_mm"], abs=1e-3)
    if (~counted).any():
        assert float(dev[~counted].max()) == pytest.approx(summary["deviation_after_stalls_mm"], abs=1e-3)
    # read by read, against the compiled timeline's ticks (not the nearest ticks of the plan)
    t = tl.compile_timeline(checked.program, dry)
    sent = tool_deviation_mm(robot, read[own], pos[own], t.ticks, np.rint(t.t_s / robot.profile.control_period_s))
    assert np.allclose(dev, sent, atol=1e-9)


def test_a_cube_on_the_plate_is_shown_where_the_turn_took_it(tmp_path):
    prog = tmp_path / "turn.arm"
    prog.write_text('robot "openmanipulator-x"\ncube size 20 mm\nplate center (240, -12, 43) radius 82 knob height 10\n'
                    'spot off at (247, -52, 43)\nplace cube at off\nrotate_plate by 90 deg\n')
    checked, dry = build(str(prog))
    data = web.page_data(checked, dry, "turn.arm")
    frames = data["frames"]
    shown = [data["worlds"][w]["box"] for w in (frames["world"][0], frames["world"][-1])]
    assert [[round(v) for v in box[:2]] for box in shown[0]] == [[247, -52]]
    assert [[round(v) for v in box[:2]] for box in shown[-1]] == [[280, -5]]  # a quarter turn round the centre
