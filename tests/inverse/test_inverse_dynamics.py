"""Inverse dynamics from planar paths and from wheel trajectories."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from appell.errors import AppellError
from appell.inverse import inverse_path, inverse_wheels
from appell.inverse.dynamics import _speeds_for
from appell.numeric import compile_model
from appell.paths import circle, figure_eight, line
from appell.simulate import simulate


@pytest.fixture(scope="module")
def compiled(derived):
    return {n: compile_model(derived(n)) for n in ("amigobot", "amigobot_castor")}


@pytest.mark.parametrize("name", ["amigobot", "amigobot_castor"])
def test_inverse_then_forward_returns_the_reference_path(compiled, name):
    """The torques of the figure eight, played back through the forward dynamics from the
    reference's initial state, retrace the path (open loop, 10 s)."""
    cm = compiled[name]
    ref = inverse_path(cm, figure_eight(size=1.0, period=20.0), duration=10.0, dt=0.002)
    torque = CubicSpline(ref.t, ref.tau)
    run = simulate(cm, ref.q[0], ref.u[0], lambda t: torque(t), 10.0, dt=0.02,
                   rtol=1e-11, atol=1e-12)
    path = figure_eight(size=1.0, period=20.0).position(run.t)
    assert np.max(np.abs(run.q[:, :2] - path)) < 1e-8
    assert np.max(np.abs(run.q - ref.q[::10])) < 1e-8           # every coordinate
    assert np.max(np.abs(ref.tau)) > 0.01                        # torques did something


def test_line_at_constant_speed_needs_only_the_rolling_resistance(compiled):
    cm = compiled["amigobot"]
    p = cm.parameters
    ref = inverse_path(cm, line(speed=0.4, heading=0.7), duration=2.0, dt=0.1)
    assert np.allclose(ref.u, 0.4 / p["r"], rtol=1e-12)
    assert np.allclose(ref.udot, 0.0, atol=1e-9)
    assert np.allclose(ref.q[:, 2], 0.7)
    assert np.allclose(ref.tau, [p["N1"] * p["f1"], p["N2"] * p["f2"]], rtol=1e-9)


def test_circle_power_goes_into_rolling_resistance(compiled):
    """Steady turning: kinetic energy is constant, so tau . u = F . u; the wheels' speeds
    are (v +/- omega l1) / r for the right (outer) and left (inner) wheel of a left turn."""
    cm = compiled["amigobot"]
    p = cm.parameters
    R, v = 0.5, 0.3
    ref = inverse_path(cm, circle(radius=R, speed=v), duration=3.0, dt=0.1)
    omega = v / R
    assert np.allclose(ref.u, [(v + omega * p["l1"]) / p["r"], (v - omega * p["l1"]) / p["r"]],
                       rtol=1e-10)
    power = np.sum(ref.tau * ref.u, axis=1)
    losses = p["N1"] * p["f1"] * np.abs(ref.u[:, 0]) + p["N2"] * p["f2"] * np.abs(ref.u[:, 1])
    assert np.allclose(power, losses, rtol=1e-9)
    assert not np.allclose(ref.tau[:, 0], ref.tau[:, 1])   # the turn needs unequal torques


def test_wheel_trajectories_at_constant_acceleration(compiled):
    cm = compiled["amigobot"]
    p = cm.parameters
    t = np.linspace(0.0, 2.0, 41)
    a = 1.5                                                    # rad/s^2, both wheels
    angles = np.column_stack([0.5 * a * t**2 + 0.2 * t, 0.5 * a * t**2 + 0.2 * t])
    ref = inverse_wheels(cm, t, angles)
    M = cm.mass_matrix(np.zeros(cm.n))
    assert np.allclose(ref.udot, a, rtol=1e-9)
    expected = M @ [a, a] + [p["N1"] * p["f1"], p["N2"] * p["f2"]]
    assert np.allclose(ref.tau, expected, rtol=1e-9)
    assert np.allclose(ref.q[:, 0], p["r"] * angles[:, 0], rtol=1e-9)   # x_A = r alpha
    assert np.allclose(ref.q[:, 1:3], 0.0, atol=1e-12)


