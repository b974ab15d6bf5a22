"""The ``arm`` command: ``main`` parses the arguments, one module per command family runs them.

``program`` (check, fmt, compile), ``kinematics`` (fk, ik), ``run`` (run, ports), ``plot`` (plot,
animate, reach), ``emulator`` (emulator). Each module's ``register`` adds its subcommands and
imports what they need only when they run.

This module imports nothing heavy itself, so a Ctrl-C while the rest loads is caught by ``main``
("interrupted", exit 1) instead of ending in a traceback.
"""

import sys


def _unraisable(hook_args) -> None:
    """A Ctrl-C that lands in a callback Python calls on its own (the import system's module-lock
    cleanup, a weakref finaliser) cannot be caught there and would print "Exception ignored ...
    Traceback"; the run is being interrupted anyway and ``main`` says so. Anything else goes to
    Python's own hook."""
    if isinstance(hook_args.exc_value, KeyboardInterrupt):
        return
    sys.__unraisablehook__(hook_args)


def is_interrupt(exc: BaseException) -> bool:
    """A Ctrl-C, or an error Python raised because of one: a KeyboardInterrupt inside a class's
    ``__set_name__`` while a module loads comes out as a RuntimeError caused by it (Python 3.11)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _say_interrupted() -> int:
    try:
        sys.stderr.write("interrupted\n")
    except (OSError, ValueError, AttributeError):
        pass
    return 1


def main(argv=None) -> int:
    sys.unraisablehook = _unraisable
    try:
        from .app import main as run_main

        return run_main(argv)
    except BaseException as exc:  # noqa: BLE001 - a Ctrl-C, however Python wrapped it
        if not is_interrupt(exc):
            raise
        return _say_interrupted()


def __getattr__(name: str):
    if name in ("EXIT_ERRORS", "EXIT_OK", "EXIT_USAGE", "build_parser"):
        from . import app as main_module

        return getattr(main_module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["EXIT_ERRORS", "EXIT_OK", "EXIT_USAGE", "build_parser", "main"]
