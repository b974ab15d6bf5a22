"""Rewrite the .expected files from the current output (review the diff before committing).

    .venv/bin/python tests/programs/update_expected.py
"""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent


def concise(path: Path) -> str:
    out = subprocess.run([sys.executable, "-m", "armscript.interpreter", "check", "--format", "concise",
                          str(path.relative_to(HERE))], capture_output=True, text=True, cwd=HERE)
    return out.stderr


def timeline_digests() -> dict:
    import json
    import tempfile

    root = HERE.parent.parent
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for prog in sorted((root / "programs").glob("*.arm")):
            rel = prog.relative_to(root)
            target = Path(tmp) / (prog.stem + ".npz")
            subprocess.run([sys.executable, "-m", "armscript.interpreter", "compile", str(rel), "-o", str(target)],
                           cwd=root, check=True, capture_output=True)
            from armscript.interpreter.planning import timeline

            out[str(rel)] = timeline.load(str(target)).digest
    return json.loads(json.dumps(out))


if __name__ == "__main__":
    import json

    # valid/ and invalid/ (helps/ is tests/test_helps_cure.py's, with no expected diagnostics)
    for prog in sorted(HERE.glob("valid/*.arm")) + sorted(HERE.glob("invalid/*.arm")):
        prog.with_suffix(".expected").write_text(concise(prog))
        print("wrote", prog.with_suffix(".expected").relative_to(HERE))
    (HERE / "timeline_digests.json").write_text(json.dumps(timeline_digests(), indent=2, sort_keys=True) + "\n")
    print("wrote timeline_digests.json")
