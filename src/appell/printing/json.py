"""The JSON contract: keys and meaning documented in README.md ("The JSON contract")."""
from __future__ import annotations

import json

import sympy as sp

from ..symbolic.model import DynamicModel
from .common import sections, symbol_names

FORMAT_VERSION = 1


def _rows(A: sp.Matrix) -> list[list[str]]:
    return [[sp.sstr(A[i, j]) for j in range(A.cols)] for i in range(A.rows)]


def model_to_dict(model: DynamicModel) -> dict:
    out = {
        "format_version": FORMAT_VERSION,
        "robot": model.name,
        "equation": "M*speeds_dot + C*speeds + F = Q",
        "coordinates": [s.name for s in model.q],
        "speeds": [s.name for s in model.u],
        "speeds_dot": [s.name for s in model.u_dot],
        "coordinate_speeds": [s.name for s in model.qd],
        "inputs": [s.name for s in model.inputs],
        "parameters": {p.name: {"value": p.value, "unit": p.unit, "description": p.description,
                                "source": p.source} for p in model.parameters.values()},
        "symbols": symbol_names(model),
    }
    for key, _, A in sections(model):
        out[key] = _rows(A)
    return out


def to_json(model: DynamicModel) -> str:
    return json.dumps(model_to_dict(model), indent=2, allow_nan=False) + "\n"   # strict JSON
