"""Swedish (mecanum, omni) wheels: the constraint of the contact roller, against the
platforms' inverse kinematics from the literature, energy conservation, Campion's type."""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

import appell
from appell.errors import AppellError
from appell.numeric import compile_model
from appell.robots.mobility import mobility
from appell.simulate import simulate


def _wheel_speeds(model):
    """r w_i as SymPy expressions of the chassis-frame speeds (vx, vy, w), from D."""
    c = model.system.coords
    beta = c.q[c.index("beta")]
    vx, vy, w = sp.symbols("vx vy w", real=True)
    world = {model.u[0]: vx * sp.cos(beta) - vy * sp.sin(beta),
             model.u[1]: vx * sp.sin(beta) + vy * sp.cos(beta), model.u[2]: w}
    qdot = (model.D * sp.Matrix(model.u)).xreplace(world)
    r = model.parameters["r"].symbol
    return {name: sp.simplify(r * qdot[c.index(name)]) for name in
            (s.name for s in c.q) if name.startswith("phi")}, (vx, vy, w)


def test_mecanum_kinematics_are_the_textbook_inverse_kinematics(derived):
    """r w = vx -+ vy -+ (lx + ly) w with the rollers in the X pattern (e.g. Taheri, Qiao,
    Ghaeminezhad, Int. J. Computer Applications 113 (2015), eq. 4), derived here from the
    rollers' constraint alone."""
    model = derived("mecanum4")
    speeds, (vx, vy, w) = _wheel_speeds(model)
    p = model.parameters
    lx, ly = p["lx"].symbol, p["ly"].symbol
    expected = {"phiFL": vx - vy - (lx + ly) * w, "phiFR": vx + vy + (lx + ly) * w,
                "phiRL": vx + vy - (lx + ly) * w, "phiRR": vx - vy + (lx + ly) * w}
    gamma = p["gamma"].symbol
    for name, value in expected.items():
        assert sp.simplify(speeds[name].subs(gamma, sp.pi / 4) - value) == 0, name


def test_kiwi_kinematics_are_the_textbook_inverse_kinematics(derived):
    """r w_i = -sin(t_i) vx + cos(t_i) vy + L w for omni wheels at angles t_i rolling
    tangentially (e.g. Siegwart and Nourbakhsh, Autonomous Mobile Robots, sec. 3.2)."""
    model = derived("kiwi3")
    speeds, (vx, vy, w) = _wheel_speeds(model)
    L = model.parameters["L"].symbol
    for name, degrees in (("phi1", 0), ("phi2", 120), ("phi3", 240)):
        t = sp.pi * degrees / 180
        assert sp.simplify(speeds[name] - (-sp.sin(t) * vx + sp.cos(t) * vy + L * w)) == 0


@pytest.mark.parametrize("name", ["mecanum4", "kiwi3"])
def test_without_torque_or_rolling_resistance_the_kinetic_energy_stays(derived, name):
    """10 s coasting from a strafe-and-spin, no dissipation: T = u^T M u / 2 constant."""
    c = compile_model(derived(name)).with_parameters(f=0.0)
    u0 = np.array([0.3, -0.2, 1.1])
    run = simulate(c, np.zeros(c.n), u0, np.zeros(c.k), 10.0, friction="sign",
                   rtol=1e-13, atol=1e-14)
    T = np.array([0.5 * u @ c.mass_matrix(q) @ u for q, u in zip(run.q, run.u)])
    assert T[0] > 0.1
    np.testing.assert_allclose(T, T[0], rtol=1e-12)
    assert np.ptp(run.q[:, 2]) > 5.0                    # it really spun


def test_campion_types():
    assert mobility(appell.load_robot("amigobot")).type == (2, 0)
    assert mobility(appell.load_robot("amigobot_castor")).type == (2, 0)
    assert mobility(appell.load_robot("mecanum4")).type == (3, 0)
    assert mobility(appell.load_robot("kiwi3")).type == (3, 0)


