"""Model text never becomes code: names and descriptions with comment closers, quotes,
newlines, NUL, backslashes and LaTeX commands, in generated C and Python, LaTeX and text.

Robot files refuse such names when read; these models are built in Python (as a
MechanicalSystem user could), so the writers' own escaping is what is tested.
"""
from __future__ import annotations

import ast
import dataclasses
import json
import os
import re
import shlex
import shutil
import unicodedata

import pytest
import sympy as sp

from appell.escaping import comment_text, latex_text, plain_text
from appell.numeric import c_emitter, codegen, compile_model
from appell.printing import to_json, to_latex, to_text

EVIL = ('x */ __attribute__((constructor)) static void evil(void) '
        '{ system("touch PWNED"); } /* """ \'\'\' \n\r\x00\x1b[31m \\ ??/\n'
        ' \\input{/etc/passwd} \\write18{touch PWNED} \\\\ $ & # ^ _ % ~ \u202e end')

_cc = shlex.split(os.environ.get("CC") or "cc")
requires_cc = pytest.mark.skipif(not _cc or shutil.which(_cc[0]) is None,
                                 reason="no C compiler on this machine")


@pytest.fixture(scope="module")
def hostile(derived):
    """AmigoBot with the robot, a parameter, a coordinate, its speed and an input renamed
    to EVIL-laden names, and every parameter's unit, description and source EVIL."""
    model = derived("amigobot")
    old = {"m3": model.parameters["m3"].symbol, "x": model.q[0], "xd": model.qd[0],
           "M1": model.inputs[0]}
    new = {"m3": sp.Symbol("m3 " + EVIL, positive=True), "x": sp.Symbol("x " + EVIL, real=True),
           "xd": sp.Symbol("xd " + EVIL, real=True), "M1": sp.Symbol("M1 " + EVIL, real=True)}
    rep = {old[k]: new[k] for k in old}
    params = {}
    for name, p in model.parameters.items():
        p = dataclasses.replace(p, unit=EVIL, description=EVIL, source=EVIL)
        if name == "m3":
            p = dataclasses.replace(p, name=new["m3"].name, symbol=new["m3"])
        params[p.name] = p
    swap = lambda xs: tuple(rep.get(s, s) for s in xs)
    return dataclasses.replace(
        model, name=EVIL, q=swap(model.q), qd=swap(model.qd), inputs=swap(model.inputs),
        parameters=params, **{k: getattr(model, k).xreplace(rep)
                              for k in ("J", "gamma", "D", "M", "C", "F", "Q")})


def c_code_without_comments(source: str) -> str:
    return re.sub(r"/\*.*?\*/", "/**/", source, flags=re.S)


# ----------------------------------------------------------------------------
# The escaping functions

@pytest.mark.parametrize("text", [EVIL, "*/", "a*/b", "??/", "\\", "\n", "\x00", '"""', "'''",
                                  "\u2028", "é", "/* */"])
def test_comment_text_cannot_end_a_comment_or_a_docstring(text):
    out = comment_text(text)
    assert len(out) == len(text)
    for bad in ("*/", "/*", "*", "/", "\\", "?", '"', "\n", "\r", "\x00"):
        assert bad not in out
    assert all(c.isascii() and c.isprintable() for c in out)
    compile(f'"""{out}"""', "<test>", "eval")           # a valid docstring ...
    assert ast.literal_eval(f'"""{out}"""') == out       # ... holding exactly the text


def test_comment_text_keeps_ordinary_names():
    assert comment_text("'amigobot'") == "'amigobot'"
    assert comment_text("q[5] = {x_A, y_A, beta, alpha1, alpha2}") == \
        "q[5] = {x_A, y_A, beta, alpha1, alpha2}"


@pytest.mark.parametrize("text, latex", [
    ("\\input{/etc/passwd}", r"\textbackslash{}input\{/etc/passwd\}"),
    ("$ & # ^ _ % ~", r"\$ \& \# \^{} \_ \% \~{}"),
    ("a\nb\x00c\x1b", "a b c "),
    ("kg m^2", r"kg m\^{}2"),
])
def test_latex_text(text, latex):
    assert latex_text(text) == latex


def test_plain_text_shows_control_characters():
    assert plain_text("a\x1b[31mb\x00\n\u202e") == "a\\x1b[31mb\\x00\\x0a\\u202e"
    assert plain_text("kg m² — ok") == "kg m² — ok"


# ----------------------------------------------------------------------------
# Generated C

def test_generated_c_holds_the_text_only_in_comments(hostile, derived):
    src = c_emitter.c_source(hostile)
    plain = c_emitter.c_source(derived("amigobot"))
    assert c_code_without_comments(src) == c_code_without_comments(plain)   # same code
    assert "??" not in src and "PWNED" in src                 # the text is there, defused
    comments = re.findall(r"/\*.*?\*/", src, flags=re.S)
    assert all("\\" not in c and "\x00" not in c for c in comments)


@requires_cc
def test_generated_c_compiles_and_runs_nothing(hostile, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cm = compile_model(hostile, backend="c", cache_dir=tmp_path / "cache")
    assert cm.backend == "c"
    cm.forward_dynamics([0.1] * 5, [1.0, 0.5], [0.1, 0.2])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]
    assert not list(tmp_path.rglob("PWNED"))


# ----------------------------------------------------------------------------
# Generated Python

def test_generated_python_holds_the_text_only_in_its_docstring(hostile, derived, tmp_path,
                                                              monkeypatch):
    src = codegen.numpy_source(hostile)
    tree = ast.parse(src)
    doc = ast.get_docstring(tree, clean=False)
    assert comment_text(repr(EVIL)) in doc and EVIL not in src
    assert all(c == "\n" or c.isprintable() for c in src)

    def code(t):                   # the module without its docstrings
        for node in ast.walk(t):
            body = getattr(node, "body", None)
            if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                    and isinstance(body[0].value, ast.Constant):
                body.pop(0)
        return ast.dump(t)
    assert code(tree) == code(ast.parse(codegen.numpy_source(derived("amigobot"))))
    monkeypatch.chdir(tmp_path)
    cm = compile_model(hostile, backend="numpy")
    cm.forward_dynamics([0.1] * 5, [1.0, 0.5], [0.1, 0.2])
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------
# LaTeX, text and JSON

def test_latex_runs_no_command_from_the_text(hostile, derived):
    tex = to_latex(hostile)
    assert "\\input" not in tex and "\\write18" not in tex
    assert r"\textbackslash{}input\{/etc/passwd\}" in tex
    commands = set(re.findall(r"\\[A-Za-z]+", tex))
    known = set(re.findall(r"\\[A-Za-z]+", to_latex(derived("amigobot"))))
    assert commands <= known | {r"\text", r"\textbackslash"}, commands - known
    assert all(c == "\n" or not unicodedata.category(c).startswith("C") for c in tex)


def test_text_output_sends_no_control_character(hostile):
    out = to_text(hostile)
    assert all(c == "\n" or not unicodedata.category(c).startswith("C") for c in out)
    assert "\\x00" in out and "\\x1b[31m" in out and "\\u202e" in out


def test_json_keeps_the_text_exactly(hostile):
    data = json.loads(to_json(hostile))
    assert data["robot"] == EVIL
    assert all(p["description"] == EVIL for p in data["parameters"].values())
    assert to_json(hostile).isascii()
