"""The signals that stop a run: Ctrl-C (SIGINT), SIGTERM, SIGHUP and SIGQUIT.

During a run each one sets the runtime's ``stop_event``: the stream stops at the next cycle and
the arm holds; a second one only says the stop is under way. After the run the command ignores
them, so a late one cannot end the process by the signal while Python shuts down.
"""

from __future__ import annotations

import signal
import sys

STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT")
                     if hasattr(signal, name))


def ignore_stop_signals() -> None:
    """After a command's run: ignore the stop signals for the rest of the process. Python puts the
    default action back for its own handlers while it shuts down, so a Ctrl-C then would end the
    process by the signal (exit -2) after the summary was printed; an ignored signal stays ignored."""
    for sig in STOP_SIGNALS:
        try:
            signal.signal(sig, signal.SIG_IGN)
        except (OSError, ValueError):
            pass


def install_interrupt(runtime, out=sys.stderr):
    """Ctrl-C, SIGTERM, SIGHUP and SIGQUIT stop the stream at the next cycle (the arm holds); a
    second one says the safe stop is under way and changes nothing. Returns a function that puts
    the previous handlers back."""
    old = {}

    def handler(signum, frame):
        if runtime.stop_event.is_set():
            try:
                out.write("\nstopping safely: the arm holds, the log and summary are being written\n")
            except (OSError, ValueError):
                pass
        runtime.stop_event.set()

    for sig in STOP_SIGNALS:
        try:
            old[sig] = signal.signal(sig, handler)
        except (OSError, ValueError):  # not the main thread, or a signal this platform cannot catch
            pass

    def restore():
        for sig, h in old.items():
            signal.signal(sig, h)

    return restore
