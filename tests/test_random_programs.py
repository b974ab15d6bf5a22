"""Random programs through the whole front half: `arm check --diff` (the check, the dry run, every
help tried and every fix round) and `arm compile`, in process. Whatever the program, the answer is
exit 0, 1 or 2 with diagnostics, never an "internal error"; a program that compiles has a timeline
inside the profile's limits. The programs are made of what a user writes (spots in reach or
nearly, cube moves, flips and stacks, drawings, moves with every option, repeats, the plate, a
task called with lets), so all get through the parser and most through the dry run, where the
mutations of test_fuzz.py seldom go.

A few dozen seeded programs run in `make test`; set ARM_RANDOM_PROGRAMS=2000 for a longer run. A
failure prints the seed and the program, so it repeats. (A run of 1,450 found an `up` blended into
from a straight move whose help was a TypeError, and a scene declared late told as missing at every
command after it.)"""

import contextlib
import io
import math
import os
import random

from armscript.interpreter.cli import main
from armscript.interpreter.planning import timeline
from armscript.robot import load_robot

CASES = int(os.environ.get("ARM_RANDOM_PROGRAMS", "40"))
PROFILES = ["linear", "cubic", "quintic", "trapezoid"]


def _point(rng: random.Random) -> str:
    a, r = rng.uniform(-2.2, 2.2), rng.uniform(140, 280)
    return f"({r * math.cos(a):.0f}, {r * math.sin(a):.0f}, {rng.uniform(20, 200):.0f})"


def _options(rng: random.Random) -> str:
    out = []
    if rng.random() < 0.3:
        out.append(rng.choice(["pitch -90 deg", "pitch -45 deg", "pitch 0 deg", "pitch auto"]))
    if rng.random() < 0.2:
        out.append(rng.choice(["elbow up", "elbow down"]))
    timing = rng.random()
    if timing < 0.2:
        out.append(f"in {rng.choice([0.3, 1, 2.5, 6])} s")
    elif timing < 0.4:
        out.append(f"at {rng.choice([10, 40, 120, 300])} mm/s")
    if rng.random() < 0.2:
        out.append(f"profile {rng.choice(PROFILES)}")
    if rng.random() < 0.1:
        out.append("straight")
    return "".join(" " + o for o in out)


