"""tests/programs/{valid,invalid}: each program with its exact expected diagnostics (concise form).

Run ``tests/programs/update_expected.py`` after an intended change and review the diff.
"""

from pathlib import Path

import pytest

from armscript.interpreter.cli import main

HERE = Path(__file__).parent / "programs"
VALID = sorted((HERE / "valid").glob("*.arm"))
INVALID = sorted((HERE / "invalid").glob("*.arm"))


def run_check(path, capsys, monkeypatch):
    monkeypatch.chdir(HERE)
    code = main(["check", "--format", "concise", str(path.relative_to(HERE))])
    return code, capsys.readouterr()


@pytest.mark.parametrize("path", INVALID, ids=lambda p: p.stem)
def test_invalid_program_gets_exactly_its_diagnostics(path, capsys, monkeypatch):
    code, out = run_check(path, capsys, monkeypatch)
    assert code == 1
    assert out.err == path.with_suffix(".expected").read_text()
    expected_code = path.stem.split("_")[0]
    if expected_code.startswith("E"):
        assert f"error[{expected_code}]" in out.err  # the file is named after the error it shows


@pytest.mark.parametrize("path", VALID, ids=lambda p: p.stem)
def test_valid_program_checks_clean(path, capsys, monkeypatch):
    code, out = run_check(path, capsys, monkeypatch)
    assert code == 0, out.err
    assert out.err == path.with_suffix(".expected").read_text()
    assert "error[" not in out.err


def test_every_example_program_checks(capsys, monkeypatch):
    programs = sorted((HERE.parent.parent / "programs").glob("*.arm"))
    assert {p.stem for p in programs} >= {"squares", "cubes", "draw", "sushi"}
    for p in programs:
        assert main(["check", str(p)]) == 0, capsys.readouterr().err


def test_the_readme_examples_check(tmp_path, capsys, monkeypatch):
    """Every whole program in the README's tutorial checks (its failing example is a fragment)."""
    import re

    readme = (HERE.parent.parent / "README.md").read_text()
    blocks = re.findall(r"```\n(robot .*?)```", readme, re.S)
    assert len(blocks) >= 3
    results = []
    for i, block in enumerate(blocks):
        path = tmp_path / f"block{i}.arm"
        path.write_text(block)
        results.append(main(["check", str(path)]))
        capsys.readouterr()
    assert results == [0] * len(blocks), results


@pytest.mark.parametrize("path", INVALID, ids=lambda p: p.stem)
def test_every_error_of_an_invalid_program_says_what_to_do(path):
    from armscript.interpreter.pipeline import check_file

    _, _, diagnostics, _ = check_file(str(path))
    assert diagnostics
    for d in diagnostics:
        assert d.help and d.help.strip(), (path.name, d.code, d.message)


def test_the_readme_failing_example_is_what_arm_check_prints(tmp_path, capsys, monkeypatch):
    """The tutorial's "When it does not fit" output is the checker's own, word for word."""
    import re

    readme = (HERE.parent.parent / "README.md").read_text()
    program = re.findall(r"```\n(robot .*?)```", readme, re.S)[0]
    new = re.search(r"Change the first move to `(move to [^`]+)`", readme).group(1)
    first = re.search(r"^move to .*$", program, re.M).group(0)
    shown = re.search(r"check again:\n\n```\n(error.*?)```", readme, re.S).group(1)
    (tmp_path / "hello.arm").write_text(program.replace(first, new, 1))
    monkeypatch.chdir(tmp_path)
    assert main(["check", "hello.arm"]) == 1
    assert shown.strip() in capsys.readouterr().err
