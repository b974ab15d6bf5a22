"""The language front end: ``.arm`` text → AST (``parser``) → checked ops (``checker``).

Stages, each callable alone: ``parse(text, path)`` gives a ``ParseResult`` with the typed AST
(``ast``, every node with its ``Span`` from ``source``); ``check(program)`` resolves names and
units (``units``), expands tasks and repeats, tracks the world and returns a ``CheckResult`` whose
``checked.ops`` (``ops``) is what planning consumes. ``formatter`` writes the canonical layout;
``diagnostics`` holds diagnostics as data with their renderers, ``codes`` the table of every code.
"""
