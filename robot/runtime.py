"""Running a timeline on the arm: validate, approach the first pose, stream goals at the control
period, settle where the plan says so (the report's §2.4/§3.2 correction), stop safely.

The runtime talks to servos only through ``DynamixelBus`` (the SDK). Every goal it sends is inside
the profile's limits: the timeline is validated before anything moves, and the approach and the
correction goals are clipped to the limits.
"""

from __future__ import annotations

import json
import math
import sys
import threading
from dataclasses import dataclass, field

import numpy as np

from . import servo_map
from .bus import BusError, DynamixelBus
from .errors import ArmError
from .files import atomic_output
from .host_clock import HostClock
from .servo_profile import carried_s, share_done, streaming_lag_periods
from .stop_signals import STOP_SIGNALS, ignore_stop_signals, install_interrupt  # noqa: F401 - re-exported


APPROACH_ROW = -1  # the row logged for goals sent and positions read on the way to the first pose
#: A cycle moves the timeline on by the wall time since the previous cycle, but by at most this
#: many control periods: after a stall the goal takes at most this many of the plan's steps at once
#: and the rest of the stall becomes slip (the program runs later, never faster than planned).
MAX_ADVANCE_ROWS = 1.5
STALL_WARNING_S = 0.1  # on a real port, a stall longer than this is a warning in the summary
#: The settle correction moves its aim by at most this much a try: through the streaming profile
#: (two periods) that is at most 600 ticks/s, about 53 deg/s, below the approach speed ...
SETTLE_MAX_CORRECTION_TICKS = 12
#: ... and aims at most this far beyond the target in all (about 2 degrees): enough for a loaded
#: joint that a position loop without integral gain leaves short under the arm's weight (the
#: emulator's gravity model: up to 13 ticks on cubes.arm's shoulder). A joint further off is still
#: on its way and is waited for, not pushed.
SETTLE_MAX_TOTAL_TICKS = 24


@dataclass
class RunOptions:
    release: bool = False  # torque off at the end (default: hold)
    progress: str = "auto"  # auto | line | json | none
    settle_tolerance_ticks: int = 1  # a settled joint reads at most this far from its target
    settle_timeout_s: float = 1.0
    approach_speed_share: float = 0.25  # of the servo's top speed, for the move to the first pose
    hardware_check_every: int = 10  # cycles between Hardware Error Status reads
    time_scale: float = 1.0  # > 1 only against the built-in emulator running as fast (ScaledClock)
    speed_share: float = 1.0  # the speed override, 0.1..1: the program's timeline plays this much slower
    start_row: int = 0  # `--from LINE`: the timeline row the program starts at (the approach goes there)
    follow: bool = True  # correct, during motions too, what the load leaves (Runtime._follow, FOLLOW_*)
    lead: bool = True  # send the joints' goals early by the streaming profile's lag (Runtime.lead_periods)
    load_model: bool = True  # add to the goals what the arm's weight will hold each joint short by (robot.load)
    feedback: bool = True  # with follow, the lead starts where the servos are, not the plan (Runtime._lead_from)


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
    max_deviation_mm: float = 0.0  # the tool from the plan at the same moment (reads just after a stall apart)
    max_deviation_at: str = ""  # the program line of that read
    deviation_after_stalls_mm: float = 0.0  # the largest in the reads just after a stall of the host
    deviation_reads: int = 0  # the program's reads max_deviation_mm is over (0 with reads: every one after a stall)
    read_deviation_mm: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per read (NaN: approach)
    read_after_stall: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))  # per read
    sent_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sent: np.ndarray = field(default_factory=lambda: np.zeros((0, 5), dtype=np.int32))
    sent_row: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))
    read_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    read: np.ndarray = field(default_factory=lambda: np.zeros((0, 5), dtype=np.int32))
    read_row: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))
    read_pos: np.ndarray = field(default_factory=lambda: np.zeros(0))  # periods into the timeline; NaN: approach
    warnings: list = field(default_factory=list)
    missed_reads: int = 0  # state reads that failed after the bus's retries and were tried again
    reads_asked_again: int = 0  # reads the bus asked once more after a miss (their first answer may have been stale)
    slip_s: float = 0.0  # how much later than planned the program ran because the host stalled or the bus waited
    stalls: int = 0  # program cycles that came more than MAX_ADVANCE_ROWS periods after the previous one (of `cycles`),
    # the host's (the bus's waits apart, below)
    longest_stall_s: float = 0.0  # the longest gap between two cycles, s
    longest_stall_at: str = ""  # the program line it happened at
    # of those, the gaps in which the bus waited for answers that did not come in time (a reply timeout a
    # miss, and its retry): the bus's, not the host's (a cable, the power, a servo; or a busy emulator)
    bus_waits: int = 0
    longest_bus_wait_s: float = 0.0
    longest_bus_wait_at: str = ""

    @property
    def exit_code(self) -> int:
        return 0 if self.completed else 1

    def lateness_ms(self, q: float) -> float:
        return float(np.percentile(self.lateness_s, q) * 1000) if self.lateness_s.size else 0.0

    def save_log(self, path: str, meta: dict) -> None:
        """Write the run log (.npz) atomically: an old log at ``path`` stays whole on any failure."""
        with atomic_output(path, "log") as tmp:
            self._write_log(tmp, meta)

    def _write_log(self, path: str, meta: dict) -> None:
        np.savez_compressed(path, sent_t=self.sent_t, sent=self.sent, sent_row=self.sent_row, read_t=self.read_t,
                            read=self.read, read_row=self.read_row, read_pos=self.read_pos,
                            read_after_stall=self.read_after_stall, lateness_s=self.lateness_s,
                            meta_json=np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8))


class RunStopped(ArmError):
    pass


