"""``arm view``: the plan as one interactive HTML page (plotly.js, the ``view`` extra)."""

from __future__ import annotations

import sys
from pathlib import Path

from armscript.robot.errors import UsageError
from armscript.robot.files import check_path, refuse_overwriting, write_text_atomic

from .args import finite_float
from ..wording import counted

SIZE_WARNING_BYTES = 20 * 1024 * 1024


def register(sub) -> None:
    vw = sub.add_parser("view", help="an interactive 3-D page of the plan (one HTML file, no network needed)",
                        description="Write one self-contained HTML page: the arm in 3-D at any moment of the "
                        "program, a scrubber and play/pause, the tool path coloured by what it does (pen on "
                        "paper, travel, carrying a cube, turning the plate), the scene, and the source line of "
                        "the moment beside it. With --log, the executed path over the plan and the deviation at "
                        "the moment. A program whose dry run fails is shown up to its first failing command, "
                        "marked (exit 1). Needs the `view` extra (pip install 'armscript[view]').")
    vw.add_argument("program", metavar="PROG.arm")
    vw.add_argument("-o", "--output", metavar="PLAN.html", help="where to write it (default: PROG.html beside the program)")
    vw.add_argument("--log", metavar="RUN.npz", help="a run log (`arm run --log`) to show over the plan")
    vw.add_argument("--every", type=finite_float, metavar="S",
                    help="a frame every S seconds of program time (default 0.05; at most 4,000 frames in all)")
    vw.set_defaults(handler=run_view)


def run_view(args) -> int:
    output = args.output if args.output is not None else str(Path(args.program).with_suffix(".html"))
    check_path(output, "page")  # an empty -o is bad usage, not the default page
    if Path(output).suffix.lower() not in (".html", ".htm"):
        raise UsageError(f"{output}: the page must end in .html")
    if args.every is not None and not 0.01 <= args.every <= 3600:
        raise UsageError("--every takes 0.01 to 3600 (seconds of program time between frames)")
    refuse_overwriting(output, [args.program, args.log], "page")
    try:
        import plotly  # noqa: F401 - carries plotly.js
    except ImportError:
        raise UsageError("arm view needs plotly (it carries plotly.js)",
                         help="install the extra: pip install 'armscript[view]'") from None
    from ..planning import dryrun
    from ..views import web
    from .program import build

    built = build(args.program, keep_failing=True)
    if built is None:
        return 1
    checked, dry = built
    failing = None
    if not dry.ok:
        full = dryrun.dry_run(checked)
        _, line = full.up_to_first_error(checked.ops)
        errors = [d for d in full.diagnostics if d.is_error]
        first = next((d for d in errors if d.span is not None and d.span.line == line), errors[0])
        failing = (first.span.line if first.span else line or 0,
                   f"error[{first.code}]: {first.message}" + (f": {first.label}" if first.label else ""))
    log = None
    if args.log is not None:  # an empty path is bad usage, not no log
        check_path(args.log, "run log")
        log = _log(checked, dry, args.log)
    data = web.page_data(checked, dry, Path(args.program).name, every_s=args.every, log=log, failing=failing)
    page = web.render_page(data)
    write_text_atomic(output, page, "page")
    size = len(page.encode("utf-8"))
    note = f"; the executed path deviates up to {max(log[2]):.1f} mm" if log is not None else ""
    frames = counted(len(data["frames"]["t"]), "frame")
    print(f"wrote {output} ({size / 1e6:.1f} MB, {frames}{note}); open it in a browser")
    if size > SIZE_WARNING_BYTES:
        sys.stderr.write(f"warning: {output} is {size / 1e6:.0f} MB; `--every 0.2` makes fewer frames\n")
    return 0 if dry.ok else 1


def _log(checked, dry, path: str):
    """(executed tool points (K, 3) mm, their rows (K,), deviations (K,) mm) of a run log, or None."""
    from ..views import plotting

    points, read, rows, pos = plotting.executed_tool_path(checked.robot, path, dry, plotting.motion_digest(checked, dry))
    if not len(rows):
        sys.stderr.write(f"warning: {path} has no positions from the program itself (the run stopped before "
                         "the first pose); showing the plan alone\n")
        return None
    if rows.max() >= len(dry.samples):
        raise UsageError(f"{path}: the log has rows beyond this program's {len(dry.samples):,} samples",
                         help="give the log of a run of this program")
    return points, rows, plotting.log_deviation_mm(checked.robot, dry, read, rows, pos)
