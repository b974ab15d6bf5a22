"""Running a timeline on the arm: validate, approach the first pose, stream goals at the control
period, settle where the plan says so (the report's §2.4/§3.2 correction), stop safely.

The runtime talks to servos only through ``DynamixelBus`` (the SDK). Every goal it sends is inside
the profile's limits: the timeline is validated before anything moves, and the approach and the
correction goals are clipped to the limits.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from . import servo_map
from .bus import BusError, DynamixelBus
from .errors import ArmError


APPROACH_ROW = -1  # the row logged for goals sent and positions read on the way to the first pose


@dataclass
class RunOptions:
    release: bool = False  # torque off at the end (default: hold)
    progress: str = "auto"  # auto | line | json | none
    settle_tolerance_ticks: int = 2
    settle_timeout_s: float = 1.0
    approach_speed_share: float = 0.25  # of the servo's top speed, for the move to the first pose
    hardware_check_every: int = 10  # cycles between Hardware Error Status reads
    grip_tolerance_mm: float = 4.0
    time_scale: float = 1.0  # > 1 only against the built-in emulator running as fast (ScaledClock)


@dataclass
class SettleResult:
    row: int
    line: str
    error_ticks: np.ndarray  # (4,) after correction
    error_mm: float
    tries: int


@dataclass
class RunReport:
    completed: bool
    stop_reason: str = ""
    stopped_at: str = ""
    duration_s: float = 0.0
    cycles: int = 0
    lateness_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    settles: list = field(default_factory=list)
    max_deviation_mm: float = 0.0
    sent_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sent: np.ndarray = field(default_factory=lambda: np.zeros((0, 5), dtype=np.int32))
    sent_row: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))
    read_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    read: np.ndarray = field(default_factory=lambda: np.zeros((0, 5), dtype=np.int32))
    read_row: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))
    warnings: list = field(default_factory=list)
    missed_reads: int = 0  # state reads that failed after the bus's retries and were tried again

    @property
    def exit_code(self) -> int:
        return 0 if self.completed else 1

    def lateness_ms(self, q: float) -> float:
        return float(np.percentile(self.lateness_s, q) * 1000) if self.lateness_s.size else 0.0

    def save_log(self, path: str, meta: dict) -> None:
        np.savez_compressed(path, sent_t=self.sent_t, sent=self.sent, sent_row=self.sent_row, read_t=self.read_t,
                            read=self.read, read_row=self.read_row, lateness_s=self.lateness_s,
                            meta_json=np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8))


class RunStopped(ArmError):
    pass


class Runtime:
    """Plays one timeline through one bus. ``hooks`` may have ``on_grip(width_mm)`` and
    ``on_release()``: the built-in emulator uses them to put the gripped object between the fingers."""

    def __init__(self, timeline, robot, bus: DynamixelBus, options: RunOptions | None = None, hooks=None,
                 out=sys.stderr):
        self.t = timeline
        self.robot = robot
        self.profile = robot.profile
        self.bus = bus
        self.opt = options or RunOptions()
        self.hooks = hooks
        self.out = out
        self.stop_event = threading.Event()
        self.period = self.profile.control_period_s / self.opt.time_scale  # wall-clock seconds per row
        self._sent_t, self._sent, self._sent_row = [], [], []
        self._read_t, self._read, self._read_row = [], [], []
        self._lateness = []
        self._last_progress = 0.0
        self.missed_reads = 0
        self._t0 = 0.0
        self._lo, self._hi = robot.joint_tick_limits
        self._glo, self._ghi = robot.gripper_tick_limits

    # -- safety -----------------------------------------------------------------------------------
    def _safe(self, ticks) -> np.ndarray:
        """Goals clipped into the profile's limits (joints) and the gripper's stroke."""
        t = np.array(ticks, dtype=np.int64)
        t[:4] = np.clip(t[:4], self._lo, self._hi)
        t[4] = min(max(t[4], self._glo), self._ghi)
        return t

    def _send(self, ticks, row: int) -> None:
        goal = self._safe(ticks)
        self.bus.write_goals(goal)
        self._sent_t.append(time.perf_counter() - self._t0)
        self._sent.append(goal)
        self._sent_row.append(row)

    MAX_MISSED_READS = 3  # cycles in a row whose state read fails (after the bus's own retries)

    def _read_state(self, row: int):
        for missed in range(self.MAX_MISSED_READS):
            try:
                state = self.bus.read_state()
                break
            except BusError as exc:
                if "went away" in exc.message or missed == self.MAX_MISSED_READS - 1:
                    raise
                self.missed_reads += 1
                time.sleep(self.period)
        self._read_t.append(state.t_s - self._t0)
        self._read.append(state.position.copy())
        self._read_row.append(row)
        return state

    # -- the run ----------------------------------------------------------------------------------
    def run(self) -> RunReport:
        report = RunReport(completed=False)
        self._t0 = time.perf_counter()
        self.current_row = row = 0
        try:
            self.bus.open()
            self.bus.ping_all()
            self.bus.setup(self.period)
            state = self.bus.read_state()
            present = state.position
            self.bus.write_goals(self._safe(present))  # torque on holds where it is
            self.bus.torque(True)
            self._approach(present)
            row = self._stream(report)
            self._progress(row, force=True)
            report.completed = not self.stop_event.is_set()
            if self.stop_event.is_set():
                report.stop_reason = "interrupted"
                report.stopped_at = self.t.line_of(row)
                self._hold(row)
            elif self.opt.release:
                self.bus.torque(False)
        except BusError as exc:
            report.stop_reason = exc.message + (f"\n  help: {exc.help}" if exc.help else "")
            report.stopped_at = self.t.line_of(self.current_row)
            self._hold(self.current_row)
        except RunStopped as exc:
            report.stop_reason = exc.message
            report.stopped_at = self.t.line_of(self.current_row)
            self._hold(self.current_row)
        finally:
            self._progress_end()
            self.bus.close()
        report.duration_s = time.perf_counter() - self._t0
        report.lateness_s = np.array(self._lateness)
        report.cycles = len(self._lateness)
        report.sent_t, report.sent_row = np.array(self._sent_t), np.array(self._sent_row, dtype=np.int32)
        report.sent = np.array(self._sent, dtype=np.int32).reshape(-1, 5)
        report.read_t, report.read_row = np.array(self._read_t), np.array(self._read_row, dtype=np.int32)
        report.read = np.array(self._read, dtype=np.int32).reshape(-1, 5)
        report.max_deviation_mm = self._deviation(report)
        report.missed_reads = self.missed_reads
        return report

    def _hold(self, row: int) -> None:
        """Stop where the arm is: the present positions become the goals (best effort)."""
        try:
            state = self.bus.read_state()
            self.bus.write_goals(self._safe(state.position))
        except Exception:  # noqa: BLE001 - the bus may be the thing that failed
            pass

    def _approach(self, present) -> None:
        """A slow quintic joint move from where the arm is to the timeline's first pose."""
        first = self.t.ticks[0].astype(np.int64)
        start = self._safe(present)
        delta = np.abs(first[:4] - start[:4]).max() * 2 * math.pi / self.profile.servo.ticks_per_rev
        speed = self.profile.limits.max_speed_rad_s * self.opt.approach_speed_share
        duration = max(0.5, 1.875 * delta / speed)
        n = int(math.ceil(duration / self.period))
        tau = np.arange(1, n + 1) / n
        s = tau ** 3 * (10 + tau * (-15 + 6 * tau))
        path = np.rint(start[None, :] + (first - start)[None, :] * s[:, None]).astype(np.int64)
        self._stream_rows(path, rows=np.full(n, APPROACH_ROW), settle_rows=(), report=None)
        self._settle(first, APPROACH_ROW, report=None)

    def _stream(self, report: RunReport) -> int:
        t = self.t
        settle_rows = set()
        for i, seg in enumerate(t.segments):
            rows = np.flatnonzero(t.segment == i)
            if rows.size and seg.get("settle"):
                settle_rows.add(int(rows[-1]))
        return self._stream_rows(t.ticks, np.arange(len(t)), settle_rows, report)

    def _stream_rows(self, ticks, rows, settle_rows, report) -> int:
        period = self.period
        next_deadline = time.perf_counter()
        current_units = None
        last_seg = None
        for k in range(len(ticks)):
            if self.stop_event.is_set():
                return int(rows[k])
            row = int(rows[k])
            if report is not None:
                self.current_row = row
            now = time.perf_counter()
            if report is not None:
                self._lateness.append(max(0.0, now - next_deadline))
            if report is not None:
                units = int(self.t.goal_current[row])
                if units != current_units:
                    self.bus.write_gripper_current(units)
                    current_units = units
                seg = int(self.t.segment[row])
                if seg != last_seg:
                    self._segment_started(seg, row)
                    last_seg = seg
            self._send(ticks[k], row)
            self._read_state(row)
            if report is not None and k % self.opt.hardware_check_every == 0:
                errors = self.bus.hardware_errors()
                if errors:
                    sid, bits = next(iter(errors.items()))
                    from .control_table import hardware_error_text

                    raise BusError(f"servo {sid} reports a hardware error: {hardware_error_text(bits)}",
                                   help="the servo dropped its torque; find the cause, then power-cycle it",
                                   servo_ids=[sid], register="Hardware_Error_Status", hardware=bits)
            if report is not None:
                self._progress(row)
            if report is not None and row in settle_rows:
                self._settle(self.t.ticks[row].astype(np.int64), row, report)
                self._check_grip(row, report)
                next_deadline = time.perf_counter()  # the schedule restarts after a settle
            next_deadline += period
            self._sleep_until(next_deadline)
        return int(rows[-1]) if len(rows) else 0

    def _sleep_until(self, deadline: float) -> None:
        while True:
            left = deadline - time.perf_counter()
            if left <= 0:
                return
            if left > 0.002:
                time.sleep(left - 0.0015)
            # the last ~1.5 ms: yield without oversleeping
            elif left > 0.0002:
                time.sleep(0)

    # -- settle and grip --------------------------------------------------------------------------
    def _settle(self, target, row: int, report) -> None:
        """The report's correction: aim beyond the target by a shrinking share of the error until
        every joint is within tolerance or the time runs out."""
        tol = self.opt.settle_tolerance_ticks
        deadline = time.perf_counter() + self.opt.settle_timeout_s
        share, tries = 1.0, 0
        state = self._read_state(row)
        while True:
            err = target[:4] - state.position[:4]
            if np.all(np.abs(err) <= tol) or time.perf_counter() > deadline or self.stop_event.is_set():
                break
            goal = target.copy()
            goal[:4] = target[:4] + np.rint(err * share).astype(np.int64)
            self._send(goal, row)
            tries += 1
            share = max(share * 0.6, 0.1)
            t_wait = time.perf_counter() + 3 * self.period
            while time.perf_counter() < t_wait:
                time.sleep(0.001)
            state = self._read_state(row)
        self._send(target, row)
        if report is not None:
            err = (target[:4] - state.position[:4]).astype(np.int64)
            q_t = self.robot.ticks_to_joints(target[None, :4], check=False)
            q_p = self.robot.ticks_to_joints(state.position[None, :4], check=False)
            mm = float(np.linalg.norm(self.robot.fk(q_t)[0] - self.robot.fk(q_p)[0]))
            report.settles.append(SettleResult(row, self.t.line_of(row), err, mm, tries))

    def _segment_started(self, seg: int, row: int) -> None:
        if seg < 0 or self.hooks is None:
            return
        info = self.t.segments[seg]
        g = self.profile.gripper
        if info.get("expect_object_mm") and hasattr(self.hooks, "on_grip"):
            self.hooks.on_grip(float(info["expect_object_mm"]))
        elif hasattr(self.hooks, "on_release"):
            goal_mm = servo_map.gripper_ticks_to_mm(g, self.t.ticks[np.flatnonzero(self.t.segment == seg)[-1], 4])
            if goal_mm > g.opening_mm[1] * 0.5:
                self.hooks.on_release()

    def _check_grip(self, row: int, report) -> None:
        seg = int(self.t.segment[row])
        info = self.t.segments[seg] if seg >= 0 else {}
        expect = info.get("expect_object_mm")
        if not expect:
            return
        g = self.profile.gripper
        state = self._read_state(row)
        opening = float(servo_map.gripper_ticks_to_mm(g, state.position[4]))
        if opening < expect - self.opt.grip_tolerance_mm:
            raise RunStopped(f"the gripper closed on nothing at {self.t.line_of(row)}: it is {opening:.1f} mm open, "
                             f"the plan expected an object {expect:.0f} mm wide")

    # -- progress ---------------------------------------------------------------------------------
    def _progress(self, row: int, force: bool = False) -> None:
        mode = self.opt.progress
        if mode == "none":
            return
        now = time.perf_counter()
        if now - self._last_progress < 0.2 and not force:
            return
        self._last_progress = now
        total = self.t.duration_s
        line = self.t.line_of(row)
        done = float(self.t.t_s[row])
        if mode == "json":
            print(json.dumps({"event": "progress", "line": line, "t_s": round(done, 2), "total_s": round(total, 2)}),
                  flush=True)
            return
        if mode == "auto" and not getattr(self.out, "isatty", lambda: False)():
            return
        seg = int(self.t.segment[row])
        label = self.t.segments[seg]["label"] if seg >= 0 else "start"
        width = 24
        filled = int(width * done / total) if total else width
        self.out.write(f"\r{'█' * filled}{'·' * (width - filled)} {done:6.1f}/{total:.1f} s  {line}  {label:<22}")
        self.out.flush()

    def _progress_end(self) -> None:
        if self.opt.progress in ("auto", "line") and getattr(self.out, "isatty", lambda: False)() or \
                self.opt.progress == "line":
            self.out.write("\n")

    # -- after ------------------------------------------------------------------------------------
    def _deviation(self, report: RunReport) -> float:
        """The largest deviation over the program's own rows (the approach has no plan to follow)."""
        program = report.read_row != APPROACH_ROW
        if not program.any():
            return 0.0
        return float(tool_deviation_mm(self.robot, report.read[program, :4], report.read_row[program],
                                       self.t.ticks[:, :4]).max())


