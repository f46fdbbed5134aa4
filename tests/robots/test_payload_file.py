"""[[payload]] in a robot file: a body on the chassis, in M, in the statics, in Kane."""
import copy
import tomllib
from importlib import resources

import pytest
import sympy as sp

import appell
from appell.errors import RobotFileError
from appell.robots import parse_robot
from appell.robots.build import normal_load_parameters

RAW = tomllib.loads((resources.files("appell.robots") / "data" / "amigobot.toml").read_text())


def _with(payload):
    raw = copy.deepcopy(RAW)
    raw["payload"] = [payload]
    return raw


def test_a_payload_is_a_body_the_statics_and_both_derivations_see():
    from appell.verify.report import verify_robot
    spec = parse_robot(_with({"name": "box", "mass": 0.8, "center_of_mass": [-0.04, 0.02, 0.1],
                              "inertia": [0.001, 0.002, 0.0025]}), "p.toml")
    loads = {p.name: p.value for p in normal_load_parameters(spec)}
    level = {p.name: p.value for p in normal_load_parameters(parse_robot(RAW, "a.toml"))}
    g = spec.parameters["g"].value
    assert sum(loads.values()) - sum(level.values()) == pytest.approx(0.8 * g, rel=1e-12)
    assert loads["N2"] > loads["N1"]                      # it sits left of the axis
    model = appell.derive(spec)
    bare = appell.derive(parse_robot(RAW, "a.toml"))
    v = model.system.values
    r, l1 = v[sp.Symbol("r", positive=True)], v[sp.Symbol("l1", positive=True)]
    # straight ahead at wheel speed w the kinetic energy is (sum of M's entries) w^2 / 2,
    # and the payload adds m (r w)^2 / 2 to it: the sum grows by m r^2
    total = lambda M: float(sum(M).xreplace(v))
    assert total(model.M) - total(bare.M) == pytest.approx(0.8 * r**2, rel=1e-12)
    assert model.M[0, 0] != model.M[1, 1] and l1 > 0       # off the axis: not symmetric
    assert verify_robot(spec).ok


@pytest.mark.parametrize("payload, key, message", [
    ({"name": "b", "mass": -1, "center_of_mass": [0, 0, 0]}, "payload[0].mass", "must not be"),
    ({"name": "b", "mass": 1, "center_of_mass": [0, 0]}, "payload[0].center_of_mass",
     "three expressions"),
    ({"name": "b", "mass": 1, "center_of_mass": [0, 0, -0.1]}, "payload[0].center_of_mass[2]",
     "must not be negative"),
    ({"name": "b", "mass": 1, "center_of_mass": [0, 0, 0], "inertia": [1, 0.1, 0.1]},
     "payload[0].inertia[0]", "triangle inequality"),
    ({"name": "b", "mass": 1, "center_of_mass": [0, 0, 0], "colour": "red"}, "payload[0].colour",
     "unknown key"),
    ({"name": "b", "mass": 10, "center_of_mass": [0.3, 0, 0]}, "chassis.center_of_mass",
     "outside the support polygon"),
])
def test_bad_payloads_name_the_key(payload, key, message):
    with pytest.raises(RobotFileError, match=message) as err:
        parse_robot(_with(payload), "p.toml")
    assert key in str(err.value)
