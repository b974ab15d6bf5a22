"""Pictures: real images, a drawn square where the program puts it, animation frame counts."""

import re
import subprocess
import sys

import numpy as np
import pytest

from armscript.interpreter.language.checker import check
from armscript.interpreter.cli import main
from armscript.interpreter.planning.dryrun import dry_run
from armscript.interpreter.language.parser import parse

PIL = pytest.importorskip("PIL.Image")

SQUARE = """robot "openmanipulator-x"
pen holder at (60, -160, 45)
paper at z 15 mm
pick pen
draw on paper {
  line (160, -40) -> (240, -40) -> (240, 40) -> (160, 40) -> close
}
return pen
"""


@pytest.fixture(scope="module")
def square_plan():
    checked = check(parse(SQUARE, "square.arm").program)
    assert checked.ok
    return checked.program, dry_run(checked.program)


def test_plot_is_a_real_image(tmp_path):
    out = tmp_path / "cubes.png"
    assert main(["plot", "programs/cubes.arm", "-o", str(out)]) == 0
    with PIL.open(out) as img:
        assert img.size[0] >= 1200 and img.size[1] >= 400
        colors = len(set(map(tuple, np.asarray(img.convert("RGB"))[::7, ::7].reshape(-1, 3).tolist())))
        assert colors > 20  # a picture, not a blank canvas


def test_drawn_square_appears_where_the_program_puts_it(square_plan, tmp_path):
    from armscript.interpreter.views import plotting

    checked, dry = square_plan
    fig, axes = plotting.plot_program(checked, dry, "square")
    out = tmp_path / "square.png"
    fig.savefig(out)  # same dpi as the figure: display pixels are image pixels
    top = axes["top"]
    height = fig.canvas.get_width_height()[1]
    pen = np.array([int(plotting.PEN_COLOR[i:i + 2], 16) for i in (1, 3, 5)])
    with PIL.open(out) as img:
        rgb = np.asarray(img.convert("RGB")).astype(int)

    def pen_near(x_mm, y_mm):
        px, py = top.transData.transform((x_mm, y_mm))
        col, row = int(round(px)), int(round(height - py))
        patch = rgb[row - 2:row + 3, col - 2:col + 3].reshape(-1, 3)
        return np.min(np.abs(patch - pen).sum(axis=1)) < 60

    for point in [(200, -40), (240, 0), (200, 40), (160, 0), (160, -40)]:  # on the square
        assert pen_near(*point), point
    for point in [(200, 0), (100, 0), (200, 80)]:  # inside it and away from it: no ink
        assert not pen_near(*point), point