def test_verify_checks_the_independent_speeds_against_the_type(derived):
    from appell.verify.report import verify_model
    report = verify_model(derived("kiwi3"), appell.load_robot("kiwi3"))
    check = next(c for c in report.checks if c.name.startswith("independent speeds"))
    assert check.ok and "(3,0)" in check.detail


def test_a_swedish_robot_strafes_under_the_torques_the_kinematics_say(derived):
    """Mecanum torques in the pattern of a pure sideways motion move it sideways only."""
    c = compile_model(derived("mecanum4"))
    run = simulate(c, np.zeros(c.n), np.zeros(3), [0.5, -0.5, -0.5, 0.5], 2.0)
    assert run.q[-1, 1] < -1.0
    np.testing.assert_allclose(run.q[:, [0, 2]], 0.0, atol=1e-9)



@pytest.mark.parametrize("value, reason", [("0", "within [0.001, pi/2]"),
                                           ("2", "within [0.001, pi/2]")])
def test_a_roller_angle_outside_its_range_is_refused_by_key(tmp_path, value, reason):
    from importlib.resources import files
    base = (files("appell.robots") / "data" / "mecanum4.toml").read_text()
    path = tmp_path / "robot.toml"
    path.write_text(base.replace('roller_angle = "gamma"', f"roller_angle = {value}", 1))
    with pytest.raises(appell.RobotFileError, match=r"wheel\[1\]\.roller_angle") as exc:
        appell.load_robot(path)
    assert reason in str(exc.value)
    path.write_text(base.replace('roller_angle = "gamma"\n', "", 1))
    with pytest.raises(appell.RobotFileError, match="roller_angle"):
        appell.load_robot(path)


def test_what_does_not_take_swedish_wheels_says_so(derived):
    from appell.emulator.world import World
    from appell.simulate.wheel_slip import full_model
    model = derived("mecanum4")
    with pytest.raises(AppellError, match="two friction forces per contact"):
        full_model(model, compile_model(model).parameters)
    with pytest.raises(AppellError, match="two friction forces per contact"):
        World("mecanum4", wheel_slip=True)
    assert World("mecanum4").drive.holonomic          # the emulator drives it (LATVEL)
    assert math.isclose(model.parameters["gamma"].value, math.pi / 4)


def test_an_over_actuated_base_gets_the_least_norm_torques(derived):
    """Four mecanum torques for three speeds: inverse_dynamics gives the tau of least norm
    that makes the motion (forward dynamics gives the accelerations back, and tau has no
    part in B's null space, which would change nothing)."""
    c = compile_model(derived("mecanum4"))
    rng = np.random.default_rng(4)
    for _ in range(10):
        q, u, udot = rng.uniform(-1, 1, c.n), rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
        tau = c.inverse_dynamics(q, u, udot)
        np.testing.assert_allclose(c.forward_dynamics(q, u, tau)[1], udot, atol=1e-9)
        B = c.input_map(q)[0]
        null = np.linalg.svd(B)[2][3:]
        np.testing.assert_allclose(null @ tau, 0.0, atol=1e-12)


def test_computed_torque_tracks_a_figure_eight_on_the_mecanum_base(tmp_path):
    """The path turns the base as it goes; the computed-torque loop through the least-norm
    allocation follows it to a fraction of a millimetre, and the energy counts each
    wheel's power tau_j (B^T u)_j."""
    import json
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-m", "appell.cli", "track", "mecanum4",
                          "--trajectory", "figure8", "--duration", "10", "--format", "json"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert out.returncode == 0, out.stderr
    metrics = json.loads(out.stdout)
    assert metrics["rms_position_error_m"] < 1e-3
    assert metrics["energy_J"] > 0 and metrics["slip_events"] == 0


