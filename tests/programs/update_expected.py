"""Rewrite the .expected files from the current output (review the diff before committing).

    .venv/bin/python tests/programs/update_expected.py
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent


def concise(path: Path) -> str:
    out = subprocess.run([sys.executable, "-m", "armscript.interpreter", "check", "--format", "concise",
                          str(path.relative_to(HERE))], capture_output=True, text=True, cwd=HERE)
    return out.stderr


def reference_timelines() -> dict:
    """What each shipped program compiles to, as ``tests/programs/timelines.npz`` stores it (read
    by tests/test_timeline.py): ``<stem>.dticks`` the goal ticks (N, 5) as differences from the
    row before (the first row from 0; int16, so the file stays small), ``<stem>.segment`` and
    ``<stem>.goal_current`` per row, ``<stem>.segments`` the segment table as JSON."""
    import tempfile

    from armscript.interpreter.planning import timeline

    root = HERE.parent.parent
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for prog in sorted((root / "programs").glob("*.arm")):
            target = Path(tmp) / (prog.stem + ".npz")
            subprocess.run([sys.executable, "-m", "armscript.interpreter", "compile", str(prog.relative_to(root)),
                            "-o", str(target)], cwd=root, check=True, capture_output=True)
            t = timeline.load(str(target))
            out[f"{prog.stem}.dticks"] = np.diff(t.ticks, axis=0, prepend=0).astype(np.int16)
            out[f"{prog.stem}.segment"] = t.segment.astype(np.int16)
            out[f"{prog.stem}.goal_current"] = t.goal_current.astype(np.int16)
            out[f"{prog.stem}.segments"] = np.array(json.dumps(t.segments, sort_keys=True))
    return out


if __name__ == "__main__":
    # valid/ and invalid/ (helps/ is tests/test_helps_cure.py's, with no expected diagnostics)
    for prog in sorted(HERE.glob("valid/*.arm")) + sorted(HERE.glob("invalid/*.arm")):
        prog.with_suffix(".expected").write_text(concise(prog))
        print("wrote", prog.with_suffix(".expected").relative_to(HERE))
    np.savez_compressed(HERE / "timelines.npz", **reference_timelines())
    print("wrote timelines.npz")
