"""A table of commands costs the same whatever it drives: torques, voltages or currents.

The table is looked up once per evaluation of the equations, through one
:class:`~appell.simulate.run.CommandTable`, with a binary search (np.interp per column
once copied every strided column at every call: a 2*10^6-row table cost O(N) per
evaluation, and the voltage path looked it up twice).
"""
from __future__ import annotations

import numpy as np
import pytest

import appell
from appell.actuators import motors_of
from appell.numeric import compile_model
from appell.simulate import simulate
from appell.simulate.run import CommandTable, torque_input
from appell.simulate.stick_slip import ModeMachine


def test_the_table_interpolates_as_np_interp_and_holds_its_ends():
    rng = np.random.default_rng(22)
    t = np.cumsum(rng.uniform(0.01, 1.0, 40))
    values = rng.normal(size=(40, 3))
    table = CommandTable(t, values)
    queries = np.concatenate([t, (t[1:] + t[:-1]) / 2, rng.uniform(t[0] - 1, t[-1] + 1, 200),
                              [t[0] - 5, t[-1] + 5]])
    for x in queries:
        expected = [np.interp(x, t, values[:, j]) for j in range(3)]
        np.testing.assert_allclose(table(x), expected, rtol=1e-13, atol=1e-13)
    assert table.lookups == len(queries)
    held = table(t[-1] + 1.0)
    held[:] = 0.0                                    # a result is the caller's own
    np.testing.assert_array_equal(table(t[-1] + 1.0), values[-1])


def test_a_csv_becomes_one_command_table(tmp_path):
    path = tmp_path / "commands.csv"
    path.write_text("t,M2,M1\n0,1,10\n1,3,20\n")
    table = torque_input(path, ("M1", "M2"))
    assert isinstance(table, CommandTable)
    np.testing.assert_allclose(table(0.5, None, None), [15.0, 2.0])


@pytest.fixture(scope="module")
def pioneer(derived):
    return compile_model(derived("pioneer3dx")), motors_of(appell.load_robot("pioneer3dx"))


@pytest.mark.parametrize("drive, level", [("torque", 0.3), ("voltage", 6.0), ("current", 1.5)])
def test_one_table_lookup_per_evaluation_whatever_the_drive(pioneer, tmp_path, monkeypatch,
                                                            drive, level):
    compiled, motors = pioneer
    t = np.linspace(0.0, 0.02, 21)
    path = tmp_path / f"{drive}.csv"
    path.write_text("t,M1,M2\n" + "".join(f"{ti!r},{level * (1 + ti)!r},{level * (1 - ti)!r}\n"
                                          for ti in t.tolist()))
    lookups, per_evaluation = [0], []
    real_lookup, real_rhs = CommandTable.__call__, ModeMachine.rhs

    def lookup(self, *args):
        lookups[0] += 1
        return real_lookup(self, *args)

    def rhs(self, t, x, modes):
        before = lookups[0]
        out = real_rhs(self, t, x, modes)
        per_evaluation.append(lookups[0] - before)
        return out
    monkeypatch.setattr(CommandTable, "__call__", lookup)
    monkeypatch.setattr(ModeMachine, "rhs", rhs)
    run = simulate(compiled, np.zeros(compiled.n), np.zeros(compiled.m), path, 0.02,
                   method="rk4", dt=1e-4, drive=drive, motors=motors)
    assert len(per_evaluation) >= 4 * 200                  # RK4: four per step
    # one lookup, or none where the same (t, x) was just looked up (a mode decision)
    assert max(per_evaluation) == 1 and sum(per_evaluation) >= 0.9 * len(per_evaluation)
    assert np.all(np.isfinite(run.q)) and np.ptp(run.u) > 0
