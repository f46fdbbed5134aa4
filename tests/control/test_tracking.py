"""The issue's claims about tracking, each measured on a closed-loop run."""
from __future__ import annotations

import numpy as np
import pytest

import appell
from appell.control.controllers import Gains
from appell.control.loop import Sensing
from appell.control.references import feasible_reference, limit_ratios
from appell.control.regressor import regressor
from appell.control.tracking import tracking_experiment
from appell.numeric import compile_model
from appell.paths import figure_eight, flat_outputs

JSON_KEYS = {"rms_position_error_m", "max_position_error_m", "rms_heading_error_rad",
             "rms_torque_Nm", "peak_torque_Nm", "energy_J", "slip_events"}


@pytest.fixture(scope="module")
def setup(derived):
    model = derived("amigobot")
    compiled = compile_model(model)
    limits = appell.load_robot("amigobot").limits
    reference = feasible_reference(compiled, figure_eight(), limits)
    return model, compiled, reference


def run(setup, controller, **options):
    model, compiled, reference = setup
    options.setdefault("check_slip", False)
    return tracking_experiment("amigobot", None, controller, model=model, compiled=compiled,
                               reference=reference, **options)


def test_exact_model_computed_torque_tracks_within_a_millimetre(setup):
    exp = run(setup, "computed-torque", check_slip=True)
    m = exp.metrics
    assert JSON_KEYS <= set(m)
    assert m["rms_position_error_m"] < 1e-3 and m["max_position_error_m"] < 1e-3
    # the start is 5.8 cm off: the transient is real, and it is gone after 5 s
    assert exp.result.position_error[0] > 0.05
    assert m["slip_events"] == 0 and m["saturated_fraction"] == 0.0


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_under_20_percent_mismatch_computed_torque_beats_pd(setup, seed):
    ct = run(setup, "computed-torque", mismatch=0.2, seed=seed).metrics
    pd = run(setup, "pd", mismatch=0.2, seed=seed).metrics
    assert ct["rms_position_error_m"] < pd["rms_position_error_m"]


@pytest.mark.parametrize("seed", [1, 2])
def test_under_30_percent_mismatch_adaptive_ends_better_and_learns(setup, seed):
    model = setup[0]
    ct = run(setup, "computed-torque", mismatch=0.3, seed=seed)
    ad = run(setup, "adaptive", mismatch=0.3, seed=seed)
    last = ct.result.motion.t > 15.0
    rms = lambda e: np.sqrt(np.mean(e.result.position_error[last] ** 2))
    assert rms(ad) < rms(ct)
    assert ad.plant_parameters == ct.plant_parameters          # the same plant
    true = regressor(model).theta_values(ad.result.plant_parameters)
    err = lambda th: np.linalg.norm((th - true) / true)
    assert err(ad.result.estimates[-1]) < 0.9 * err(ad.result.estimates[0])


def test_a_controller_that_saturates_says_so(setup):
    exp = run(setup, "computed-torque", start_offset=(0.6, -0.4, 1.0))
    assert exp.metrics["saturated_fraction"] > 0
    assert any("saturates" in note for note in exp.notes)
    assert exp.metrics["peak_torque_Nm"] <= 0.3 + 1e-12         # clipped at the motor limit


def test_an_infeasible_path_is_slowed_down_until_the_limits_hold(setup):
    model, compiled, _ = setup
    limits = appell.load_robot("amigobot").limits
    ref = feasible_reference(compiled, figure_eight(size=1.0, period=4.0), limits)
    assert ref.slowdown > 2 and ref.t[-1] == pytest.approx(4.0 * ref.slowdown, rel=1e-2)
    flat = flat_outputs(ref.path, ref.t)
    ratios = limit_ratios(flat.v, flat.v_dot, flat.omega, ref.tau, limits)
    assert max(ratios.values()) <= 1.0 + 1e-9
    assert "breaks the robot's limits" in ref.notes[0] and "slowed down" in ref.notes[1]


def test_noise_and_encoders_are_seeded_and_cost_accuracy(setup):
    sensing = Sensing(pose_noise=1e-3, heading_noise=2e-3, encoder_ticks=2048, seed=5)
    a = run(setup, "computed-torque", sensing=sensing).metrics
    b = run(setup, "computed-torque", sensing=sensing).metrics
    exact = run(setup, "computed-torque").metrics
    assert a == b                                                     # reproducible
    assert exact["rms_position_error_m"] < a["rms_position_error_m"] < 5e-3


def test_the_same_seed_draws_the_same_plant(setup):
    a = run(setup, "pd", mismatch=0.2, seed=4)
    b = run(setup, "pd", mismatch=0.2, seed=4)
    c = run(setup, "pd", mismatch=0.2, seed=5)
    assert a.plant_parameters == b.plant_parameters != c.plant_parameters
    assert all(abs(v / setup[1].parameters[k] - 1) <= 0.2 for k, v in c.plant_parameters.items())
    assert a.metrics == b.metrics


def test_gains_change_the_result(setup):
    soft = run(setup, "computed-torque", mismatch=0.2, seed=1,
               gains=Gains(k_p=4.0, k_d=4.0)).metrics
    stiff = run(setup, "computed-torque", mismatch=0.2, seed=1).metrics
    assert stiff["rms_position_error_m"] < soft["rms_position_error_m"]
