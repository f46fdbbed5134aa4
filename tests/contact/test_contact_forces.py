"""Recovered friction forces and normal loads, against Newton's laws for the whole robot."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from appell.contact import contact_forces, slip_events, slip_report
from appell.contact.lambdas import rows_function
from appell.numeric import compile_model
from appell.simulate import simulate
from appell.symbolic.kinematics import acceleration, position

ROBOTS = ["amigobot", "amigobot_castor"]


@pytest.fixture(scope="module")
def compiled(derived):
    return {n: compile_model(derived(n)).with_parameters(sign_smoothing_speed=1e-4)
            for n in ROBOTS}


def wobbly_run(cm, duration=3.0):
    """Torques that speed up, turn and brake: every force component is exercised."""
    torques = lambda t: np.array([0.08 * np.sin(1.3 * t) + 0.03, 0.06 * np.cos(0.9 * t)])
    q0 = np.zeros(cm.n)
    return simulate(cm, q0, np.array([2.0, 1.0]), torques, duration, dt=0.05)


def parameters(model, cm):
    """(symbols, values) of the model's parameters at the compiled model's values."""
    return ([p.symbol for p in model.parameters.values()],
            [cm.parameters[name] for name in model.parameters])


def momentum_rate(model, cm, run):
    """Sum of m_b a_b of every body (world frame), sampled along the run: (N, 3)."""
    system = model.system
    c = system.coords
    symbols, values = parameters(model, cm)
    rate = sum((b.mass * acceleration(position(b.chain), c) for b in system.bodies),
               sp.zeros(3, 1))
    f = rows_function(rate, (c.q, c.qd, c.qdd), symbols)
    qd, qdd = [], []
    for q, u, tau in zip(run.q, run.u, run.tau):
        a, udot = cm.forward_dynamics(q, u, tau)
        qd.append(a.copy())
        qdd.append(cm.qddot(q, u, udot))
    return f(run.q, np.array(qd), np.array(qdd), values=values)


def friction_resultant(model, cm, run, forces):
    """Sum over wheels of T e_rolling + T0 e_lateral, world frame: (N, 2)."""
    c = model.system.coords
    symbols, values = parameters(model, cm)
    dirs = sp.Matrix([[*ct.directions[0][:2], *ct.directions[1][:2]]
                      for ct in model.system.contacts])
    E = rows_function(dirs, (c.q,), symbols)(run.q, values=values).reshape(len(run.t), -1, 2, 2)
    return (np.einsum("nw,nwk->nk", forces.longitudinal, E[:, :, 0])
            + np.einsum("nw,nwk->nk", forces.lateral, E[:, :, 1]))


@pytest.mark.parametrize("name", ROBOTS)
def test_friction_forces_move_the_centre_of_mass(derived, compiled, name):
    """Newton for the whole robot: the only horizontal external forces are the recovered
    friction forces, so their resultant equals sum m a (an identity the Appell equations
    do not contain term by term)."""
    model, cm = derived(name), compiled[name]
    run = wobbly_run(cm)
    forces = contact_forces(model, cm, run)
    rate = momentum_rate(model, cm, run)
    resultant = friction_resultant(model, cm, run, forces)
    scale = np.abs(rate[:, :2]).max()
    assert scale > 0.05
    assert np.max(np.abs(resultant - rate[:, :2])) < 1e-9 * scale
    assert forces.residual < 1e-10          # the full Appell equations close


@pytest.mark.parametrize("name", ROBOTS)
def test_normal_loads_carry_the_weight(derived, compiled, name):
    model, cm = derived(name), compiled[name]
    run = wobbly_run(cm)
    forces = contact_forces(model, cm, run)
    mass = sum(float(b.mass.xreplace(model.system.values)) for b in model.system.bodies)
    g = cm.parameters["g"]
    assert np.allclose(forces.normal.sum(axis=1), mass * g, rtol=1e-12)
    moved = np.abs(forces.normal - forces.normal[:1]).max()
    assert moved > 1e-3                                     # load transfer happened
    static = contact_forces(model, cm, run, load_transfer=False)
    assert np.all(static.normal == static.normal[0])
    assert np.allclose(static.normal[0], [cm.parameters[s.normal_load.name]
                                          for s in model.system.supports])


def test_at_rest_the_loads_are_the_statics(amigobot, compiled):
    cm = compiled["amigobot"]
    rest = simulate(cm, np.zeros(cm.n), np.zeros(cm.m), [0.0, 0.0], 0.1, dt=0.05)
    forces = contact_forces(amigobot, cm, rest)
    static = [cm.parameters[s.normal_load.name] for s in amigobot.system.supports]
    assert np.allclose(forces.normal, static, rtol=1e-12)
    assert np.allclose(forces.longitudinal, 0, atol=1e-12)
    assert np.allclose(forces.lateral, 0, atol=1e-12)


def test_straight_acceleration_closed_form(amigobot, compiled):
    """Equal torques from rest: each wheel pushes half the robot's m a; the castor takes the
    pitch moment m_b z_b a plus the wheels' spin-up moment (closed form by hand)."""
    cm = compiled["amigobot"]
    p = cm.parameters
    run = simulate(cm, np.zeros(cm.n), np.zeros(cm.m), [0.04, 0.04], 0.5, dt=0.05)
    forces = contact_forces(amigobot, cm, run)
    r, m1, m3, g = p["r"], p["m1"], p["m3"], p["g"]
    alpha_ddot = np.array([cm.forward_dynamics(q, u, tau)[1][0]
                           for q, u, tau in zip(run.q, run.u, run.tau)])
    a = r * alpha_ddot
    mass = m3 + 2 * m1
    assert np.allclose(forces.longitudinal, (mass * a / 2)[:, None], rtol=1e-10)
    assert np.allclose(forces.lateral, 0, atol=1e-12)
    # pitch moment about the axle (x = 0): N_c x_c = m3 (-g l2 - h3 a) - 2 m1 r a - 2 Iz1 alpha''
    castor = (m3 * (-g * p["l2"] - p["h3"] * a) - 2 * m1 * r * a
              - 2 * p["Iz1"] * alpha_ddot) / p["xc"]
    assert np.allclose(forces.normal[:, 2], castor, rtol=1e-10)
    assert np.allclose(forces.normal[:, 0], forces.normal[:, 1], rtol=1e-12)


