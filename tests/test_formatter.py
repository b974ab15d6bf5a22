"""`arm fmt`: one canonical layout, idempotent, and parse(fmt(p)) == parse(p) (hypothesis)."""

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from armscript.interpreter.language.formatter import format_program
from armscript.interpreter.language.parser import parse

NAMES = st.sampled_from(["a", "b", "pt", "c2", "Spot_1", "h"])
UNITS = st.sampled_from(["", " mm", "mm", " cm", " deg", " s", " ms", " %", " mm/s", " deg/s", " rad"])
NUMBERS = st.one_of(st.integers(0, 500).map(str), st.floats(0, 500, allow_nan=False).map(lambda f: f"{f:.3g}"
                                                                                           .replace("e+", "e")))
SPACE = st.sampled_from(["", " ", "  "])


def quantity():
    return st.builds(lambda n, u: n + u if not u.strip() or not n.endswith(("e",)) else n + u, NUMBERS, UNITS)


def expressions():
    leaf = st.one_of(quantity(), NAMES)
    def extend(inner):
        return st.one_of(
            st.builds(lambda a, b, s: f"({s}{a},{s}{b}{s})", inner, inner, SPACE),
            st.builds(lambda a, b, c, s: f"({a},{s}{b},{s}{c})", inner, inner, inner, SPACE),
            st.builds(lambda a, op, b, s: f"{a}{s}{op}{s}{b}", inner, st.sampled_from("+-*/"), inner, SPACE),
            st.builds(lambda a: f"-{a}", inner),
            st.builds(lambda a: f"({a})", inner),
        )
    return st.recursive(leaf, extend, max_leaves=6)


E = expressions()
OPTIONS = st.lists(st.one_of(
    E.map(lambda e: f"pitch {e}"), st.just("pitch auto"), st.sampled_from(["elbow up", "elbow down", "straight"]),
    E.map(lambda e: f"in {e}"), E.map(lambda e: f"at {e}"), st.sampled_from(["profile quintic", "profile linear"]),
    E.map(lambda e: f"blend {e}"),
), max_size=3).map(lambda opts: "".join(" " + o for o in opts))


def simple_statements():
    return st.one_of(
        st.builds(lambda e, o: f"move to {e}{o}", E, OPTIONS),
        st.builds(lambda e, o: f"move by {e}{o}", E, OPTIONS),
        st.builds(lambda e: f"up {e}", E), st.builds(lambda e: f"down {e}", E),
        st.builds(lambda e: f"wait {e}", E), st.just("home"), st.just("pick pen"), st.just("return pen"),
        st.sampled_from(["grip open", "grip close"]), st.builds(lambda e, f: f"grip {e} force {f}", E, E),
        st.builds(lambda n, e: f"let {n} = {e}", NAMES, E),
        st.builds(lambda a, b: f"move cube {a} -> {b}", NAMES, NAMES),
        st.builds(lambda a, b: f"move cube {a} -> {b} flip toward", NAMES, NAMES),
        st.builds(lambda a, e: f"flip cube at {a} by {e}", NAMES, E),
        st.builds(lambda a, b: f"stack {a} onto {b}", NAMES, NAMES),
        st.builds(lambda pts, close: "line " + " -> ".join(pts) + (" -> close" if close else ""),
                  st.lists(E, min_size=2, max_size=4), st.booleans()),
        st.builds(lambda c, r, a, b: f"arc center {c} radius {r} from {a} to {b}", E, E, E, E),
        st.builds(lambda e: f"rotate_plate by {e}", E), st.builds(lambda e: f"rotate_plate to face {e}", E),
        st.builds(lambda n, args: f"{n}({', '.join(args)})", NAMES, st.lists(E, max_size=3)),
        st.builds(lambda n, e: f"spot {n} at {e}", NAMES, E),
        st.builds(lambda e, n: f"place {e} cubes at {n}", quantity(), NAMES),
        st.builds(lambda e: f"cube size {e}", E),
        st.builds(lambda c, r, h: f"plate center {c} radius {r} knob height {h}", E, E, E),
    )


def statements(depth=2):
    s = simple_statements()
    if depth == 0:
        return s
    inner = st.lists(statements(depth - 1), max_size=3)
    block = lambda body, sep: "{" + sep + sep.join(body) + sep + "}"  # noqa: E731
    return st.one_of(
        s, s,
        st.builds(lambda e, b, sep: f"repeat {e} " + block(b, sep), quantity(), inner, st.sampled_from(["\n", "; ", "\n\n"])),
        st.builds(lambda n, ps, b: f"task {n}({', '.join(ps)}) " + block(b, "\n"), NAMES, st.lists(NAMES, max_size=2,
                                                                                                   unique=True), inner),
        st.builds(lambda b: "draw on paper " + block(b, "\n"), inner),
        st.builds(lambda items: "settings {" + "; ".join(items) + "}", st.lists(st.one_of(
            quantity().map(lambda q: f"speed {q}"), st.just("profile quintic"), st.just("pen lift 5 mm"),
            st.just("elbow down"), st.just("pitch auto")), max_size=3)),
    )


COMMENT = st.sampled_from(["", "  # note", " #x", "# a comment"])
programs = st.lists(st.tuples(statements(), COMMENT, st.sampled_from(["\n", "\n\n", "\n# between\n"])),
                    max_size=6).map(lambda items: "".join(s + c + sep for s, c, sep in items))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(programs)
