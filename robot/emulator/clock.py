"""Clocks for the emulator: real time by default, or a simulated clock tests advance by hand."""

from __future__ import annotations

import threading
import time


class RealClock:
    """Seconds since the clock was made (time.monotonic)."""

    def __init__(self):
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0


class ScaledClock:
    """Real time sped up ``scale`` times: the emulated servos move that much faster, so a run at
    ``arm run --emulator-speed N`` takes 1/N of the time (the built-in emulator only)."""

    def __init__(self, scale: float = 1.0):
        if scale <= 0:
            raise ValueError("the scale must be positive")
        self.scale = scale
        self._t0 = time.monotonic()

    def now(self) -> float:
        return (time.monotonic() - self._t0) * self.scale


class SimClock:
    """A clock that moves only when told: ``advance(seconds)``. Thread-safe."""

    def __init__(self, start: float = 0.0):
        self._t = start
        self._lock = threading.Lock()

    def now(self) -> float:
        with self._lock:
            return self._t

    def advance(self, seconds: float) -> float:
        if seconds < 0:
            raise ValueError("a clock does not run backwards")
        with self._lock:
            self._t += seconds
            return self._t
