"""``arm plot``, ``arm animate`` and ``arm reach``: seeing the plan (matplotlib, imported lazily)."""

from __future__ import annotations

import math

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
    rc.add_argument("--z", type=finite_float, default=None, metavar="MM",
                    help="the plane's height above the table, mm (default: a drawing program's paper)")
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
        # (a line that rewrites itself is for a terminal: in a log or a pipe it is 40 lines run together)
        shown = not args.quiet and sys.stderr is not None and sys.stderr.isatty()
        n = plotting.animate_program(checked, dry, tmp, fps=args.fps, title=Path(args.program).name,
                                     every_s=args.every, progress=progress if shown else None)
    print(f"wrote {args.output} ({counted(n, 'frame')})")
    return 0 if dry.ok else 1


def _sample_points(robot, samples) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) mm and (N,) deg: where each sample puts the tool, and at what pitch: a Cartesian
    sample's target (also one out of reach: what a drawing that does not fit asked for), else where
    its joints put the tool (NaN where it has none)."""
    tool = np.array(samples.target_mm, dtype=float)
    pitch = np.degrees(np.asarray(samples.pitch_rad, dtype=float))
    joint_only = ~np.isfinite(tool).all(axis=1) & np.isfinite(samples.q).all(axis=1)
    if joint_only.any():
        tool[joint_only], pitch[joint_only] = robot.fk(samples.q[joint_only])
    return tool, pitch


def _path_points(ops, step_mm: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """(M, 3) mm and (M,) deg: points about every ``step_mm`` along the lines and arcs of ``ops``
    (a drawing's strokes too), as the program writes them (the planner's ``stroke_points``), and
    the pitch each asks for (NaN: auto)."""
    from ..language import ops as O
    from ..planning.planner.pen import stroke_points

    out, pitch = [np.zeros((0, 3))], [np.zeros(0)]
    for op in ops:
        for stroke in getattr(op, "strokes", ()) or (op,):
            if isinstance(stroke, O.LineOp):
                corners = np.asarray(stroke.points_mm, dtype=float)
                longest = float(np.linalg.norm(np.diff(corners, axis=0), axis=1).max(initial=0.0))
                if stroke.closed:
                    longest = max(longest, float(np.linalg.norm(corners[-1] - corners[0])))
                pieces = int(longest / step_mm) + 1  # points a leg
            elif isinstance(stroke, O.ArcOp):
                pieces = int(abs(stroke.end_rad - stroke.start_rad) * stroke.radius_mm / (2 * step_mm)) + 1
            else:
                continue
            points = stroke_points(stroke, per_piece=max(2, pieces))
            # a drawing's strokes are drawn at its `pen pitch` (its own motion's)
            motion = op.motion if isinstance(op, O.DrawOp) else stroke.motion
            asked = motion.pitch_rad if motion is not None else None
            out.append(points)
            pitch.append(np.full(len(points), np.nan if asked is None else math.degrees(asked)))
    return np.vstack(out), np.concatenate(pitch)


def run_reach(args) -> int:
    _suffix(args.output, IMAGE_SUFFIXES)
    refuse_overwriting(args.output, [args.program], "picture")
    if args.z is None and not args.program:
        raise UsageError("give the plane's height: `--z MM` (or a drawing program, whose paper it takes)")
    points, ok_program = None, True
    if args.program:
        built = _built(args.program)
        if built is None:
            return 1
        checked, dry = built
        ok_program = dry.ok
        robot = checked.robot
        if args.z is None:
            if checked.scene.paper_z_mm is None:
                raise UsageError(f"{args.program} has no paper: give the plane's height with `--z MM`")
            args.z = checked.scene.paper_z_mm
        tool, pitches = _sample_points(robot, dry.samples)
        from ..planning.sampler import sample_tips_mm

        tips = sample_tips_mm(dry.plan, dry.samples)
        drawn = tips > 0
        if drawn.any():  # a drawing's points are its pen tip's, beyond the tool point: so is the map of them
            from ..planning.planner.core import tool_point_to_tip

            tool[drawn] = tool_point_to_tip(tool[drawn], np.radians(pitches[drawn]), float(tips[drawn].max()))
            if abs(args.z - (checked.scene.paper_z_mm or 0.0)) < 1e-9:
                robot = robot.pen_robot
        # and the paths of the lines and arcs the plan has no samples of (the one that does not fit)
        sampled = {g.op_index for g in dry.plan.segments}
        unplanned, asked = _path_points([op for k, op in enumerate(checked.ops) if k not in sampled])
        tool, pitches = np.vstack([tool, unplanned]), np.concatenate([pitches, asked])
        here = np.abs(tool[:, 2] - args.z) < 1.0
        points = tool[here]
    else:
        from armscript.robot import load_robot

        robot = load_robot(args.robot)
    pitch, whose = args.pitch, ""
    known = pitches[here][np.isfinite(pitches[here])] if points is not None else np.array([])
    if pitch is None:  # the pitch the program has at that height: what a drawing there is drawn at
        pitch, whose = (round(float(np.median(known)), 1), " (the program's there)") if len(known) else (0.0, "")
    from ..views import plotting

    fig, ok = plotting.reach_map(robot, args.z, pitch, args.elbow, points)
    _save(fig, args.output)
    extra = f", {counted(len(points), 'program point')} at that height" if points is not None else ""
    print(f"wrote {args.output}: {ok.mean() * 100:.0f}% of the 800 x 800 mm square is reachable at pitch "
          f"{pitch:g}°{whose}, elbow {args.elbow}{extra}")
    if not ok.any():
        print(f"  nothing is reachable at z {args.z:g} mm at that pitch: try a lower --z or another --pitch")
    return 0 if ok_program else 1
