"""``arm where``: the arm's present pose, read from the servos, and the `.arm` line that reproduces it."""

from __future__ import annotations

import json
import math
import time

WATCH_PERIOD_S = 0.2


def register(sub) -> None:
    wh = sub.add_parser("where", help="the arm's present pose: ticks, joint angles, the tool, and the line for it",
                        description="Read every servo's Present Position (nothing is written: torque stays as it "
                        "is) and print the ticks, the joint angles (deg), the tool point (x, y, z) mm and pitch, "
                        "the gripper's opening, and the `move to` line that reproduces the pose. Without --port, on "
                        "the built-in emulator.")
    wh.add_argument("--port", metavar="DEVICE", help="the U2D2's serial port, or auto (the one U2D2 present); "
                    "default: the built-in emulator")
    wh.add_argument("--robot", default="openmanipulator-x", help="robot profile name or .toml path")
    wh.add_argument("--baud", type=int, help="baud rate (default: the profile's, 1,000,000)")
    wh.add_argument("--json", action="store_true", help="one JSON object (a line per reading with --watch)")
    wh.add_argument("--watch", action="store_true", help="read again every 0.2 s until Ctrl-C")
    wh.set_defaults(handler=run_where)


def pose_report(robot, ticks) -> dict:
    """What ``arm where`` says about servo ticks (5,): joints in the profile's order, then the gripper."""
    import numpy as np

    from armscript.robot import servo_map

    ticks = np.asarray(ticks, dtype=np.int64)
    q = robot.ticks_to_joints(ticks[None, :4], check=False)[0]
    tool, pitch = robot.fk(q[None, :])
    tool, pitch = tool[0], float(pitch[0])
    lim = robot.joint_limits_rad
    outside = [robot.profile.joints[j].name for j in range(4) if not lim[j, 0] - 1e-9 <= q[j] <= lim[j, 1] + 1e-9]
    elbow = robot.elbow_of(q)
    opening = float(servo_map.gripper_ticks_to_mm(robot.profile.gripper, ticks[4]))
    x, y, z = (round(float(v), 1) + 0.0 for v in tool)
    line = f"move to ({x:g}, {y:g}, {z:g}) pitch {round(pitch, 1) + 0.0:g} deg elbow {elbow}"
    return {"ticks": [int(t) for t in ticks], "joints_deg": [round(math.degrees(v), 2) for v in q],
            "tool_mm": [x, y, z], "pitch_deg": round(pitch, 2), "elbow": elbow, "gripper_mm": round(opening, 1),
            "outside_limits": outside, "line": line}


def _text(report: dict, robot) -> str:
    names = [j.name for j in robot.profile.joints[:4]]
    joints = "  ".join(f"{n} {d:7.2f}°" for n, d in zip(names, report["joints_deg"]))
    ticks = "  ".join(f"{t:5d}" for t in report["ticks"])
    x, y, z = report["tool_mm"]
    out = [f"joints  {joints}", f"ticks   {ticks}  (servos {', '.join(map(str, robot.profile.servo_ids))})",
           f"tool    ({x:g}, {y:g}, {z:g}) mm, pitch {report['pitch_deg']:g}°, elbow {report['elbow']}; "
           f"gripper {report['gripper_mm']:g} mm open",
           f"line    {report['line']}"]
    if report["outside_limits"]:
        out.append(f"warning: outside the profile's limits: {', '.join(report['outside_limits'])} (moved by hand?)")
    play = [(j.name, math.degrees(p) / 2) for j, p in zip(robot.profile.joints[:4], robot.profile.servo.backlash_rad)
            if p > 0]
    if play:  # the encoders see the motors; which side of its play a link is, no read says
        out.append("note    these are the motors' angles: each link may be up to half its play off, on the side "
                   "it was last driven from (" + ", ".join(f"{n} {d:.2f}°" for n, d in play) + "); `arm jog` "
                   "knows the side after its first step and shows the links")
    return "\n".join(out)


def run_where(args) -> int:
    from armscript.robot import load_robot

    from .run import check_baud, open_bus

    check_baud(args.baud)
    robot = load_robot(args.robot)
    bus, chain = open_bus(robot, args.port, args.baud,
                          "no --port: reading the built-in emulator (at {port}, the arm at its home pose)")
    try:
        bus.open()
        bus.ping_all()
        while True:
            ticks = [bus.read(sid, "Present_Position") for sid in robot.profile.servo_ids]
            report = pose_report(robot, ticks)
            print(json.dumps(report) if args.json else _text(report, robot), flush=True)
            if not args.watch:
                return 0
            time.sleep(WATCH_PERIOD_S)
            if not args.json:
                print()
    except KeyboardInterrupt:
        return 0
    finally:
        bus.close()
        if chain is not None:
            chain.stop()