def test_lateral_split_is_indeterminate_and_proportional(amigobot, compiled):
    cm = compiled["amigobot"]
    forces = contact_forces(amigobot, cm, wobbly_run(cm))
    assert forces.friction_names == ("T1", "T01", "T2", "T02")
    assert forces.indeterminate == ("T01 - T02",)
    assert forces.determined == (True, False, True, False)
    ratio = forces.lateral / forces.wheel_normal
    big = np.abs(forces.lateral).sum(axis=1) > 1e-6
    assert np.allclose(ratio[big, 0], ratio[big, 1], rtol=1e-9)


def test_castor_robot_lateral_split_is_indeterminate_too(derived, compiled):
    forces = contact_forces(derived("amigobot_castor"), compiled["amigobot_castor"],
                            wobbly_run(compiled["amigobot_castor"], 1.0))
    assert len(forces.indeterminate) == 1 and "T01" in forces.indeterminate[0]
    assert forces.determined[4:] == (True, True)      # the castor wheel's T3, T03


def test_slip_is_reported_where_friction_runs_out(amigobot, compiled):
    cm = compiled["amigobot"]
    gentle = contact_forces(amigobot, cm, simulate(cm, np.zeros(5), np.zeros(2),
                                                   [0.04, 0.04], 1.0, dt=0.05))
    assert slip_events(gentle) == []
    assert "No slip" in slip_report(gentle)
    # a hard launch: 1.5 N m per wheel needs about 29 N of traction on 3.5 N of load
    hard = contact_forces(amigobot, cm, simulate(cm, np.zeros(5), np.zeros(2),
                                                 [1.5, 1.5], 0.5, dt=0.05))
    events = slip_events(hard)
    assert {e.wheel for e in events} == {"wheel_1", "wheel_2"}
    assert all(e.peak > 5 for e in events) and events[0].start == 0.0
    text = slip_report(hard)
    assert "SLIP" in text and "wheel_1" in text and "t = 0.000" in text


def test_contact_csv_has_a_column_per_force(amigobot, compiled, tmp_path):
    cm = compiled["amigobot"]
    forces = contact_forces(amigobot, cm, wobbly_run(cm, 0.5))
    forces.to_csv(tmp_path / "f.csv")
    header = (tmp_path / "f.csv").read_text().splitlines()[0].split(",")
    assert header == ["t", "T_wheel_1", "T0_wheel_1", "T_wheel_2", "T0_wheel_2",
                      "N_wheel_1", "N_wheel_2", "N_castor_rear", "use_wheel_1", "use_wheel_2"]
    table = np.loadtxt(tmp_path / "f.csv", delimiter=",", skiprows=1)
    assert np.allclose(table[:, 1], forces.longitudinal[:, 0])