class Runtime:
    """Plays one timeline through one bus. ``hooks`` may have ``on_grip(width_mm)`` and
    ``on_release()``: the built-in emulator uses them to put the gripped object between the fingers."""

    def __init__(self, timeline, robot, bus: DynamixelBus, options: RunOptions | None = None, hooks=None,
                 out=sys.stderr, clock=None):
        self.t = timeline
        self.robot = robot
        self.profile = robot.profile
        self.bus = bus
        self.opt = options or RunOptions()
        self.hooks = hooks
        self.out = out
        self.stop_event = threading.Event()
        self.clock = clock or HostClock()
        self._cycles = 0
        self._missed_hw = 0
        self.slip_s = 0.0
        self.stalls = 0
        self.longest_stall_s = 0.0
        self.longest_stall_row = 0
        self.bus_waits = 0
        self.longest_bus_wait_s = 0.0
        self.longest_bus_wait_row = 0
        self.period = self.profile.control_period_s / self.opt.time_scale  # wall-clock seconds per row
        from .run_control import RunControl

        limits = self.profile.limits
        #: pause, resume and the speed override during the run (the CLI's keys drive it)
        self.control = RunControl(self.opt.speed_share, ramp_s=limits.max_speed_rad_s / limits.max_acceleration_rad_s2)
        self._hold_bias: np.ndarray | None = None  # the last settle's correction, kept while its pose is held
        self._follow_bias = np.zeros(5)  # ticks added to the joints' goals: what the load leaves (see _follow)
        self._motion_bias = np.zeros(4)  # ticks added in each joint's direction of motion (see _follow)
        self._held_pose: np.ndarray | None = None
        self._last_goal: np.ndarray | None = None  # the joints' last goal sent (ticks)
        self._last_aim: np.ndarray | None = None  # that goal less the offsets (float ticks), for _lead_from
        self._last_pace: np.ndarray | None = None  # the pace (4,) ticks a period the last goal asked (see _follow)
        self._last_speed = np.zeros(4)  # the plan's speed (ticks/s, servo time) as the servos took up that goal
        self._last_aim_t = 0.0  # when the servos took it up (clock s): see _read_state's ``_answer_late_s``
        self._read_span_s = math.inf  # how long a read's answer usually takes (a slowly rising floor), s
        self._answer_late_s = 0.0  # how much longer than usual the last read's answer took, s
        self._take_up_s = 0.0  # how long after a cycle starts the servos usually take its goal up, s
        self._sent_t, self._sent, self._sent_row = [], [], []
        self._read_t, self._read, self._read_row, self._read_pos = [], [], [], []
        self._lateness = []
        self._stall_reads: list[int] = []
        self._last_progress = 0.0
        self.missed_reads = 0
        self._t0 = 0.0
        self._lo, self._hi = robot.joint_tick_limits
        self._glo, self._ghi = robot.gripper_tick_limits

    @property
    def lead_periods(self) -> float:
        """How many periods early the joints' goals go out: the lag the servos' streaming profile
        adds (``servo_profile.streaming_lag_periods``), so the arm is where the plan says on time."""
        total_ms, accel_ms = self.bus.stream_profile_ms
        return streaming_lag_periods(total_ms, accel_ms, self.profile.control_period_s * 1000.0)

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
        self._last_goal = goal[:4].copy()
        self._sent_t.append(self.clock.now() - self._t0)
        self._sent.append(goal)
        self._sent_row.append(row)

    MAX_MISSED_READS = 3  # cycles in a row whose state read fails (after the bus's own retries)

    def _read_state(self, row: int, pos: float = math.nan, since: float | None = None, rate: float = 1.0):
        """The servos' state, logged with ``row`` and ``pos``: where on the timeline the run was (in
        periods; NaN outside the program's own stream). With ``since`` (the clock when the timeline
        was at ``pos``, moving ``rate`` periods a period) the logged moment is that of the read
        itself, the middle of its request and its answer: a read the host or a servo delays finds
        the arm further on. A read that takes longer than a period is counted with the stalls."""
        before = self.clock.now()
        for missed in range(self.MAX_MISSED_READS):
            try:
                state = self.bus.read_state()
                break
            except BusError as exc:
                if "went away" in exc.message or missed == self.MAX_MISSED_READS - 1:
                    raise
                self.missed_reads += 1
                self.clock.sleep(self.period)
        after = self.clock.now()
        # an answer slower than usual: the servos (an emulator a process the OS can deschedule, or
        # a bus whose adapter held the bytes) took up the goal written just before about as late
        span = after - before
        self._read_span_s = min(span, self._read_span_s + READ_SPAN_RISE_S)
        self._answer_late_s = max(0.0, span - self._read_span_s)
        if since is not None:
            # never further on than the timeline itself goes in a cycle: through a stall inside
            # the read the timeline stands, and the arm with it (else the read counts against the
            # plan of a moment the run did not reach: 38 mm once, at 4x)
            pos += min(((before + after) / 2 - since) / self.period, MAX_ADVANCE_ROWS) * rate
            if after - before > self.period:  # stalled inside the read: its moment is uncertain
                self._stall_reads.append(len(self._read))
        self._read_t.append(after - self._t0)
        self._read.append(state.position.copy())
        self._read_row.append(row)
        self._read_pos.append(pos)
        return state

    # -- the run ----------------------------------------------------------------------------------
    def run(self) -> RunReport:
        report = RunReport(completed=False)
        self._t0 = self.clock.now()
        self.current_row = row = 0
        try:
            self.bus.open()
            self.bus.ping_all()
            self.bus.setup(self.profile.control_period_s)  # in the servos' own time (an emulator may run faster)
            state = self.bus.read_state()
            present = state.position
            present = self._into_limits(present)  # torque goes on here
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
            report.stop_reason = exc.message + (f"\n  help: {exc.help}" if exc.help else "")
            report.stopped_at = self.t.line_of(self.current_row)
            self._hold(self.current_row)
        finally:
            self._progress_end()
            self.bus.close()
        report.duration_s = self.clock.now() - self._t0
        report.slip_s, report.stalls = self.slip_s, self.stalls
        report.longest_stall_s = self.longest_stall_s
        report.longest_stall_at = self.t.line_of(self.longest_stall_row) if self.stalls else ""
        report.bus_waits, report.longest_bus_wait_s = self.bus_waits, self.longest_bus_wait_s
        report.longest_bus_wait_at = self.t.line_of(self.longest_bus_wait_row) if self.bus_waits else ""
        report.lateness_s = np.array(self._lateness)
        report.cycles = len(self._lateness)
        report.sent_t, report.sent_row = np.array(self._sent_t), np.array(self._sent_row, dtype=np.int32)
        report.sent = np.array(self._sent, dtype=np.int32).reshape(-1, 5)
        report.read_t, report.read_row = np.array(self._read_t), np.array(self._read_row, dtype=np.int32)
        report.read = np.array(self._read, dtype=np.int32).reshape(-1, 5)
        report.read_pos = np.array(self._read_pos, dtype=float)
        self._deviation(report)
        report.missed_reads = self.missed_reads
        report.reads_asked_again = self.bus.asked_again
        return report

    def _hold(self, row: int) -> None:
        """Stop where the arm is: the present positions become the goals (best effort)."""
        try:
            state = self.bus.read_state()
            self.bus.write_goals(self._safe(state.position))
        except Exception:  # noqa: BLE001 - the bus may be the thing that failed
            pass

    def _into_limits(self, present) -> np.ndarray:
        """Torque on, holding where the arm is. A servo outside the profile's limits (an arm moved
        by hand while off) is brought to its nearest limit by the servo's own time-based profile,
        at no more than the approach speed: one goal, at the limit, never a goal outside it.
        Returns the pose the arm then holds (ticks, (5,))."""
        present = np.asarray(present, dtype=np.int64)
        safe = self._safe(present)
        off = np.abs(safe - present)
        if not off.any():
            self._send(present, APPROACH_ROW)  # torque on holds where it is
            self.bus.torque(True)
            return present
        per_rad = self.profile.servo.ticks_per_rev / (2 * math.pi)
        speed = self.profile.limits.max_speed_rad_s * self.opt.approach_speed_share * per_rad  # ticks/s
        servo_s = max(0.5, 1.5 * float(off.max()) / speed)  # a trapezoid with a third of its time ramping
        self.bus.set_profile_ms(int(math.ceil(servo_s * 1000)), int(math.ceil(servo_s * 1000 / 3)))
        self.bus.torque(True)  # the servos take their present position as the goal
        self._send(safe, APPROACH_ROW)
        deadline = self.clock.now() + servo_s / self.opt.time_scale + self.opt.settle_timeout_s
        state = self._read_state(APPROACH_ROW)
        while np.abs(state.position[:4] - safe[:4]).max() > self.opt.settle_tolerance_ticks:
            if self.clock.now() > deadline or self.stop_event.is_set() or not state.moving[:4].any():
                break  # arrived, as near as the servos' own profile goes (the approach settles after)
            self.clock.sleep_until(self.clock.now() + self.period)
            state = self._read_state(APPROACH_ROW)
        self.bus.set_profile_ms(*self.bus.stream_profile_ms)
        return safe

    def _approach(self, present) -> None:
        """A slow quintic joint move from where the arm is to the pose the program starts at (the
        timeline's first, or ``start_row``'s)."""
        first = self.t.ticks[self.opt.start_row].astype(np.int64)
        start = self._safe(present)
        delta = np.abs(first[:4] - start[:4]).max() * 2 * math.pi / self.profile.servo.ticks_per_rev
        speed = self.profile.limits.max_speed_rad_s * self.opt.approach_speed_share
        duration = max(0.5, 1.875 * delta / speed)
        n = int(math.ceil(duration / self.period))
        tau = np.arange(1, n + 1) / n
        s = tau ** 3 * (10 + tau * (-15 + 6 * tau))
        path = np.rint(start[None, :] + (first - start)[None, :] * s[:, None]).astype(np.int64)
        self._stream_rows(path, rows=np.full(n, APPROACH_ROW), times=np.arange(n, dtype=float), settle_rows=(),
                          report=None)
        self._settle(first, APPROACH_ROW, report=None)

    # -- without a timeline: the interactive tools' moves (arm jog, teach, calibrate) --------------
    def take_hold(self) -> np.ndarray:
        """Torque on where the arm is (a servo outside the limits brought to the nearest one, slowly);
        returns the pose (5,) ticks it then holds. The bus must be open and set up."""
        return self._into_limits(self.bus.read_state().position)

    def play(self, path_ticks) -> np.ndarray:
        """Stream ``path_ticks`` (K, 5), one goal a control period, stall-safe as a program's rows
        (``_stream_rows``), then settle at the last with the end-of-move correction; returns the
        present position (5,) ticks read at the end. Every goal is clipped into the limits."""
        path = np.asarray(path_ticks, dtype=np.int64).reshape(-1, 5)
        if len(path) == 0:
            return self.bus.read_state().position
        self._stream_rows(path, rows=np.full(len(path), APPROACH_ROW), times=np.arange(len(path), dtype=float),
                          settle_rows=(), report=None)
        self._settle(self._safe(path[-1]), APPROACH_ROW, report=None)
        return self._read_state(APPROACH_ROW).position

    def _stream(self, report: RunReport) -> int:
        t = self.t
        settle_rows = set()
        for i, seg in enumerate(t.segments):
            rows = np.flatnonzero(t.segment == i)
            if rows.size and seg.get("settle"):
                settle_rows.add(int(rows[-1]))
        times = np.rint(t.t_s / self.profile.control_period_s)  # whole periods (validated)
        k = self.opt.start_row
        return self._stream_rows(t.ticks[k:], np.arange(k, len(t)), times[k:], settle_rows, report)

    def _stream_rows(self, ticks, rows, times, settle_rows, report) -> int:
        """Play ``ticks`` (K, 5) at ``times`` (K,), in control periods, and return the last row reached.

        Rows are one period apart, or further apart where they are the same pose (a compact hold:
        that goal is sent every period until the later row's time).

        Stall-safe: each cycle advances the timeline by the wall time since the previous cycle,
        but by at most ``MAX_ADVANCE_ROWS`` rows, and sends the goal interpolated there. After a
        stall the timeline's clock slips (the path goes on as planned, only later); it never
        catches up, so a goal never advances faster than the plan moves. Settle rows are always
        reached exactly (the timeline's clock stops there for the correction).
        """
        period = self.period
        clock = self.clock
        n = len(ticks)
        if n == 0:
            return 0
        ticks = np.asarray(ticks, dtype=np.int64)
        times = np.asarray(times, dtype=float)
        end = float(times[-1])
        settles = [k for k in range(n) if int(rows[k]) in settle_rows]
        next_settle = 0
        pos = float(times[0])  # where on the timeline we are, in periods
        i = 0  # the row at or before pos
        lead = self.lead_periods if report is not None and self.opt.lead else 0.0
        feed = self._load_offsets(ticks) if report is not None and self.opt.follow and self.opt.load_model else None
        crossed = -1  # the last row whose start-of-row actions (segment, gripper current) are done
        current_units = None
        last_seg = None
        last_cycle = None
        misses = self.bus.misses  # the bus's missed tries at the last cycle: a gap with more waited for the bus
        next_deadline = clock.now()
        while True:
            if self.stop_event.is_set():
                return int(rows[i])
            now = clock.now()
            late = now - next_deadline
            # the speed override slows the program's own timeline (never the approach): every
            # speed and acceleration of the plan scales down with it, so no limit is exceeded
            share = self.control.share(now) if report is not None else 1.0
            if last_cycle is not None:
                gap = now - last_cycle
                capped = min(gap / period, MAX_ADVANCE_ROWS)
                if gap > MAX_ADVANCE_ROWS * period and report is not None:  # the program's own cycles
                    self._stall(gap, gap - capped * period, int(rows[i]), waited=self.bus.misses > misses)
                pos += capped * share
            last_cycle, misses = now, self.bus.misses
            if report is not None:
                self._lateness.append(max(0.0, late))
            if late > period:  # a stall: the schedule restarts from now instead of catching up
                next_deadline = now
            at_settle = False
            if next_settle < len(settles) and pos >= times[settles[next_settle]] - 1e-9:
                pos, at_settle = float(times[settles[next_settle]]), True
                next_settle += 1
            pos = min(pos, end)
            while i + 1 < n and times[i + 1] <= pos + 1e-9:
                i += 1
            follow = report is not None and self.opt.follow
            planned, goal = _plan_at(ticks, times, i, pos)  # the plan at pos: float ticks, goal ticks
            step = (ticks[i + 1] - ticks[i]).astype(float) if i + 1 < n else np.zeros(ticks.shape[1])
            # the plan where the next cycle will be (never past the next settle point or the end):
            # the joints' goals lead towards it by the servos' lag, so they get there on time
            limit = float(times[settles[next_settle]]) if next_settle < len(settles) else end
            # the servos take the goal up a little after the cycle starts (the computing and the
            # write's way to them): the lead is from the plan at that moment, ``up`` periods on
            up = 0.0 if at_settle else min(self._take_up_s / self.period * share, limit - pos, 0.5)
            nxt = pos if at_settle else min(pos + up + share, limit)  # a settle point is held: no lead
            j = int(np.searchsorted(times, nxt, side="right")) - 1
            aim = planned
            velocity = step[:4] / (times[i + 1] - times[i]) if i + 1 < n else np.zeros(4)  # ticks a period
            pace = velocity
            speed = np.zeros(4)
            if lead and nxt > pos:
                # from the plan a period either side too: the rounded plan steps unevenly
                taken = _plan_smoothed(ticks, times, pos + up, float(times[0]), limit)
                ahead = _plan_smoothed(ticks, times, nxt, float(times[0]), limit)
                aim = _lead(taken, ahead, lead)
                start = taken
                speed = (ahead[:4] - taken[:4]) / self.profile.control_period_s  # ticks/s, the servos' time
                if follow and self.opt.feedback:  # from where the servos are, never far from the plan's own lead
                    start = self._lead_from(now + self._take_up_s, taken)
                    # only for the joints the plan moves: a held joint keeps one goal, as the running
                    # correction's deadband keeps it (fed back, it would hunt by the read's tick)
                    moving = ahead != taken
                    start = np.where(moving, start, taken)
                    aim = aim + np.clip(_made_up(taken, start, self._period_share), -FEEDBACK_MAX_TICKS,
                                        FEEDBACK_MAX_TICKS)
                pace = (aim[:4] - start[:4]) / lead
                goal = goal.copy()
                goal[:4] = np.rint(aim[:4]).astype(np.int64)  # the gripper keeps its time
            if follow:  # the running correction of what the load leaves (see _follow), and its model
                offset = self._follow_bias[:4] + _moving_weight(pace) * np.sign(pace) * self._motion_bias
                if feed is not None:
                    offset = offset + _plan_at(feed, times, j, nxt)[0]
                goal = goal.copy()
                goal[:4] = np.rint(aim[:4] + offset).astype(np.int64)
            if (lead or follow) and self._last_goal is not None:
                # the lead and the offsets never step a goal further than the plan steps near here
                # in a cycle's largest advance (and a tick): rounding along a line makes the plan's
                # ticks step unevenly, which the lead would otherwise pass on doubled
                near = np.abs(step[:4])
                if j + 1 < n:
                    near = np.maximum(near, np.abs(ticks[j + 1, :4] - ticks[j, :4]))
                room = np.floor(MAX_ADVANCE_ROWS * near).astype(np.int64) + 1
                goal = goal.copy()
                goal[:4] = np.clip(goal[:4], self._last_goal - room, self._last_goal + room)
            row = int(rows[i])
            self.current_row = row  # APPROACH_ROW during the approach
            if report is not None:
                for k in range(crossed + 1, i + 1):  # every row passed: its segment start and current
                    r = int(rows[k])
                    units = int(self.t.goal_current[r])
                    if units != current_units:
                        self.bus.write_gripper_current(units)
                        current_units = units
                    seg = int(self.t.segment[r])
                    if seg != last_seg:
                        self._segment_started(seg, r)
                        if last_seg is not None:
                            self.control.segment_started()
                        last_seg = seg
            crossed = max(crossed, i)
            if self._hold_bias is not None and not follow:  # a settled correction holds while the plan holds the pose
                if np.array_equal(goal[:4], self._held_pose):
                    goal = goal.copy()
                    goal[:4] = goal[:4] + self._hold_bias
                else:
                    self._hold_bias = None
            self._send(goal, row)
            written = clock.now()
            self._last_aim = self._last_goal - (offset if follow else 0.0)  # as sent: within the limits
            state = self._read_state(row, pos, since=now, rate=share) if report is not None else self._read_state(row)
            # the servos took the goal up about as long after it was written as the read's request
            # took to reach them (half its usual round trip), later by what its answer was late
            taken_up = written + self._read_span_s / 2
            self._last_aim_t = taken_up + self._answer_late_s
            self._take_up_s += TAKE_UP_GAIN * (min(taken_up - now, period / 2) - self._take_up_s)
            if follow and not at_settle:
                # against the plan at the read's own moment, not the cycle's start, within the row
                # this goal was sent for (a held pose is not corrected by the motion after it)
                at_read = _plan_near(ticks, times, min(self._read_pos[-1], times[i + 1] if i + 1 < n else end))
                self._follow(at_read, state.position, velocity, self._last_pace)
            self._last_pace = pace
            self._last_speed = speed  # zero where the goal did not lead
            self._cycles += 1
            if report is not None and (self._cycles % self.opt.hardware_check_every == 0 or self._missed_hw):
                self._check_hardware()
            if report is not None:
                self._progress(row, at_s=pos * self.profile.control_period_s)
            if at_settle and report is not None:
                modelled = feed[i] if follow and feed is not None else np.zeros(4)
                push = self._settle(self.t.ticks[row].astype(np.int64), row, report,
                                    start=np.rint(self._follow_bias[:4] + modelled).astype(np.int64) if follow else None)
                if follow:
                    self._follow_bias[:4] = push - modelled  # what the settle found beyond the model
                self._check_grip(row, report)
            if at_settle:
                self._last_aim = None  # the settle's goals are its own
                next_deadline = clock.now()  # the schedule restarts after a settle
                last_cycle = None
            if i == n - 1:
                return row
            next_deadline += period
            clock.sleep_until(next_deadline)

    @property
    def _period_share(self) -> float:
        """The share of a goal's distance the servos' streaming profile covers in a period
        (``servo_profile.share_done``)."""
        total_ms, accel_ms = self.bus.stream_profile_ms
        return share_done(self.profile.control_period_s, accel_ms / 1000.0, total_ms / 1000.0)

    def _lead_from(self, now: float, planned) -> np.ndarray:
        """Where the joints are now (float ticks, (5,) with the gripper's plan): the last read
        moved on by what its profile has done since it took up the last aim (the share of the way,
        ``servo_profile.share_done``, and what the speed it took it up at carried it,
        ``servo_profile.carried_s``), so the lead makes up what the last cycle left instead of
        carrying it; the plan ``planned`` itself when there is no last cycle to go from."""
        if self._last_aim is None or not self._read:
            return planned
        total_ms, accel_ms = self.bus.stream_profile_ms
        elapsed = (now - self._last_aim_t) / self.period * self.profile.control_period_s  # the servos' time
        shape = (elapsed, accel_ms / 1000.0, total_ms / 1000.0)
        at = np.array(planned, dtype=float)
        at[:4] = _present_estimate(self._read[-1][:4], self._last_aim, share_done(*shape),
                                   carried_s(*shape) * self._last_speed)
        return at

    def _load_offsets(self, ticks) -> np.ndarray | None:
        """Per row (K, 4) float ticks to add to the joints' goals: what the arm's weight will hold
        each joint short by there (``robot.load.sag_ticks``, with the gains read from the servos);
        None when the profile has no ``[load]``. A joint with integral gain carries its load itself
        and gets none."""
        from . import load

        gains = getattr(self.bus, "position_gains", None) or []
        if self.profile.load is None or len(gains) < 4:
            return None
        q = self.robot.ticks_to_joints(np.asarray(ticks)[:, :4], check=False)
        unit = load.sag_ticks(self.robot, q, 128.0)  # at K_P = 1: scaled by each joint's own below
        scale = np.array([128.0 / p if p > 0 and i == 0 else 0.0 for p, i in gains[:4]])
        return -unit * scale

    def _follow(self, planned, present, velocity_ticks, pace_ticks=None) -> None:
        """The running correction: the joints' goals carry biases that slow integrals of the error
        (the plan now less the position read) build up, by at most FOLLOW_STEP_TICKS a cycle; so
        what the load leaves (beyond the load model) is corrected during the motion, not only at
        its end, and never by a jump. An error within FOLLOW_DEADBAND_TICKS is left alone, so a
        held pose gets one goal, not a goal that hunts by a tick.

        Two biases, told apart by the plan's speed (``velocity_ticks`` (4,) a period):
        - the static one (what the weight leaves, FOLLOW_MAX_TICKS at most) learns while the plan
          moves slowly: fully while the fastest joint makes under FOLLOW_SLOW_TICKS / 2 a period,
          not at all above FOLLOW_SLOW_TICKS;
        - the moving one, per joint and signed by its direction (FOLLOW_MOTION_MAX_TICKS at most),
          learns what a joint leaves while it moves fast (``_moving_weight``): the report saw
          servos in time-based mode stop short of each goal (its §3.2), so a moving joint trails
          by a little more than its profile's lag. It is added in the direction of motion, fading
          out as the joint slows, so a reversal passes through zero, not a step.
        """
        err = np.asarray(planned, dtype=float)[:4] - np.asarray(present, dtype=float)[:4]
        err = np.sign(err) * np.maximum(np.abs(err) - FOLLOW_DEADBAND_TICKS, 0.0)  # within a tick: leave it
        v = np.asarray(velocity_ticks, dtype=float)
        learn = min(max(2.0 - 2.0 * float(np.abs(v).max()) / FOLLOW_SLOW_TICKS, 0.0), 1.0)
        if learn > 0.0:
            step = np.clip(err * FOLLOW_GAIN * learn, -FOLLOW_STEP_TICKS, FOLLOW_STEP_TICKS)
            self._follow_bias[:4] = np.clip(self._follow_bias[:4] + step, -FOLLOW_MAX_TICKS, FOLLOW_MAX_TICKS)
        pace = v if pace_ticks is None else np.asarray(pace_ticks, dtype=float)
        moving = _moving_weight(pace)
        step = np.clip(err * np.sign(pace) * FOLLOW_GAIN * moving, -FOLLOW_STEP_TICKS, FOLLOW_STEP_TICKS)
        self._motion_bias = np.clip(self._motion_bias + step, -FOLLOW_MOTION_MAX_TICKS, FOLLOW_MOTION_MAX_TICKS)

    def _stall(self, gap_s: float, slip_s: float, row: int, waited: bool = False) -> None:
        """Record a cycle that came ``gap_s`` after the previous one: the host stalled, or with
        ``waited`` the bus waited for answers that did not come in time (its tries' reply timeouts)."""
        self.slip_s += slip_s
        if waited:
            if gap_s > self.longest_bus_wait_s:
                self.longest_bus_wait_s, self.longest_bus_wait_row = gap_s, row
            self.bus_waits += 1
        else:
            if gap_s > self.longest_stall_s:
                self.longest_stall_s, self.longest_stall_row = gap_s, row
            self.stalls += 1
        self._stall_reads.append(len(self._read))  # this cycle's read is the first after the stall

    def _check_hardware(self) -> None:
        """Hardware Error Status of every servo; a read that fails after the bus's retries is tried
        again at the next cycle, and only ``MAX_MISSED_READS`` failures in a row stop the run."""
        try:
            errors = self.bus.hardware_errors()
        except BusError as exc:
            self._missed_hw += 1
            if "went away" in exc.message or self._missed_hw >= self.MAX_MISSED_READS:
                raise
            self.missed_reads += 1
            return
        self._missed_hw = 0
        if errors:
            from .control_table import hardware_error_text

            sid, bits = next(iter(errors.items()))
            raise BusError(f"servo {sid} reports a hardware error: {hardware_error_text(bits)}",
                           help="the servo dropped its torque; find the cause, then power-cycle it",
                           servo_ids=[sid], register="Hardware_Error_Status", hardware=bits)

    # -- settle and grip --------------------------------------------------------------------------
    def _settle(self, target, row: int, report, start=None) -> np.ndarray:
        """The report's correction: move the aim beyond the target by the error (a shrinking share
        of it after the first try, at most ``SETTLE_MAX_CORRECTION_TICKS`` a try and
        ``SETTLE_MAX_TOTAL_TICKS`` in all) until every joint is within tolerance or the time runs
        out. The aim is kept: a joint that stops short by a constant amount (a time-based
        profile's shortfall, a load) stays corrected. Returns the offset (4,) ticks it aims with,
        for the rows that hold this pose (see ``_stream_rows``)."""
        tol = self.opt.settle_tolerance_ticks
        deadline = self.clock.now() + self.opt.settle_timeout_s
        share, tries = 1.0, 0
        push = np.zeros(4, dtype=np.int64) if start is None else np.asarray(start, dtype=np.int64)[:4].copy()
        at = float(self.t.t_s[row]) / self.profile.control_period_s if row >= 0 else math.nan
        state = self._read_state(row, at)
        while True:
            err = target[:4] - state.position[:4]
            if np.all(np.abs(err) <= tol) or self.clock.now() > deadline or self.stop_event.is_set():
                break
            step = settle_step(err, share, tol)
            push = np.clip(push + step, -SETTLE_MAX_TOTAL_TICKS, SETTLE_MAX_TOTAL_TICKS)
            goal = target.copy()
            goal[:4] = target[:4] + push
            self._send(goal, row)
            tries += 1
            share = max(share * 0.7, 0.2)
            self.clock.sleep_until(self.clock.now() + 3 * self.period)
            state = self._read_state(row, at)
        if not push.any() and start is None:
            self._send(target, row)
        if report is not None:
            err = (target[:4] - state.position[:4]).astype(np.int64)
            q_t = self.robot.ticks_to_joints(target[None, :4], check=False)
            q_p = self.robot.ticks_to_joints(state.position[None, :4], check=False)
            mm = float(np.linalg.norm(self.robot.fk(q_t)[0] - self.robot.fk(q_p)[0]))
            report.settles.append(SettleResult(row, self.t.line_of(row), err, mm, tries))
        self._hold_bias, self._held_pose = push, target[:4].copy()
        return push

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
        """After a grip that should close on an object: the fingers stop at the object's width, or
        run on to the goal (the plan asks for a little less than the width) when nothing is there.
        Nearer the goal than the object's width is a grip on nothing, and the run stops there."""
        seg = int(self.t.segment[row])
        info = self.t.segments[seg] if seg >= 0 else {}
        expect = info.get("expect_object_mm")
        if not expect:
            return
        g = self.profile.gripper
        goal = float(servo_map.gripper_ticks_to_mm(g, self.t.ticks[row, 4]))
        state = self._read_state(row)
        opening = float(servo_map.gripper_ticks_to_mm(g, state.position[4]))
        if opening < (expect + goal) / 2:
            raise RunStopped(f"the gripper closed on nothing: it is {opening:.1f} mm open, "
                             f"the plan expected an object {expect:.0f} mm wide there",
                             help="is the object where the program says? the arm holds here; check the scene, "
                                  "then run again")

    # -- progress ---------------------------------------------------------------------------------
    def _progress(self, row: int, force: bool = False, at_s: float | None = None) -> None:
        """The progress line (or JSON event) at ``row``, ``at_s`` seconds into the timeline (in a
        compact hold, later than the row's own time)."""
        mode = self.opt.progress
        if mode == "none":
            return
        now = self.clock.now()
        if now - self._last_progress < 0.2 and not force:
            return
        self._last_progress = now
        total = self.t.duration_s
        line = self.t.line_of(row)
        done = float(self.t.t_s[row]) if at_s is None else at_s
        left = max(0.0, total - done)
        if mode == "json":
            print(json.dumps({"event": "progress", "line": line, "t_s": round(done, 2), "total_s": round(total, 2),
                              "left_s": round(left, 2)}), flush=True)
            return
        if mode == "auto" and not getattr(self.out, "isatty", lambda: False)():
            return
        seg = int(self.t.segment[row])
        label = self.t.segments[seg]["label"] if seg >= 0 else "start"
        width = 24
        filled = int(width * done / total) if total else width
        self.out.write(f"\r{'█' * filled}{'·' * (width - filled)} {left:6.1f} s left  {line}  {label:<22}")
        self.out.flush()

    def _progress_end(self) -> None:
        if self.opt.progress in ("auto", "line") and getattr(self.out, "isatty", lambda: False)() or \
                self.opt.progress == "line":
            self.out.write("\n")

    # -- after ------------------------------------------------------------------------------------
    def _deviation(self, report: RunReport) -> None:
        """The largest deviation from the plan in time over the program's own reads (the approach
        has no plan to follow), and where; the few reads after each stall of the host, while the
        servos catch up with the goals' step, apart (``deviation_after_stalls_mm``)."""
        after = np.zeros(len(report.read_pos), dtype=bool)
        for k in self._stall_reads:
            after[k:k + STALL_RECOVERY_READS] = True
        report.read_after_stall = after
        program = np.flatnonzero(~np.isnan(report.read_pos))
        if not program.size:
            return
        times = np.rint(self.t.t_s / self.profile.control_period_s)
        dev = tool_deviation_mm(self.robot, report.read[program], report.read_pos[program], self.t.ticks, times)
        report.read_deviation_mm = np.full(len(report.read_pos), np.nan)
        report.read_deviation_mm[program] = dev
        stalled = after[program]
        if stalled.any():
            report.deviation_after_stalls_mm = float(dev[stalled].max())
        report.deviation_reads = int((~stalled).sum())
        if (~stalled).any():
            worst = int(np.argmax(np.where(stalled, -1.0, dev)))
            report.max_deviation_mm = float(dev[worst])
            report.max_deviation_at = self.t.line_of(int(report.read_row[program[worst]]))


