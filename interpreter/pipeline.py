"""The front half of the pipeline, as ``arm check`` runs it: parse, check, dry run. Shared by the
command line (``cli.program``) and the editor (``editor.analysis``)."""

from __future__ import annotations

from .language.checker import check
from .language.diagnostics import sort_key
from .language.parser import parse
from .language.source import read_source


def check_file(path: str, robot=None, source=None, trace=None, round_ahead: bool = False):
    """(parse result, check result or None, diagnostics, dry run or None) for one program file
    (``source``: its text, if already read; ``trace``: a ``CheckTrace`` to fill, for the editor;
    ``round_ahead``: a caller that compiles, ``dryrun.dry_run``);
    the dry run is None when the check did not get that far, and is returned so that no caller
    runs it twice."""
    source = source or read_source(path)
    parsed = parse(source.text, source.path)  # (the standard input's is `<stdin>`)
    dry = None
    if parsed.program is None:
        return parsed, None, parsed.diagnostics, dry
    checked = check(parsed.program, robot, trace)
    diags = list(checked.diagnostics)
    if checked.program is not None:
        from .planning import dryrun  # the kinematic dry run: every sample of every motion

        dry = dryrun.dry_run(checked.program, round_ahead)
        diags += dry.diagnostics
    return parsed, checked, sorted(diags, key=sort_key), dry
