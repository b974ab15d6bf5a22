"""The ``arm`` command: one subcommand per pipeline stage.

Exit codes: 0 ok, 1 the program has errors or the run failed, 2 bad usage or unreadable input.
No traceback reaches a user; set ``ARM_DEBUG=1`` to see one for an internal error.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from importlib import metadata

from armscript.robot.errors import ArmError

from . import calibrate, editor, emulator, is_interrupt, jog, kinematics, plot, program, run, view, where

EXIT_OK, EXIT_ERRORS, EXIT_USAGE = 0, 1, 2


def version() -> str:
    try:
        return metadata.version("armscript")
    except metadata.PackageNotFoundError:  # running from a source tree that is not installed
        return "0+unknown"


class _Parser(argparse.ArgumentParser):
    """argparse that exits with 2 and a one-line hint, as every other usage error does."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.print_usage(sys.stderr)
        sys.stderr.write(f"error: {message}\n  help: run '{self.prog} --help' for the options\n")
        raise SystemExit(EXIT_USAGE)

    def parse_args(self, args=None, namespace=None):
        """As argparse's, but an argument too many is told with the usage of the command it was
        given to (`arm fk 0 0 0 0 0` shows `arm fk`'s), not the top level's."""
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            subs = [a for a in self._actions if isinstance(a, argparse._SubParsersAction)]
            command = getattr(ns, "command", None)
            target = subs[0].choices.get(command, self) if subs and command else self
            target.error(f"unrecognized arguments: {' '.join(extras)}")
        return ns


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="arm", description="armscript: programs for Dynamixel robot arms "
                     "(parse, check, compile, run).")
    parser.add_argument("--version", action="version", version=f"armscript {version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module in (kinematics, program, run, where, jog, calibrate, plot, view, emulator, editor):
        module.register(sub)  # each module imports what its commands need only when they run
    return parser


def _streams_present() -> None:
    """A closed standard output or error (``arm check p.arm >&-``) leaves ``sys.stdout`` None:
    write to nowhere instead of failing, so the exit code still tells the result."""
    for name in ("stdout", "stderr"):
        if getattr(sys, name) is None:
            setattr(sys, name, open(os.devnull, "w", encoding="utf-8"))


def main(argv: list[str] | None = None) -> int:
    _streams_present()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "handler", None):
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        code = args.handler(args)
    except SystemExit as exc:  # argparse, --help, --version
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_USAGE)
    except ArmError as exc:
        sys.stderr.write(exc.render() + "\n")
        code = exc.exit_code
    except BrokenPipeError:
        code = EXIT_OK
    except (Exception, KeyboardInterrupt) as exc:  # pragma: no cover - the last line of defence
        if is_interrupt(exc):  # a Ctrl-C, or an error Python raised because of one
            sys.stderr.write("interrupted\n")
        else:
            if os.environ.get("ARM_DEBUG"):
                traceback.print_exc()
            sys.stderr.write(f"internal error: {type(exc).__name__}: {exc}\n"
                             "  help: this is a bug in armscript; run again with ARM_DEBUG=1 and report it\n")
        code = EXIT_ERRORS
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        pass
    return code


