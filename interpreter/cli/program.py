"""``arm check`` and ``arm fmt``: the front door for .arm programs."""

from __future__ import annotations

import sys

from armscript.robot.errors import UsageError
from armscript.robot.files import refuse_overwriting, rewrite_in_place

from ..language.diagnostics import Diagnostic, render_concise, render_full, render_json, summary_line
from ..language.formatter import format_program
from ..language.parser import parse
from ..language.source import STDIN, STDIN_NAME, read_source
from ..pipeline import check_file
from ..wording import counted


def register(sub) -> None:
    ck = sub.add_parser("check", help="check programs without moving the arm (a dry run)",
                        description="Parse and check .arm programs: names, units, world state and, for "
                        "every sample of every motion, the kinematics. Exit 0 clean (warnings allowed), "
                        "1 errors, 2 bad usage or an unreadable file.")
    ck.add_argument("programs", nargs="+", metavar="PROG.arm", help="programs to check (`-`: the standard input)")
    ck.add_argument("--format", choices=["full", "concise", "json"], default="full")
    ck.add_argument("--explain", action="store_true", help="print the plan chosen for each source line")
    ck.add_argument("--fix", action="store_true",
                    help="make the fixes the diagnostics name (a misspelling's replacement; the pitch, elbow, time or "
                    "setting a dry run's help names), in place, then check again")
    ck.add_argument("--diff", action="store_true",
                    help="change no file: print the fixes --fix would make as a unified diff (exit 1 if there are any)")
    ck.set_defaults(handler=run_check)

    co = sub.add_parser("compile", help="compile a program to a servo timeline (.npz, .csv, .json or .ros2.yaml)",
                        description="Check a program and write its timeline; the output's extension picks "
                        "the format: .npz (native, what `arm run` plays), .csv (ticks), .json, or .ros2.yaml (a "
                        "ROS 2 trajectory_msgs/msg/JointTrajectory for the open_manipulator arm controller, with "
                        "the gripper's commands in .gripper.yaml beside it).")
    co.add_argument("program", metavar="PROG.arm")
    co.add_argument("-o", "--output", required=True, metavar="OUT")
    co.add_argument("--format", choices=["full", "concise", "json"], default="full", help="diagnostics format")
    co.set_defaults(handler=run_compile)

    fm = sub.add_parser("fmt", help="rewrite programs in the canonical layout",
                        description="Rewrite each program in one canonical layout (in place), or with "
                        "--check list the ones that would change (exit 1).")
    fm.add_argument("programs", nargs="+", metavar="PROG.arm",
                    help="programs to rewrite in place (`-`: the standard input, formatted to the standard output)")
    fm.add_argument("--check", action="store_true", help="change nothing; exit 1 if a file is not formatted")
    fm.set_defaults(handler=run_fmt)


def _read_all(paths) -> dict:
    """Every program read first (an unreadable one is bad usage, exit 2, whatever the others say),
    by the name its diagnostics give it (``-``, the standard input, is ``<stdin>``)."""
    if list(paths).count(STDIN) > 1:
        raise UsageError("the standard input (`-`) can be read once", help="give `-` once")
    return {source.path: source for source in (read_source(path) for path in paths)}


def run_check(args) -> int:
    if args.fix and not args.diff and STDIN in args.programs:
        raise UsageError("`--fix` rewrites files: the standard input (`-`) has none to write",
                         help="give the program's file, or use `--diff` to see the fixes")
    texts = _read_all(args.programs)
    if args.diff:
        return _show_fixes(texts)
    checks: dict = {}
    if args.fix:  # (the fixed programs are checked already)
        texts, checks = _make_fixes(texts, sys.stderr if args.format == "json" else sys.stdout)
    all_diags: list[Diagnostic] = []
    sources = {}
    reports = []
    fixes = []
    for path in texts:
        parsed, checked, diags, _ = checks.get(path) or check_file(path, source=texts[path])
        sources[path] = parsed.source
        all_diags += diags
        reports.append((path, checked, diags))
        if args.format == "json":
            fixes += [_fix_json(parsed, d) for d in diags]
    if args.format == "json":
        print(render_json(all_diags, fixes))
    else:
        for path, checked, diags in reports:
            for d in diags:
                text = render_full(d, sources) if args.format == "full" else render_concise(d)
                sys.stderr.write(text + ("\n\n" if args.format == "full" else "\n"))
            errors = [d for d in diags if d.is_error]
            if not errors:
                extra = f" ({summary_line(diags)})" if diags else ""
                print(f"{path}: ok{extra}" + _plan_summary(checked))
                if args.explain:
                    _explain(checked)
            else:
                print(f"{path}: {summary_line(diags)}")
    return 1 if any(d.is_error for d in all_diags) else 0


def _make_fixes(texts: dict, out_stream) -> tuple[dict, dict]:
    """Each program with its fixes made and written (atomically), each fix made listed on
    ``out_stream`` (the standard output; the standard error under the JSON), and each fixed
    program's check."""
    from ..editor.fix_rounds import fixed_source

    out, checks = {}, {}
    for path, source in texts.items():
        rounds = fixed_source(source)
        if rounds.made:
            rewrite_in_place(path, rounds.source.text)
        for line in rounds.made:
            out_stream.write(f"fixed {line}\n")
        for line in rounds.declined:
            out_stream.write(f"not fixed {line}\n")
        out[path], checks[path] = rounds.source, rounds.check
    return out, checks


