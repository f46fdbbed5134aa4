"""The energy balance the reports print: gravity has its own term, the rest is dissipated."""
import numpy as np
import pytest
from scipy.integrate import simpson

import appell
from appell.energy import energy_balance
from appell.numeric import compile_model
from appell.robots.spec import with_slope
from appell.simulate import simulate

from test_cli import appell as run_appell


@pytest.fixture(scope="module")
def on_slope():
    model = appell.derive(with_slope(appell.load_robot("amigobot"), 0.2))
    return model, compile_model(model)


def test_rolling_down_a_slope_gravity_pays_and_rolling_resistance_takes(on_slope):
    """No torque on a 0.2 rad slope: the potential energy gravity gives up is the kinetic
    energy gained plus the rolling resistance's losses, each from its own formula."""
    model, robot = on_slope
    run = simulate(robot, np.zeros(robot.n), np.zeros(robot.m), [0, 0], 2.0, dt=1e-3)
    e = energy_balance(model, robot, run)
    p = robot.parameters
    mass = p["m3"] + 2 * p["m1"]
    dx = run.q[-1, 0] - run.q[0, 0]            # it rolls straight down (beta stays 0)
    assert dx < -3.0 and np.allclose(run.q[:, 2], 0)
    assert e.potential == pytest.approx(mass * p["g"] * np.sin(0.2) * dx, rel=1e-12)
    assert e.potential == pytest.approx(-24.06, abs=0.01)
    # rolling resistance N f sign(w) at each wheel: its power N f |w|, never negative
    losses = simpson(p["N1"] * p["f1"] * np.abs(run.u[:, 0]) + p["N2"] * p["f2"] *
                     np.abs(run.u[:, 1]), x=run.t)
    assert e.dissipated == pytest.approx(losses, rel=1e-6) and e.dissipated > 2
    assert e.work == 0 and abs(e.residual) < 1e-6 * e.scale
    assert e.conservative == ("gravity_chassis", "gravity_wheel_1", "gravity_wheel_2")


def test_the_report_books_gravity_and_a_lossless_robot_dissipates_zero(tmp_path):
    out = run_appell("simulate", "amigobot", "--torques", "0,0", "--slope", "0.2",
                     "--duration", "2", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    line = next(s for s in out.stdout.splitlines() if s.startswith("energy:"))
    assert "potential energy change -24.06" in line and "dissipated 2.28" in line, line
    root = __import__("pathlib").Path(__file__).resolve().parents[2]
    out = run_appell("simulate", str(root / "examples" / "mini.toml"), "--torques",
                     "0.01,0.012", "--duration", "2", cwd=tmp_path)     # no rolling resistance
    assert out.returncode == 0, out.stderr
    line = next(s for s in out.stdout.splitlines() if s.startswith("energy:"))
    assert line.endswith("+ dissipated 0 J (rolling resistance)"), line
    assert "potential" not in line                  # level ground: V does not change
