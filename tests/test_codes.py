"""Every diagnostic code is documented, and docs/errors.md is generated from the table."""

import re
from pathlib import Path

from armscript.interpreter.language.codes import CODES, markdown

ROOT = Path(__file__).parent.parent


def test_every_code_used_in_the_code_is_in_the_table():
    used = set()
    for f in (ROOT / "interpreter").rglob("*.py"):
        if f.name != "codes.py":
            used |= set(re.findall(r'"([EW]\d{4})"', f.read_text()))
    assert used, "the checker emits codes"
    assert used <= set(CODES), sorted(used - set(CODES))


def test_every_diagnostic_the_code_makes_says_what_to_do():
    """Each error and warning built with a code (`error("E0101", ...)`, `ck.warn(...)`) gives a help."""
    import ast

    missing = []
    for f in sorted((ROOT / "interpreter").rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if not isinstance(node, ast.Call) or not node.args:
                continue
            name = getattr(node.func, "attr", getattr(node.func, "id", None))
            code = node.args[0]
            if name in ("err", "error", "warn", "warning") and isinstance(code, ast.Constant) \
                    and re.fullmatch(r"[EW]\d{4}", str(code.value)):
                if not {k.arg for k in node.keywords} & {"help", None}:
                    missing.append(f"{f.relative_to(ROOT)}:{node.lineno} {code.value}")
    assert not missing, missing


def test_docs_errors_md_is_up_to_date():
    assert (ROOT / "docs" / "errors.md").read_text() == markdown(), \
        "regenerate: python -m armscript.interpreter.language.codes > docs/errors.md"


def test_the_pipeline_entry_points_import_from_the_package():
    from armscript import interpreter
    from armscript.interpreter.language.parser import parse

    assert interpreter.parse is parse
    for name in interpreter.__all__:
        assert callable(getattr(interpreter, name)), name