def _lead(now, next_cycle, lag_periods: float) -> np.ndarray:
    """The goal (float ticks) that brings a servo from the plan ``now`` to the plan at the next
    cycle, ``next_cycle``, when its goals must lead it by ``lag_periods`` at a constant speed
    (``servo_profile.streaming_lag_periods``: x' = x + s (g - x) + c v with the servo moving at the
    plan's speed v = (x' - x) / T), so g = x + lag (x' - x). At a constant speed this is the plan
    ``lag_periods`` ahead and the servo moves evenly on it; while the plan accelerates it is off by
    half the acceleration at most (the speed the servo carries into each goal is the plan's last,
    not its next), where a goal taken further ahead overshoots by the acceleration. It rests where
    the plan rests."""
    return now + lag_periods * (next_cycle - now)


def _present_estimate(read, aim, done: float, carried_ticks=0.0) -> np.ndarray:
    """Where a servo is (float ticks) that was read at ``read`` just as it took up the goal
    ``aim``, once its profile has done the share ``done`` of the way and the speed it took the
    goal up at has carried it ``carried_ticks`` on: read + done (aim - read) + carried.
    What it really did differently (a goal it stopped short of, a goal it took up late) shows in
    the next read, and the lead from this estimate makes it up in the cycle after, instead of
    passing it on (tests/test_lag_compensation.py)."""
    read = np.asarray(read, dtype=float)
    return read + done * (np.asarray(aim, dtype=float) - read) + carried_ticks


