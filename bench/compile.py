"""Compile a long drawing (>= 60,000 samples) and compare with the CLI's own start-up, same run.

Prints samples per second and the ratio of compile time to `arm --version` start-up time
(target <= 2x; the two run in turn, nine times, and the pairs' median ratio is the verdict; the
package's bytecode is compiled first, as an install has it), and checks that `arm check` does
not import matplotlib. Then the check's cost per line: `arm check` of programs of N and 5N lines of `wait` (the start-up subtracted), which must be
linear (per line, the second costs at most 1.2x the first) and is reported in ms per line.

    python bench/compile.py [--lines 10000]
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DRAWING = """robot "openmanipulator-x"
pen holder at (60, -160, 45)
paper at z 15 mm
settings {
  speed 10 mm/s
  pen lift 10 mm
}
pick pen
repeat 3 {
  draw on paper {
    arc center (200, 0) radius 40 from 0 deg to 720 deg
    line (160, -60) -> (240, -60) -> (240, 60) -> (160, 60) -> close
    arc center (200, 0) radius 20 from 0 deg to 720 deg
    line (170, -50) -> (230, -50) -> (230, 50) -> (170, 50) -> close
    arc center (200, 0) radius 50 from 0 deg to 360 deg
  }
}
return pen
"""


def timed(cmd, repeats=5) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def timed_pairs(first, second, repeats=9) -> tuple[float, float, float]:
    """Medians (s) of two commands run in turn (first, second, first, ...), so both meet the
    machine in the same moods, and the median of the pairs' ratios second / first."""
    a, b = [], []
    for _ in range(repeats):
        a.append(timed(first, repeats=1))
        b.append(timed(second, repeats=1))
    return statistics.median(a), statistics.median(b), statistics.median(y / x for x, y in zip(a, b))


def check_per_line(arm, tmp: Path, lines: int, startup: float) -> tuple[float, float]:
    """(ms per line at N lines, at 5N lines) of `arm check`, start-up subtracted."""
    out = []
    for n in (lines, 5 * lines):
        prog = tmp / f"waits{n}.arm"
        prog.write_text('robot "openmanipulator-x"\n' + "wait 1 ms\n" * n)
        out.append(max(0.0, timed(arm + ["check", str(prog)], repeats=1) - startup) * 1000 / n)
    return out[0], out[1]


def collision_share(program: Path) -> tuple[float, float]:
    """(the collision check's time, the rest of `arm check`'s in-process work), both s, best of 3,
    for one program."""
    from armscript.interpreter.language.checker import check
    from armscript.interpreter.language.parser import parse
    from armscript.interpreter.planning import collisions, dryrun

    text = program.read_text()
    rest, coll = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        checked = check(parse(text, str(program)).program).program
        d = dryrun.dry_run(checked)
        t1 = time.perf_counter()
        collisions.check_collisions(checked, d.plan, d.samples)
        coll.append(time.perf_counter() - t1)
        rest.append(t1 - t0 - coll[-1])  # dry_run already ran the check once
    return min(coll), min(rest)


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--lines", type=int, default=10_000)
    args = ap.parse_args()
    arm = [sys.executable, "-m", "armscript.interpreter"]
    # the bytecode an install has (the Makefile compiles it once): where PYTHONDONTWRITEBYTECODE is
    # set, a module edited since is compiled from its source at every start, which is not the CLI's cost
    root = Path(__file__).resolve().parent.parent
    folders = [str(root / d) for d in ("interpreter", "robot", "grammar")]
    subprocess.run([sys.executable, "-m", "compileall", "-q", *folders], check=True, capture_output=True)
    with tempfile.TemporaryDirectory() as tmp:
        prog = Path(tmp) / "long.arm"
        prog.write_text(DRAWING)
        out = Path(tmp) / "long.npz"
        timed(arm + ["compile", str(prog), "-o", str(out)], repeats=1)  # the grammar's cache, the page cache
        startup, compile_s, ratio = timed_pairs(arm + ["--version"], arm + ["compile", str(prog), "-o", str(out)])
        from armscript.interpreter.planning import timeline

        n = len(timeline.load(str(out)))
        assert n >= 60_000, n
        check_imports = subprocess.run(arm[:1] + ["-X", "importtime", "-m", "armscript.interpreter", "check",
                                                  str(prog)], capture_output=True, text=True).stderr
        small, large = check_per_line(arm, Path(tmp), args.lines, startup)
    print(f"samples: {n:,}")
    print(f"CLI start-up (arm --version): {startup * 1000:.0f} ms")
    print(f"arm compile (whole process):  {compile_s * 1000:.0f} ms = {n / compile_s:,.0f} samples/s")
    print(f"ratio compile / start-up: {ratio:.2f} (the median of 9 pairs run in turn; "
          f"target <= 2: {'met' if ratio <= 2 else 'NOT met'})")
    heavy = [m for m in ("matplotlib", "scipy", "pandas") if f" {m}" in check_imports]
    print(f"arm check imports matplotlib: {'yes (BAD)' if 'matplotlib' in heavy else 'no'}")
    cubes = Path(__file__).parent.parent / "programs" / "cubes.arm"
    coll, rest = collision_share(cubes)
    whole = timed(arm + ["check", str(cubes)])
    share = coll / max(whole - coll, 1e-9)
    print(f"collision check of programs/cubes.arm: {coll * 1000:.0f} ms; it adds {share:.0%} to `arm check "
          f"programs/cubes.arm` ({whole * 1000:.0f} ms, the whole process; budget 30%: "
          f"{'met' if share <= 0.3 else 'NOT met'}), {coll / max(rest, 1e-9):.0%} to its work after start-up")
    linear = large <= 1.2 * small
    print(f"arm check per line: {small:.3f} ms at {args.lines:,} lines, {large:.3f} ms at {5 * args.lines:,} "
          f"(linear: {'yes' if linear else 'NO'}; budget 0.2 ms per line: {'met' if large <= 0.2 else 'NOT met'})")


if __name__ == "__main__":
    main()