def test_animation_has_the_expected_frame_count(square_plan, tmp_path):
    from armscript.interpreter.views import plotting

    checked, dry = square_plan
    out = tmp_path / "square.gif"
    n = plotting.animate_program(checked, dry, str(out), fps=1.0, title="square")
    expected = int(dry.samples.t_s[-1] * 1.0) + 1  # a frame a second of program time, the start included
    assert n == expected
    with PIL.open(out) as img:
        assert img.n_frames == n and img.size[0] >= 300
        img.seek(0)
        first = np.asarray(img.convert("RGB"), dtype=int)
        img.seek(n // 2)
        middle = np.asarray(img.convert("RGB"), dtype=int)
    # frames are written as they are drawn, each over the last: the arm has moved by the middle
    assert (np.abs(first - middle).sum(axis=2) > 60).sum() > 100
    # a frame every 4 s of program time: a quarter of them, and progress told as they are written
    seen = []
    sparse = tmp_path / "sparse.gif"
    m = plotting.animate_program(checked, dry, str(sparse), fps=1.0, every_s=4.0, progress=lambda d, t: seen.append((d, t)))
    assert m == int(dry.samples.t_s[-1] / 4.0) + 1
    assert seen and seen[-1] == (m, m) and [d for d, _ in seen] == sorted(d for d, _ in seen)


@pytest.mark.parametrize("terminal", [True, False])
def test_animate_shows_its_progress_bar_at_a_terminal_only(terminal, tmp_path, monkeypatch, capsys):
    """The bar rewrites its line with carriage returns, about 40 times: at a terminal that is one
    line moving on; in a log or a pipe it would be all of them run together, so there it is not shown."""
    import io
    import sys

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    prog = tmp_path / "square.arm"
    prog.write_text(SQUARE)
    err = Terminal() if terminal else io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    assert main(["animate", str(prog), "-o", str(tmp_path / "square.gif"), "--every", "4"]) == 0
    assert ("frames [" in err.getvalue()) == terminal
    assert "wrote" in capsys.readouterr().out


def test_reach_map_takes_the_program_s_pitch_at_that_height_unless_told(tmp_path, capsys):
    prog = tmp_path / "p.arm"  # a drawing at pen pitch -45: the map a user asks for is at -45
    prog.write_text('robot "openmanipulator-x"\npen holder at (60, -160, 45)\npaper at z 15 mm\n'
                    'settings {\n  pen pitch -45 deg\n}\npick pen\ndraw on paper {\n'
                    '  line (170, -20) -> (210, -20)\n}\nreturn pen\n')
    out = tmp_path / "r.png"
    assert main(["reach", "--z", "15", str(prog), "-o", str(out)]) == 0
    assert "at pitch -45° (the program's there)" in capsys.readouterr().out
    assert main(["reach", "--z", "15", "--pitch", "-90", str(prog), "-o", str(out)]) == 0
    told = capsys.readouterr().out
    assert "at pitch -90°," in told and "program's" not in told
    assert main(["reach", "--z", "2000", "-o", str(out)]) == 0
    assert "nothing is reachable at z 2000 mm" in capsys.readouterr().out


def test_reach_map_of_a_drawing_that_does_not_fit_is_at_its_paper_with_its_points(tmp_path, capsys):
    # what the dry run's "`arm reach` shows where" asks for: without --z the paper's height, and
    # the line that is out of reach on the map (the plan has no samples of it: none was shown)
    prog = tmp_path / "far.arm"
    prog.write_text('robot "openmanipulator-x"\npen holder at (90, -170, 45)\npaper at z 15 mm\npick pen\n'
                    'draw on paper {\n  line (100, 0) -> (350, 0)\n}\nreturn pen\n')
    out = tmp_path / "far.png"
    assert main(["reach", str(prog), "-o", str(out)]) == 1  # the program has an error: exit 1, the map drawn
    told = capsys.readouterr().out
    assert "at pitch -60° (the program's there)" in told, told  # the `pen pitch` the drawing is drawn at
    n = int(re.search(r"([\d,]+) program points at that height", told).group(1).replace(",", ""))
    assert n >= 250 / 2.0  # the 250 mm line, a point every 2 mm
    assert out.stat().st_size > 10_000


@pytest.mark.parametrize("body", [
    'pen holder at (90, -170, 45)\npaper at z 15 mm\npick pen\ndraw on paper {\n  line (100, 0) -> (350, 0)\n}\n'
    'return pen\n',
    'cube size 25 mm\nspot A at (150, -120)\nspot B at (400, 0)\nplace cube at A\nmove cube A -> B\n',
])
def test_the_reach_command_a_help_names_runs_as_written(tmp_path, capsys, monkeypatch, body):
    import shlex

    from armscript.interpreter.pipeline import check_file

    prog = tmp_path / "p.arm"
    prog.write_text('robot "openmanipulator-x"\n' + body)
    helps = [d.help for d in check_file(str(prog))[2] if d.help and "`arm reach" in d.help]
    assert helps, "the error names the map that shows it"
    command = shlex.split(re.search(r"`arm (reach [^`]+)`", helps[0]).group(1))
    assert str(prog) in command and "--z" in command
    monkeypatch.chdir(tmp_path)
    assert main(command) in (0, 1)  # 1: the program still has its error
    assert (tmp_path / "reach.png").stat().st_size > 10_000


def test_reach_map_without_a_height_is_told_what_to_give(tmp_path, capsys):
    prog = tmp_path / "cubes.arm"
    prog.write_text('robot "openmanipulator-x"\nmove to (200, 0, 100) pitch -60 deg\n')
    assert main(["reach", "-o", str(tmp_path / "a.png")]) == 2
    assert main(["reach", str(prog), "-o", str(tmp_path / "b.png")]) == 2  # no paper to take the height of
    assert "--z MM" in capsys.readouterr().err


def test_reach_map_with_and_without_a_program(tmp_path, capsys):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    assert main(["reach", "--z", "15", "--pitch", "-60", "-o", str(a)]) == 0
    assert main(["reach", "--z", "15", "--pitch", "-60", "programs/draw.arm", "-o", str(b)]) == 0
    out = capsys.readouterr().out
    assert "reachable" in out and "program points" in out
    for p in (a, b):
        with PIL.open(p) as img:
            assert img.size[0] >= 500


def test_plot_with_a_run_log(tmp_path, monkeypatch, capsys):
    prog = tmp_path / "short.arm"
    prog.write_text('robot "openmanipulator-x"\nsettings { pitch -60 deg }\nmove to (200, 0, 60)\nhome\n')
    log = tmp_path / "run.npz"
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "run", str(prog), "--quiet", "--log", str(log),
                           "--emulator-speed", "4"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "with-log.png"
    assert main(["plot", str(prog), "--log", str(log), "-o", str(out)]) == 0
    assert out.stat().st_size > 10_000
    # the same program by another path is the same motion; another program's is not drawn over it
    monkeypatch.chdir(tmp_path)
    assert main(["plot", "short.arm", "--log", str(log), "-o", str(tmp_path / "again.png")]) == 0
    other = tmp_path / "other.arm"
    other.write_text(prog.read_text().replace("(200, 0, 60)", "(210, 0, 60)"))
    for command, suffix in (("plot", "png"), ("view", "html")):
        assert main([command, str(other), "--log", str(log), "-o", str(tmp_path / f"o.{suffix}")]) == 2
        assert not (tmp_path / f"o.{suffix}").exists()
        assert "the log is of another motion than this program's" in capsys.readouterr().err


def test_check_does_not_import_matplotlib():
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "armscript.interpreter", "check",
                           "programs/draw.arm"], capture_output=True, text=True)
    assert proc.returncode == 0
    assert "matplotlib" not in proc.stderr


