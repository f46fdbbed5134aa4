"""The three output formats: text shows every entry, JSON reads back, LaTeX compiles."""
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
import sympy as sp

import appell
from appell.printing import to_json, to_latex, to_text
from appell.printing.common import MEANINGS, sections
from appell.printing.latex import latex_symbol
from appell.symbolic.simplify import is_zero

ROOT = Path(__file__).resolve().parents[2]
requires_pdflatex = pytest.mark.skipif(
    shutil.which("pdflatex") is None,
    reason="pdflatex not installed (apt-get install texlive-latex-base)")


@pytest.fixture(scope="module")
def mini(tmp_path_factory):
    """The minimal robot of docs/robot-file.md ("A minimal example"), taken from there:
    wheels R and L, angles phiR and phiL, parameters mb, mw, Ib."""
    toml = re.search(r"```toml\n(.*?)```", (ROOT / "docs/robot-file.md").read_text(
        encoding="utf-8"), re.S)
    assert toml, "docs/robot-file.md lost its minimal example"
    path = tmp_path_factory.mktemp("robots") / "mini.toml"
    path.write_text(toml.group(1), encoding="utf-8")
    return appell.derive(appell.load_robot(path))


def _model(name, derived, mini):
    return mini if name == "mini" else derived(name)


ROBOTS = [*sorted(appell.builtin_robots()), "mini"]


def _read_json_as_readme_shows(text):
    data = json.loads(text)
    names = {n: sp.Symbol(n) for n in data["symbols"]}
    matrix = lambda key: sp.Matrix([[sp.sympify(e, locals=names) for e in row]
                                    for row in data[key]])
    return data, names, matrix


@pytest.mark.parametrize("robot", ["amigobot", "amigobot_castor"])
def test_json_reads_back_to_the_same_model(derived, robot):
    model = derived(robot)
    data, names, matrix = _read_json_as_readme_shows(to_json(model))
    plain = {s: names[s.name] for s in model.symbols.values()}
    for key in ("M", "C", "F", "Q", "D", "J"):
        ours = getattr(model, key).xreplace(plain)
        assert matrix(key).shape == ours.shape
        assert is_zero(matrix(key) - ours), key


def test_json_keys_and_names_follow_the_contract(amigobot):
    data = json.loads(to_json(amigobot))
    assert {"robot", "coordinates", "speeds", "parameters", "M", "C", "F", "Q", "D"} <= set(data)
    assert data["coordinates"] == ["x_A", "y_A", "beta", "alpha1", "alpha2"]
    assert data["speeds"] == ["alpha1_dot", "alpha2_dot"]
    assert data["inputs"] == ["M1", "M2"]
    assert data["F"] == [["N1*f1*sign(alpha1_dot)"], ["N2*f2*sign(alpha2_dot)"]]
    for name in ("m1", "m3", "Ix1", "Iz1", "Iz3", "l1", "l2", "r", "N1", "N2", "f1", "f2"):
        entry = data["parameters"][name]
        assert set(entry) == {"value", "unit", "description", "source"}
        assert entry["source"]
    # Every free name in M, C, F, Q is a coordinate, speed, input or parameter.
    _, names, matrix = _read_json_as_readme_shows(to_json(amigobot))
    allowed = set(data["coordinates"]) | set(data["speeds"]) | set(data["inputs"]) \
        | set(data["parameters"])
    for key in ("M", "C", "F", "Q"):
        assert {s.name for s in matrix(key).free_symbols} <= allowed


def test_bare_sympy_names_are_read_as_symbols_with_the_readme_recipe():
    from appell.printing.json import _rows
    beta, S, E = sp.symbols("beta S E")
    data, names, matrix = _read_json_as_readme_shows(json.dumps(
        {"symbols": ["beta", "S", "E"], "X": _rows(sp.Matrix([[beta * S + E]]))}))
    assert matrix("X")[0] == names["beta"] * names["S"] + names["E"]
    assert sp.sympify("beta(2)") != names["beta"]   # what a bare sympify would do instead


def test_text_lists_every_entry_and_parameter(amigobot):
    text = to_text(amigobot)
    for key, A in (("M", amigobot.M), ("C", amigobot.C)):
        for i in range(A.rows):
            for j in range(A.cols):
                assert f"{key}[{i + 1},{j + 1}] = {sp.sstr(A[i, j])}" in text
    for p in amigobot.parameters.values():
        assert p.source in text


@requires_pdflatex
@pytest.mark.parametrize("robot", ROBOTS)
def test_latex_document_compiles_within_the_page(derived, mini, robot, tmp_path):
    """Every built-in robot and the docs' minimal robot: pdflatex compiles the document
    and no line runs off the page (no overfull box wider than 10 pt; amigobot_castor's
    M, C, F ran 2371 pt over when each entry was one unbreakable line)."""
    tex = tmp_path / "model.tex"
    tex.write_text(to_latex(_model(robot, derived, mini)))
    run = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", tex.name],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout[-2000:]
    assert (tmp_path / "model.pdf").stat().st_size > 1000
    log = (tmp_path / "model.log").read_text(encoding="latin-1")
    overfull = [float(w) for w in re.findall(r"Overfull \\[hv]box \(([\d.]+)pt too wide", log)]
    assert max(overfull, default=0.0) <= 10.0, overfull


