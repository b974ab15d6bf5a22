"""``arm teach``'s program side: the lines recorded go into the program file at a cursor, and the
file is never lost (every write is whole, to a temporary file renamed over it; the version from
before the session is kept as ``PROG.arm.bak``)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

from armscript.robot.errors import UsageError
from armscript.robot.files import check_output_place, rewrite_in_place, write_text_atomic

from ..wording import counted

SPOT = re.compile(r"^\s*spot\s+([A-Za-z_][A-Za-z0-9_]*)", re.MULTILINE)
INDENT = "    "


class ProgramRecorder:
    """Inserts lines into ``path`` before line ``at_line`` (1-based; None: at the end), each after
    the one before; a missing file is created with a ``robot`` line."""

    def __init__(self, path: str, at_line: int | None = None, robot_name: str | None = None):
        from ..language.source import read_source

        check_output_place(path, "program")
        self.path = path
        self.existed = Path(path).exists()
        if self.existed:
            self.original = read_source(path).text
        else:
            self.original = ""
        text = self.original or f'robot "{robot_name or "openmanipulator-x"}"\n'
        self.newline = "\r\n" if "\r\n" in text else "\n"
        self.lines = text.splitlines(keepends=True)
        if self.lines and not self.lines[-1].endswith(("\n", "\r")):
            self.lines[-1] += self.newline
        last = len(self.lines) + 1
        if at_line is not None and not 1 <= at_line <= last:
            raise UsageError(f"--at {at_line}: {path} has lines 1 to {last - 1}",
                             help=f"give a line from 1 to {last} ({last}: after the last)")
        self.cursor = (at_line - 1) if at_line is not None else len(self.lines)
        self.recorded: list[tuple[int, str]] = []  # (index, line) of every line inserted, for undo
        self.backed_up = False

    @property
    def backup_path(self) -> str:
        return self.path + ".bak"

    def _indent(self) -> str:
        """The indentation at the cursor: the next line's, or inside a block just opened, one more."""
        after = self.lines[self.cursor] if self.cursor < len(self.lines) else ""
        before = next((ln for ln in reversed(self.lines[:self.cursor]) if ln.strip()), "")
        lead = re.match(r"[ \t]*", before).group(0)
        if before.rstrip().endswith("{"):
            return lead + INDENT
        if after.strip() and not after.strip().startswith("}"):
            return re.match(r"[ \t]*", after).group(0)
        return lead

    def insert(self, line: str) -> str:
        """Put ``line`` at the cursor, write the file, and say where."""
        text = self._indent() + line + self.newline
        self.lines.insert(self.cursor, text)
        self.recorded.append((self.cursor, text))
        self.cursor += 1
        self._write()
        return f"{self.path}:{self.cursor}: {line}"

    def insert_spot(self, line: str) -> str:
        """Put a ``spot`` declaration where the language takes it: at the cursor when that is in the
        scene (at the top level, before the first command), else after the program's last spot
        (or its last scene line before the first command); the cursor stays on its line."""
        index = self._scene_index()
        if index is None:
            return self.insert(line)
        text = line + self.newline
        self.lines.insert(index, text)
        self.recorded.append((index, text))
        if index <= self.cursor:
            self.cursor += 1
        self._write()
        return f"{self.path}:{index + 1}: {line} (with the scene: a spot comes before the first command)"

    def _scene_index(self) -> int | None:
        """Where a spot goes when not at the cursor (None: the cursor is right, or the program does
        not parse and the cursor is all there is)."""
        from ..language import ast
        from ..language.parser import parse

        parsed = parse("".join(self.lines), self.path)
        if parsed.program is None:
            return None
        top = parsed.program.statements
        first = min((st.span.line - 1 for st in top if isinstance(st, ast.COMMANDS)), default=len(self.lines))
        in_task = any(isinstance(st, ast.TaskDef) and st.span.line - 1 < self.cursor < st.span.end_line
                      for st in top)
        if self.cursor <= first and not in_task:
            return None
        scene = [st for st in top if isinstance(st, ast.DECLARATIONS) and not isinstance(st, ast.TaskDef)
                 and st.span.line - 1 < first]
        spots = [st for st in scene if isinstance(st, ast.SpotDecl)]
        after = (spots or scene)
        return max(st.span.end_line for st in after) if after else 0

    def undo(self) -> str:
        if not self.recorded:
            return "nothing to undo"
        index, text = self.recorded.pop()
        del self.lines[index]
        if index < self.cursor:
            self.cursor -= 1
        self._write()
        return f"removed {self.path}:{index + 1}: {text.strip()}"

    def spot_names(self) -> list[str]:
        return SPOT.findall("".join(self.lines))

    def _write(self) -> None:
        if self.existed and not self.backed_up:
            write_text_atomic(self.backup_path, self.original, "backup")
            self.backed_up = True
        rewrite_in_place(self.path, "".join(self.lines))

    def summary(self) -> str:
        n = len(self.recorded)
        out = f"{self.path}: {counted(n, 'line')} recorded"
        if self.backed_up:
            out += f"; the version from before is {self.backup_path}"
        return out + (f"; check it with `arm check {self.path}`" if n else "")


def teach_scene(path: str, robot_name: str | None):
    """(robot, jog scene, robot name) for teaching into ``path``: the program's robot and scene
    when it checks; else (a new or broken program) ``--robot``'s and no scene, said on stderr."""
    from armscript.robot import load_robot

    from ..language.checker import check
    from ..language.parser import parse
    from ..language.source import read_source
    from ..planning.jog import JogScene, scene_of

    robot = load_robot(robot_name) if robot_name else None
    if not Path(path).exists():
        return robot or load_robot(), JogScene(), robot_name
    parsed = parse(read_source(path).text, path)
    checked = check(parsed.program, robot) if parsed.program is not None else None
    errors = [d for d in (checked.diagnostics if checked else parsed.diagnostics) if d.is_error]
    if checked is None or checked.program is None or errors:
        sys.stderr.write(f"{path} has errors ({len(errors)}; see `arm check {path}`): jogging without its scene\n")
        return robot or load_robot(), JogScene(), robot_name
    program = checked.program
    return program.robot, scene_of(program), robot_name
