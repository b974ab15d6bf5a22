"""editors/vscode: the extension's TextMate grammar colours .arm files as the language's own
lexer reads them. The shipped and sample programs are tokenized by VS Code's own engine
(the npm packages vscode-textmate and vscode-oniguruma, under node) and every token lark's lexer
finds is checked against the scope the grammar gives it."""

import json
import re
import subprocess
from pathlib import Path

import pytest
from conftest import node_packages
from lark import Token

from armscript.interpreter.language.parser import arm_parser, parse

ROOT = Path(__file__).parent.parent
EXT = ROOT / "editors" / "vscode"
PROGRAMS = sorted((ROOT / "programs").glob("*.arm")) + sorted((ROOT / "tests" / "programs" / "valid").glob("*.arm"))
LARK_KEYWORDS = set(re.findall(r'"([a-z_]+)"', (ROOT / "grammar" / "arm.lark").read_text()))


def tm_grammar() -> dict:
    return json.loads((EXT / "syntaxes" / "arm.tmLanguage.json").read_text())


def test_the_extension_names_files_that_exist():
    pkg = json.loads((EXT / "package.json").read_text())
    assert (EXT / pkg["main"]).is_file()
    (lang,) = pkg["contributes"]["languages"]
    (grammar,) = pkg["contributes"]["grammars"]
    assert lang["extensions"] == [".arm"] and grammar["language"] == lang["id"]
    assert (EXT / lang["configuration"]).is_file() and (EXT / grammar["path"]).is_file()
    assert grammar["scopeName"] == tm_grammar()["scopeName"]
    assert '"lsp"' in (EXT / pkg["main"]).read_text()  # the client starts `arm lsp`


def test_every_keyword_of_the_language_is_in_the_textmate_grammar():
    words = set()
    for rule in tm_grammar()["repository"]["keyword"]["patterns"]:
        words |= set(re.fullmatch(r"\\b\((.*)\)\\b", rule["match"]).group(1).split("|"))
    assert LARK_KEYWORDS - {"z"} <= words, LARK_KEYWORDS - words  # `z` only after `paper at`
    assert words <= LARK_KEYWORDS, words - LARK_KEYWORDS


@pytest.fixture(scope="module")
def tokenized():
    node_packages(EXT, ["vscode-textmate", "vscode-oniguruma"], "the grammar is tested with VS Code's tokenizer")
    done = subprocess.run(["node", "tokenize.js", *map(str, PROGRAMS)], cwd=EXT, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def scopes_at(tokens, line0: int, col0: int) -> list[str]:
    for t in tokens:
        if t["line"] == line0 and t["start"] <= col0 < t["end"]:
            return t["scopes"]
    raise AssertionError(f"no token at {line0 + 1}:{col0 + 1}")


def test_the_grammar_colours_every_token_as_the_lexer_reads_it(tokenized):
    checked = 0
    for path in PROGRAMS:
        text = path.read_text()
        tokens = tokenized[str(path)]
        problems = []

        def expect(line, col, what, ok):
            scopes = scopes_at(tokens, line - 1, col - 1)
            if not ok(" ".join(scopes)):
                problems.append(f"{path.name}:{line}:{col} {what}: {scopes[-1]}")

        tree = arm_parser().parse(text)
        for tok in tree.scan_values(lambda v: isinstance(v, Token)):
            word = str(tok)
            if tok.type == "NUMBER":
                expect(tok.line, tok.column, word, lambda s: "constant.numeric" in s)
            elif tok.type == "UNIT":
                expect(tok.line, tok.column, word, lambda s: "keyword.other.unit" in s)
            elif tok.type == "STRING":
                expect(tok.line, tok.column, word, lambda s: "string.quoted" in s)
            elif word in LARK_KEYWORDS and tok.type != "NAME":
                expect(tok.line, tok.column, word, lambda s: "keyword" in s or "constant.language" in s)
            elif tok.type == "NAME" and word not in LARK_KEYWORDS:
                # a name is never coloured as a keyword, a number, a unit, a string or a comment
                expect(tok.line, tok.column, word, lambda s: not re.search(r"keyword|numeric|string|comment", s))
            checked += 1
        for c in parse(text, str(path)).program.comments:
            expect(c.span.line, c.span.column, "comment", lambda s: "comment.line" in s)
        assert not problems, "\n".join(problems[:20])
    assert checked > 1000  # the programs hold that many tokens: the comparison really ran