def test_generated_programs_parse_and_fmt_keeps_their_meaning(src):
    first = parse(src, "gen.arm")
    assert first.program is not None, (src, first.diagnostics)
    formatted = format_program(first.program)
    second = parse(formatted, "gen.arm")
    assert second.program is not None, (formatted, second.diagnostics)
    assert second.program == first.program
    assert format_program(second.program) == formatted  # idempotent
    assert [c.text.strip() for c in first.program.comments] == [c.text.strip() for c in second.program.comments]


def test_canonical_layout():
    src = ('robot   "openmanipulator-x"\nsettings {speed 80 mm/s;profile quintic}\nlet c=(200,0,50)+(1,2,3)*2\n'
           'task sq(p,s){line p->p+(s,0,0)->close   # trailing\nrepeat 3 {up 10mm;down 10 mm}}\n\n\n'
           'move cube A->B flip toward at 50mm/s\nmove to -(c - (1, 2, 3)) pitch -90deg\n')
    assert format_program(parse(src).program) == (
        'robot "openmanipulator-x"\n'
        "settings {\n  speed 80 mm/s\n  profile quintic\n}\n"
        "let c = (200, 0, 50) + (1, 2, 3) * 2\n"
        "task sq(p, s) {\n  line p -> p + (s, 0, 0) -> close  # trailing\n  repeat 3 {\n    up 10 mm\n    down 10 mm\n  }\n}\n"
        "\n"
        "move cube A -> B flip toward at 50 mm/s\n"
        "move to -(c - (1, 2, 3)) pitch -90 deg\n")


def test_a_comment_after_a_one_line_block_stays_with_its_closing_brace():
    # it was moved onto the block's first statement, as if it said something of that one
    src = ("settings { speed 40 mm/s; pitch -60 deg }  # slow for the pen\n"
           "repeat 2 { move to (200, 0, 60); draw on paper { line (150, 0) -> (160, 0) } }  # twice\n"
           "repeat 2 { up 5 mm  # the lift\n}\n")
    assert format_program(parse(src).program) == (
        "settings {\n  speed 40 mm/s\n  pitch -60 deg\n}  # slow for the pen\n"
        "repeat 2 {\n  move to (200, 0, 60)\n  draw on paper {\n    line (150, 0) -> (160, 0)\n  }\n}  # twice\n"
        "repeat 2 {\n  up 5 mm  # the lift\n}\n")


def test_a_minus_before_a_negative_is_written_apart_from_it():
    for src, out in (("let y = - - 5\n", "let y = -(-5)\n"), ("let y = -(-a)\n", "let y = -(-a)\n"),
                     ("let y = -(-(-5 mm))\n", "let y = -(-(-5 mm))\n")):
        formatted = format_program(parse(src).program)
        assert formatted == out and "--" not in formatted
        assert parse(formatted).program == parse(src).program


def test_fmt_command_check_mode(tmp_path, capsys):
    from armscript.interpreter.cli import main

    f = tmp_path / "p.arm"
    f.write_text("home;home\n")
    assert main(["fmt", "--check", str(f)]) == 1
    assert f.read_text() == "home;home\n"
    assert main(["fmt", str(f)]) == 0
    assert f.read_text() == "home\nhome\n"
    assert main(["fmt", "--check", str(f)]) == 0
    assert "reformatted" in capsys.readouterr().out


def test_the_shipped_programs_and_the_readme_examples_are_in_the_canonical_layout():
    import re
    from pathlib import Path

    root = Path(__file__).parent.parent
    texts = {str(p): p.read_text() for p in sorted((root / "programs").glob("*.arm"))}
    for i, block in enumerate(re.findall(r"```\n(robot .*?)```", (root / "README.md").read_text(), re.S)):
        texts[f"README.md block {i}"] = block
    assert len(texts) >= 5
    for name, text in texts.items():
        parsed = parse(text, name)
        assert parsed.program is not None, name
        assert format_program(parsed.program) == text, name


def test_a_run_of_trailing_comments_is_aligned_and_stays_so():
    src = "home  # one\nwait 1 s      # two\n\nup 10 mm # alone\n"
    out = format_program(parse(src, "a.arm").program)
    assert out == "home      # one\nwait 1 s  # two\n\nup 10 mm  # alone\n"
    assert format_program(parse(out, "a.arm").program) == out


def _arm(args, text):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "armscript.interpreter", *args], input=text, capture_output=True,
                          text=True, timeout=120)


def test_a_dash_formats_and_checks_the_standard_input_as_an_editors_format_on_save_pipes_it():
    messy = 'robot "openmanipulator-x"\nmove  to (200,0,100)   # c\n'
    out = _arm(["fmt", "-"], messy)
    assert out.returncode == 0 and out.stdout == 'robot "openmanipulator-x"\nmove to (200, 0, 100)  # c\n'
    assert _arm(["fmt", "-"], out.stdout).stdout == out.stdout  # formatted stays as it is
    would = _arm(["fmt", "--check", "-"], messy)
    assert would.returncode == 1 and "would reformat <stdin>" in would.stdout
    # what does not parse comes back as it was, with the error on stderr, named <stdin>
    broken = 'robot "openmanipulator-x"\nmove to (200, 0\n'
    kept = _arm(["fmt", "-"], broken)
    assert kept.returncode == 1 and kept.stdout == broken and "<stdin>:2:" in kept.stderr
    checked = _arm(["check", "--format", "concise", "-"], broken)
    assert checked.returncode == 1 and checked.stderr.startswith("<stdin>:2:")
    twice = _arm(["check", "-", "-"], messy)
    assert twice.returncode == 2 and "can be read once" in twice.stderr
    # a run reads its keys on the standard input: it takes a file, and says how to make one
    run = _arm(["run", "-"], messy)
    assert run.returncode == 2 and "not the standard input" in run.stderr and "arm compile - -o" in run.stderr
