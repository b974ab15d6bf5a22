"""Grammar-aware fuzzing of the language: mutations of the shipped and test programs, token by
token, each checked in-process by `arm check`. Whatever the input, the answer is exit 0, 1 or 2
with diagnostics, never an "internal error" (the CLI's last line of defence) or a traceback.

A few hundred seeded cases run in `make test`; set ARM_FUZZ_CASES=20000 for a longer run. A failure
prints the seed and the mutated program, so it repeats."""

import os
import random
import re
from pathlib import Path

from armscript.interpreter.cli import main

ROOT = Path(__file__).parent.parent
SOURCES = sorted((ROOT / "programs").glob("*.arm")) + sorted((ROOT / "tests" / "programs" / "valid").glob("*.arm"))
CASES = int(os.environ.get("ARM_FUZZ_CASES", "300"))
TOKEN = re.compile(r'"[^"\n]*"|#[^\n]*|\d+(?:\.\d*)?(?:e[+-]?\d+)?|[A-Za-z_][A-Za-z_0-9]*|->|[{}()\[\],*/+\-%]|\n|\s+|.')
NUMBERS = ["0", "-0", "1", "-1", "1e308", "1e-308", "1e999", "1000000000", "0.0000001", "360", "-720", "3.5"]
UNITS = ["mm", "cm", "m", "deg", "rad", "s", "ms", "mm/s", "deg/s", "%", "inch", "kg"]
KEYWORDS = ["robot", "cube", "size", "spot", "at", "place", "cubes", "pen", "holder", "paper", "plate", "center",
            "radius", "knob", "height", "settings", "task", "let", "move", "to", "by", "straight", "flip", "toward",
            "away", "blend", "stack", "onto", "up", "down", "home", "grip", "open", "close", "wait", "pick", "return",
            "draw", "on", "line", "arc", "from", "rotate_plate", "face", "repeat", "times", "in", "pitch", "auto",
            "elbow", "profile", "quintic", "cubic", "linear", "trapezoid", "force", "close", "->", "{", "}", "(", ")",
            ",", "*", "/", "+", "-"]


def mutate(text: str, rng: random.Random, others: list[str]) -> str:
    tokens = TOKEN.findall(text)
    words = [i for i, t in enumerate(tokens) if t.strip()]
    for _ in range(rng.randint(1, 4)):
        if not words:
            break
        i = rng.choice(words)
        kind = rng.randrange(9)
        if kind == 0:
            tokens[i] = ""  # delete
        elif kind == 1:
            tokens[i] = tokens[i] + " " + tokens[i]  # duplicate
        elif kind == 2 and i + 2 < len(tokens):
            tokens[i], tokens[i + 2] = tokens[i + 2], tokens[i]  # swap neighbours
        elif kind == 3 and re.fullmatch(r"[\d.]+(e[+-]?\d+)?", tokens[i]):
            tokens[i] = rng.choice(NUMBERS)
        elif kind == 4:
            tokens[i] = rng.choice(KEYWORDS)
        elif kind == 5:
            tokens[i] = tokens[i] + " " + rng.choice(UNITS)
        elif kind == 6:
            tokens[i] = rng.choice(NUMBERS) + " " + rng.choice(UNITS)
        elif kind == 7:  # a line from another program
            line = rng.choice(rng.choice(others).splitlines() or [""])
            tokens[i] = "\n" + line + "\n"
        else:
            tokens[i] = rng.choice(["{", "}", "(", ")", "\n", "#", '"', "->", "repeat 3 {"])
    return "".join(tokens)


def test_mutated_programs_get_diagnostics_never_an_internal_error(tmp_path, capsys):
    texts = [p.read_text() for p in SOURCES]
    failures = []
    codes = {0: 0, 1: 0, 2: 0}
    for seed in range(CASES):
        rng = random.Random(seed)
        program = mutate(rng.choice(texts), rng, texts)
        path = tmp_path / f"fuzz{seed}.arm"
        path.write_text(program)
        code = main(["check", "--format", "concise", str(path)])
        out = capsys.readouterr()
        if code not in codes or "internal error" in out.err or "Traceback" in out.err:
            failures.append((seed, code, out.err[-600:], program[:1500]))
            continue
        codes[code] += 1
    assert not failures, "\n\n".join(f"seed {s}: exit {c}\n{e}\n--- program ---\n{p}" for s, c, e, p in failures[:3])
    assert codes[1] > CASES // 4, codes  # most mutations are errors the checker explains
    assert codes[0] > 0, codes  # and some still check clean (the dry run ran on them)


EDITOR_CASES = max(20, CASES // 6)


def test_the_editor_answers_on_mutated_programs_without_failing():
    """What an editor sends while a user types: the same mutations, each analysed and asked hover,
    definition, references and completion at many offsets; never an exception. And the outline
    of a program that does not parse keeps its spans: every name it finds is in the text there."""
    from armscript.interpreter.editor import features as F
    from armscript.interpreter.editor.analysis import analyze

    texts = [p.read_text() for p in SOURCES]
    for seed in range(EDITOR_CASES):
        rng = random.Random(10_000 + seed)
        program = mutate(rng.choice(texts), rng, texts)
        try:
            an = analyze(program, f"fuzz{seed}.arm")
            for d in an.definitions:
                assert program[d.span.start:d.span.end] == d.name
            for offset in sorted(rng.sample(range(len(program) + 1), min(12, len(program) + 1))):
                F.hover_at(an, offset)
                F.references_at(an, offset)
                F.completions_at(an, offset)
                F.signature_at(an, offset)
                F.fixes_in(an, offset, offset + 5)
            F.document_symbols(an)
            F.inlay_hints(an, 0, len(program))
            F.formatted(an)
        except Exception as exc:  # noqa: BLE001 - the failure message must show the program
            raise AssertionError(f"seed {seed}: {type(exc).__name__}: {exc}\n--- program ---\n{program[:1500]}") from exc
