"""How closely a run on the emulated arm follows its plan in time, with and without the compensation.

Runs a program (programs/draw.arm by default) on the built-in realistic emulator, once per setting,
logs every read, and prints the tool's deviation from the plan at each read's own moment (the
measure of `arm run`'s summary, ``runtime.tool_deviation_mm``): the largest, p99 and p95 over the
whole run and over the strokes (the lines and arcs), the reads just after a stall of the host
counted apart, as the summary counts them. The settings: all the compensation (the lead from the read, the
load model and the running correction), none of it, and with ``--each`` each left out and the
ideal emulator's servos. A second line per run gives the strokes' reads against the ideal path
(the Cartesian targets before the ticks were rounded).
Target (issue 15): the largest <= 0.5 mm on draw.arm in a run without stalls.

    python bench/follow.py [--program programs/draw.arm] [--each] [--only NAME] [--repeats 1] [--emulator-speed N]
                           [--emulated-play]

Each run is also judged by the emulator's exact reads (``--emulator-exact-reads``): the unrounded
positions against the plan, and the ink (the links, after the backlash) against the ideal path.
``--emulated-play`` runs with a profile that knows the emulator's play (docs/planning.md, "Backlash").

The emulated servos stop 1-3 ticks short at random where they creep to rest (docs/emulator.md), and
the host's cycles come late at random, so runs vary: give ``--repeats`` for the spread. ``--emulator-speed`` runs faster than real time (the servos'
own time is the same; the host's stalls are not).
"""

from __future__ import annotations

import argparse
import functools
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SETTINGS = {
    "all": [],
    "no feedback": ["--no-feedback"],
    "no lead": ["--no-lead"],
    "no load model": ["--no-load-model"],
    "no running correction": ["--no-follow"],
    "none": ["--no-lead", "--no-load-model", "--no-follow"],
    # servos that do what their profile says (no weight, so no load model): the runtime's own floor
    "ideal servos": ["--ideal-emulator", "--no-load-model"],
}
STROKES = ("line", "arc")


@functools.lru_cache(maxsize=None)
def compiled(program: Path, profile: str | None = None):
    """(timeline, robot, ideal) of a program, compiled once for all its runs (with the robot
    profile file ``profile`` instead of its own, as `arm run --robot` does): ``ideal`` (N, 3) mm is
    the tool's Cartesian target at each row before any rounding (NaN where the motion is planned in
    joint space)."""
    from armscript.interpreter import pipeline
    from armscript.interpreter.planning import timeline as tl
    from armscript.robot import load_robot

    _, checked, _, dry = pipeline.check_file(str(program), robot=load_robot(profile) if profile else None)
    return tl.compile_timeline(checked.program, dry), checked.program.robot, dry.samples.target_mm.copy()


def emulated_play_profile(folder: Path) -> Path:
    """The shipped profile with the built-in emulator's own play (``Realism.typical``) in
    ``servo.backlash_deg`` and the report's base-play gain off: an arm whose play was measured."""
    from importlib import resources

    from armscript.robot.emulator import Realism

    play = [Realism.typical(sid).backlash_ticks * 360 / 4096 for sid in (11, 12, 13, 14)]
    text = (resources.files("armscript.robot.profiles") / "openmanipulator-x.toml").read_text()
    text = text.replace("backlash_deg = [0.0, 0.0, 0.0, 0.0]", f"backlash_deg = {play!r}")
    text = text.replace("base_play_gain = 0.03", "base_play_gain = 0.0")
    path = folder / "emulated-play.toml"
    path.write_text(text)
    return path


def ideal_deviation_mm(robot, read_ticks, read_pos, ideal_mm, planned_periods) -> np.ndarray:
    """Distance (K,) mm between the tool the servos reported and the ideal path (the Cartesian target
    before the ticks were rounded) at each read's moment, NaN where the path has no target: what
    the ink does, beside the measure against the rounded plan's ticks."""
    from armscript.robot.runtime import rows_at

    at = rows_at(ideal_mm, planned_periods, read_pos)
    tool = robot.fk(robot.ticks_to_joints(np.asarray(read_ticks)[:, :4], check=False))[0]
    return np.linalg.norm(tool - at, axis=1)