def _made_up(planned, start, share: float) -> np.ndarray:
    """What to add to the plan's own lead (``_lead``) for a servo at ``start`` instead of on the
    plan ``planned`` (float ticks), so that it gets where the plan goes in a period all the same.
    Its profile covers the share s = ``share`` of a goal's distance in a period, and its speed
    carries it on the same either way, so the goal that brings it there is
    start + (x' - start - c v) / s; less the plan's own lead from ``planned``, that is
    (planned - start) (1 / s - 1): the gap, which a goal that much further makes up."""
    return (np.asarray(planned, dtype=float) - np.asarray(start, dtype=float)) * (1.0 / share - 1.0)


def _plan_smoothed(ticks, times, pos: float, lo: float, hi: float) -> np.ndarray:
    """The plan at ``pos`` periods averaged with the plan a period before and a period after it
    (each within ``lo``..``hi`` periods: the timeline's start, the next settle point or its end),
    float ticks: what the lead goes from and towards. The rounded plan steps unevenly: its ticks
    are chosen for the tool (``rounding.path_ticks``), so a joint whose path moves 2 ticks a period
    steps 1, 3, 1, 3. A servo that keeps its speed into each goal cannot follow such steps, and a
    lead that passes them on makes it lurch; the average follows the path the ticks were rounded
    from. At a constant speed it is the plan itself; while the plan accelerates by a ticks a
    period², it is a / 3 ahead (tests/test_lag_compensation.py). On draw.arm's strokes it took the
    largest deviation from 0.78–1.27 mm to 0.48–0.73 mm (docs/runtime.md)."""
    return sum(_plan_near(ticks, times, min(max(pos + k, lo), hi)) for k in (-1.0, 0.0, 1.0)) / 3.0