FOLLOW_ROWS = 3  # a servo reaches a goal up to its 2-period profile (+1 read) after it is sent


def tool_deviation_mm(robot, read_ticks, read_row, planned_ticks) -> np.ndarray:
    """Distance (K,) mm between the tool the servos reported and the planned tool, allowing the
    servos their follow-up time: each read is compared with the nearest of the last few planned
    rows before it."""
    tool_read = robot.fk(robot.ticks_to_joints(np.asarray(read_ticks)[:, :4], check=False))[0]
    best = np.full(len(tool_read), np.inf)
    n = len(planned_ticks)
    for lag in range(FOLLOW_ROWS + 1):
        rows = np.clip(np.asarray(read_row) - lag, 0, n - 1)
        q_plan = robot.ticks_to_joints(np.asarray(planned_ticks)[rows, :4], check=False)
        best = np.minimum(best, np.linalg.norm(tool_read - robot.fk(q_plan)[0], axis=1))
    return best


def install_interrupt(runtime: Runtime):
    """Ctrl-C (and SIGTERM) stop the stream at the next cycle; returns a function that undoes it."""
    old = {}

    def handler(signum, frame):
        runtime.stop_event.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        old[sig] = signal.signal(sig, handler)

    def restore():
        for sig, h in old.items():
            signal.signal(sig, h)

    return restore
