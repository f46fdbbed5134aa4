"""A complete LaTeX document of a derived model, in the paper's notation.

Names: SymPy's convention where it applies (alpha1 -> \\alpha_{1}, x_A -> x_{A}), the
paper's inertias (Iz1 -> I_{z1}), and any other name of several letters set as one
name, \\mathit{phiR}, not as the product p h i R; a speed carries its dot over the
whole name, \\dot{\\mathit{phiR}}.  Each matrix is listed entry by entry, one
paragraph of inline display-style math each, so TeX breaks a long entry at its
top-level + and - (long sums are written \\bigl( ... \\bigr), which do not stop a
break, instead of \\left( ... \\right), which do).  Only amsmath, amssymb, geometry
and longtable are used: texlive-latex-base compiles it.
"""
from __future__ import annotations

import re

import sympy as sp
from sympy.printing.conventions import split_super_sub
from sympy.printing.latex import translate

from ..escaping import latex_text
from ..symbolic.model import DynamicModel
from .common import latex_meaning, sections

# Symbol names SymPy prints as they are (letters, digits, _ : alpha1 -> \alpha_{1}); any
# other name (a model built in Python) is printed as escaped text, never as LaTeX source.
_PLAIN_NAME = re.compile(r"[A-Za-z0-9_]+")

# An entry whose LaTeX is longer than this (characters of source) is written so that
# TeX can break it; shorter ones are SymPy's own form.
BREAKABLE_FROM = 120


def latex_symbol(name: str, accent: str = "") -> str:
    """LaTeX of a plain symbol name, with ``accent`` (``dot``, ``ddot``) over its head.

    SymPy's convention (alpha1 -> \\alpha_{1}, x_A -> x_{A}, accented
    \\dot{\\alpha}_{1}) unless the name's base has several letters and is no Greek
    letter: then it is one name, mb -> \\mathinner{\\mathit{mb}}, mf1 ->
    \\mathinner{\\mathit{mf}}_{1}, accented \\mathinner{\\dot{\\mathit{phiR}}}.
    \\mathinner gives it a thin space from a neighbouring factor, so mf rc reads as
    two names, not as the product m f r c.
    """
    default = sp.latex(sp.Symbol(name))
    base, _, _ = split_super_sub(name)
    if len(base) > 1 and translate(base) == base and default.startswith(base):
        word = rf"\mathit{{{base}}}"
        word = rf"\{accent}{{{word}}}" if accent else word
        return rf"\mathinner{{{word}}}" + default[len(base):]
    if not accent:
        return default
    head, _, sub = default.partition("_")
    return rf"\{accent}{{{head}}}" + (f"_{sub}" if sub else "")


def latex_names(model: DynamicModel) -> dict[sp.Symbol, str]:
    """alpha1 -> \\alpha_{1}, alpha1_dot -> \\dot{\\alpha}_{1}, Iz1 -> I_{z1},
    phiR_dot -> \\dot{\\mathit{phiR}}, mb -> \\mathit{mb}, and so on."""
    names = {}
    for p in model.parameters.values():
        m = re.fullmatch(r"I([xyz]+)(\w*)", p.name)
        if m:
            names[p.symbol] = f"I_{{{m.group(1)}{m.group(2)}}}"
    coordinate = dict(zip(model.qd, model.q))
    for q, qd in zip(model.q, model.qd):
        if _PLAIN_NAME.fullmatch(q.name):
            names[q], names[qd] = latex_symbol(q.name), latex_symbol(q.name, "dot")
        else:
            names[q], names[qd] = _text_symbol(q), rf"\dot{{{_text_symbol(q)}}}"
    for a, u in zip(model.u_dot, model.u):
        q = coordinate.get(u)
        names[a] = (latex_symbol(q.name, "ddot") if q is not None and _PLAIN_NAME.fullmatch(q.name)
                    else names[u].replace(r"\dot", r"\ddot", 1))
    for s in _symbols(model):
        if not _PLAIN_NAME.fullmatch(s.name):
            names[s] = _text_symbol(s)
        elif s not in names:
            names[s] = latex_symbol(s.name)
    return names


def _symbols(model: DynamicModel) -> set[sp.Symbol]:
    out = {p.symbol for p in model.parameters.values()}
    out |= set(model.q) | set(model.qd) | set(model.u) | set(model.u_dot)
    out |= set(model.inputs)
    for _, _, A in sections(model):
        out |= A.free_symbols
    return out


def _text_symbol(s: sp.Symbol) -> str:
    return rf"\text{{{latex_text(s.name)}}}"


def _index(A: sp.Matrix, i: int, j: int) -> str:
    return f"{i + 1}" if A.cols == 1 else f"{i + 1}{j + 1}"


