"""Lagrange's equations with multipliers agree with the Appell-Maggi model."""
import pytest
import sympy as sp

import appell
from appell.verify.compare import model_equal, numerically_equal, symbolically_equal
from appell.verify.lagrange import forward_dynamics_agree, kinetic_energy, lagrange_reduced


@pytest.mark.parametrize("robot", appell.builtin_robots())
def test_lagrange_projection_matches(derived, robot):
    model = derived(robot)
    M_L, h_L = lagrange_reduced(model)
    # exact for a canonical model; a structured one (trailers) at 50-digit points
    assert model_equal(model, M_L, model.M)
    assert model_equal(model, h_L, model.h_M)


@pytest.mark.parametrize("robot", appell.builtin_robots())
def test_augmented_lagrange_forward_dynamics_matches(derived, robot):
    """No D here: q-ddot from [[M_L, J^T], [J, 0]] at 20 random states, 50 digits."""
    assert forward_dynamics_agree(derived(robot), points=20, digits=50) < 1e-30


def test_kinetic_energy_is_half_u_M_u_on_the_constraints(derived):
    model = derived("amigobot_castor")
    T = kinetic_energy(model.system)
    u = sp.Matrix(model.u)
    on = {s: e for s, e in zip(model.qd, model.D * u)}
    assert numerically_equal(T.xreplace(on), (u.T * model.M * u)[0] / 2,
                             values=model.system.values)


def test_comparison_detects_a_wrong_mass_matrix(amigobot):
    M_L, _ = lagrange_reduced(amigobot)
    wrong = amigobot.M.copy()
    wrong[0, 1] = -wrong[0, 1]
    assert not symbolically_equal(M_L, wrong)
    assert not numerically_equal(M_L, wrong, values=amigobot.system.values)


def test_forward_dynamics_comparison_detects_a_wrong_coriolis_matrix(amigobot):
    from dataclasses import replace
    wrong = replace(amigobot, C=-amigobot.C)
    assert forward_dynamics_agree(wrong, points=3) > 1e-6