def test_a_holonomic_path_has_its_own_heading(derived):
    """facing(): the mecanum base goes round a circle with its heading held (it strafes);
    inverse dynamics keeps the heading to 1e-12 and its torques give the accelerations
    back; a differential drive cannot, and says so."""
    from appell.inverse.dynamics import inverse_path
    from appell.paths import circle, facing
    c = compile_model(derived("mecanum4"))
    path = facing(circle(radius=0.5, speed=0.2, duration=6.0), start=0.3)
    run = inverse_path(c, path, dt=0.01)
    names = list(c.coordinate_names)
    np.testing.assert_allclose(run.q[:, names.index("beta")], 0.3, atol=1e-12)
    np.testing.assert_allclose(run.q[:, [names.index("x_A"), names.index("y_A")]],
                               path.position(run.t), atol=1e-12)
    for i in (50, 300, 550):
        np.testing.assert_allclose(c.forward_dynamics(run.q[i], run.u[i], run.tau[i])[1],
                                   run.udot[i], atol=1e-8)
    with pytest.raises(appell.AppellError, match="needs a holonomic base"):
        inverse_path(compile_model(derived("amigobot")), path, dt=0.01)


def test_tracking_a_turning_holonomic_path(derived):
    """The kiwi robot follows the figure-eight while its heading turns at its own rate:
    the world-frame pose loop brings the start offset down below a millimetre."""
    from appell.control.tracking import tracking_experiment
    exp = tracking_experiment("kiwi3", "figure8", "computed-torque", duration=12.0,
                              path_options={"facing": 0.2, "facing_rate": 0.25})
    assert exp.metrics["rms_position_error_m"] < 1e-3
    motion = exp.result.motion
    beta = motion.q[:, motion.q_names.index("beta")]
    late = exp.reference.t > 6.0
    np.testing.assert_allclose(beta[late], 0.2 + 0.25 * exp.reference.t[late], atol=2e-3)


def test_a_swedish_file_without_independent_speeds_is_told_which_to_choose(tmp_path):
    """mecanum4 without robot.independent_speeds: four wheel angles for three freedoms.
    The message names the key and a choice that works, and that choice derives."""
    import re

    from importlib.resources import files

    from test_cli import appell as run, assert_clean_error
    base = (files("appell.robots") / "data" / "mecanum4.toml").read_text()
    assert 'independent_speeds = ["x_A", "y_A", "beta"]\n' in base
    path = tmp_path / "robot.toml"
    path.write_text(base.replace('independent_speeds = ["x_A", "y_A", "beta"]\n', ""))
    result = run("derive", str(path), cwd=tmp_path)
    assert_clean_error(result, "3 degree(s) of freedom", "4 independent speed(s)",
                       'set robot.independent_speeds = ["x_A", "y_A", "beta"]', "Swedish")
    chosen = re.search(r"independent_speeds = (\[[^]]*\])", result.stderr).group(1)
    path.write_text(base.replace('independent_speeds = ["x_A", "y_A", "beta"]',
                                 f"independent_speeds = {chosen}"))
    assert run("derive", str(path), cwd=tmp_path).returncode == 0


def test_the_suggested_speeds_fit_a_differential_drive_too(tmp_path):
    """One speed for two freedoms: the suggestion is a choice of the pose that derives."""
    import re

    from importlib.resources import files

    from test_cli import appell as run
    base = (files("appell.robots") / "data" / "amigobot.toml").read_text()
    path = tmp_path / "robot.toml"
    default = 'independent_speeds = ["alpha1", "alpha2"]'
    assert default in base
    path.write_text(base.replace(default, 'independent_speeds = ["alpha1"]', 1))
    result = run("derive", str(path), cwd=tmp_path)
    assert result.returncode == 2 and "Swedish" not in result.stderr
    chosen = re.search(r"independent_speeds = (\[[^]]*\])", result.stderr).group(1)
    assert chosen == '["x_A", "beta"]'
    path.write_text(base.replace(default, f"independent_speeds = {chosen}", 1))
    assert run("derive", str(path), cwd=tmp_path).returncode == 0