def _plan_near(ticks, times, pos: float) -> np.ndarray:
    """The plan at ``pos`` periods (float ticks (5,)), its row found by search (``_plan_at``)."""
    return _plan_at(ticks, times, int(np.searchsorted(times, pos, side="right")) - 1, pos)[0]


def _plan_at(ticks, times, i: int, pos: float):
    """The plan at ``pos`` periods, between row ``i`` (at or before it) and the next: float ticks
    (5,), and the goal ticks (the row's own ticks when ``pos`` is on it, else rounded)."""
    if i + 1 >= len(ticks):
        return ticks[i].astype(float), ticks[i]
    frac = (pos - times[i]) / (times[i + 1] - times[i])
    planned = ticks[i] + frac * (ticks[i + 1] - ticks[i]).astype(float)
    return planned, (ticks[i] if frac < 1e-9 else np.rint(planned).astype(np.int64))


#: reads after a stall of the host while the servos catch up with the goal's step (each period
#: halves what is left: 1/32 after five), counted apart from the deviation of the run
STALL_RECOVERY_READS = 5
#: the most the feedback moves a goal from the plan's own lead (ticks): a joint held back (blocked,
#: or slower than the plan) is not chased by goals running ahead of the plan it was checked on
FEEDBACK_MAX_TICKS = 8.0
READ_SPAN_RISE_S = 1e-5  # how fast the usual read's duration may rise, a read (0.01 ms)
TAKE_UP_GAIN = 0.05  # the usual take-up delay follows the measured one with a time constant of 20 cycles
FOLLOW_GAIN = 0.05  # of the error, a cycle: a time constant of 20 periods (0.2 s)
FOLLOW_STEP_TICKS = 0.5  # the most the correction changes in a cycle
FOLLOW_SLOW_TICKS = 4.0  # plan speeds (ticks a period) above which the correction does not learn
FOLLOW_MAX_TICKS = SETTLE_MAX_TOTAL_TICKS
FOLLOW_DEADBAND_TICKS = 0.5  # an error this small is left alone (the goals then stay as they are)
FOLLOW_MOTION_MAX_TICKS = 6.0  # the most the moving bias adds in a joint's direction of motion