def deviations(program: Path, log: Path, exact: Path | None = None, profile: str | None = None
               ) -> dict[str, np.ndarray]:
    """Per read of a run log, the program's own reads only (the approach has no plan): "plan", the
    deviation (mm) from the plan (the summary's measure), "ideal", from the ideal path, and the
    masks "strokes" and "stalled" (after a stall). With the emulator's ``exact`` reads of the same
    run (``--emulator-exact-reads``), also "exact", the unrounded positions' deviation from the
    plan, and "ink", the links' (after the backlash) from the ideal path."""
    from armscript.robot.emulator import exact_reads
    from armscript.robot.runtime import tool_deviation_mm

    t, robot, ideal = compiled(program, profile)
    d = np.load(log)
    own = ~np.isnan(d["read_pos"])
    rows = d["read_row"][own]
    pos = d["read_pos"][own]
    periods = np.rint(t.t_s / robot.profile.control_period_s)
    out = {"plan": tool_deviation_mm(robot, d["read"][own, :4], pos, t.ticks, periods),
           "ideal": ideal_deviation_mm(robot, d["read"][own, :4], pos, ideal, periods)}
    labels = np.array([s["label"] for s in t.segments] + [""])
    out["strokes"] = np.isin(labels[t.segment[np.clip(rows, 0, len(t.segment) - 1)]], STROKES)
    out["stalled"] = d["read_after_stall"][own] if "read_after_stall" in d else np.zeros(len(pos), dtype=bool)
    if exact is not None:
        behind = exact_reads.behind(exact_reads.load(str(exact)), list(robot.profile.servo_ids), d["read"])
        if behind is None:
            sys.exit(f"{exact}: the exact reads do not match the run's log")
        present, link = (b[own][:, :4] for b in behind)
        out["exact"] = tool_deviation_mm(robot, present, pos, t.ticks, periods)
        out["ink"] = ideal_deviation_mm(robot, link, pos, ideal, periods)
    return out


def figures(values: np.ndarray) -> str:
    if not values.size:
        return "(none)"
    return (f"largest {values.max():.2f}  p99 {np.percentile(values, 99):.2f}  "
            f"p95 {np.percentile(values, 95):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--program", type=Path, default=ROOT / "programs" / "draw.arm")
    ap.add_argument("--each", action="store_true", help="also each compensation left out alone")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--only", action="append", choices=list(SETTINGS), help="run only these settings")
    ap.add_argument("--emulator-speed", type=float, default=1.0)
    ap.add_argument("--emulated-play", action="store_true",
                    help="run with a profile that knows the emulator's play (servo.backlash_deg; base_play_gain 0)")
    args = ap.parse_args()
    names = args.only or (list(SETTINGS) if args.each else ["all", "none"])
    arm = [sys.executable, "-m", "armscript.interpreter", "run"]
    print(f"{args.program}: deviation from the plan at each read's moment, mm (stalled reads apart)")
    with tempfile.TemporaryDirectory() as tmp:
        profile = str(emulated_play_profile(Path(tmp))) if args.emulated_play else None
        if profile:
            print("  with the emulator's play in the profile (servo.backlash_deg), base_play_gain 0")
        for name in names:
            for k in range(args.repeats):
                log, exact = Path(tmp) / f"run{k}.npz", Path(tmp) / f"exact{k}.npz"
                cmd = arm + [str(args.program), "--log", str(log), "--progress", "none", "--quiet",
                             "--emulator-exact-reads", str(exact), "--emulator-speed", str(args.emulator_speed),
                             *SETTINGS[name], *(["--robot", profile] if profile else [])]
                proc = subprocess.run(cmd, capture_output=True, text=True)
                if proc.returncode != 0 or "warning: could not write the exact reads" in proc.stderr:
                    sys.exit(f"{name}: the run failed:\n{proc.stderr[-2000:]}")
                m = deviations(args.program, log, exact, profile)
                dev, strokes, stalled = m["plan"], m["strokes"], m["stalled"]
                calm = ~stalled
                inked = calm & strokes & ~np.isnan(m["ideal"])
                print(f"  {name:22s} whole run: {figures(dev[calm])} | strokes: {figures(dev[calm & strokes])}"
                      f" | {int(stalled.sum())} reads after stalls, largest "
                      f"{dev[stalled].max() if stalled.any() else 0.0:.2f}")
                print(f"  {'':22s} exact (unrounded) positions, from the plan: whole run: {figures(m['exact'][calm])}"
                      f" | strokes: {figures(m['exact'][calm & strokes])}")
                print(f"  {'':22s} strokes against the ideal path: reads {figures(m['ideal'][inked])}"
                      f" | ink (the links, after the backlash) {figures(m['ink'][inked])}")
                if name == "all" and args.program.name == "draw.arm" and calm.any():
                    met = dev[calm].max() <= 0.5
                    exact_met = m["exact"][calm].max() <= 0.5
                    print(f"  target (largest <= 0.5 mm on draw.arm): {'met' if met else 'NOT met'} by the reads,"
                          f" {'met' if exact_met else 'NOT met'} by the exact positions")


if __name__ == "__main__":
    main()
