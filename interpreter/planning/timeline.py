"""The servo timeline: what the runtime plays, one row of goals per control period (a hold: two).

Layout (docs/timeline.md): ``t_s`` (N,) seconds; ``ticks`` (N, 5) int32, columns j1-j4 then the
gripper; ``goal_current`` (N,) int16, the gripper's Goal Current in 2.69 mA units; ``segment``
(N,) int32, the segment each row belongs to (-1 for the start row); ``segments``, one entry per
segment with its source span, label, whether the arm must settle at its end, and the width of the
object a grip should close on; ``meta`` with the format version, robot profile name and digest,
source digest, control period and armscript version. The same program compiles to byte-identical
files; ``digest`` covers everything and the runtime re-checks it.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import zipfile
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from armscript.robot import servo_map
from armscript.robot.errors import ArmError, UsageError
from armscript.robot.files import atomic_output, check_regular

FORMAT_VERSION = 1
CSV_HEADER = ["t_s", "j1", "j2", "j3", "j4", "gripper", "goal_current", "segment"]
CSV_MAGIC = "# armscript timeline"
MAX_TIMELINE_BYTES = 512 * 1024 * 1024  # a timeline file larger than this is refused unread
DIGEST_CHARS = 64  # SHA-256 in hex
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


class TimelineError(ArmError):
    """A timeline that cannot be loaded or does not fit the robot (exit 1)."""


@dataclass
class Timeline:
    t_s: np.ndarray
    ticks: np.ndarray
    goal_current: np.ndarray
    segment: np.ndarray
    segments: list[dict]
    meta: dict
    digest: str = field(default="")

    def __post_init__(self):
        self.t_s = np.ascontiguousarray(self.t_s, dtype=np.float64)
        self.ticks = np.ascontiguousarray(self.ticks, dtype=np.int32)
        self.goal_current = np.ascontiguousarray(self.goal_current, dtype=np.int16)
        self.segment = np.ascontiguousarray(self.segment, dtype=np.int32)
        if not self.digest:
            self.digest = self.compute_digest()

    def __len__(self) -> int:
        return int(self.t_s.size)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1]) if len(self) else 0.0

    def compute_digest(self) -> str:
        h = hashlib.sha256()
        for arr in (self.t_s, self.ticks, self.goal_current, self.segment):
            h.update(arr.tobytes())
        h.update(_canonical(self.segments).encode())
        h.update(_canonical({k: v for k, v in self.meta.items() if k != "digest"}).encode())
        return h.hexdigest()

    def motion_digest(self) -> str:
        """A digest of the motion alone (the rows' times, ticks and gripper currents): the same for
        the same program whatever path it was compiled by, or the armscript that compiled it; what
        a run log records to tell which motion it ran (``arm plot --log``, ``arm view --log``)."""
        h = hashlib.sha256()
        for arr in (self.t_s, self.ticks, self.goal_current):
            h.update(np.ascontiguousarray(arr).tobytes())
        return h.hexdigest()

    def line_of(self, row: int) -> str:
        """'file:line' of the source line a row came from, with ', called at file:line' (the program's
        own line that calls the task) for a line in a task ('the start pose' for the start row, 'the
        approach to the first pose' for row -1, which the runtime logs the approach at)."""
        if row < 0:
            return "the approach to the first pose"
        seg = int(self.segment[min(row, len(self) - 1)])
        if seg < 0:
            return "the start pose"
        s = self.segments[seg]
        called = f", called at {s['calls'][0]}" if s.get("calls") else ""  # a task's line: where the program calls it
        return f"{s['file']}:{s['line']}{called}"


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def armscript_version() -> str:
    try:
        return metadata.version("armscript")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def compile_timeline(checked, dry) -> Timeline:
    """The timeline of a checked, dry-run program (``dryrun.dry_run``); refuses if it has errors."""
    if not dry.ok:
        raise TimelineError("the program has errors; run `arm check` to see them")
    robot = checked.robot
    prof = robot.profile
    s = dry.samples
    servo_map.joints_to_ticks(prof, s.q, check=True)  # every angle inside its limits, or an error
    joints = dry.joint_ticks(robot)  # the ticks nearest the path (robot.rounding)
    grip = servo_map.gripper_mm_to_ticks(prof.gripper, s.gripper_mm)
    current = servo_map.force_percent_to_current_units(prof.gripper, s.force_percent)
    ticks = np.column_stack([joints, grip]).astype(np.int32)
    segments = []
    for seg in dry.plan.segments:
        sp = seg.span
        segments.append({
            "file": sp.file, "line": sp.line, "column": sp.column, "end_line": sp.end_line,
            "end_column": sp.end_column, "label": seg.label, "space": seg.space, "settle": bool(seg.settle),
            "duration_s": round(seg.duration_s, 6), "expect_object_mm": seg.expect_object_mm,
            "calls": [f"{c.file}:{c.line}" for c in seg.call_stack],
        })
    source_text = checked.source.text if checked.source is not None else ""
    meta = {
        "format": FORMAT_VERSION,
        "robot": prof.name,
        "profile_digest": prof.digest,
        "source": checked.source.path if checked.source is not None else "",
        "source_digest": hashlib.sha256(source_text.encode("utf-8")).hexdigest(),
        "control_period_s": prof.control_period_s,
        "servo_ids": list(prof.servo_ids),
        "armscript_version": armscript_version(),
        "samples": int(len(s)),
    }
    return Timeline(s.t_s.copy(), ticks, current, s.segment.copy(), segments, meta)


# -- files -------------------------------------------------------------------------------------------
def _writer(path: str):
    suffix = Path(path).suffix.lower()
    writers = {".npz": _save_npz, ".csv": _save_csv, ".json": _save_json}
    if suffix not in writers:
        raise UsageError(f"{path}: unknown timeline format {suffix or '(none)'}",
                         help="name the output .npz (to run), .csv or .json (or, for arm compile, .ros2.yaml: ROS 2)")
    return writers[suffix]


def check_format(path: str) -> None:
    """``UsageError`` if ``save`` cannot write this extension (before compiling for it)."""
    _writer(path)


def save(timeline: Timeline, path: str) -> None:
    """Write .npz (native), .csv (ticks only) or .json, chosen by the extension."""
    writer = _writer(path)
    with atomic_output(path, "timeline") as tmp:  # the old file stays whole until the new one is
        writer(timeline, tmp)


def _save_npz(t: Timeline, path: str) -> None:
    arrays = {"t_s": t.t_s, "ticks": t.ticks, "goal_current": t.goal_current, "segment": t.segment,
              "segments_json": np.frombuffer(_canonical(t.segments).encode(), dtype=np.uint8),
              "meta_json": np.frombuffer(_canonical({**t.meta, "digest": t.digest}).encode(), dtype=np.uint8)}
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, arr in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.ascontiguousarray(arr), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)  # no clock: byte-identical output
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, buf.getvalue(), compresslevel=1)