def _moving_weight(velocity_ticks) -> np.ndarray:
    """Per joint (4,), how much of the moving bias applies and learns at a plan speed of
    ``velocity_ticks`` a period: none below FOLLOW_SLOW_TICKS / 2, all above FOLLOW_SLOW_TICKS."""
    return np.clip(2.0 * np.abs(np.asarray(velocity_ticks, dtype=float)) / FOLLOW_SLOW_TICKS - 1.0, 0.0, 1.0)


def settle_step(error_ticks, share: float, tolerance_ticks: int) -> np.ndarray:
    """How far (ticks, int (4,)) one try of the settle moves the aim: ``share`` of the error
    (target less read, ticks), at most ``SETTLE_MAX_CORRECTION_TICKS``; a joint still more than
    ``tolerance_ticks`` off moves a tick at least, so a small share never leaves it waiting out
    the timeout 2 ticks short."""
    err = np.asarray(error_ticks)
    step = np.rint(err * share).astype(np.int64)
    off = np.abs(err) > tolerance_ticks
    step[off] = np.sign(err[off]).astype(np.int64) * np.maximum(np.abs(step[off]), 1)
    return np.clip(step, -SETTLE_MAX_CORRECTION_TICKS, SETTLE_MAX_CORRECTION_TICKS)