def random_program(rng: random.Random) -> str:
    """A program of the scene first, then its commands; cube moves take from spots that have cubes."""
    lines, commands = ['robot "openmanipulator-x"'], []
    kind = rng.choice(["moves", "cubes", "draw", "mix"])
    if rng.random() < 0.5:
        lines += ["settings {", f"  speed {rng.choice([20, 50, 80, 150])} mm/s"]
        if rng.random() < 0.5:
            lines.append(f"  pitch {rng.choice([-90, -60, -30, 0])} deg")
        if rng.random() < 0.3:
            lines.append(f"  profile {rng.choice(PROFILES)}")
        lines.append("}")
    if kind in ("cubes", "mix"):
        lines.append(f"cube size {rng.choice([20, 25, 30])} mm")
        spots = "ABCD"[:rng.randint(2, 4)]
        for k, name in enumerate(spots):
            a, r = -1.6 + k * 1.05 + rng.uniform(-0.2, 0.2), rng.uniform(150, 260)
            lines.append(f"spot {name} at ({r * math.cos(a):.0f}, {r * math.sin(a):.0f})")
        cubes = {name: 0 for name in spots}
        cubes["A"] = rng.randint(1, 3)
        lines.append(f"place {cubes['A']} cubes at A")
        for _ in range(rng.randint(1, 4)):
            a = rng.choice([name for name, n in cubes.items() if n])
            b = rng.choice([name for name in spots if name != a])
            what = rng.random()
            if what < 0.5:
                flip = rng.choice(["", " flip toward", " flip away", " flip by 180 deg"])
                commands.append(f"move cube {a} -> {b}{flip}" + rng.choice(["", "", " in 30 s", " at 40 mm/s"]))
                cubes[a], cubes[b] = cubes[a] - 1, cubes[b] + 1
            elif what < 0.7:
                commands.append(f"stack {a} onto {b}")
                cubes[a], cubes[b] = 0, cubes[b] + cubes[a]
            else:
                commands.append(f"flip cube at {a} by {rng.choice([90, 180, -90])} deg")
    if kind in ("draw", "mix"):
        lines += ["pen holder at (60, -160, 45)", f"paper at z {rng.choice([0, 10, 15, 30])} mm"]
        commands += ["pick pen", "draw on paper {"]
        for _ in range(rng.randint(1, 3)):
            if rng.random() < 0.5:
                points = [f"({rng.uniform(150, 260):.0f}, {rng.uniform(-80, 80):.0f})"
                          for _ in range(rng.randint(2, 5))]
                commands.append("  line " + " -> ".join(points) + rng.choice(["", " -> close"])
                                + rng.choice(["", "", " blend 0 mm", " blend 5 mm"])
                                + rng.choice(["", "", " at 20 mm/s"]))
            else:
                commands.append(f"  arc center ({rng.uniform(170, 240):.0f}, {rng.uniform(-60, 60):.0f}) radius "
                                f"{rng.uniform(5, 40):.0f} from {rng.choice([0, 90])} deg to "
                                f"{rng.choice([180, 360, -90])} deg")
        commands += ["}", "return pen"]
    if kind in ("moves", "mix"):
        body = []
        for _ in range(rng.randint(1, 5)):
            what = rng.random()
            if what < 0.4:
                body.append("move to " + _point(rng) + _options(rng) + rng.choice(["", "", " blend 5 mm"]))
            elif what < 0.6:
                body.append(f"move by ({rng.randint(-40, 40)}, {rng.randint(-40, 40)}, {rng.randint(-40, 40)})"
                            + _options(rng))
            elif what < 0.7:
                body.append(f"up {rng.randint(5, 50)} mm")
            elif what < 0.8:
                body.append(f"line {_point(rng)} -> {_point(rng)}" + _options(rng))
            elif what < 0.9:
                body.append(rng.choice(["grip open", "grip close", "grip 20 mm"]))
            else:
                body.append("home" + _options(rng))
        if rng.random() < 0.3:
            body = [f"repeat {rng.randint(1, 3)} {{"] + ["  " + b for b in body] + ["}"]
        commands += body
    if rng.random() < 0.3:  # the turntable, turned by its knob
        lines.append("plate center (0, 220, 30) radius 60 knob height 25")
        commands.append(rng.choice(["rotate_plate by 90 deg", "rotate_plate to 0 deg",
                                    "rotate_plate by -45 deg in 20 s"]))
    if rng.random() < 0.4:  # a task with a parameter, called with a `let` and a distance
        lines += [f"let lift = {rng.choice(['20 mm', '2 cm', '35 mm'])}", f"let p = {_point(rng)}",
                  "task hop(d) {", "  up d", "  move by (10, 0, 0)" + _options(rng), "  down d", "}"]
        commands += [f"hop({rng.choice(['lift', '10 mm', '40 mm'])})", "move to p" + _options(rng), "hop(lift)"]
    return "\n".join(lines + commands) + "\n"


def run(*argv) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(list(argv))
    return code, err.getvalue()


def test_random_programs_get_diagnostics_and_timelines_inside_the_limits_never_an_internal_error(tmp_path):
    robot = load_robot()
    (lo, hi), (g_lo, g_hi) = robot.joint_tick_limits, robot.gripper_tick_limits
    failures, compiled = [], 0
    for seed in range(CASES):
        program = random_program(random.Random(seed))
        path = tmp_path / f"random{seed}.arm"
        path.write_text(program)
        out = tmp_path / f"random{seed}.npz"
        for argv in (["check", "--diff", str(path)], ["compile", str(path), "-o", str(out)]):
            code, err = run(*argv)
            if code not in (0, 1, 2) or "internal error" in err or "Traceback" in err:
                failures.append((seed, argv[0], code, err[-600:], program))
        if out.exists():
            compiled += 1
            ticks = timeline.load(str(out)).ticks
            assert ((ticks[:, :4] >= lo) & (ticks[:, :4] <= hi)).all(), seed  # no goal outside the limits
            assert ((ticks[:, 4] >= g_lo) & (ticks[:, 4] <= g_hi)).all(), seed
    assert not failures, "\n\n".join(f"seed {s}: {c} exit {e}\n{t}\n--- program ---\n{p}"
                                     for s, c, e, t, p in failures[:3])
    assert compiled > CASES // 10, compiled  # some get all the way to a timeline