def _save_csv(t: Timeline, path: str) -> None:
    """Comment lines with the meta (and digest) and the segments as JSON, then a header and one row
    per sample; times are written exactly (``repr``), so the file loads to the same digest."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        f.write(f"{CSV_MAGIC} {FORMAT_VERSION}\n")
        f.write("# meta " + _canonical({**t.meta, "digest": t.digest}) + "\n")
        f.write("# segments " + _canonical(t.segments) + "\n")
        w = csv.writer(f, lineterminator="\n")
        w.writerow(CSV_HEADER)
        for ts, row, cur, seg in zip(t.t_s.tolist(), t.ticks.tolist(), t.goal_current.tolist(), t.segment.tolist()):
            w.writerow([repr(ts), *row, cur, seg])


def _save_json(t: Timeline, path: str) -> None:
    doc = {"meta": {**t.meta, "digest": t.digest}, "segments": t.segments, "t_s": t.t_s.tolist(),
           "ticks": t.ticks.tolist(), "goal_current": t.goal_current.tolist(), "segment": t.segment.tolist()}
    with open(path, "w", encoding="utf-8") as f:
        json.dump(doc, f, separators=(",", ":"), ensure_ascii=False)
        f.write("\n")


def load(path: str) -> Timeline:
    """Load a .npz, .json or .csv timeline; any damage is a TimelineError naming the file.

    Only a regular file is read (not a FIFO or a device), at most ``MAX_TIMELINE_BYTES``; the
    stored digest is kept as it is (never recomputed), for ``validate`` to compare."""
    suffix = Path(path).suffix.lower()
    readers = {".npz": _load_npz, ".json": _load_json, ".csv": _load_csv}
    if suffix not in readers:
        raise UsageError(f"{path}: not a timeline (.npz, .json or .csv)",
                         help="run the program itself, or the timeline `arm compile` wrote")
    check_regular(path, MAX_TIMELINE_BYTES, "timeline")
    try:
        t_s, ticks, current, segment, segments, meta = readers[suffix](path)
        if not isinstance(meta, dict):
            raise ValueError("its meta is not an object")
        if not isinstance(segments, list) or not all(isinstance(s, dict) for s in segments):
            raise ValueError("its segments are not a list of objects")
        digest = meta.get("digest")
        if not isinstance(digest, str) or len(digest) != DIGEST_CHARS or any(c not in "0123456789abcdef"
                                                                          for c in digest):
            raise TimelineError(f"{path}: the timeline has no valid digest, so nothing proves it is what "
                                "`arm compile` wrote", help="compile the program again; never edit a timeline")
        arrays = [_numeric(t_s, np.float64, "t_s"), _numeric(ticks, np.int32, "ticks"),
                  _numeric(current, np.int16, "goal_current"), _numeric(segment, np.int32, "segment")]
        return Timeline(*arrays, segments, {k: v for k, v in meta.items() if k != "digest"}, digest=digest)
    except (TimelineError, UsageError):
        raise
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file") from None
    except (OSError, ValueError, KeyError, TypeError, OverflowError, RecursionError, IndexError, zipfile.BadZipFile,
            UnicodeDecodeError, csv.Error) as exc:
        raise TimelineError(f"{path}: not a readable timeline ({type(exc).__name__}: {str(exc)[:200]})",
                            help="compile it again with `arm compile`") from None


def _numeric(values, dtype, name: str) -> np.ndarray:
    """``values`` as an array of ``dtype``, refusing what does not fit it exactly (no wrap-around,
    no truncated fractions, no objects)."""
    arr = np.asarray(values)
    if arr.dtype == object or arr.dtype.kind not in "iufb":
        raise ValueError(f"`{name}` holds something other than numbers")
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        if arr.size and (not np.all(np.isfinite(arr)) or arr.min() < info.min or arr.max() > info.max
                         or np.any(arr != np.round(arr))):
            raise ValueError(f"`{name}` holds values that are not {np.dtype(dtype).name} integers")
    return np.ascontiguousarray(arr, dtype=dtype)


#: the arrays an .npz timeline holds (``_save_npz``)
NPZ_ARRAYS = ("t_s", "ticks", "goal_current", "segment", "segments_json", "meta_json")


def _load_npz(path: str):
    if not zipfile.is_zipfile(path):  # (np.load would take it for a pickle, and say so)
        raise ValueError("it is not a zip archive, as an .npz is")
    with np.load(path, allow_pickle=False) as z:
        missing = [name for name in NPZ_ARRAYS if name not in z.files]
        if missing:
            raise ValueError(f"it has no {', '.join(missing)} array{'s' if len(missing) > 1 else ''}")
        arrays = {k: z[k] for k in NPZ_ARRAYS}
    meta = json.loads(bytes(arrays["meta_json"]).decode())
    segments = json.loads(bytes(arrays["segments_json"]).decode())
    return arrays["t_s"], arrays["ticks"], arrays["goal_current"], arrays["segment"], segments, meta


def _load_json(path: str):
    with open(path, encoding="utf-8") as f:
        doc = json.load(f)
    if not isinstance(doc, dict):
        raise ValueError("the document is not an object")
    return doc["t_s"], doc["ticks"], doc["goal_current"], doc["segment"], doc["segments"], doc["meta"]


def _load_csv(path: str):
    with open(path, encoding="utf-8", newline="") as f:
        first = f.readline().rstrip("\n")
        if not first.startswith(CSV_MAGIC):
            raise ValueError(f"the first line is not `{CSV_MAGIC} {FORMAT_VERSION}`")
        meta_line, seg_line = f.readline(), f.readline()
        if not meta_line.startswith("# meta ") or not seg_line.startswith("# segments "):
            raise ValueError("the meta and segments comment lines are missing")
        meta = json.loads(meta_line[len("# meta "):])
        segments = json.loads(seg_line[len("# segments "):])
        reader = csv.reader(f)
        if next(reader) != CSV_HEADER:
            raise ValueError("the header is not " + ",".join(CSV_HEADER))
        rows = [r for r in reader]
    if any(len(r) != len(CSV_HEADER) for r in rows):
        raise ValueError(f"a row does not have {len(CSV_HEADER)} columns")
    t_s = [float(r[0]) for r in rows]
    ints = np.array([[int(v) for v in r[1:]] for r in rows], dtype=np.int64).reshape(-1, len(CSV_HEADER) - 1)
    return t_s, ints[:, :5], ints[:, 5], ints[:, 6], segments, meta


_SEGMENT_FIELDS = {"file": str, "line": int, "column": int, "end_line": int, "end_column": int, "label": str,
                   "space": str, "settle": bool, "duration_s": (int, float), "calls": list}


def _shown(value, limit: int = 80) -> str:
    """A name the file gives, for a message: whole up to ``limit`` characters, else its start and
    its end (a profile's path ends in its file name, which is what the user must see)."""
    text = str(value)
    if len(text) <= limit:
        return text
    keep = limit - 1
    return text[:keep // 3] + "…" + text[len(text) - (keep - keep // 3):]


def validate(t: Timeline, robot, source: str = "the timeline") -> None:
    """Refuse a timeline that was tampered with or does not fit this robot, before anything moves.

    Every field is checked, so nothing in the file can fail once the arm moves: the digest, the
    format, the profile (the one the user chose, never one the file names), the shapes, the times,
    every segment entry, every goal against the limits and every step against the servo's speed.
    """
    prof = robot.profile
    if t.meta.get("format") != FORMAT_VERSION:
        raise TimelineError(f"{source}: timeline format {t.meta.get('format')!r}, this armscript reads {FORMAT_VERSION}",
                            help="compile the program again")
    if t.digest != t.compute_digest():
        raise TimelineError(f"{source}: the digest does not match its contents (the file was changed)",
                            help="compile the program again; never edit a timeline by hand")
    if t.meta.get("robot") != prof.name or t.meta.get("profile_digest") != prof.digest:
        raise TimelineError(f"{source}: compiled for robot profile {_shown(t.meta.get('robot'))!r} "
                            f"(digest {str(t.meta.get('profile_digest'))[:12]}), not for {prof.name!r} "
                            f"(digest {prof.digest[:12]}), the profile this run uses",
                            help="compile the program again for this robot, or name the profile it was compiled "
                                 "for with --robot if that is the arm's")
    n = len(t)
    if n == 0 or t.ticks.shape != (n, 5) or t.goal_current.shape != (n,) or t.segment.shape != (n,):
        raise TimelineError(f"{source}: the arrays do not have matching shapes")
    if abs(float(t.meta.get("control_period_s", 0) or 0) - prof.control_period_s) > 1e-12:
        raise TimelineError(f"{source}: control period {t.meta.get('control_period_s')!r} s, the profile's is "
                            f"{prof.control_period_s} s")
    if not np.all(np.isfinite(t.t_s)) or t.t_s[0] != 0.0:
        raise TimelineError(f"{source}: sample times are not finite numbers starting at 0")
    _validate_times(t, prof.control_period_s, source)
    _validate_segments(t, source)
    lo, hi = robot.joint_tick_limits
    bad = (t.ticks[:, :4] < lo) | (t.ticks[:, :4] > hi)
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        raise TimelineError(f"{source}: row {row} ({t.line_of(row)}) sends joint {col + 1} to tick "
                            f"{t.ticks[row, col]}, outside {lo[col]}..{hi[col]}",
                            help="compile the program again; never edit a timeline by hand")
    g = prof.gripper
    glo, ghi = robot.gripper_tick_limits
    if np.any((t.ticks[:, 4] < glo) | (t.ticks[:, 4] > ghi)):
        row = int(np.flatnonzero((t.ticks[:, 4] < glo) | (t.ticks[:, 4] > ghi))[0])
        raise TimelineError(f"{source}: row {row} sends the gripper to tick {t.ticks[row, 4]}, outside {glo}..{ghi}")
    max_units = servo_map.force_percent_to_current_units(g, 100.0)
    if np.any(np.abs(t.goal_current.astype(np.int32)) > max_units):
        raise TimelineError(f"{source}: a gripper goal current beyond {max_units} units")
    per_tick = prof.servo.ticks_per_rev / (2 * np.pi)
    max_step = prof.limits.max_speed_rad_s * prof.control_period_s * per_tick + 1.0  # +1: rounding
    steps = np.abs(np.diff(t.ticks[:, :4].astype(np.int64), axis=0))
    if steps.size and steps.max() > max_step:
        row, col = map(int, np.argwhere(steps > max_step)[0])
        raise TimelineError(f"{source}: joint {col + 1} jumps {steps[row, col]} ticks in one period at row {row + 1} "
                            f"({t.line_of(row + 1)}); the servo manages {max_step:.0f}",
                            help="compile the program again; never edit a timeline by hand")


def _validate_times(t: Timeline, period_s: float, source: str) -> None:
    """Rows are one control period apart, or a whole number of periods where the arm holds still
    (a compact hold: the rows on both sides send the same goals, so nothing moves in between)."""
    if len(t) < 2:
        return
    periods = np.diff(t.t_s) / period_s
    whole = np.rint(periods)
    if np.any(whole < 1) or np.any(np.abs(periods - whole) > 1e-6 * np.maximum(1.0, whole)):
        raise TimelineError(f"{source}: sample times are not whole control periods ({period_s} s) apart")
    gaps = np.flatnonzero(whole > 1)
    same = np.all(t.ticks[gaps] == t.ticks[gaps + 1], axis=1) & (t.goal_current[gaps] == t.goal_current[gaps + 1]) \
        & (t.segment[gaps] == t.segment[gaps + 1])
    if not np.all(same):
        row = int(gaps[~same][0]) + 1
        raise TimelineError(f"{source}: row {row} ({t.line_of(row)}) comes {periods[row - 1]:.0f} periods after the "
                            "one before but is not the same pose; only a hold may skip periods",
                            help="compile the program again; never edit a timeline by hand")


def _validate_segments(t: Timeline, source: str) -> None:
    """Every row's segment exists, segments run in order, and each entry has its fields' types."""
    count = len(t.segments)
    if t.segment.min() < -1 or t.segment.max() >= count or np.any(np.diff(t.segment) < 0):
        raise TimelineError(f"{source}: the rows' segment numbers do not run 0..{count - 1} in order")
    for i, seg in enumerate(t.segments):
        for key, kind in _SEGMENT_FIELDS.items():
            value = seg.get(key)
            if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
                raise TimelineError(f"{source}: segment {i} has no valid `{key}`")
        expect = seg.get("expect_object_mm")
        if expect is not None and (isinstance(expect, bool) or not isinstance(expect, (int, float))
                                   or not 0 < expect < 1000):
            raise TimelineError(f"{source}: segment {i} has no valid `expect_object_mm`")
        if not all(isinstance(c, str) for c in seg["calls"]):
            raise TimelineError(f"{source}: segment {i} has no valid `calls`")
