"""Systems built with the Python API: a tractor with trailers."""
import sympy as sp

import appell
from appell.examples import tractor_with_trailers
from appell.verify.lagrange import forward_dynamics_agree
from appell.verify.report import skew_symmetry_holds


def test_one_trailer_keeps_two_degrees_of_freedom_and_agrees_with_lagrange():
    system = tractor_with_trailers(1, headings="relative")
    model = appell.derive(system)
    assert len(system.coords) == 8 and model.D.shape == (8, 2)
    theta = model.symbols["theta1"]
    assert model.M.free_symbols & set(model.q) == {theta}   # only the articulation angle
    assert skew_symmetry_holds(model)
    assert forward_dynamics_agree(model, points=5, digits=40) < 1e-25


def test_trailer_follows_straight_driving_without_articulating():
    model = appell.derive(tractor_with_trailers(1, headings="relative")).expanded()
    w = sp.Symbol("w")
    qd = (model.D * sp.Matrix([w, w])).subs(model.symbols["theta1"], 0)
    names = [q.name for q in model.q]
    assert sp.simplify(qd[names.index("theta1")]) == 0
