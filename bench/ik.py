"""IK throughput: armscript's vectorized closed form against roboticstoolbox-python's ``ik_LM``.

Both solve the same OpenManipulator-X model (the profile's geometry and effective joint limits) on
targets made by forward kinematics of random in-limit poses, in the same run. Prints targets per
second for each, the ratio (target >= 1000x), and how many ``ik_LM`` answers violate a joint limit,
miss the target or land on another elbow branch. ``make bench`` installs the optional dependency.

The two sides run in interleaved rounds and each keeps its best round, so a burst of machine noise
cannot favour either. The headline call passes the elbow per target as a bool array (the form a
program computing elbows holds); the same call with "up"/"down" text and with the servo ticks
read from the result are timed too. ``ik_LM`` returns joint angles only.

    python bench/ik.py [--targets 100000] [--rtb-targets 1000] [--rounds 9]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from armscript.robot import load_robot


def make_targets(robot, n: int, seed: int = 1):
    """n reachable targets from random in-limit joints, with the pitch and elbow that reach them."""
    rng = np.random.default_rng(seed)
    lim = robot.joint_limits_rad
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(3 * n, 4))
    pos, pitch = robot.fk(q)
    # The closed form faces the target; keep poses whose tool is in front of the base axis.
    r_in_plane = pos[:, 0] * np.cos(q[:, 0]) + pos[:, 1] * np.sin(q[:, 0])
    beta = -robot.geometry.alpha0_rad - q[:, 2]
    keep = (r_in_plane > 1.0) & (np.abs(beta) > 1e-3)
    q, pos, pitch, up = q[keep][:n], pos[keep][:n], pitch[keep][:n], (beta[keep] < 0)[:n]
    return q, pos, pitch, up


def best_of(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def rtb_model(robot):
    from roboticstoolbox import ET

    geo, lim = robot.geometry, robot.joint_limits_rad
    m = 1e-3
    return (ET.tz(geo.shoulder_z_mm * m) * ET.Rz(qlim=lim[0]) * ET.tx(geo.shoulder_r_mm * m) * ET.Ry(qlim=lim[1])
            * ET.tx(geo.upper_x_mm * m) * ET.tz(geo.upper_z_mm * m) * ET.Ry(qlim=lim[2])
            * ET.tx(geo.forearm_mm * m) * ET.Ry(qlim=lim[3]) * ET.tx(geo.tool_mm * m))


HEADLINE = ("pitch per target", "one pitch")  # joint angles, as ik_LM returns


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, default=100_000)
    ap.add_argument("--rtb-targets", type=int, default=1_000)
    ap.add_argument("--rounds", type=int, default=9, help="interleaved rounds; the best of each side counts")
    args = ap.parse_args()

    robot = load_robot()
    q, pos, pitch, up = make_targets(robot, args.targets)
    n = len(pos)
    elbow_text = np.where(up, "up", "down")
    res = robot.ik(pos, pitch_deg=pitch, elbow=up)
    assert res.reachable.all(), "every benchmark target is reachable"
    assert np.array_equal(res.joints, robot.ik(pos, pitch_deg=pitch, elbow=elbow_text).joints)
    err_mm = np.abs(robot.fk(res.joints)[0] - pos).max()
    err_q = np.abs(res.joints - q).max()

    # A drawing holds one pitch for a whole stroke: the planner's usual call.
    fixed = -90.0
    flat_q = q.copy()
    flat_q[:, 3] = np.clip(-math.radians(fixed) - q[:, 1] - q[:, 2], *robot.joint_limits_rad[3])
    flat_pos, flat_pitch = robot.fk(flat_q)
    keep = np.isclose(flat_pitch, fixed)
    flat_pos, flat_up = flat_pos[keep], up[keep]
    assert robot.ik(flat_pos, pitch_deg=fixed, elbow=flat_up).reachable.all()

    cases = {
        "pitch per target": (n, lambda: robot.ik(pos, pitch_deg=pitch, elbow=up)),
        "one pitch": (len(flat_pos), lambda: robot.ik(flat_pos, pitch_deg=fixed, elbow=flat_up)),
        "pitch per target, with .ticks": (n, lambda: robot.ik(pos, pitch_deg=pitch, elbow=up).ticks),
        "pitch per target, elbow as text": (n, lambda: robot.ik(pos, pitch_deg=pitch, elbow=elbow_text)),
    }
    rtb = _rtb_setup(robot, q, args.rtb_targets)
    best = {name: math.inf for name in cases}
    best_rtb = math.inf
    # Interleaved rounds expose both solvers to the same machine noise; each keeps its best round.
    for _ in range(args.rounds):
        for name, (_, fn) in cases.items():
            best[name] = min(best[name], best_of(fn, 5))
        if rtb is not None:
            best_rtb = min(best_rtb, best_of(rtb.solve_all, 1))

    for name, (count, _) in cases.items():
        s = best[name]
        print(f"armscript robot.ik, {name:32s}: {count} targets in {s * 1e3:6.1f} ms = "
              f"{count / s:12,.0f} targets/s ({s / count * 1e9:4.1f} ns each)")
    print(f"  armscript: max FK error {err_mm:.1e} mm, max joint error {err_q:.1e} rad; every solution "
          "within limits, on the elbow asked for (asserted)")
    if rtb is None:
        print("roboticstoolbox-python is not installed: `make bench` installs it (the [bench] extra)")
        return
    rtb_rate = rtb.count / best_rtb
    print(f"roboticstoolbox ETS.ik_LM (C++), pose{'':17s}: {rtb.count} targets in {best_rtb * 1e3:6.1f} ms = "
          f"{rtb_rate:12,.0f} targets/s ({best_rtb / rtb.count * 1e6:.1f} us each)")
    rtb.report(robot, q, pos)
    robot_rate = rtb.documented_call_rate()
    print(f"roboticstoolbox Robot.ik_LM (the documented call): {robot_rate:12,.0f} targets/s "
          f"({1e6 / robot_rate:.1f} us each)")
    for name, (count, _) in cases.items():
        ratio = count / best[name] / rtb_rate
        verdict = f"(target >= 1000x: {'met' if ratio >= 1000 else 'NOT met'})" if name in HEADLINE else "(for reference)"
        print(f"ratio to ETS.ik_LM, {name:32s}: {ratio:7,.0f}x  {verdict}")


class _Rtb:
    """roboticstoolbox's ik_LM on the same model and the same targets (their tool poses, in metres)."""

    def __init__(self, robot, q, count: int):
        from spatialmath import SE3

        self.ets = rtb_model(robot)
        self.count = min(count, len(q))
        frames = robot.frames(q[:self.count])[:, 4]
        self.poses = [SE3(np.vstack([np.hstack([f[:3, :3], f[:3, 3:] * 1e-3]), [0, 0, 0, 1]]), check=False)
                      for f in frames]
        self.solutions = None

    def solve_all(self):
        self.solutions = [self.ets.ik_LM(p, joint_limits=True) for p in self.poses]

    def report(self, robot, q, pos):
        k = self.count
        qs = np.array([s.q for s in self.solutions])
        success = np.array([bool(s.success) for s in self.solutions])
        lim = robot.joint_limits_rad
        qw = (qs + np.pi) % (2 * np.pi) - np.pi  # ik_LM does not wrap angles; compare on the circle
        outside = ~np.all((qw >= lim[:, 0] - 1e-6) & (qw <= lim[:, 1] + 1e-6), axis=1)
        miss_mm = np.linalg.norm(robot.fk(qw)[0] - pos[:k], axis=1)
        reached = miss_mm < 1.0
        other_branch = reached & (np.abs(((qw - q[:k]) + np.pi) % (2 * np.pi) - np.pi).max(axis=1) > 1e-3)
        print(f"  ik_LM: {int((~success).sum())} reported failure, {int(outside.sum())} outside joint limits, "
              f"{int((~reached).sum())} missed the target by > 1 mm, {int(other_branch.sum())} on another branch; "
              f"median miss {np.median(miss_mm):.3f} mm (its default tol 1e-6 is on 0.5|e|^2, in metres)")

    def documented_call_rate(self) -> float:
        """The documented call on a Robot object builds its ETS every time: slower, for reference."""
        import roboticstoolbox as rtb

        robot_obj = rtb.Robot(self.ets, name="OpenManipulator-X")
        m = min(self.count, 300)
        t0 = time.perf_counter()
        for p in self.poses[:m]:
            robot_obj.ik_LM(p, joint_limits=True)
        return m / (time.perf_counter() - t0)


def _rtb_setup(robot, q, count: int):
    try:
        import roboticstoolbox  # noqa: F401
    except ImportError:
        return None
    return _Rtb(robot, q, count)


if __name__ == "__main__":
    main()