def test_bad_output_names_are_usage_errors(tmp_path):
    assert main(["plot", "programs/draw.arm", "-o", str(tmp_path / "x.jpg")]) == 2
    assert main(["animate", "programs/draw.arm", "-o", str(tmp_path / "x.png")]) == 2


INTO_THE_STACK = """robot "openmanipulator-x"
cube size 25 mm
spot B at (190, 0)
place 3 cubes at B
settings {
  pitch -60 deg
}
move to (190, 60, 120)
move to (190, 0, 120)
move to (190, 0, 40) straight
move to (190, 60, 120)
home
"""


def test_a_failing_program_is_drawn_up_to_its_first_error(tmp_path, capsys):
    prog = tmp_path / "crash.arm"
    prog.write_text(INTO_THE_STACK)
    checked = check(parse(INTO_THE_STACK, str(prog)).program).program
    dry = dry_run(checked)
    assert not dry.ok
    cut, line = dry.up_to_first_error(checked.ops)
    assert line == 10  # the move into the stack
    assert {checked.ops[s.op_index].span.line for s in cut.plan.segments} == {8, 9, 10}
    assert cut.samples.segment[-1] == len(cut.plan.segments) - 1 and len(cut.samples) < len(dry.samples)
    # the samples in the stack are the ones marked red, and only those of the failing move
    from armscript.interpreter.planning.collisions import colliding_rows

    hit = colliding_rows(checked, cut.plan, cut.samples)
    lines = {checked.ops[cut.plan.segments[k].op_index].span.line for k in cut.samples.segment[hit]}
    assert hit.any() and lines == {10}
    for command in (["plot", str(prog), "-o", str(tmp_path / "crash.png"), "--geometry"],
                    ["reach", "--z", "40", "--pitch", "-60", str(prog), "-o", str(tmp_path / "reach.png")]):
        assert main(command) == 1  # the program has errors, and the picture is there
        err = capsys.readouterr().err
        assert "error[E0408]" in err and "up to line 10" in err
    assert (tmp_path / "crash.png").stat().st_size > 10_000 and (tmp_path / "reach.png").exists()


def test_a_program_with_a_name_error_is_still_refused(tmp_path, capsys):
    prog = tmp_path / "typo.arm"
    prog.write_text('robot "openmanipulator-x"\nmove cube A -> B\n')
    assert main(["plot", str(prog), "-o", str(tmp_path / "typo.png")]) == 1
    assert not (tmp_path / "typo.png").exists()


def test_geometry_draws_the_collision_model(tmp_path):
    prog = tmp_path / "stack.arm"
    prog.write_text(INTO_THE_STACK.replace("move to (190, 0, 40) straight\n", ""))
    plain, geo = tmp_path / "plain.png", tmp_path / "geo.png"
    assert main(["plot", str(prog), "-o", str(plain)]) == 0
    assert main(["plot", str(prog), "-o", str(geo), "--geometry"]) == 0
    with PIL.open(plain) as a, PIL.open(geo) as b:
        arm_panel = (slice(60, 460), slice(0, 480))  # the 3-D view, left third

        def blue_ink(img):  # the capsules' colour (ARM_COLOR)
            px = np.asarray(img.convert("RGB"))[arm_panel].astype(int)
            return int(((np.abs(px - [76, 114, 176]) < 40).all(axis=2)).sum())

        assert blue_ink(b) > blue_ink(a) + 500


def test_an_empty_log_path_is_bad_usage_for_the_plot_and_the_page(tmp_path, capsys):
    # an empty --log is a mistake to name, not a plot without the run drawn over it
    prog = tmp_path / "p.arm"
    prog.write_text('robot "openmanipulator-x"\nmove to (200, 0, 80)\n')
    for argv in (["plot", str(prog), "-o", str(tmp_path / "p.png"), "--log", ""],
                 ["view", str(prog), "-o", str(tmp_path / "p.html"), "--log", ""]):
        assert main(argv) == 2, argv
        assert "bad run log path" in capsys.readouterr().err
        assert not list(tmp_path.glob("p.png")) and not list(tmp_path.glob("p.html"))
    # and an empty -o is bad usage too, never the default page beside the program
    for argv, words in ((["plot", str(prog), "-o", ""], "bad output path"),
                        (["view", str(prog), "-o", ""], "bad page path"),
                        (["animate", str(prog), "-o", ""], "bad output path")):
        assert main(argv) == 2, argv
        assert words in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == [prog]
