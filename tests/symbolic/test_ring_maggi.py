"""Maggi's projection in the polynomial ring against the expression route: the same M and
C, exactly, for every built-in robot it applies to, and None where it does not."""
from __future__ import annotations

import pytest
import sympy as sp

import appell
from appell.robots import build_system, load_robot
from appell.symbolic.constraints import constraint_jacobian, structured_speed_transform
from appell.symbolic.maggi import coriolis_by_body, mass_matrix_by_body, project_bodies
from appell.symbolic.ring_maggi import mass_and_coriolis
from appell.symbolic.simplify import is_zero


def _expression_route(model):
    bodies = project_bodies(model.system, model.D, model.u, model.intermediates)
    return mass_matrix_by_body(bodies), coriolis_by_body(bodies, model.u)


@pytest.mark.parametrize("name", ["amigobot", "amigobot_castor", "mecanum4", "car",
                                  "tricycle", "tractor_trailer"])
def test_the_ring_route_gives_the_expression_routes_m_and_c(name):
    """tractor_trailer has named intermediates, generators of the ring with their rates."""
    model = appell.derive(name)
    assert bool(model.intermediates) == (name == "tractor_trailer")
    ring = mass_and_coriolis(model.system, model.D, model.u, model.intermediates)
    assert ring is not None
    M, C = _expression_route(model)
    assert ring[0] == M and ring[1] == C                    # the same readable form, too
    assert is_zero(ring[0] - M) and is_zero(ring[1] - C)


def test_outside_its_class_the_ring_route_steps_aside():
    """A gear ratio times an angle (the Pioneer's motor rotors: sin(ng alpha)) and an
    irrational number (the kiwi robot's sqrt(3)) are not polynomials in sin and cos of
    the coordinates over QQ: the expression route serves, with the same result."""
    for name in ("pioneer3dx", "kiwi3"):
        model = appell.derive(name)
        assert mass_and_coriolis(model.system, model.D, model.u) is None
        M, C = _expression_route(model)
        assert M == model.M and C == model.C


def test_a_denominator_that_is_not_a_monomial_steps_aside():
    spec = load_robot("amigobot")
    system = build_system(spec)
    D, _ = structured_speed_transform(constraint_jacobian(system), system, True)
    r = sp.Symbol("r", real=True)
    q = system.coords.q[2]
    bent = D.applyfunc(lambda e: e / (r + sp.cos(q)))          # 1/(r + cos beta)
    u = tuple(system.coords.qd[system.coords.index(n)] for n in system.independent)
    assert mass_and_coriolis(system, bent, u) is None