def test_a_sideways_pose_rate_is_infeasible(compiled):
    cm = compiled["amigobot"]
    with pytest.raises(AppellError, match="not feasible at t = 1.5 s"):
        _speeds_for(cm, np.zeros(cm.n), [0, 1, 2], np.array([0.0, 0.3, 0.0]), 1.5)


def test_bad_wheel_trajectories_are_rejected(compiled):
    cm = compiled["amigobot"]
    with pytest.raises(AppellError, match="expected 2 columns"):
        inverse_wheels(cm, np.linspace(0, 1, 10), np.zeros((10, 3)))
    with pytest.raises(AppellError, match="strictly increasing"):
        inverse_wheels(cm, np.zeros(10), np.zeros((10, 2)))
    with pytest.raises(AppellError, match="not among the coordinates"):
        inverse_path(cm, line(), initial={"beta": 1.0})


def test_samples_too_coarse_for_the_turn_are_refused(compiled):
    """A 1 mm circle at 0.2 m/s turns 2 rad between samples 10 ms apart: the heading cannot
    be unwrapped and the energy integrals are wrong, so it is an error, not a result."""
    tiny = circle(radius=1e-3, speed=0.2)
    with pytest.raises(AppellError, match=r"2 rad between samples 0.01 s apart"):
        inverse_path(compiled["amigobot"], tiny, duration=1.0, dt=0.01)
    fine = inverse_path(compiled["amigobot"], tiny, duration=0.1, dt=1e-3)   # 0.2 rad: fine
    np.testing.assert_allclose(np.diff(fine.q[:, 2]), 0.2, rtol=1e-9)


def test_a_waypoint_path_that_ends_at_rest_starts_and_stops_both_wheels(compiled):
    """Rest to rest: the wheels stand still at both ends and the drive's work all goes into
    rolling resistance; without it (whose sign jumps as a wheel starts) the work is zero
    and the torques played back from rest retrace the path."""
    from appell.paths import waypoints
    t_way = np.array([0.0, 1.5, 3.0, 4.5, 6.0, 7.5, 9.0])
    path = waypoints(t_way, [0.0, 0.3, 0.7, 1.0, 1.1, 1.0, 0.8],
                     [0.0, 0.05, 0.2, 0.5, 0.9, 1.2, 1.4], ends="rest")
    cm = compiled["amigobot"]
    ref = inverse_path(cm, path, dt=0.005)
    np.testing.assert_array_equal(ref.u[[0, -1]], 0.0)
    assert np.abs(ref.u).max() > 1.0                                 # it did move
    p = cm.parameters
    work = np.trapezoid(np.sum(ref.tau * ref.u, axis=1), ref.t)
    loss = np.trapezoid(p["N1"] * p["f1"] * np.abs(ref.u[:, 0])
                        + p["N2"] * p["f2"] * np.abs(ref.u[:, 1]), ref.t)
    assert work == pytest.approx(loss, rel=1e-4)                     # trapezoid error only
    ideal = cm.with_parameters(f1=0.0, f2=0.0)
    ref = inverse_path(ideal, path, dt=0.005)
    power = np.sum(ref.tau * ref.u, axis=1)
    assert abs(np.trapezoid(power, ref.t)) < 1e-6 * np.abs(power).max() * path.duration
    torque = CubicSpline(ref.t, ref.tau)
    run = simulate(ideal, ref.q[0], ref.u[0], lambda t: torque(t), path.duration, dt=0.05,
                   rtol=1e-11, atol=1e-12)
    assert np.max(np.abs(run.q[:, :2] - path.position(run.t))) < 1e-7
    assert np.max(np.abs(run.u[-1])) < 1e-6                          # and it stops
