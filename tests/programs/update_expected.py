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


if __name__ == "__main__":
    for prog in sorted(HERE.glob("*/*.arm")):
        prog.with_suffix(".expected").write_text(concise(prog))
        print("wrote", prog.with_suffix(".expected").relative_to(HERE))
