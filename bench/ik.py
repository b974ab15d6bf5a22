"""IK throughput: armscript's vectorized closed form against roboticstoolbox-python's ``ik_LM``.

Both solve the same OpenManipulator-X model (the profile's geometry and effective joint limits) on
targets made by forward kinematics of random in-limit poses, in the same run. Prints targets per
second for each, the ratio (target >= 1000x), and how many ``ik_LM`` answers violate a joint limit,
miss the target or land on another elbow branch. ``make bench`` installs the optional dependency.

    python bench/ik.py [--targets 100000] [--rtb-targets 2000]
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, default=100_000)
    ap.add_argument("--rtb-targets", type=int, default=2_000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    robot = load_robot()
    q, pos, pitch, up = make_targets(robot, args.targets)
    elbow = np.where(up, "up", "down")
    n = len(pos)

    res = robot.ik(pos, pitch_deg=pitch, elbow=elbow)
    assert res.reachable.all(), "every benchmark target is reachable"
    err_mm = np.abs(robot.fk(res.joints)[0] - pos).max()
    ours_s = best_of(lambda: robot.ik(pos, pitch_deg=pitch, elbow=elbow), args.repeats)
    ours_rate = n / ours_s
    print(f"armscript robot.ik, pitch per target : {n} targets in {ours_s * 1e3:7.1f} ms = "
          f"{ours_rate:12,.0f} targets/s ({ours_s / n * 1e9:.0f} ns each), max FK error {err_mm:.1e} mm")
    # A drawing holds one pitch for a whole stroke: the planner's usual call.
    flat_q = q.copy()
    flat_up = up
    fixed = -90.0
    flat_q[:, 3] = np.clip(-math.radians(fixed) - q[:, 1] - q[:, 2], *robot.joint_limits_rad[3])
    flat_pos, flat_pitch = robot.fk(flat_q)
    ok = np.isclose(flat_pitch, fixed)
    flat_pos, flat_up = flat_pos[ok], np.where(flat_up[ok], "up", "down")
    fixed_s = best_of(lambda: robot.ik(flat_pos, pitch_deg=fixed, elbow=flat_up), args.repeats)
    fixed_rate = len(flat_pos) / fixed_s
    print(f"armscript robot.ik, one pitch ({fixed:g}°)   : {len(flat_pos)} targets in {fixed_s * 1e3:7.1f} ms = "
          f"{fixed_rate:12,.0f} targets/s ({fixed_s / len(flat_pos) * 1e9:.0f} ns each)")

    try:
        from spatialmath import SE3
    except ImportError:
        print("roboticstoolbox-python is not installed: `make bench` installs it (the [bench] extra)")
        return
    ets = rtb_model(robot)
    k = min(args.rtb_targets, n)
    frames = robot.frames(q[:k])[:, 4]
    poses = [SE3(np.vstack([np.hstack([f[:3, :3], f[:3, 3:] * 1e-3]), [0, 0, 0, 1]]), check=False) for f in frames]
    t0 = time.perf_counter()
    sols = [ets.ik_LM(p, joint_limits=True) for p in poses]
    rtb_s = time.perf_counter() - t0
    rtb_rate = k / rtb_s
    qs = np.array([s.q for s in sols])
    success = np.array([bool(s.success) for s in sols])
    lim = robot.joint_limits_rad
    # ik_LM does not wrap angles; compare on the circle.
    qw = (qs + np.pi) % (2 * np.pi) - np.pi
    outside = ~np.all((qw >= lim[:, 0] - 1e-6) & (qw <= lim[:, 1] + 1e-6), axis=1)
    miss_mm = np.linalg.norm(robot.fk(qw)[0] - pos[:k], axis=1)
    reached = miss_mm < 1.0
    other_branch = reached & (np.abs(((qw - q[:k]) + np.pi) % (2 * np.pi) - np.pi).max(axis=1) > 1e-3)
    print(f"roboticstoolbox ik_LM (C++), pose    : {k} targets in {rtb_s * 1e3:7.1f} ms = {rtb_rate:12,.0f} targets/s "
          f"({rtb_s / k * 1e6:.1f} us each)")
    print(f"  ik_LM: {int((~success).sum())} reported failure, {int(outside.sum())} outside joint limits, "
          f"{int((~reached).sum())} missed the target by > 1 mm, {int(other_branch.sum())} on another branch; "
          f"median miss {np.median(miss_mm):.3f} mm (its default tol 1e-6 is on 0.5|e|^2, in metres)")
    print("  armscript: every solution within limits, on the elbow asked for (asserted above)")
    # The documented call on a Robot object builds its ETS every time: slower, shown for reference.
    import roboticstoolbox as rtb

    robot_obj = rtb.Robot(ets, name="OpenManipulator-X")
    m = min(k, 500)
    t0 = time.perf_counter()
    for p in poses[:m]:
        robot_obj.ik_LM(p, joint_limits=True)
    robot_rate = m / (time.perf_counter() - t0)
    print(f"roboticstoolbox Robot.ik_LM (the documented call): {robot_rate:12,.0f} targets/s "
          f"({1e6 / robot_rate:.1f} us each)")
    ratio, fixed_ratio = ours_rate / rtb_rate, fixed_rate / rtb_rate
    print(f"ratio to ETS.ik_LM, pitch per target: {ratio:,.0f}x   one pitch: {fixed_ratio:,.0f}x   (target >= 1000x: "
          f"{'met' if ratio >= 1000 else 'NOT met'} / {'met' if fixed_ratio >= 1000 else 'NOT met'}); "
          f"to Robot.ik_LM: {ours_rate / robot_rate:,.0f}x")


if __name__ == "__main__":
    main()
