"""``arm plot``, ``arm animate`` and ``arm reach``: seeing the plan (matplotlib, imported lazily)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from armscript.robot.errors import UsageError
from armscript.robot.files import atomic_output, check_path, refuse_overwriting

from .args import finite_float, pitch_deg
from ..wording import counted

IMAGE_SUFFIXES = (".png", ".svg", ".pdf")


def register(sub) -> None:
    pl = sub.add_parser("plot", help="draw the plan: the arm in 3-D, the table from above, the joints in time",
                        description="One figure: (a) the arm at key poses with each frame's axes and the tool "
                        "path, (b) the table from above with what the pen draws and where cubes end up, (c) joint "
                        "angles against time with their limits shaded. With --log, the executed path over it. Samples where "
                        "the arm comes within the collision margin of something are red. A program whose dry run "
                        "fails is drawn up to and including its first failing command (exit 1).")
    pl.add_argument("program", metavar="PROG.arm")
    pl.add_argument("-o", "--output", required=True, metavar="OUT.png|svg|pdf")
    pl.add_argument("--log", metavar="RUN.npz", help="a run log (`arm run --log`) to draw over the plan")
    pl.add_argument("--geometry", action="store_true",
                    help="draw the collision model: the arm's capsules at the key poses and the scene's objects")
    pl.set_defaults(handler=run_plot)

    an = sub.add_parser("animate", help="an animated GIF of the arm moving through the program")
    an.add_argument("program", metavar="PROG.arm")
    an.add_argument("-o", "--output", required=True, metavar="OUT.gif")
    an.add_argument("--fps", type=finite_float, default=10.0, help="frames per second the GIF plays (default 10)")
    an.add_argument("--every", type=finite_float, metavar="S",
                    help="a frame every S seconds of program time (default 1 / fps: real time; more is faster and "
                         "smaller; at most 1,200 frames in all)")
    an.add_argument("--quiet", action="store_true", help="no progress on standard error")
    an.set_defaults(handler=run_animate)

    rc = sub.add_parser("reach", help="the reachable region of a plane at a pitch, with a program's points",
                        description="Where the tool can be at height z with the gripper at a pitch: so a user "
                        "can see why a drawing does not fit.")
    rc.add_argument("program", nargs="?", metavar="PROG.arm", help="draw this program's points on it")
    rc.add_argument("--z", type=finite_float, required=True, metavar="MM", help="the plane's height above the table, mm")
    rc.add_argument("--pitch", type=pitch_deg, default=None, metavar="DEG",
                    help="the gripper's pitch, degrees (0 horizontal, -90 down; default: the program's own pitch "
                    "at that height, else 0)")
    rc.add_argument("--elbow", choices=["up", "down"], default="up", help="the elbow's side (default up)")
    rc.add_argument("--robot", default="openmanipulator-x",
                    help="profile name or .toml path, without a program (a program's own robot line wins)")
    rc.add_argument("-o", "--output", default="reach.png", metavar="OUT.png|svg|pdf",
                    help="the picture to write (default reach.png)")
    rc.set_defaults(handler=run_reach)


def _suffix(path: str, allowed) -> None:
    check_path(path, "output")
    if Path(path).suffix.lower() not in allowed:
        raise UsageError(f"{path}: the output must end in {' or '.join(allowed)}")


def _built(path: str):
    """(checked, dry run) for a picture: a program whose dry run fails is drawn up to and including
    its first failing command (the exit code is still 1)."""
    from .program import build

    return build(path, keep_failing=True)


def _save(fig, path: str) -> None:
    with atomic_output(path, "picture") as tmp:
        fig.savefig(tmp, format=Path(path).suffix.lower().lstrip("."))


def run_plot(args) -> int:
    _suffix(args.output, IMAGE_SUFFIXES)
    refuse_overwriting(args.output, [args.program, args.log], "picture")
    built = _built(args.program)
    if built is None:
        return 1
    checked, dry = built
    from ..views import plotting

    log = read = rows = None
    if args.log is not None:  # an empty path is bad usage, not no log
        check_path(args.log, "run log")
        log, read, rows, pos = plotting.executed_tool_path(checked.robot, args.log, dry,
                                                           plotting.motion_digest(checked, dry))
        if not len(rows):
            sys.stderr.write(f"warning: {args.log} has no positions from the program itself (the run stopped "
                             "before the first pose); drawing the plan alone\n")
            log = read = rows = None
    title = f"{args.program} — {dry.samples.t_s[-1]:.1f} s" + ("" if dry.ok else " (up to its first error)")
    fig, axes = plotting.plot_program(checked, dry, title, log=log, geometry=args.geometry)
    if log is not None:
        dev = plotting.log_deviation_mm(checked.robot, dry, read, rows, pos)
        axes["top"].set_title(f"seen from above; the executed path deviates up to {dev.max():.1f} mm", fontsize=9)
    _save(fig, args.output)
    print(f"wrote {args.output}")
    return 0 if dry.ok else 1


def run_animate(args) -> int:
    _suffix(args.output, (".gif",))
    refuse_overwriting(args.output, [args.program], "animation")
    if not 0.5 <= args.fps <= 50:
        raise UsageError("--fps takes 0.5 to 50")
    if args.every is not None and not 0.01 <= args.every <= 3600:
        raise UsageError("--every takes 0.01 to 3600 (seconds of program time between frames)")
    built = _built(args.program)
    if built is None:
        return 1
    checked, dry = built
    from ..views import plotting

    def progress(done: int, total: int) -> None:  # a line that rewrites itself, about 40 times in all
        if done == total or done % max(1, total // 40) == 0:
            bar = "#" * (30 * done // total)
            sys.stderr.write(f"\rframes [{bar:<30}] {done}/{total}" + ("\n" if done == total else ""))
            sys.stderr.flush()

    with atomic_output(args.output, "animation") as tmp:
        n = plotting.animate_program(checked, dry, tmp, fps=args.fps, title=Path(args.program).name,
                                     every_s=args.every, progress=None if args.quiet else progress)
    print(f"wrote {args.output} ({counted(n, 'frame')})")
    return 0 if dry.ok else 1


def run_reach(args) -> int:
    _suffix(args.output, IMAGE_SUFFIXES)
    refuse_overwriting(args.output, [args.program], "picture")
    points, ok_program = None, True
    if args.program:
        built = _built(args.program)
        if built is None:
            return 1
        checked, dry = built
        ok_program = dry.ok
        robot = checked.robot
        tool, pitches = robot.fk(np.nan_to_num(dry.samples.q))
        here = np.abs(tool[:, 2] - args.z) < 1.0
        points = tool[here]
    else:
        from armscript.robot import load_robot

        robot = load_robot(args.robot)
    pitch, whose = args.pitch, ""
    if pitch is None:  # the pitch the program has at that height: what a drawing there is drawn at
        pitch = round(float(np.median(pitches[here])), 1) if points is not None and len(points) else 0.0
        whose = " (the program's there)" if points is not None and len(points) else ""
    from ..views import plotting

    fig, ok = plotting.reach_map(robot, args.z, pitch, args.elbow, points)
    _save(fig, args.output)
    extra = f", {counted(len(points), 'program point')} at that height" if points is not None else ""
    print(f"wrote {args.output}: {ok.mean() * 100:.0f}% of the 800 x 800 mm square is reachable at pitch "
          f"{pitch:g}°{whose}, elbow {args.elbow}{extra}")
    if not ok.any():
        print(f"  nothing is reachable at z {args.z:g} mm at that pitch: try a lower --z or another --pitch")
    return 0 if ok_program else 1
