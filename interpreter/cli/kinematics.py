"""``arm fk`` and ``arm ik``: the kinematics at the command line (single targets or CSV batches)."""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys

import numpy as np

from armscript.robot import FRAME_NAMES, load_robot
from armscript.robot.errors import ServoRangeError, UsageError
from armscript.robot.files import atomic_output, refuse_overwriting
from armscript.robot.model import base_direction_help, format_intervals_deg

from .args import finite_float, pitch_deg


def register(sub) -> None:
    fk = sub.add_parser("fk", help="forward kinematics: tool position and pitch from four joints",
                        description="Tool position (mm) and pitch (deg) for joint values: ticks by "
                        "default (what `arm where` prints), degrees with --deg, radians with --rad.")
    fk.add_argument("joints", nargs=4, type=finite_float, metavar="J",
                    help="joint 1-4 value (ticks, or deg with --deg, rad with --rad)")
    unit = fk.add_mutually_exclusive_group()
    unit.add_argument("--deg", action="store_true", help="the joint values are degrees (0 0 0 0: the zero pose)")
    unit.add_argument("--rad", action="store_true", help="the joint values are radians")
    fk.add_argument("--json", action="store_true", help="print JSON with every frame")
    fk.add_argument("--robot", default="openmanipulator-x", help="profile name or .toml path")
    fk.set_defaults(handler=run_fk)

    ik = sub.add_parser("ik", help="inverse kinematics: joints and ticks for a tool position",
                        description="Joint angles and ticks for a tool point X Y Z (mm) at a gripper "
                        "pitch; exit 1 with the reason and the reachable pitches when there is none.")
    ik.add_argument("xyz", nargs="*", type=finite_float, metavar="X Y Z", help="target in mm (robot frame)")
    ik.add_argument("--pitch", type=pitch_deg, default=0.0, metavar="DEG",
                    help="gripper pitch: 0 horizontal, -90 pointing down (default 0)")
    ik.add_argument("--elbow", choices=["up", "down"], default="up")
    ik.add_argument("--json", action="store_true")
    ik.add_argument("--batch", metavar="IN.csv", help="CSV with columns x,y,z[,pitch_deg[,elbow]]")
    ik.add_argument("-o", "--output", metavar="OUT.csv", help="where --batch writes its results (default stdout)")
    ik.add_argument("--robot", default="openmanipulator-x", help="profile name or .toml path")
    ik.set_defaults(handler=run_ik)


def run_fk(args) -> int:
    robot = load_robot(args.robot)
    values = np.array([args.joints])
    if args.rad or args.deg:
        q = np.radians(values) if args.deg else values
        robot.joints_to_ticks(q)  # refuses angles outside the limits
    else:
        if not np.all(values == np.rint(values)):
            raise UsageError("ticks are whole numbers", help="use --deg (or --rad) for joint angles")
        q = robot.ticks_to_joints(values)
        try:
            robot.joints_to_ticks(q)
        except ServoRangeError as exc:  # `arm fk 0 0 0 0` meant as degrees reads as ticks
            zero = robot.profile.servo.zero_tick
            raise ServoRangeError(exc.message, exc.index, exc.joint,
                                  help=f"the values are ticks ({zero} is 0°): give --deg for degrees") from None
    pos, pitch = robot.fk(q)
    frames = robot.frames(q)[0]
    ticks = robot.joints_to_ticks(q)[0]
    if args.json:
        out = {
            "x": round(float(pos[0, 0]), 6), "y": round(float(pos[0, 1]), 6), "z": round(float(pos[0, 2]), 6),
            "pitch_deg": round(float(pitch[0]), 6),
            "joints_rad": [round(float(v), 9) for v in q[0]],
            "ticks": [int(t) for t in ticks],
            "frames": {name: {"position_mm": [round(float(v), 6) for v in frames[i, :3, 3]],
                              "rotation": [[round(float(v), 9) for v in row] for row in frames[i, :3, :3]]}
                       for i, name in enumerate(FRAME_NAMES)},
        }
        print(json.dumps(out, indent=2))
        return 0
    print(f"tool   x {pos[0, 0]:9.2f} mm   y {pos[0, 1]:9.2f} mm   z {pos[0, 2]:9.2f} mm   pitch {pitch[0]:7.2f}°")
    print("joints " + "  ".join(f"j{i + 1} {math.degrees(v):8.2f}°" for i, v in enumerate(q[0])))
    print("ticks  " + "  ".join(f"j{i + 1} {t:5d}" for i, t in enumerate(ticks)))
    for i, name in enumerate(FRAME_NAMES):
        x, y, z = frames[i, :3, 3]
        print(f"  {name:<8} ({x:8.2f}, {y:8.2f}, {z:8.2f}) mm")
    return 0