def tool_deviation_mm(robot, read_ticks, read_pos, planned_ticks, planned_periods) -> np.ndarray:
    """Distance (K,) mm between the tool the servos reported and the tool the plan puts there at
    that moment: each read against the plan interpolated at ``read_pos`` (K,) periods into the
    timeline, whose rows ``planned_ticks`` (N, 4+) are at ``planned_periods`` (N,). In time, not
    along the path: a servo that trails its goals counts by how far it trails."""
    at = rows_at(np.asarray(planned_ticks)[:, :4], planned_periods, read_pos)
    tool = [robot.fk(robot.ticks_to_joints(t, check=False))[0] for t in (np.asarray(read_ticks)[:, :4], at)]
    return np.linalg.norm(tool[0] - tool[1], axis=1)


def rows_at(rows, row_periods, pos) -> np.ndarray:
    """The timeline's ``rows`` (N, M) (ticks, or any per-row values), whose rows are at
    ``row_periods`` (N,), interpolated at ``pos`` (K,) periods: (K, M) floats, held at the ends."""
    rows = np.asarray(rows, dtype=float)
    times = np.asarray(row_periods, dtype=float)
    pos = np.asarray(pos, dtype=float)
    j = np.clip(np.searchsorted(times, pos, side="right") - 1, 0, max(len(times) - 2, 0))
    nxt = np.minimum(j + 1, len(times) - 1)
    span = np.where(nxt > j, times[nxt] - times[j], 1.0)
    frac = np.clip((pos - times[j]) / span, 0.0, 1.0)[:, None]
    return rows[j] + frac * (rows[nxt] - rows[j])
