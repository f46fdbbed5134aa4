"""A complete LaTeX document of a derived model, in the paper's notation."""
from __future__ import annotations

import re

import sympy as sp

from ..escaping import latex_text
from ..symbolic.model import DynamicModel
from .common import sections

# Symbol names SymPy prints as they are (letters, digits, _ : alpha1 -> \alpha_{1}); any
# other name (a model built in Python) is printed as escaped text, never as LaTeX source.
_PLAIN_NAME = re.compile(r"[A-Za-z0-9_]+")


def latex_names(model: DynamicModel) -> dict[sp.Symbol, str]:
    """alpha1 -> \\alpha_{1}, alpha1_dot -> \\dot{\\alpha}_{1}, Iz1 -> I_{z1}, and so on."""
    names = {}
    for p in model.parameters.values():
        m = re.fullmatch(r"I([xyz]+)(\w*)", p.name)
        if m:
            names[p.symbol] = f"I_{{{m.group(1)}{m.group(2)}}}"
    for q, qd in zip(model.q, model.qd):
        base = sp.latex(sp.Symbol(q.name))
        names[q] = base
        head, _, sub = base.partition("_")
        names[qd] = rf"\dot{{{head}}}" + (f"_{sub}" if sub else "")
    for a, q in zip(model.u_dot, model.u):
        names[a] = names[q].replace(r"\dot", r"\ddot", 1)
    for s in _symbols(model):
        if not _PLAIN_NAME.fullmatch(s.name):
            names[s] = _text_symbol(s)
    return names


def _symbols(model: DynamicModel) -> set[sp.Symbol]:
    out = {p.symbol for p in model.parameters.values()}
    out |= set(model.q) | set(model.qd) | set(model.u) | set(model.u_dot)
    for _, _, A in sections(model):
        out |= A.free_symbols
    return out


def _text_symbol(s: sp.Symbol) -> str:
    return rf"\text{{{latex_text(s.name)}}}"


def _symbol(s: sp.Symbol) -> str:
    """sp.latex of a symbol with a plain name, else its name as escaped text."""
    return sp.latex(s) if _PLAIN_NAME.fullmatch(s.name) else _text_symbol(s)


def _index(A: sp.Matrix, i: int, j: int) -> str:
    return f"{i + 1}" if A.cols == 1 else f"{i + 1}{j + 1}"


def to_latex(model: DynamicModel) -> str:
    names = latex_names(model)
    sym = lambda xs: ", ".join(names.get(s, sp.latex(s)) for s in xs)
    body = [
        rf"\section*{{Dynamic model of {_escape(model.name)}}}",
        r"Derived by Appell's equations with the friction forces eliminated by Maggi's "
        r"equations in projective form.",
        rf"Coordinates $q = ({sym(model.q)})$, independent speeds "
        rf"$\dot q_M = ({sym(model.u)})$.",
        r"\begin{equation*} M \ddot q_M + C \dot q_M + F = Q \end{equation*}",
    ]
    for key, meaning, A in sections(model):
        body.append(rf"\paragraph{{${key}$}} {_escape(meaning)}")
        body.append(r"\begin{align*}")
        body.append(" \\\\\n".join(
            rf"{key}_{{{_index(A, i, j)}}} &= {sp.latex(A[i, j], symbol_names=names)}"
            for i in range(A.rows) for j in range(A.cols)))
        body.append(r"\end{align*}")
    rows = [rf"${_symbol(p.symbol)}$ & {p.value:.6g} & {_escape(p.unit)} & "
            rf"{_escape(p.description)} \\" for p in model.parameters.values()]
    body += [r"\paragraph{Parameters}", r"\begin{longtable}{llll}",
             r"symbol & value & unit & meaning \\ \hline", *rows, r"\end{longtable}"]
    return "\n".join([
        r"\documentclass[10pt]{article}",
        r"\usepackage[a4paper,landscape,margin=1.5cm]{geometry}",
        r"\usepackage{amsmath,amssymb,longtable}",
        r"\allowdisplaybreaks",
        r"\begin{document}",
        *body,
        r"\end{document}",
    ]) + "\n"


def _escape(text: str) -> str:
    """Model text (name, unit, description) for LaTeX text mode: see appell.escaping."""
    return latex_text(text)
