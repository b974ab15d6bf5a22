"""Source files and spans. A ``Span`` is a half-open range of one file, with 1-based lines and
columns (columns count characters); every AST node, plan segment and timeline sample keeps one."""

from __future__ import annotations

import sys

import bisect
from dataclasses import dataclass

from armscript.robot.errors import UsageError
from armscript.robot.files import read_regular


@dataclass(frozen=True)
class Span:
    file: str
    line: int
    column: int
    end_line: int
    end_column: int
    start: int  # character offsets into the source text
    end: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"

    def to_json(self) -> dict:
        return {"file": self.file, "line": self.line, "column": self.column, "end_line": self.end_line,
                "end_column": self.end_column}


def span_key(span) -> tuple | None:
    """(file, line, column) of a span (None for none): one statement, whatever run or call of it."""
    return None if span is None else (span.file, span.line, span.column)


@dataclass(frozen=True)
class SourceFile:
    """The text of one program and where its lines start."""

    path: str
    text: str

    def __post_init__(self):
        starts = [0]
        starts.extend(i + 1 for i, ch in enumerate(self.text) if ch == "\n")
        object.__setattr__(self, "_line_starts", starts)

    def line_text(self, line: int) -> str:
        """The text of a 1-based line, without its newline."""
        starts = self._line_starts
        if not 1 <= line <= len(starts):
            return ""
        end = starts[line] - 1 if line < len(starts) else len(self.text)
        return self.text[starts[line - 1]:end].rstrip("\r")

    def span(self, start: int, end: int) -> Span:
        """The span of character offsets [start, end)."""
        line, col = self.position(start)
        end_line, end_col = self.position(max(end, start))
        return Span(self.path, line, col, end_line, end_col, start, end)

    def position(self, offset: int) -> tuple[int, int]:
        i = bisect.bisect_right(self._line_starts, offset) - 1
        return i + 1, offset - self._line_starts[i] + 1

    @property
    def line_count(self) -> int:
        return len(self._line_starts)


MAX_PROGRAM_BYTES = 16 * 1024 * 1024  # a program larger than this is refused unread


STDIN = "-"  # a program path that means the standard input...
STDIN_NAME = "<stdin>"  # ...and the name its diagnostics give it


def read_source(path: str) -> SourceFile:
    """Read a program as UTF-8; a missing file, a folder, a pipe or device, a file over
    ``MAX_PROGRAM_BYTES`` or other bytes than UTF-8 raise ``UsageError`` (exit 2). ``-`` is the
    standard input (an editor's format-on-save pipes the text), named ``<stdin>``."""
    if path == STDIN:
        data, path = sys.stdin.buffer.read(MAX_PROGRAM_BYTES + 1), STDIN_NAME
        if len(data) > MAX_PROGRAM_BYTES:
            raise UsageError(f"{path}: more than a program can be ({MAX_PROGRAM_BYTES:,} bytes)")
    else:
        data = read_regular(path, MAX_PROGRAM_BYTES, "program")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise UsageError(f"{path}:{line}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})",
                         help="save the program as UTF-8") from None
    if text.startswith("\ufeff"):
        text = text[1:]
    return SourceFile(path, text)
