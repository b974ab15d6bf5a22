"""Diagnostics as data, and their three renderers: full (rustc-style), concise and JSON.

Wording (docs/errors.md): the headline stands on its own, lower-case, no final period; the label
under the caret says what is wrong at that spot; ``help`` says what to do.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from enum import Enum

from ..wording import counted
from .source import SourceFile, Span


class Severity(str, Enum):
    ERROR = "error"
    WARNING = "warning"


@dataclass(frozen=True)
class Diagnostic:
    code: str
    severity: Severity
    message: str
    span: Span | None
    label: str = ""
    notes: tuple[str, ...] = ()
    help: str | None = None
    related: tuple[tuple[Span, str], ...] = field(default=())
    replacement: str | None = None  # the text the span should be, when the fix is sure (a misspelling)

    @property
    def is_error(self) -> bool:
        return self.severity is Severity.ERROR

    def to_json(self) -> dict:
        return {
            "code": self.code, "severity": self.severity.value, "message": self.message,
            "span": self.span.to_json() if self.span else None, "label": self.label,
            "notes": list(self.notes), "help": self.help,
            "related": [{"span": s.to_json(), "label": label} for s, label in self.related],
            "replacement": self.replacement,
        }


def error(code: str, message: str, span: Span | None, label: str = "", *, notes=(), help=None, related=(),
          replacement=None):
    return Diagnostic(code, Severity.ERROR, message, span, label, tuple(notes), help, tuple(related), replacement)


def warning(code: str, message: str, span: Span | None, label: str = "", *, notes=(), help=None, related=(),
            replacement=None):
    return Diagnostic(code, Severity.WARNING, message, span, label, tuple(notes), help, tuple(related), replacement)


def sort_key(d: Diagnostic):
    s = d.span
    return (s.file, s.line, s.column) if s else ("", 0, 0)


# -- renderers ---------------------------------------------------------------------------------------
def render_concise(d: Diagnostic) -> str:
    where = f"{d.span}: " if d.span else ""
    text = f"{where}{d.severity.value}[{d.code}]: {d.message}"
    if d.label:
        text += f": {d.label}"
    return text


def render_full(d: Diagnostic, sources: dict[str, SourceFile]) -> str:
    head = f"{d.severity.value}[{d.code}]: {d.message}"
    out = [head]
    src = sources.get(d.span.file) if d.span else None
    pad = " "  # the gutter: as wide as the largest line number shown, so `|` and `=` line up
    if d.span is None:
        pass
    elif src is None:
        out.append(f"  --> {d.span}")
    else:
        snippets = [(d.span, d.label, "^")] + [(s, label, "-") for s, label in d.related if s.file == d.span.file]
        width = len(str(max(s.line for s, _, _ in snippets)))
        pad = " " * width
        out.append(f"{pad}--> {d.span}")
        out.append(f"{pad} |")
        for span, label, mark in sorted(snippets, key=lambda t: (t[0].line, t[0].column)):
            text = src.line_text(span.line)
            shown = _expand_tabs(text)
            start = len(_expand_tabs(text[:span.column - 1]))
            end_col = span.end_column if span.end_line == span.line else len(text) + 1
            length = max(1, len(_expand_tabs(text[:max(end_col - 1, span.column - 1)])) - start)
            if len(shown) > 160:  # a very long line: show a window around the span
                lo = max(0, start - 60)
                shown = ("…" if lo else "") + shown[lo:lo + 150] + "…"
                start = start - lo + (1 if lo else 0)
                length = min(length, 150 - (start - 1))
            out.append(f"{span.line:>{width}} | {shown}")
            caret = " " * start + mark * length
            out.append(f"{pad} | {caret}" + (f" {label}" if label else ""))
        out.append(f"{pad} |")
    for note in d.notes:
        out.append(f"{pad} = note: {note}")
    if d.help:
        out.append(f"{pad} = help: {d.help}")
    return "\n".join(out)


def _expand_tabs(text: str) -> str:
    return text.replace("\t", "    ")


def render_json(diagnostics: list[Diagnostic], fixes: list | None = None) -> str:
    """The diagnostics as a JSON list; with ``fixes`` (one JSON object or None per diagnostic,
    ``arm check``'s), each has its ``fix``."""
    items = [d.to_json() for d in diagnostics]
    if fixes is not None:
        items = [item | {"fix": fix} for item, fix in zip(items, fixes, strict=True)]
    return json.dumps(items, indent=2, ensure_ascii=False)


def summary_line(diagnostics: list[Diagnostic]) -> str:
    errors = sum(d.is_error for d in diagnostics)
    warnings = len(diagnostics) - errors
    parts = []
    if errors:
        parts.append(counted(errors, "error"))
    if warnings:
        parts.append(counted(warnings, "warning"))
    return ", ".join(parts)
