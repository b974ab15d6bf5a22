"""armscript.interpreter: the pipeline from ``.arm`` text to the servo timeline, and the CLI.

    parse → check → plan → sample → check samples → compile → run

``language`` (parse, check, fmt, diagnostics), ``planning`` (plan, sample, dry run, timeline),
``cli`` (the ``arm`` command) and ``views`` (pictures). Each stage is callable alone, and the
common entry points are importable from here (loaded on first use, so importing this package
costs nothing)::

    from armscript.interpreter import parse, check, dry_run, compile_timeline
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "parse": "armscript.interpreter.language.parser",
    "check": "armscript.interpreter.language.checker",
    "format_program": "armscript.interpreter.language.formatter",
    "plan": "armscript.interpreter.planning.planner",
    "sample": "armscript.interpreter.planning.sampler",
    "dry_run": "armscript.interpreter.planning.dryrun",
    "compile_timeline": "armscript.interpreter.planning.timeline",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = sorted(_EXPORTS)
