"""The clock the stream keeps time by: the host's, or a test's that stalls on purpose."""

from __future__ import annotations

import time


class HostClock:
    """The host's clock for the stream (``time.perf_counter``, s). A test may pass a clock whose
    ``sleep_until`` oversleeps, to stall the stream on purpose."""

    def now(self) -> float:
        return time.perf_counter()

    def sleep(self, seconds: float) -> None:
        time.sleep(seconds)

    def sleep_until(self, deadline: float) -> None:
        """Sleep to within 1.5 ms of ``deadline``, then yield until it (no oversleeping)."""
        while True:
            left = deadline - time.perf_counter()
            if left <= 0:
                return
            if left > 0.002:
                time.sleep(left - 0.0015)
            elif left > 0.0002:
                time.sleep(0)
