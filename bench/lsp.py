"""The language server's cost per edit: `arm lsp` is started as an editor starts it, a program is
opened, and N edits are sent one by one (each waiting for its diagnostics); the server process's
CPU time (from /proc) over the edits, per edit, is compared with the same check done in this
process (`check_file`, what `arm check` runs) and with a one-line program's edits (what the
server's own protocol work costs). Target: re-checking programs/cubes.arm after an edit costs at
most 100 ms of CPU in a warm server.

    python bench/lsp.py [--edits 20] [--program programs/cubes.arm]
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from lsp_client import LspClient  # noqa: E402

BUDGET_MS = 100.0


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def variants(text: str, n: int) -> list[str]:
    """``n`` edits of a program, each a real change: its first number one larger each time (or a
    comment line, if it has no number), as someone typing would make."""
    m = re.search(r"\d+(?= ?mm/s)", text) or re.search(r"\d+", text)
    if m is None:
        return [text + f"# edit {i}\n" for i in range(n)]
    return [text[:m.start()] + str(int(m.group()) + i + 1) + text[m.end():] for i in range(n)]


def server_ms_per_edit(path: Path, text: str, edits: int) -> tuple[float, float]:
    """(CPU ms per edit, CPU ms of the first check on open) of a fresh server."""
    client = LspClient(path.parent)
    try:
        started = cpu_s(client.proc.pid)
        uri = client.open(path, text)
        client.diagnostics(uri, version=1)
        opened = (cpu_s(client.proc.pid) - started) * 1000
        for version, new in enumerate(variants(text, 3), start=2):  # warm up
            client.notify("textDocument/didChange", {"textDocument": {"uri": uri, "version": version},
                                                     "contentChanges": [{"text": new}]})
            client.diagnostics(uri, version=version)
        before = cpu_s(client.proc.pid)
        for version, new in enumerate(variants(text, edits), start=10):
            client.notify("textDocument/didChange", {"textDocument": {"uri": uri, "version": version},
                                                     "contentChanges": [{"text": new}]})
            client.diagnostics(uri, version=version)
        return (cpu_s(client.proc.pid) - before) * 1000 / edits, opened
    finally:
        client.close()


def in_process_ms(path: Path, text: str, edits: int) -> float:
    from armscript.interpreter.pipeline import check_file
    from armscript.interpreter.language.source import SourceFile

    for new in variants(text, 3):
        check_file(str(path), source=SourceFile(str(path), new))
    t0 = time.process_time()
    for new in variants(text, edits):
        check_file(str(path), source=SourceFile(str(path), new))
    return (time.process_time() - t0) * 1000 / edits


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--edits", type=int, default=20)
    ap.add_argument("--program", default=str(ROOT / "programs" / "cubes.arm"))
    args = ap.parse_args()
    path = Path(args.program).resolve()
    text = path.read_text()
    tiny = 'robot "openmanipulator-x"\nwait 1 s\n'
    server, opened = server_ms_per_edit(path, text, args.edits)
    protocol, _ = server_ms_per_edit(path.with_name("_bench_tiny.arm"), tiny, args.edits)
    check = in_process_ms(path, text, args.edits)
    print(f"{path.name}: {args.edits} edits, each re-checked by the warm server")
    print(f"  server CPU per edit:           {server:7.1f} ms   (budget {BUDGET_MS:g} ms: "
          f"{'met' if server <= BUDGET_MS else 'NOT met'})")
    print(f"  first check, on open:          {opened:7.1f} ms   (the planner's caches empty)")
    print(f"  the same check in process:     {check:7.1f} ms   (what `arm check` runs, start-up aside)")
    print(f"  a one-line program's edit:     {protocol:7.1f} ms   (the protocol's own cost)")
    print(f"ratio server / in-process check: {server / max(check, 1e-9):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
