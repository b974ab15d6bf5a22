"""``arm calibrate``: a guided calibration. The joints go limp, the user puts the arm in the
reference (zero) pose, the servos' ticks there give each joint's offset; then each joint turns a
little, slowly, and the user confirms its direction. A copy of the profile with what was measured
is written (``robot.calibration``); the profile it started from is never edited."""

from __future__ import annotations

import datetime
from pathlib import Path

import numpy as np

from armscript.robot.errors import ArmError, UsageError

CHECK_TURN_DEG = 10.0  # the small move of the direction check
READS = 5  # Present Position reads averaged at the reference pose

REFERENCE_POSE = """Put the arm in the reference pose, the profile's zero (docs/first-hour.md has pictures in words):
  - the base turned so the arm points straight forward, along the base plate's long edge;
  - the upper arm upright: its straight link vertical (a set square on the table helps);
  - the forearm level, pointing forward (a spirit level on it, or the square);
  - the gripper level, in line with the forearm.
The joints are limp now: move them by hand."""


def register(sub) -> None:
    cb = sub.add_parser("calibrate", help="measure the servo offsets at the zero pose and write a calibrated profile",
                        description="Guided calibration: the joints go limp, you put the arm in the zero pose and "
                        "press Enter; the ticks there become the offsets. Then each joint turns 10° and you say "
                        "whether it went the way the profile says. A copy of the profile with the offsets and "
                        "directions is written to -o (the packaged profile is never edited); use it with "
                        '`robot "my-arm.toml"` or --robot my-arm.toml. Without --port, on the built-in emulator.')
    cb.add_argument("-o", "--output", required=True, metavar="MY-ARM.toml", help="the calibrated profile to write")
    cb.add_argument("--port", metavar="DEVICE", help="the U2D2's serial port, or auto; default: the built-in emulator")
    cb.add_argument("--robot", default="openmanipulator-x", metavar="PROFILE",
                    help="the profile to start from (default openmanipulator-x)")
    cb.add_argument("--baud", type=int, help="baud rate (default: the profile's, 1,000,000)")
    cb.add_argument("--emulator-offsets", metavar="ID:TICKS,...",
                    help="the built-in emulator's servos mounted this far off zero (arm emulator --offsets), to "
                         "try the calibration")
    cb.set_defaults(handler=run_calibrate)


def direction_words(joint) -> str:
    """How a joint turns for a positive angle, in words a person at the arm can check."""
    if joint.axis == "z":
        return "counter-clockwise seen from above (the arm swings to its left)"
    return {"shoulder": "forward, tilting the arm down toward the front",
            "elbow": "down: the forearm tips toward the table",
            "wrist": "down: the gripper tips toward the table"}.get(joint.name, "down, toward the table")


def _ask(prompt: str) -> str:
    try:
        return input(prompt).strip().lower()
    except EOFError:
        raise UsageError("the calibration needs answers, and the input ended",
                         help="run it at a terminal, or give every answer") from None


def _yes(prompt: str) -> bool:
    while True:
        answer = _ask(prompt + " [y/n] ")
        if answer in ("y", "yes"):
            return True
        if answer in ("n", "no"):
            return False
        print("answer y or n")