def _math(tex: str) -> list[str]:
    """The math of the document: every $...$ (entries included), \\[...\\] and equation*."""
    body = tex[tex.index(r"\begin{document}"):]
    return re.findall(r"\$(.+?)\$", body, re.S) + re.findall(
        r"\\begin\{equation\*\}(.+?)\\end\{equation\*\}", body, re.S)


def _loose_words(math: str) -> set[str]:
    """Runs of two or more letters that TeX would set as a product of letters: what is
    left after commands, \\mathit{...}/\\operatorname{...}/\\text{...} names and
    subscripts (labels such as I_{xc}, x_{A}) are taken out."""
    math = re.sub(r"\\(mathit|operatorname|text)\{[^{}]*\}", " ", math)
    math = re.sub(r"_\{[^{}]*\}", " ", math)
    math = re.sub(r"\\[A-Za-z]+", " ", math)
    return set(re.findall(r"[A-Za-z]{2,}", math))


@pytest.mark.parametrize("robot", ROBOTS)
def test_latex_names_are_names_not_products(derived, mini, robot):
    tex = to_latex(_model(robot, derived, mini))
    loose = set().union(*(_loose_words(m) for m in _math(tex)))
    assert loose == set(), loose


def test_latex_minimal_robot_names(mini):
    tex = to_latex(mini)
    for name in ("mb", "mw", "Ib", "phiR", "phiL", "tauR", "NR"):
        assert rf"\mathit{{{name}}}" in tex
    assert r"\mathinner{\dot{\mathit{phiR}}}" in tex            # the dot over the whole name
    assert r"\dot{phiR}" not in tex and r"\dot{\mathit{phi}}" not in tex
    assert latex_symbol("phiR", "ddot") == r"\mathinner{\ddot{\mathit{phiR}}}"


def test_latex_symbol_follows_sympy_where_its_convention_applies():
    assert latex_symbol("alpha1") == r"\alpha_{1}"
    assert latex_symbol("alpha1", "dot") == r"\dot{\alpha}_{1}"
    assert latex_symbol("x_A") == "x_{A}" and latex_symbol("beta") == r"\beta"
    assert latex_symbol("mf1") == r"\mathinner{\mathit{mf}}_{1}"
    assert latex_symbol("r") == "r" and latex_symbol("mu") == r"\mu"


@pytest.mark.parametrize("robot", ["amigobot", "mini"])
def test_latex_captions_are_typeset(derived, mini, robot):
    """The matrices' meanings in LaTeX: D^T as $D^T$, not the text D\\^{}T."""
    tex = to_latex(_model(robot, derived, mini))
    captions = re.findall(r"\\paragraph\{.*", tex)
    assert len(captions) == len(sections(derived("amigobot"))) + 1      # and Parameters
    for line in captions:
        assert r"\^{}" not in line and r"\_" not in line, line
    assert r"$M = D^T M_q D$" in tex and r"$Q = D^T \Pi$" in tex
    # every key has its meaning; Z (named intermediates) only for a structured model
    assert set(MEANINGS) - {"Z"} == {key for key, _, _ in sections(derived("amigobot"))}


def test_long_entries_are_breakable(derived):
    model = derived("amigobot_castor")
    tex = to_latex(model)
    entries = re.findall(r"^\\entry\{(.*)\}$", tex, re.M)
    assert len(entries) == sum(A.rows * A.cols for _, _, A in sections(model))
    for entry in entries:
        # no \left( ... \right) group (which TeX cannot break) longer than a short line
        depth, start = 0, 0
        for m in re.finditer(r"\\left[(.]|\\right[).]", entry):
            if m.group().startswith(r"\left"):
                depth, start = depth + 1, (m.start() if depth == 0 else start)
            else:
                depth -= 1
                if depth == 0:
                    assert m.end() - start < 400, entry[start:m.end()]
        assert not re.search(r"\\frac\{[^{}]{200,}\}", entry)     # no long numerator


def test_latex_uses_the_papers_notation(amigobot):
    tex = to_latex(amigobot)
    assert r"\dot{\alpha}_{1}" in tex and r"I_{z1}" in tex and r"\beta" in tex
    assert tex.startswith(r"\documentclass") and tex.rstrip().endswith(r"\end{document}")


def test_breakable_form_of_a_long_entry():
    """Sums long enough to need a break go in \\bigl( \\bigr), a function's long argument
    too; the short factors stay SymPy's; a short entry is SymPy's form unchanged."""
    from appell.printing.latex import entry_latex
    x = sp.symbols("x1:12")
    b, r, mb = sp.symbols("b r mb")
    long = sum(xi**2 * b for xi in x)
    terms = " + ".join(f"b x_{{{i}}}^{{2}}" for i in (1, 10, 11, *range(2, 10)))
    assert entry_latex(-r**2 * long / (40000 * b**2), {}) == \
        rf"- \frac{{r^{{2}}}}{{40000 b^{{2}}}} \bigl({terms}\bigr)"
    assert entry_latex(sp.sign(long) * r + mb, {mb: r"\mathit{mb}"}) == \
        rf"\mathit{{mb}} + r \operatorname{{sign}}\bigl({terms}\bigr)"
    assert entry_latex(x[0] / 2 + x[1], {}) == sp.latex(x[0] / 2 + x[1])
