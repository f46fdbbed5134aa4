"""All checks of one robot's model, as a report that the CLI prints and tests read."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import sympy as sp

from ..progress import stage
from ..robots.parts import RobotSpec
from ..symbolic.model import DynamicModel, derive
from . import file_checks as fc
from .compare import model_equal
from .lagrange import forward_dynamics_agree, lagrange_reduced


@dataclass
class Check:
    name: str
    ok: bool
    seconds: float
    detail: str = ""


@dataclass
class Report:
    robot: str
    checks: list[Check] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    def text(self) -> str:
        lines = [f"verification of {self.robot}:"]
        for c in self.checks:
            mark = "ok  " if c.ok else "FAIL"
            lines.append(f"  {mark} {c.name:<58} {c.seconds:7.2f} s  {c.detail}")
        lines.append("all checks passed" if self.ok else "SOME CHECKS FAILED")
        return "\n".join(lines) + "\n"


def skew_symmetry_holds(model: DynamicModel) -> bool:
    """M-dot - 2C is skew-symmetric (symbolically; at random points for a structured model)."""
    N = model.rate(model.M) - 2 * model.C
    return _vanishes(model, N + N.T)


def _vanishes(model: DynamicModel, A, numeric: bool = False) -> bool:
    """A zero test: exact for a canonical model, at 20 random points x 50 digits for a
    structured one (``appell.symbolic.structure``)."""
    A = sp.Matrix(A)
    return model_equal(model, A, sp.zeros(*A.shape), numeric)


def verify_model(model: DynamicModel, spec: RobotSpec | None = None, *,
                 numeric: bool = False, document: dict | None = None) -> Report:
    """Every check of ``model``; with ``spec`` also mobility, Kane's derivation and the
    statics, and with ``document`` (the robot file's TOML, :mod:`.file_checks`) the checks
    that read the file again instead of trusting the spec (issue 23: both derivations
    shared the spec's reading and so the same dropped figure)."""
    report = Report(model.name)
    numeric = numeric or bool(model.intermediates)
    equal = lambda a, b: model_equal(model, a, b, numeric)
    how = "20 points x 50 digits" if numeric else "simplified to zero"
    vanishes = lambda A: _vanishes(model, A)

    def run(name, fn, detail=""):
        """fn gives the verdict, or (verdict, how it was reached) to replace ``detail``."""
        t = time.perf_counter()
        with stage(f"verifying {model.name}: {name}"):
            result = fn()
        ok, detail = result if isinstance(result, tuple) else (result, detail)
        report.checks.append(Check(name, bool(ok), time.perf_counter() - t, detail))

    run("J D = 0", lambda: vanishes(model.J * model.D))
    run("D^T Pi_friction = 0 (friction eliminated)", lambda: vanishes(model.D.T * model.Pi_friction))
    run("M symmetric", lambda: vanishes(model.M - model.M.T))
    run("M-dot - 2C skew-symmetric", lambda: skew_symmetry_holds(model))
    with stage(f"verifying {model.name}: Lagrange's equations"):
        M_L, h_L = lagrange_reduced(model)
    run("Lagrange (kinetic energy): M", lambda: equal(M_L, model.M), how)
    run("Lagrange (kinetic energy): h_M = C q-dot_M", lambda: equal(h_L, model.h_M), how)
    run("Lagrange augmented system: forward dynamics",
        lambda: forward_dynamics_agree(model) < 1e-30, "20 points x 50 digits, no D used")
    if spec is not None:
        from ..robots.mobility import mobility
        kind = mobility(spec)
        # every wheel angle follows from the chassis's motion and the steering rates, so
        # the independent speeds are exactly its degrees of freedom and steerability
        run("independent speeds = degree of mobility + steerability",
            lambda: len(model.u) == kind.manoeuvrability, kind.describe())
        from .kane import kane_comparison
        run("SymPy KanesMethod: M and forcing",
            lambda: kane_comparison(model, spec, method="numeric" if numeric else "symbolic"))
        run("normal loads carry every body's weight and moment",
            lambda: fc.statics_balance(model.system, document))
    if document is not None:
        run("every file parameter reaches the model",
            lambda: fc.parameter_coverage(model.system, document))
        run("1/2 u^T M u = the file's bodies' kinetic energy",
            lambda: fc.kinetic_energy_agrees(model, document))
    return report


def verify_robot(spec: RobotSpec, *, numeric: bool = False, source=None) -> Report:
    """All checks of a robot; its file (``source``, by default the one it was loaded from)
    is read again for :mod:`.file_checks` when the spec is what that file reads."""
    from .file_checks import document_of
    return verify_model(derive(spec), spec, numeric=numeric,
                        document=document_of(spec, source))
