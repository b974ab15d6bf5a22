"""The ``arm`` command: ``main`` parses the arguments, one module per command family runs them.

``program`` (check, fmt, compile), ``kinematics`` (fk, ik), ``run`` (run, ports), ``plot`` (plot,
animate, reach), ``emulator`` (emulator). Each module's ``register`` adds its subcommands and
imports what they need only when they run.
"""

from .main import EXIT_ERRORS, EXIT_OK, EXIT_USAGE, build_parser, main

__all__ = ["EXIT_ERRORS", "EXIT_OK", "EXIT_USAGE", "build_parser", "main"]
