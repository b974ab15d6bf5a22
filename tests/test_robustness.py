"""The front door under abuse: each input gets a diagnostic or exit 2, never a traceback or a hang.

Each run is a real `arm check` subprocess; the timeout only guards against a hang (the target is
a second or two; no timing is asserted).
"""

import os
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armscript.interpreter.language.checker import check
from armscript.interpreter.language.parser import parse


def arm_check(tmp_path, content: bytes, name="p.arm"):
    f = tmp_path / name
    f.write_bytes(content)
    proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "check", str(f)],
                          capture_output=True, text=True, timeout=60)
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr, proc.stderr[-2000:]
    return proc


@pytest.mark.parametrize("content, code, words", [
    (os.urandom(4096), 2, "not UTF-8"),
    (b"home\n\xff\xfe\n", 2, "not UTF-8"),
    (b"home\n\x00\x00\n", 1, "E0001"),
    (b"move to " + b"(" * 50_000 + b"1" + b")" * 50_000 + b"\n", 1, "E0004"),
    (b"wait " + b"1 s + " * 200_000 + b"1 s\n", 1, "E0006"),
    (b"wait " + b"1 s + " * 5_000 + b"1 s\n", 1, "E0005"),
    (b"# " + b"x" * 1_000_000 + b"\nhome\n", 0, "ok"),
    (b"let a = " + b"1" * 1_000_000 + b"\nup a\n", 1, "E0006"),
    (b"let a = " + b"1" * 50_000 + b"\nup a\n", 1, "E0204"),
    (b'robot "openmanipulator-x"\nrepeat 1000000000000 {\n  home\n}\n', 1, "E0308"),
    (b'robot "openmanipulator-x"\nrepeat 1000 { repeat 1000 { repeat 1000 { home } } }\n', 1, "E0308"),
    (b'robot "openmanipulator-x"\ntask a() { b() }\ntask b() { c() }\ntask c() { a() }\na()\n', 1, "a → b → c → a"),
    # a speed of next to nothing: the motion would last aeons. A blended line's joints were solved at
    # each of its periods before its length was weighed (462 TiB asked of numpy; the fuzzer found it)
    (b'robot "openmanipulator-x"\npen holder at (60, -160, 45)\npaper at z 15 mm\nsettings { speed 1e-308 mm/s }\n'
     b'pick pen\ndraw on paper {\n  line (150, -40) -> (230, -40) -> (230, 40) -> (150, 40) -> close\n}\n', 1,
     "this motion alone would take"),
    (b'robot "openmanipulator-x"\nsettings { speed 1e-308 mm/s }\nline (200, 0, 60) -> (220, 0, 60) -> (220, 20, 60)\n',
     1, "E0309"),
    (b'robot "openmanipulator-x"\nsettings { joint speed 1e-308 deg/s }\nmove to (200, 0, 100) pitch 0 deg\n', 1,
     "would take forever"),  # the time, infinite, was an OverflowError
    (b'robot "openmanipulator-x"\nsettings { joint speed 1e-9 deg/s }\nmove to (200, 0, 100) pitch 0 deg\n', 1,
     "E0309"),
    (b'robot "openmanipulator-x"\nmove to (200, 0, 100) in 1e300 s\n', 1, "E0205"),
    # a relative move blended into from a straight move, out of reach: its help asked where its
    # runs start, which only a move planned on its own had recorded (random programs found it)
    (b'robot "openmanipulator-x"\nmove to (200, 0, 100) pitch 0 deg straight blend 5 mm\nup 300 mm\n', 1,
     "the `up` target is out of reach"),
    (b'robot "openmanipulator-x"\nrepeat 2 {\n  move to (200, 0, 100) pitch 0 deg straight blend 5 mm\n'
     b'  up 300 mm\n}\n', 1, "the `up` target is out of reach"),
])
def test_abusive_input_gets_a_clear_answer(tmp_path, content, code, words):
    proc = arm_check(tmp_path, content)
    assert proc.returncode == code, proc.stderr[-1000:]
    assert words in proc.stderr + proc.stdout


def test_missing_file_and_folder_are_usage_errors(tmp_path):
    for target in [tmp_path / "missing.arm", tmp_path]:
        proc = subprocess.run([sys.executable, "-m", "armscript.interpreter", "check", str(target)],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        assert "no such file" in proc.stderr or "is a folder" in proc.stderr


@settings(max_examples=400, deadline=None)
@given(st.lists(st.sampled_from(list("()1234567890,.-+*/ \n;{}#\"abcmdegs%>_=") +
                               ["move ", "to ", "cube ", "repeat ", "task ", "line ", "->", "mm", "deg", "spot ",
                                "at ", "place ", "draw on paper ", "let ", "grip ", "settings "]),
                max_size=60).map("".join))
def test_fuzzed_text_never_escapes_as_an_exception(text):
    result = parse(text, "fuzz.arm")
    if result.program is not None:
        check(result.program)  # the checker must not raise either
    else:
        assert result.diagnostics and all(d.span is not None for d in result.diagnostics)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200))
def test_fuzzed_bytes_decoded_never_raise(data):
    text = data.decode("utf-8", errors="replace")
    result = parse(text, "fuzz.arm")
    assert result.program is not None or result.diagnostics
