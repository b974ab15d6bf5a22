"""The exact positions behind an emulated run's reads (``arm emulator --exact-reads``), matched to
the run's own log (``arm run --log``), read for read.

A read is a whole tick: on an XM430 a tick is 0.088°, and one tick on one joint moves the
OpenManipulator-X's tool 0.3–0.5 mm. The emulator knows where its motors really are between the
ticks, and where the links are after the backlash (what the tool does), so a run on it can be
judged without the encoder's rounding, and by its ink.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import UsageError
from ..files import read_regular

MAX_FILE_BYTES = 512 * 1024 * 1024


@dataclass(frozen=True)
class ExactReads:
    """Per read instruction of Present Position: ``t_s`` (K,) s since the emulator started,
    ``present`` (K, n) the unrounded Present Position, ``link`` (K, n) the output shaft after the
    backlash, both in the register's ticks, columns in the order of ``ids`` (n,); NaN where a
    servo did not answer."""

    t_s: np.ndarray
    ids: np.ndarray
    present: np.ndarray
    link: np.ndarray


def load(path: str) -> ExactReads:
    """Read an ``--exact-reads`` file; a file that is not one is a ``UsageError``."""
    import io
    import zipfile

    data = read_regular(path, MAX_FILE_BYTES, "exact reads")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            out = ExactReads(z["t_s"], z["ids"], z["present"], z["link"])
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise UsageError(f"{path}: not an emulator's exact reads ({exc})",
                         help="write one with `arm run --emulator-exact-reads FILE` "
                              "or `arm emulator --exact-reads FILE`") from None
    if out.present.shape != out.link.shape or out.present.shape != (len(out.t_s), len(out.ids)):
        raise UsageError(f"{path}: its arrays do not agree in shape (not an emulator's exact reads)")
    return out


def match(read_ticks, present) -> np.ndarray | None:
    """For each logged read (K, n) of whole ticks, the index into ``present`` (M, n) of the exact
    read it was rounded from (Present Position is the exact value rounded to the nearest tick):
    the reads in order, each at the first exact read after the one before whose ticks it has.
    None when some logged read has no such exact read (the files are not of the same run)."""
    read = np.asarray(read_ticks, dtype=float)
    whole = np.rint(np.asarray(present, dtype=float))
    if len(read) == len(whole) and np.array_equal(read, whole):
        return np.arange(len(read))  # one exact read per logged read: the usual case
    same = {}  # ticks -> indices of the exact reads that round to them, in order
    for j, row in enumerate(map(tuple, whole)):
        same.setdefault(row, []).append(j)
    out = np.empty(len(read), dtype=np.int64)
    at = -1
    for k, row in enumerate(map(tuple, read)):
        candidates = same.get(row)
        if not candidates:
            return None
        later = int(np.searchsorted(candidates, at, side="right"))
        if later == len(candidates):
            return None
        at = out[k] = candidates[later]
    return out


def behind(e: ExactReads, servo_ids, read_ticks) -> tuple[np.ndarray, np.ndarray] | None:
    """(present, link) (K, len(servo_ids)) ticks: the exact positions behind each of a run log's
    reads ``read_ticks`` (K, n, the servos in the order of ``servo_ids``), in that order; None when
    a servo is not in ``e`` or the reads are not this file's (``match``)."""
    if not set(servo_ids) <= set(e.ids.tolist()):
        return None
    columns = [int(np.flatnonzero(e.ids == sid)[0]) for sid in servo_ids]
    at = match(read_ticks, e.present[:, columns])
    if at is None:
        return None
    return e.present[at][:, columns], e.link[at][:, columns]


def largest_deviation_mm(path: str, robot, timeline, report) -> float | None:
    """The largest distance (mm) between the tool where the emulated servos' exact positions put it
    and the plan at each read's moment, over the reads the run's own figure is over (the
    program's, those just after a stall apart: ``RunReport.max_deviation_mm``): that figure
    without the encoder's whole ticks. None when the file cannot be read or is not this run's."""
    from ..runtime import tool_deviation_mm

    try:
        e = load(path)
    except UsageError:
        return None
    exact = behind(e, list(robot.profile.servo_ids), report.read) if len(report.read) else None
    counted = ~np.isnan(report.read_pos) & ~report.read_after_stall
    if exact is None or not counted.any():
        return None
    present = exact[0][counted][:, :4]
    times = np.rint(timeline.t_s / robot.profile.control_period_s)
    dev = tool_deviation_mm(robot, present, report.read_pos[counted], timeline.ticks, times)
    return float(np.nanmax(dev)) if np.isfinite(dev).any() else None
