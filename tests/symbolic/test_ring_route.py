"""Maggi's projection in the polynomial ring against the expression route: the same M and
C, exactly, for every built-in robot it applies to, and None where it does not."""
from __future__ import annotations

import pytest
import sympy as sp

import appell
from appell.robots import build_system, load_robot
from appell.symbolic.constraints import constraint_jacobian, structured_speed_transform
from appell.symbolic.maggi import coriolis_by_body, mass_matrix_by_body, project_bodies
from appell.symbolic.ring_route import mass_and_coriolis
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


@pytest.mark.parametrize("name", ["amigobot_castor", "mecanum4", "tricycle",
                                  "tractor_trailer", "pioneer3dx"])
def test_the_ring_route_gives_the_same_forces_and_constraints(name):
    """F, Q (sign(...) kept opaque) and J, gamma* by the ring against the expression route."""
    from appell.symbolic.constraints import constraint_bias
    from appell.symbolic.forces import reduced_generalized_forces
    from appell.symbolic.maggi import on_constraints
    from appell.symbolic.ring_route import jacobian_and_bias, reduced_forces
    from appell.symbolic.simplify import tidy
    from appell.symbolic.system import APPLIED, INPUT
    model = appell.derive(name)
    s, D, u, inter = model.system, model.D, model.u, model.intermediates
    reduced = lambda role: tidy(on_constraints(reduced_generalized_forces(s, role, D),
                                               s.coords, D, u))
    assert reduced_forces(s, APPLIED, D, u, inter, sign=-1) == tidy(-reduced(APPLIED))
    assert reduced_forces(s, INPUT, D, u, inter) == reduced(INPUT)
    J, gamma = jacobian_and_bias(s)
    assert J == constraint_jacobian(s) and gamma == constraint_bias(J, s.coords)