def entry_latex(expr: sp.Expr, names: dict) -> str:
    """An entry as LaTeX: SymPy's form when short, else one TeX can break (see the
    module's docstring)."""
    plain = sp.latex(expr, symbol_names=names)
    return plain if len(plain) <= BREAKABLE_FROM else _breakable(expr, names)


def _breakable(expr: sp.Expr, names: dict) -> str:
    latex = lambda e: sp.latex(e, symbol_names=names)
    if isinstance(expr, sp.Add):
        parts = []
        for k, term in enumerate(expr.as_ordered_terms()):
            negative = term.could_extract_minus_sign()
            body = _breakable(-term if negative else term, names)
            parts.append(("- " if negative else "") + body if k == 0
                         else ("- " if negative else "+ ") + body)
        return " ".join(parts)
    if expr.could_extract_minus_sign():
        return "- " + _breakable(-expr, names)
    if isinstance(expr, sp.Function) and len(expr.args) == 1 and _long(expr.args[0], names):
        head = _function_head(expr.func)
        if head is not None:
            return rf"{head}\bigl({_breakable(expr.args[0], names)}\bigr)"
    if not isinstance(expr, sp.Mul):
        return latex(expr)
    num, den = sp.fraction(expr)
    factors = sp.Mul.make_args(num)
    long = [f for f in factors if isinstance(f, (sp.Add, sp.Function)) and _long(f, names)]
    if not long:
        return latex(expr)
    rest = sp.Mul(*[f for f in factors if f not in long]) / den
    head = "" if rest == 1 else latex(rest) + " "
    return head + " ".join(rf"\bigl({_breakable(f, names)}\bigr)" if isinstance(f, sp.Add)
                           else _breakable(f, names) for f in long)


def _long(expr: sp.Expr, names: dict) -> bool:
    return len(sp.latex(expr, symbol_names=names)) > 40


_SLOT = sp.Symbol("SLOT")


def _function_head(func) -> str | None:
    """How SymPy writes the name of a function of one argument (\\operatorname{sign},
    \\cos), or None if its argument is not simply in parentheses after it."""
    text = sp.latex(func(_SLOT))
    for tail in (r"{\left(SLOT \right)}", r"\left(SLOT \right)", r"{\left(SLOT\right)}"):
        if text.endswith(tail) and "SLOT" not in text[: -len(tail)]:
            return text[: -len(tail)]
    return None


def _entries(key: str, A: sp.Matrix, names: dict) -> list[str]:
    """One paragraph per entry, continuation lines indented."""
    return [rf"\entry{{{key}_{{{_index(A, i, j)}}} = {entry_latex(A[i, j], names)}}}"
            for i in range(A.rows) for j in range(A.cols)]


def to_latex(model: DynamicModel) -> str:
    names = latex_names(model)
    # in a list a name needs no space from its neighbours (and none before the comma)
    sym = lambda xs: ", ".join(names[s].replace(r"\mathinner{", "{") for s in xs)
    body = [
        rf"\section*{{Dynamic model of {_escape(model.name)}}}",
        r"Derived by Appell's equations with the friction forces eliminated by Maggi's "
        r"equations in projective form.",
        rf"Coordinates $q = ({sym(model.q)})$, independent speeds "
        rf"$\dot q_M = ({sym(model.u)})$.",
        r"\begin{equation*} M \ddot q_M + C \dot q_M + F = Q \end{equation*}",
    ]
    for key, _, A in sections(model):
        body.append(rf"\paragraph{{${key}$}} {latex_meaning(key)}")
        body.append(r"\par\medskip")
        body += _entries(key, A, names)
    rows = [rf"${names[p.symbol]}$ & {p.value:.6g} & {_escape(p.unit)} & "
            rf"{_escape(p.description)} \\" for p in model.parameters.values()]
    body += [r"\paragraph{Parameters}", r"\begin{longtable}{lllp{0.6\textwidth}}",
             r"symbol & value & unit & meaning \\ \hline", *rows, r"\end{longtable}"]
    return "\n".join([
        r"\documentclass[10pt]{article}",
        r"\usepackage[a4paper,landscape,margin=1.5cm]{geometry}",
        r"\usepackage{amsmath,amssymb,longtable}",
        r"\setlength{\parindent}{0pt}",
        r"% one entry: display-style math that breaks at + and -, continuation indented",
        r"\newcommand{\entry}[1]{\par{\hangindent=3em\hangafter=1\relpenalty=10000"
        r"\binoppenalty=0\medmuskip=4mu plus 2mu minus 1mu\rightskip=0pt plus 1fil"
        r" $\displaystyle #1$\par}\smallskip}",
        r"\begin{document}",
        *body,
        r"\end{document}",
    ]) + "\n"


def _escape(text: str) -> str:
    """Model text (name, unit, description) for LaTeX text mode: see appell.escaping."""
    return latex_text(text)