def run_calibrate(args) -> int:
    from armscript.robot import calibration as cal
    from armscript.robot.files import check_output_place, write_text_atomic
    from armscript.robot.model import Robot
    from armscript.robot.profile import parse_profile, read_profile_bytes
    from armscript.robot.runtime import RunOptions, Runtime, ignore_stop_signals

    from .emulator import parse_offsets
    from .run import check_baud, open_bus

    check_baud(args.baud)
    check_output_place(args.output, "profile")
    if not args.output.endswith(".toml"):
        raise UsageError(f"-o {args.output}: a profile is a .toml file", help="for example -o my-arm.toml")
    if args.port and args.emulator_offsets:
        raise UsageError("--emulator-offsets is for the built-in emulator, not --port")
    data, source = read_profile_bytes(args.robot)
    base = parse_profile(data, source)
    if args.emulator_offsets:
        parse_offsets(args.emulator_offsets, list(base.servo_ids))  # bad usage before anything starts
    name = Path(args.output).stem
    mounted = f" with servos mounted off by {args.emulator_offsets} ticks" if args.emulator_offsets else ""
    bus, chain = open_bus(Robot(base), args.port, args.baud,
                          "no --port: the built-in emulator at {port}, standing in the zero pose" + mounted,
                          at_zero=True, offsets=args.emulator_offsets)
    joints = base.joints
    try:
        bus.open()
        bus.ping_all()
        bus.setup(base.control_period_s)
        for j in joints:
            bus.write(j.servo_id, "Torque_Enable", 0)
        print(REFERENCE_POSE)
        _ask("Press Enter when the arm is in the zero pose (Ctrl-C to stop): ")
        reads = np.array([bus.read_state().position[:4] for _ in range(READS)], dtype=float)
        ticks = np.rint(reads.mean(axis=0)).astype(np.int64)
        directions = list(base.servo.direction)
        offsets = cal.offsets_deg(base, ticks, directions)
        problems = cal.offset_problems(base, offsets)
        if problems:
            raise ArmError("; ".join(problems) + "; nothing was written",
                           help="put the arm in the zero pose and calibrate again; if a joint is right and still "
                                "reads this far off, its servo is mounted a spline tooth off or the IDs are swapped")
        print("offsets at the zero pose: " + ", ".join(f"{j.name} {o:+.2f}°" for j, o in zip(joints, offsets)))
        Runtime(None, Robot(cal.with_calibration(base, offsets, directions)), bus, RunOptions()).take_hold()
        print(f"Each joint now turns {CHECK_TURN_DEG:g}° and back, slowly. Keep clear of the arm.")
        for k, joint in enumerate(joints):
            confirmed = False
            for attempt in range(2):  # as the profile says, then the other way
                robot = Robot(cal.with_calibration(base, offsets, directions))
                runtime = Runtime(None, robot, bus, RunOptions())  # its limits are the calibrated mapping's
                _turn(runtime, robot, k, CHECK_TURN_DEG)
                seen = _yes(f"Did the {joint.name} turn {direction_words(joint)}?")
                _turn(runtime, robot, k, 0.0)
                if seen:
                    confirmed = True
                    break
                directions[k] = -directions[k]
                offsets = cal.offsets_deg(base, ticks, directions)
                if attempt == 0:
                    print(f"the {joint.name}'s direction is reversed; trying it the other way")
            if not confirmed:
                raise ArmError(f"the {joint.name} (servo {joint.servo_id}) turned neither way it should; nothing "
                               "was written", help="check that each servo has the ID the profile gives its joint "
                                                   "(`arm where` reads them) and calibrate again")
        for j in joints:
            bus.write(j.servo_id, "Torque_Enable", 0)  # limp again, in the zero pose, as it was handed over
    finally:
        bus.close()
        if chain is not None:
            chain.stop()
    stamp = datetime.date.today().isoformat()
    note = (f"Calibrated by `arm calibrate` on {stamp} from {source}: offsets measured at the zero pose "
            f"(ticks {', '.join(map(str, ticks))}), directions confirmed.")
    text = cal.calibrated_text(data, source, name, offsets, directions, note)
    if Path(args.output).exists():
        write_text_atomic(args.output + ".bak", Path(args.output).read_text(encoding="utf-8"), "backup")
    write_text_atomic(args.output, text, "profile")
    print(f"wrote {args.output}: offsets {', '.join(f'{o:+.2f}°' for o in offsets)}, directions "
          f"{', '.join(f'{d:+d}' for d in directions)}")
    print(f'use it with `robot "{args.output}"` in a program, or --robot {args.output}')
    ignore_stop_signals()
    return 0


def _turn(runtime, robot, k: int, angle_deg: float) -> None:
    """Joint ``k`` to ``angle_deg`` (the others at 0), from where the arm holds, checked and slow."""
    from ..planning.jog import plan_jog

    present = runtime.bus.read_state().position
    q0 = robot.ticks_to_joints(present[None, :4], check=False)[0]
    target = np.zeros(4)
    target[k] = np.radians(angle_deg)
    from armscript.robot import servo_map

    opening = float(servo_map.gripper_ticks_to_mm(robot.profile.gripper, present[4]))
    steps = []
    q = q0.copy()
    for j in range(4):  # one joint at a time, each a checked jog step
        if abs(target[j] - q[j]) < 1e-6:
            continue
        step = plan_jog(robot, q, opening, "joint", j, float(np.degrees(target[j] - q[j])))
        if not step.ok:
            raise ArmError(f"the direction check cannot turn the {robot.profile.joints[j].name}: {step.refused}",
                           help="put the arm in the zero pose, clear around it, and calibrate again")
        steps.append(step)
        q = step.q[-1]
    if not steps:
        return
    path = np.vstack([s.goal_ticks(robot) for s in steps])
    path[:, 4] = present[4]  # the gripper stays as it is
    runtime.play(path)