def run_ik(args) -> int:
    robot = load_robot(args.robot)
    if args.batch:
        if args.xyz:
            raise UsageError("give either X Y Z or --batch, not both")
        return _run_ik_batch(robot, args)
    if len(args.xyz) != 3:
        raise UsageError(f"expected X Y Z in mm, got {len(args.xyz)} numbers", help="e.g. arm ik 200 0 100 --pitch -60")
    if args.output is not None:
        raise UsageError("-o goes with --batch")
    res = robot.ik([args.xyz], pitch_deg=args.pitch, elbow=args.elbow)
    ok = bool(res.reachable[0])
    intervals = res.pitch_intervals_deg[0]
    reason = res.reason(0) if not ok else ""
    if ok and robot.profile.collision is not None:  # joint angles that put the arm into itself
        reason = _inside_the_arm(robot, res.joints[0])
        ok = not reason
    if args.json:
        out = {"target_mm": args.xyz, "pitch_deg": args.pitch, "elbow": args.elbow, "reachable": ok,
               "reachable_pitch_deg": [list(iv) for iv in intervals]}
        if ok:
            out["joints_rad"] = [round(float(v), 9) for v in res.joints[0]]
            out["joints_deg"] = [round(math.degrees(float(v)), 6) for v in res.joints[0]]
            out["ticks"] = [int(t) for t in res.ticks[0]]
        else:
            out["reason"] = reason
        print(json.dumps(out, indent=2))
        return 0 if ok else 1
    if ok:
        print("joints " + "  ".join(f"j{i + 1} {math.degrees(v):8.2f}° ({v:+.4f} rad)" for i, v in enumerate(res.joints[0])))
        print("ticks  " + "  ".join(f"j{i + 1} {t:5d}" for i, t in enumerate(res.ticks[0])))
        return 0
    x, y, z = args.xyz
    sys.stderr.write(f"error: ({x:g}, {y:g}, {z:g}) mm is out of reach with elbow {args.elbow}\n"
                     f"  reason: {reason}\n")
    if reason.startswith("inside"):
        sys.stderr.write("  help: choose a target the arm can reach without folding into itself: further from "
                         "the base, or higher\n")
    elif intervals:
        sys.stderr.write(f"  help: reachable with pitch {format_intervals_deg(intervals)}\n")
    elif base_direction_help(robot, args.xyz):
        sys.stderr.write(f"  help: {base_direction_help(robot, args.xyz)}\n")
    else:
        other = "down" if args.elbow == "up" else "up"
        alt = robot.pitch_intervals([args.xyz], other)[0]
        if alt:
            sys.stderr.write(f"  help: no pitch reaches it with elbow {args.elbow}; with elbow {other}: "
                             f"pitch {format_intervals_deg(alt)}\n")
        else:
            sys.stderr.write("  help: no pitch and no elbow reaches this point; move it closer to the robot\n")
    return 1


def _inside_the_arm(robot, joints_rad) -> str:
    """Why these joint angles put one part of the arm into another ("" when they do not)."""
    from armscript.robot.collision import self_distances

    model = robot.profile.collision
    frames = robot.frames(np.asarray(joints_rad, dtype=float)[None, :])
    d, pairs = self_distances(model, frames, [robot.profile.gripper.opening_mm[0]])
    k = int(np.argmin(d[0]))
    if d[0, k] >= 0:
        return ""
    i, j = pairs[k]
    names = [link.name.replace("_", " ") for link in model.links]
    where = "inside the robot's base" if "base" in (names[i], names[j]) else "inside the arm itself"
    return f"{where}: the {names[j]} would be {-d[0, k]:.0f} mm into the {names[i]}"


_BATCH_COLUMNS = ["x", "y", "z", "pitch_deg", "elbow", "reachable", "j1_rad", "j2_rad", "j3_rad", "j4_rad",
                  "t1", "t2", "t3", "t4", "reason"]


def _run_ik_batch(robot, args) -> int:
    if args.output is not None:  # before anything is read: an empty path, or the input itself, is bad usage
        refuse_overwriting(args.output, [args.batch], "output")
    try:
        with open(args.batch, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"cannot read {args.batch}: {getattr(exc, 'strerror', None) or exc}") from None
    if not rows:
        raise UsageError(f"{args.batch}: no rows", help="the first line is a header: x,y,z[,pitch_deg[,elbow]]")
    targets, pitches, elbows = [], [], []
    for line, row in enumerate(rows, start=2):
        try:
            targets.append([finite_float(row["x"] or ""), finite_float(row["y"] or ""), finite_float(row["z"] or "")])
            pitches.append(pitch_deg(row["pitch_deg"]) if row.get("pitch_deg") else args.pitch)
        except (KeyError, TypeError):
            raise UsageError(f"{args.batch}:{line}: expected numbers in columns x, y, z (and pitch_deg)",
                             help="the first line is a header: x,y,z[,pitch_deg[,elbow]]") from None
        except argparse.ArgumentTypeError as exc:
            raise UsageError(f"{args.batch}:{line}: {exc}",
                             help="columns x, y, z (mm) and pitch_deg (-180 to 180) take finite numbers") from None
        elbow = (row.get("elbow") or args.elbow).strip()
        if elbow not in ("up", "down"):
            raise UsageError(f"{args.batch}:{line}: elbow must be 'up' or 'down', not {elbow!r}")
        elbows.append(elbow)
    res = robot.ik(np.array(targets), pitch_deg=np.array(pitches), elbow=np.array(elbows))
    def write(out) -> None:
        w = csv.writer(out, lineterminator="\n")
        w.writerow(_BATCH_COLUMNS)
        for i in range(len(targets)):
            ok = bool(res.reachable[i])
            q = [f"{v:.9f}" if ok else "" for v in res.joints[i]]
            t = [str(int(v)) if ok else "" for v in res.ticks[i]]
            w.writerow([*(f"{v:g}" for v in targets[i]), f"{pitches[i]:g}", elbows[i], int(ok), *q, *t,
                        res.reason(i) or ""])

    if args.output is None:
        write(sys.stdout)
    else:  # whole or not at all: an old file at the path stays as it was on any failure
        with atomic_output(args.output, "output") as tmp:
            with open(tmp, "w", newline="", encoding="utf-8") as out:
                write(out)
    bad = int((~res.reachable).sum())
    if bad:
        sys.stderr.write(f"{bad} of {len(targets)} targets are out of reach (see the reason column)\n")
    return 1 if bad else 0