def _show_fixes(texts: dict) -> int:
    """``--diff``: the fixes as a unified diff on the standard output, no file changed; 1 if any."""
    import difflib

    from ..editor.fix_rounds import fixed_source

    count = 0
    for path, source in texts.items():
        rounds = fixed_source(source)
        count += len(rounds.made)
        for line in rounds.declined:
            sys.stderr.write(f"not fixed {line}\n")
        for line in difflib.unified_diff(source.text.splitlines(keepends=True),
                                         rounds.source.text.splitlines(keepends=True), path, path):
            sys.stdout.write(line if line.endswith("\n") else line + "\n\\ No newline at end of file\n")
    sys.stderr.write(f"{counted(count, 'fix', 'fixes')} would be made\n" if count else "no fixes to make\n")
    return 1 if count else 0


def _fix_json(parsed, d: Diagnostic) -> dict | None:
    """The fix ``d`` offers, as ``--format json`` gives it: its title and its edits (spans of the
    checked text and the text each becomes), or None."""
    from ..editor.help_edits import diagnostic_fix

    fix = diagnostic_fix(parsed.program, parsed.source, d)
    if fix is None:
        return None
    title, edits = fix
    return {"title": title, "edits": [{"span": parsed.source.span(e.start, e.end).to_json(), "text": e.text}
                                      for e in edits]}


def _plan_summary(checked) -> str:
    from ..planning import dryrun

    return dryrun.summary(checked.program)


def _explain(checked) -> None:
    from ..planning import dryrun

    for line in dryrun.explain(checked.program):
        print("  " + line)


def build(path: str, robot=None, diagnostics_format: str = "full", keep_failing: bool = False,
          compiling: bool = False):
    """Read, check and dry-run a program; print its diagnostics. Returns (checked, dry run), or
    None when it has errors; an unreadable file raises UsageError (exit 2).

    With ``keep_failing`` (the pictures), a program whose names and units check but whose dry
    run fails is still returned, its plan cut after the first failing command
    (``DryRun.up_to_first_error``), so the picture shows what went wrong. ``compiling``: the
    caller compiles the timeline next (its rounding starts beside the checks)."""
    parsed, checked, diags, dry = check_file(path, robot, round_ahead=compiling)
    for d in diags:
        text = render_full(d, {path: parsed.source}) if diagnostics_format == "full" else render_concise(d)
        sys.stderr.write(text + ("\n\n" if diagnostics_format == "full" else "\n"))
    from ..planning.dryrun import dry_run

    if any(d.is_error for d in diags):
        sys.stderr.write(f"{path}: {summary_line(diags)}\n")
        static_ok = checked is not None and checked.program is not None and not any(
            d.is_error for d in checked.diagnostics)
        if not (keep_failing and static_ok):
            return None
        dry, line = (dry or dry_run(checked.program)).up_to_first_error(checked.program.ops)
        if line is not None:
            sys.stderr.write(f"{path}: drawing the plan up to line {line}, the first command with an error\n")
        return checked.program, dry
    return checked.program, dry


def run_compile(args) -> int:
    from ..planning import timeline as tl

    from ..planning import ros2

    refuse_overwriting(args.output, [args.program], "timeline")
    if ros2.is_ros2_path(args.output):
        refuse_overwriting(ros2.gripper_path(args.output), [args.program], "gripper commands")
    else:
        tl.check_format(args.output)
    built = build(args.program, diagnostics_format=args.format, compiling=True)
    if built is None:
        return 1
    checked, dry = built
    t = tl.compile_timeline(checked, dry)
    if ros2.is_ros2_path(args.output):
        arm_file, grip_file = ros2.save(t, checked.robot, args.output)
        print(f"{arm_file}: a trajectory_msgs/msg/JointTrajectory of {counted(len(t), 'point')}, {t.duration_s:.2f} s; "
              f"{grip_file}: the gripper's commands")
        return 0
    tl.save(t, args.output)
    print(f"{args.output}: {counted(len(t), 'sample')}, {t.duration_s:.2f} s, {counted(len(t.segments), 'segment')}, "
          f"digest {t.digest[:12]}")
    return 0


def run_fmt(args) -> int:
    texts = _read_all(args.programs)  # all readable, or exit 2 first
    changed, failed = [], False
    for path, source in texts.items():
        parsed = parse(source.text, path)
        if parsed.program is None:
            for d in parsed.diagnostics:
                sys.stderr.write(render_full(d, {path: parsed.source}) + "\n\n")
            failed = True
            if path == STDIN_NAME and not args.check:
                sys.stdout.write(source.text)  # a filter gives back what it cannot format, as it was
            continue
        out = format_program(parsed.program)
        if path == STDIN_NAME and not args.check:
            sys.stdout.write(out)  # the standard input, formatted, to the standard output
            continue
        if out != source.text:
            changed.append(path)
            if not args.check:
                rewrite_in_place(path, out)  # a full disk leaves the program whole
    for path in changed:
        print(f"{'would reformat' if args.check else 'reformatted'} {path}")
    if failed:
        return 1
    return 1 if (args.check and changed) else 0
