"""Robot files: every mistake is a RobotFileError naming the file, the dotted key and the reason.

Each test starts from the text of the built-in ``amigobot.toml`` and makes one
small mutation, so the rest of the file stays valid and the error must point at
exactly the mutated key.
"""
from __future__ import annotations

import math
import re
from importlib import resources
from pathlib import Path

import pytest
import sympy as sp

import appell
from appell.robots.build import normal_load_parameters

DATA = resources.files("appell.robots") / "data"
AMIGOBOT = (DATA / "amigobot.toml").read_text(encoding="utf-8")
CASTOR = (DATA / "amigobot_castor.toml").read_text(encoding="utf-8")


# ----------------------------------------------------------------------------
# Helpers

def replace(text: str, old: str, new: str, nth: int = 1) -> str:
    """Replace the nth occurrence of ``old`` (which must occur) by ``new``."""
    starts = [m.start() for m in re.finditer(re.escape(old), text)]
    assert len(starts) >= nth, f"{old!r} occurs {len(starts)} time(s) in the base file"
    i = starts[nth - 1]
    return text[:i] + new + text[i + len(old):]


def section(text: str, header: str) -> str:
    """The text of one table (``[chassis]``) or array-of-tables entry, up to the next header."""
    start = text.index(header)
    nxt = re.search(r"^\[", text[start + len(header):], flags=re.M)
    end = start + len(header) + nxt.start() if nxt else len(text)
    return text[start:end]


def without(text: str, header: str) -> str:
    """``text`` without the first table called ``header``."""
    return text.replace(section(text, header), "", 1)


def with_parameter(text: str, name: str, value: float = 2.0, unit: str = "m") -> str:
    """``text`` with one more parameter, first in [parameters]."""
    line = (f'{name} = {{ value = {value}, unit = "{unit}", description = "test parameter", '
            'source = "test" }\n')
    return replace(text, "[parameters]\n", "[parameters]\n" + line)


def write(tmp_path, text: str, name: str = "robot.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def mutate(tmp_path, old: str, new: str, nth: int = 1, base: str = AMIGOBOT):
    return write(tmp_path, replace(base, old, new, nth))


def expect_error(path, key: str, *reasons: str) -> appell.RobotFileError:
    """load_robot(path) fails naming the file, exactly ``key``, and every reason fragment."""
    with pytest.raises(appell.RobotFileError) as info:
        appell.load_robot(path)
    err = info.value
    message = str(err)
    assert isinstance(err, appell.AppellError)
    assert err.file == str(path) and message.startswith(f"{path}: "), message
    assert err.key == key, message
    if key:
        assert f"{path}: {key}: " in message, message
    for reason in reasons:
        assert reason.lower() in message.lower(), f"{reason!r} not in {message!r}"
    assert "\n" not in message
    return err


def test_the_base_file_is_valid(tmp_path):
    spec = appell.load_robot(write(tmp_path, AMIGOBOT))
    assert spec.name == "amigobot"
    assert spec.coordinate_names == ("x_A", "y_A", "beta", "alpha1", "alpha2")


# ----------------------------------------------------------------------------
# Not TOML, not a file

@pytest.mark.parametrize("old, new", [
    ("[chassis]", "[chassis"),                                   # unclosed header
    ('mass = "m3"', 'mass = "m3'),                               # unclosed string
    ('mass = "m3"', 'mass = "m3"\nmass = "m3"'),                 # key defined twice
    ("r   = { value = 0.05,", "r   = { value = 0.05,,"),         # stray comma
])
def test_invalid_toml(tmp_path, old, new):
    path = mutate(tmp_path, old, new)
    err = expect_error(path, "", "not valid TOML")
    assert re.search(r"line \d+", str(err))


def test_missing_file(tmp_path):
    expect_error(tmp_path / "nowhere.toml", "", "no such file")


def test_directory_is_not_a_robot_file(tmp_path):
    expect_error(tmp_path, "", "no such file")


def test_unknown_builtin_name():
    with pytest.raises(appell.RobotFileError, match="no built-in robot.*amigobot"):
        appell.load_robot("no_such_robot")


def test_file_not_utf8(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_bytes(AMIGOBOT.encode("utf-8").replace(b"AmigoBot", b"Amigo\xffBot"))
    expect_error(path, "", "cannot read")


# ----------------------------------------------------------------------------
# Missing required keys

@pytest.mark.parametrize("key, text", [
    ("robot", without(AMIGOBOT, "[robot]")),
    ("parameters", without(AMIGOBOT, "[parameters]")),
    ("chassis", without(AMIGOBOT, "[chassis]")),
    ("wheel", without(without(AMIGOBOT, "[[wheel]]"), "[[wheel]]")),
    ("robot.name", replace(AMIGOBOT, 'name = "amigobot"\n', "")),
    ("chassis.mass", replace(AMIGOBOT, 'mass = "m3"\n', "")),
    ("chassis.yaw_inertia", replace(AMIGOBOT, 'yaw_inertia = "Iz3"\n', "")),
    ("chassis.center_of_mass", replace(AMIGOBOT, 'center_of_mass = ["-l2", 0]\n', "")),
    ("wheel[0].radius", replace(AMIGOBOT, 'radius = "r"\n', "")),
    ("wheel[1].radius", replace(AMIGOBOT, 'radius = "r"\n', "", nth=2)),
    ("wheel[1].angle", replace(AMIGOBOT, 'angle = "alpha2"\n', "")),
    ("wheel[0].position", replace(AMIGOBOT, 'position = [0, "-l1"]\n', "")),
    ("wheel[0].normal_load", replace(AMIGOBOT, 'normal_load = "N1"\n', "")),
    ("wheel[0].spin_inertia", replace(AMIGOBOT, 'spin_inertia = "Iz1"\n', "")),
    ("wheel[0].name", replace(AMIGOBOT, 'name = "1"\n', "")),
    ("passive_castor[0].position", replace(AMIGOBOT, 'position = ["xc", 0]\n', "")),
    ("parameters.m1.source",
     replace(AMIGOBOT, ', source = "estimate: moulded wheel with rubber tyre, 100 mm diameter"',
             "")),
    ("parameters.r.unit", replace(AMIGOBOT, 'value = 0.05, unit = "m", ', "value = 0.05, ")),
    ("parameters.l1.value", replace(AMIGOBOT, "value = 0.0909090909, ", "")),
    ("parameters.m3.description",
     replace(AMIGOBOT, 'description = "chassis mass (everything but the two drive wheels)", ', "")),
])
def test_missing_required_key(tmp_path, key, text):
    assert text != AMIGOBOT
    expect_error(write(tmp_path, text), key, "missing required key")


def test_empty_source_is_refused(tmp_path):
    path = mutate(tmp_path, 'source = "estimate: as f1"', 'source = "  "')
    expect_error(path, "parameters.f2.source", "where the value comes from")


# ----------------------------------------------------------------------------
# Wrong types

@pytest.mark.parametrize("old, new, key, reason", [
    # a string where a number is needed
    ("m1  = { value = 0.1,", 'm1  = { value = "0.1",', "parameters.m1.value",
     "must be a number, got a string"),
    # booleans are not numbers
    ("r   = { value = 0.05,", "r   = { value = true,", "parameters.r.value",
     "must be a number, got a boolean"),
    ('radius = "r"', "radius = true", "wheel[0].radius",
     "must be a number or an expression string, got a boolean"),
    # a table or a list where a number or expression is needed
    ('mass = "m1"', "mass = { value = 0.1 }", "wheel[0].mass", "got a table"),
    ('yaw_inertia = "Iz3"', "yaw_inertia = [1, 2]", "chassis.yaw_inertia", "got a list"),
    # a number where a table is needed
    ("m1  = { value = 0.1, unit = \"kg\", description = \"mass of each drive wheel with its hub\", "
     "source = \"estimate: moulded wheel with rubber tyre, 100 mm diameter\" }",
     "m1  = 0.1", "parameters.m1", "must be a table, got a number"),
    # strings and booleans
    ('name = "amigobot"', "name = 7", "robot.name", "must be a string, got an integer"),
    ("driven = true", 'driven = "yes"', "wheel[0].driven", "must be true or false, got a string"),
    ('torque = "M2"', "torque = 2", "wheel[1].torque", "must be a string"),
    ('unit = "kg m^2", description = "chassis yaw', 'unit = 1, description = "chassis yaw',
     "parameters.Iz3.unit", "must be a string"),
    # vectors
    ('position = [0, "-l1"]', "position = 0", "wheel[0].position", "list of two"),
    ('position = [0, "l1"]', 'position = [0, "l1", 0]', "wheel[1].position", "list of two"),
    ('center_of_mass = ["-l2", 0]', 'center_of_mass = ["-l2", false]',
     "chassis.center_of_mass[1]", "got a boolean"),
    # choices and lists
    ('type = "fixed"', 'type = "omni"', "wheel[0].type", "'fixed', 'castor', 'steered' or 'swedish'"),
    ('pose = ["x_A", "y_A", "beta"]', 'pose = ["x_A", "y_A"]', "robot.pose", "three names"),
    ('pose = ["x_A", "y_A", "beta"]', 'pose = "x_A"', "robot.pose", "three names"),
    ('independent_speeds = ["alpha1", "alpha2"]', 'independent_speeds = "alpha1"',
     "robot.independent_speeds", "non-empty list"),
    ('independent_speeds = ["alpha1", "alpha2"]', "independent_speeds = []",
     "robot.independent_speeds", "non-empty list"),
    # not finite
    ("m1  = { value = 0.1,", "m1  = { value = inf,", "parameters.m1.value", "finite"),
    ("m1  = { value = 0.1,", "m1  = { value = nan,", "parameters.m1.value", "finite"),
])
def test_wrong_type(tmp_path, old, new, key, reason):
    expect_error(mutate(tmp_path, old, new), key, reason)


def test_top_level_table_given_as_number(tmp_path):
    text = "chassis = 3.4\n" + without(AMIGOBOT, "[chassis]")
    expect_error(write(tmp_path, text), "chassis", "must be a table, got a number")


def test_wheel_not_an_array_of_tables(tmp_path):
    text = "wheel = []\n" + without(without(AMIGOBOT, "[[wheel]]"), "[[wheel]]")
    expect_error(write(tmp_path, text), "wheel", "non-empty array of tables")
    text = "wheel = [1, 2]\n" + without(without(AMIGOBOT, "[[wheel]]"), "[[wheel]]")
    expect_error(write(tmp_path, text), "wheel[0]", "must be a table, got an integer")


def test_passive_castor_not_an_array(tmp_path):
    text = 'passive_castor = "rear"\n' + without(AMIGOBOT, "[[passive_castor]]")
    expect_error(write(tmp_path, text), "passive_castor", "array of tables")


# ----------------------------------------------------------------------------
# Unknown keys (typos must not be ignored)

@pytest.mark.parametrize("text, key", [
    ('colour = "red"\n' + AMIGOBOT, "colour"),
    (replace(AMIGOBOT, 'name = "amigobot"', 'name = "amigobot"\nversion = 2'), "robot.version"),
    (replace(AMIGOBOT, 'mass = "m3"', 'mass = "m3"\nmas = "m3"'), "chassis.mas"),
    (replace(AMIGOBOT, 'name = "2"', 'name = "2"\nradious = "r"'), "wheel[1].radious"),
    (replace(AMIGOBOT, 'name = "1"', 'name = "1"\ntrail = "l2"'), "wheel[0].trail"),
    (replace(AMIGOBOT, 'name = "rear"', 'name = "rear"\nradius = "r"'), "passive_castor[0].radius"),
    (replace(AMIGOBOT, 'm1  = { value = 0.1, unit = "kg",', 'm1  = { value = 0.1, unit = "kg", '
             'tolerance = 0.01,'), "parameters.m1.tolerance"),
])
def test_unknown_key(tmp_path, text, key):
    expect_error(write(tmp_path, text), key, "unknown key", "allowed:")


# ----------------------------------------------------------------------------
# Expressions

@pytest.mark.parametrize("old, new, key, reason", [
    ('mass = "m3"', 'mass = "l1 +* 2"', "chassis.mass", "cannot parse expression 'l1 +* 2'"),
    ('radius = "r"', 'radius = "2 r"', "wheel[0].radius", "cannot parse expression"),
    ('radius = "r"', 'radius = "(r"', "wheel[0].radius", "cannot parse expression"),
    ('radius = "r"', 'radius = ""', "wheel[0].radius", "cannot parse expression"),
    ('mass = "m3"', 'mass = "m3^2"', "chassis.mass", "write powers with **"),
    ('position = [0, "-l1"]', 'position = [0, "-l9"]', "wheel[0].position[1]",
     "unknown symbol(s) l9"),
    ('mass = "m1"', 'mass = "foo(l1)"', "wheel[0].mass", "unknown function(s) foo"),
    ('mass = "m3"', 'mass = "m3 + beta"', "chassis.mass", "unknown symbol(s) beta"),  # a coordinate
    ('mass = "m3"', 'mass = "m3 == 2"', "chassis.mass", "not a scalar expression"),
    ('mass = "m3"', 'mass = "sin"', "chassis.mass", "not a scalar expression"),
    ('mass = "m3"', 'mass = "m3.__class__"', "chassis.mass", "attribute access (.) is not allowed"),
    ('mass = "m3"', 'mass = "sqrt(-m3)"', "chassis.mass", "finite real number"),
    ('mass = "m3"', 'mass = "m3/(l1 - l1)"', "chassis.mass", "finite real number"),
])
def test_bad_expression(tmp_path, old, new, key, reason):
    expect_error(mutate(tmp_path, old, new), key, reason)


def test_expressions_keep_the_symbols(tmp_path):
    text = replace(AMIGOBOT, 'position = [0, "l1"]', 'position = [0, "2*l1 - sqrt(l1**2)"]')
    spec = appell.load_robot(write(tmp_path, text))
    l1 = spec.parameters["l1"].symbol
    assert spec.wheels[1].position == (0, l1)
    assert spec.chassis.center_of_mass[0] == -spec.parameters["l2"].symbol


PLAIN_NAMES = ["S", "E", "I", "N", "gamma", "Q", "O", "C",
               "Float", "Integer", "Symbol", "Function"]   # no longer reserved: no parser names


@pytest.mark.parametrize("name", PLAIN_NAMES)
def test_sympy_names_are_plain_parameter_symbols(tmp_path, name):
    text = replace(with_parameter(AMIGOBOT, name), 'mass = "m3"', f'mass = "m3*{name}/2"')
    spec = appell.load_robot(write(tmp_path, text))
    sym = spec.parameters[name].symbol
    assert type(sym) is sp.Symbol and sym.name == name and sym.is_positive
    assert spec.chassis.mass == spec.parameters["m3"].symbol * sym / 2
    assert sym not in (sp.S.One, sp.E, sp.I, sp.EulerGamma)


def test_S_and_E_as_parameters_derive_as_symbols(tmp_path, amigobot):
    """S and E (SymPy's singleton registry and Euler's number) are plain symbols in the model."""
    text = replace(AMIGOBOT, "[parameters]\n", "[parameters]\n"
                   'S = { value = 3.4, unit = "kg", description = "chassis mass", source = "t" }\n'
                   'E = { value = 0.05291, unit = "kg m^2", description = "yaw inertia", '
                   'source = "t" }\n')
    text = replace(text, 'mass = "m3"', 'mass = "S"')
    text = replace(text, 'yaw_inertia = "Iz3"', 'yaw_inertia = "E"')
    model = appell.derive(appell.load_robot(write(tmp_path, text)))
    names = {s.name: s for s in model.M.free_symbols}
    assert {"S", "E"} <= names.keys() and "m3" not in names and "Iz3" not in names
    assert all(type(names[n]) is sp.Symbol for n in ("S", "E"))
    assert not model.M.has(sp.E)
    assert model.symbols["S"] is names["S"]
    # Same robot as AmigoBot: the same mass matrix once the values are put in.
    a = amigobot.M.subs(amigobot.system.values)
    b = model.M.subs(model.system.values)
    assert all(math.isclose(float(x), float(y), rel_tol=1e-12) for x, y in zip(a, b))


def test_beta_as_a_parameter_when_the_heading_is_renamed(tmp_path):
    text = replace(AMIGOBOT, 'pose = ["x_A", "y_A", "beta"]', 'pose = ["x_A", "y_A", "theta"]')
    text = replace(text, "[parameters]\n", "[parameters]\n"
                   'beta = { value = 0.5, unit = "1", description = "ratio", source = "t" }\n')
    text = replace(text, 'center_of_mass = ["-l2", 0]', 'center_of_mass = ["-l2*beta*2", 0]')
    spec = appell.load_robot(write(tmp_path, text))
    beta = spec.parameters["beta"].symbol
    assert type(beta) is sp.Symbol and spec.chassis.center_of_mass[0].has(beta)
    assert spec.coordinate_names[2] == "theta"


@pytest.mark.parametrize("name, reason", [
    ("lambda", "not a valid name"),          # a Python keyword
    ("2r", "not a valid name"),
    ("_r", "not a valid name"),              # names start with a letter
    ("a" * 33, "not a valid name"),          # at most 32 characters
    ("pi", "reserved"),                      # the constant and the functions of expressions
    ("sqrt", "reserved"),
    ("Rational", "reserved"),
    ("atan2", "reserved"),
])
def test_parameter_names_that_cannot_be_symbols(tmp_path, name, reason):
    path = write(tmp_path, with_parameter(AMIGOBOT, name))
    expect_error(path, f"parameters.{name}", reason)


# ----------------------------------------------------------------------------
# Non-physical values

@pytest.mark.parametrize("old, new, key, reason", [
    ('mass = "m3"', "mass = 0", "chassis.mass", "mass must be positive"),
    ('mass = "m3"', 'mass = "-m3"', "chassis.mass", "mass must be positive"),
    ('mass = "m1"', "mass = 0", "wheel[0].mass", "mass must be positive"),
    ('mass = "m1"', 'mass = "-m1"', "wheel[1].mass", "mass must be positive"),
    ('radius = "r"', "radius = 0", "wheel[0].radius", "radius must be positive"),
    ('radius = "r"', 'radius = "-r"', "wheel[1].radius", "radius must be positive"),
    ('yaw_inertia = "Iz3"', "yaw_inertia = 0", "chassis.yaw_inertia", "must be positive"),
    ('spin_inertia = "Iz1"', 'spin_inertia = "-Iz1"', "wheel[0].spin_inertia",
     "must be positive"),
    ('diametral_inertia = "Ix1"', "diametral_inertia = 0", "wheel[1].diametral_inertia",
     "must be positive"),
    ('rolling_resistance = "f1"', 'rolling_resistance = "-f1"', "wheel[0].rolling_resistance",
     "must not be negative"),
    ('center_of_mass_height = "h3"', 'center_of_mass_height = -0.1',
     "chassis.center_of_mass_height", "must not be negative"),
    ('friction_coefficient = "mu"', 'friction_coefficient = "-mu"',
     "wheel[0].friction_coefficient", "must be positive"),
    # triangle inequality of a body of revolution: I_spin <= 2 I_diametral
    ('spin_inertia = "Iz1"', 'spin_inertia = "3*Ix1"', "wheel[0].spin_inertia",
     "triangle inequality"),
])
def test_non_physical_value(tmp_path, old, new, key, reason):
    nth = 2 if key.startswith("wheel[1]") else 1
    expect_error(mutate(tmp_path, old, new, nth), key, reason)


def test_a_parameter_value_is_checked_where_it_is_used(tmp_path):
    path = mutate(tmp_path, "m3  = { value = 3.4,", "m3  = { value = -3.4,")
    expect_error(path, "chassis.mass", "mass must be positive", "m3", "-3.4")
    path = mutate(tmp_path, "Iz1 = { value = 1.25e-4,", "Iz1 = { value = 2e-4,")
    expect_error(path, "wheel[0].spin_inertia", "triangle inequality", "2 x diametral")


def test_gravity_must_be_positive(tmp_path):
    path = write(tmp_path, with_parameter(AMIGOBOT, "g", -9.81, "m/s^2"))
    expect_error(path, "parameters.g.value", "gravitational acceleration must be positive")


def test_centre_of_mass_outside_the_support_polygon(tmp_path):
    # castor moved in front of the axle: the centre of mass, behind the axle, is outside
    path = mutate(tmp_path, "xc  = { value = -0.13,", "xc  = { value = 0.13,")
    expect_error(path, "chassis.center_of_mass", "outside the support polygon")
    path = mutate(tmp_path, 'center_of_mass = ["-l2", 0]', 'center_of_mass = ["-1", 0]')
    expect_error(path, "chassis.center_of_mass", "outside the support polygon", "-0.94")


def test_supports_on_one_line(tmp_path):
    path = mutate(tmp_path, 'position = ["xc", 0]', "position = [0, 0]")
    expect_error(path, "wheel", "cannot stand", "one line", "3 support(s)")


def test_fewer_than_three_supports(tmp_path):
    path = write(tmp_path, without(AMIGOBOT, "[[passive_castor]]"))
    expect_error(path, "wheel", "cannot stand", "three supports", "2 support(s)")


def test_normal_loads_follow_from_statics():
    spec = appell.load_robot("amigobot")
    loads = {p.name: p.value for p in normal_load_parameters(spec)}
    weight = (3.4 + 2 * 0.1) * 9.80665
    assert math.isclose(sum(loads.values()), weight, rel_tol=1e-9)
    assert math.isclose(loads["N1"], loads["N2"], rel_tol=1e-12)
    assert all(n > 0 for n in loads.values())


# ----------------------------------------------------------------------------
# Castor wheels (from amigobot_castor.toml)

@pytest.mark.parametrize("old, new, key, reason", [
    ('trail = "d"', "trail = 0", "wheel[2].trail", "trail must be positive"),
    ('trail = "d"\n', "", "wheel[2].trail", "missing required key"),
    ('swivel = "psi"\n', "", "wheel[2].swivel", "missing required key"),
    ('pivot = ["-l3", 0]', 'position = ["-l3", 0]', "wheel[2].pivot", "missing required key"),
    ('fork_mass = "mf"', 'fork_mass = "-mf"', "wheel[2].fork_mass", "must not be negative"),
    ('fork_yaw_inertia = "Izf"', 'fork_yaw_inertia = "-Izf"', "wheel[2].fork_yaw_inertia",
     "must not be negative"),
    ('swivel = "psi"', 'swivel = "d"', "wheel[2].swivel", "already used by parameters.d"),
    ('swivel = "psi"', 'swivel = "psi_dot"', "wheel[2].swivel", "_dot"),
])
def test_castor_wheel(tmp_path, old, new, key, reason):
    expect_error(mutate(tmp_path, old, new, base=CASTOR), key, reason)


# ----------------------------------------------------------------------------
# Names: every coordinate, torque, load and friction force is a new symbol

@pytest.mark.parametrize("old, new, nth, key, reason", [
    # a coordinate named like a parameter
    ('pose = ["x_A", "y_A", "beta"]', 'pose = ["x_A", "y_A", "r"]', 1, "robot.pose[2]",
     "'r' is already used by parameters.r"),
    ('angle = "alpha1"', 'angle = "l1"', 1, "wheel[0].angle", "already used by parameters.l1"),
    ('pose = ["x_A", "y_A", "beta"]', 'pose = ["x_A", "x_A", "beta"]', 1, "robot.pose[1]",
     "already used by robot.pose[0]"),
    ('angle = "alpha2"', 'angle = "alpha1"', 1, "wheel[1].angle", "already used by wheel[0].angle"),
    # two wheels, one name
    ('name = "2"', 'name = "1"', 1, "wheel[1].name", "wheel name '1' is already used"),
    # names ending in _dot / _ddot are the speeds and accelerations
    ('angle = "alpha1"', 'angle = "alpha1_dot"', 1, "wheel[0].angle", "must not end in '_dot'"),
    ('pose = ["x_A", "y_A", "beta"]', 'pose = ["x_A", "y_A", "beta_ddot"]', 1, "robot.pose[2]",
     "'_ddot'"),
    # torques and loads
    ('torque = "M2"', 'torque = "M1"', 1, "wheel[1].torque", "already used by wheel[0].torque"),
    ('torque = "M1"', 'torque = "N2"', 1, "wheel[1].normal_load",
     "already used by wheel[0].torque"),
    ('normal_load = "N3"', 'normal_load = "N1"', 1, "passive_castor[0].normal_load",
     "already used by wheel[0].normal_load"),
    # friction forces T<name>, T0<name> of each wheel
    ('torque = "M1"', 'torque = "T1"', 1, "wheel[0].torque", "friction force"),
    ('torque = "M2"', 'torque = "T01"', 1, "wheel[1].torque", "lateral friction force of wheel[0]"),
    ('name = "2"', 'name = "01"', 1, "wheel[1].name", "friction force 'T01'"),
    # gravity is g unless g is a parameter
    ('pose = ["x_A", "y_A", "beta"]', 'pose = ["x_A", "y_A", "g"]', 1, "robot.pose[2]",
     "gravitational acceleration"),
    # names must be identifiers
    ('angle = "alpha1"', 'angle = "2alpha"', 1, "wheel[0].angle", "not a valid name"),
    ('torque = "M1"', 'torque = "for"', 1, "wheel[0].torque", "not a valid name"),
    ('name = "1"', 'name = "right wheel"', 1, "wheel[0].name", "not a valid name"),
    ('name = "rear"', 'name = ""', 1, "passive_castor[0].name", "not a valid name"),
])
def test_name_clash(tmp_path, old, new, nth, key, reason):
    expect_error(mutate(tmp_path, old, new, nth), key, reason)


@pytest.mark.parametrize("name, reason", [
    ("f2_dot", "must not end in '_dot'"),
    ("l1_ddot", "'_ddot'"),
    ("T2", "rolling friction force of wheel[1]"),
    ("T01", "lateral friction force of wheel[0]"),
])
def test_parameter_name_clash(tmp_path, name, reason):
    expect_error(write(tmp_path, with_parameter(AMIGOBOT, name)), f"parameters.{name}", reason)


def test_gravity_may_be_given_as_a_parameter(tmp_path):
    line = 'g = { value = 9.81, unit = "m/s^2", description = "g", source = "local" }\n'
    spec = appell.load_robot(mutate(tmp_path, "[parameters]\n", "[parameters]\n" + line))
    assert spec.gravity is spec.parameters["g"].symbol and spec.parameters["g"].value == 9.81


# ----------------------------------------------------------------------------
# Drive torques

def test_driven_wheel_without_torque(tmp_path):
    path = mutate(tmp_path, 'torque = "M1"\n', "")
    expect_error(path, "wheel[0].torque", "driven wheel needs")


def test_torque_on_a_wheel_that_is_not_driven(tmp_path):
    path = mutate(tmp_path, "driven = true", "driven = false", nth=2)
    expect_error(path, "wheel[1].torque", "only a driven wheel")


# ----------------------------------------------------------------------------
# Independent speeds

@pytest.mark.parametrize("speeds, key, reason", [
    ('["alpha1", "l1"]', "robot.independent_speeds[1]", "'l1' is not a coordinate"),
    ('["alpha1", "alpha3"]', "robot.independent_speeds[1]", "coordinates: x_A, y_A, beta"),
    ('["alpha1", "alpha1"]', "robot.independent_speeds", "twice"),
    ('["alpha1", 2]', "robot.independent_speeds[1]", "must be a string"),
])
def test_independent_speeds_in_the_file(tmp_path, speeds, key, reason):
    path = mutate(tmp_path, '["alpha1", "alpha2"]', speeds)
    expect_error(path, key, reason)


def test_independent_speeds_default_to_the_driven_wheels(tmp_path):
    text = replace(AMIGOBOT, 'independent_speeds = ["alpha1", "alpha2"]\n', "")
    assert appell.load_robot(write(tmp_path, text)).independent_speeds == ("alpha1", "alpha2")


def test_no_driven_wheel_and_no_independent_speeds(tmp_path):
    text = replace(AMIGOBOT, 'independent_speeds = ["alpha1", "alpha2"]\n', "")
    for n in (1, 2):
        text = replace(text, "driven = true\n", "")
        text = replace(text, f'torque = "M{n}"\n', "")
    expect_error(write(tmp_path, text), "robot.independent_speeds", "non-empty list")


def _derive_error(tmp_path, speeds: str) -> str:
    path = mutate(tmp_path, '["alpha1", "alpha2"]', speeds)
    spec = appell.load_robot(path)          # the file itself is fine ...
    with pytest.raises(appell.ModelError) as info:
        appell.derive(spec)                 # ... the mechanics are not
    assert isinstance(info.value, appell.AppellError)
    return str(info.value)


def test_too_few_independent_speeds(tmp_path):
    message = _derive_error(tmp_path, '["alpha1"]')
    assert message.startswith("amigobot: ")
    assert "2 degree(s) of freedom" in message
    assert "1 independent speed(s)" in message and "alpha1" in message


def test_too_many_independent_speeds(tmp_path):
    message = _derive_error(tmp_path, '["alpha1", "alpha2", "beta"]')
    assert "2 degree(s) of freedom" in message and "3 independent speed(s)" in message


def test_speeds_tied_by_a_constraint_cannot_be_independent(tmp_path):
    # x_A-dot and y_A-dot are tied by the lateral (no side-slip) constraint of the axle
    message = _derive_error(tmp_path, '["x_A", "y_A"]')
    assert "x_A, y_A" in message and "cannot be chosen independent" in message


def test_another_valid_choice_of_independent_speeds(tmp_path):
    path = mutate(tmp_path, '["alpha1", "alpha2"]', '["x_A", "beta"]')
    model = appell.derive(appell.load_robot(path))
    assert [s.name for s in model.u] == ["x_A_dot", "beta_dot"]
    assert model.M.shape == (2, 2)


# ----------------------------------------------------------------------------
# The built-in library

def test_builtin_robots_are_listed():
    assert {"amigobot", "pioneer3dx", "amigobot_castor"} <= set(appell.builtin_robots())


@pytest.mark.parametrize("name", appell.builtin_robots())
def test_builtin_robot_loads_with_documented_parameters(name):
    spec = appell.load_robot(name)
    assert spec.name == name and spec.file == f"{name}.toml"
    assert spec.description
    assert spec.parameters
    for pname, p in spec.parameters.items():
        assert p.name == pname and isinstance(p.symbol, sp.Symbol) and p.symbol.name == pname
        assert isinstance(p.value, float) and math.isfinite(p.value), pname
        assert isinstance(p.unit, str) and p.unit.strip(), pname
        assert isinstance(p.description, str) and p.description.strip(), pname
        assert isinstance(p.source, str) and p.source.strip(), pname
    for p in normal_load_parameters(spec):
        assert p.value > 0 and p.unit == "N" and p.source.strip()
    assert set(spec.independent_speeds) <= set(spec.coordinate_names)


# ----------------------------------------------------------------------------
# The documentation's example

DOC = Path(__file__).resolve().parents[2] / "docs" / "robot-file.md"


@pytest.mark.skipif(not DOC.exists(), reason="docs/robot-file.md is not next to the tests")
def test_the_documented_minimal_example(tmp_path):
    example = re.search(r"```toml\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    model = appell.derive(appell.load_robot(write(tmp_path, example.group(1))))
    assert [s.name for s in model.q] == ["x_A", "y_A", "beta", "phiR", "phiL"]
    assert [s.name for s in model.u] == ["phiR_dot", "phiL_dot"]
    assert [s.name for s in model.inputs] == ["tauR", "tauL"]
    assert [s.name for s in model.friction] == ["TR", "T0R", "TL", "T0L"]
    assert {"NR", "NL", "NC", "g"} <= model.parameters.keys()


def test_wheels_whose_axles_share_no_point_leave_no_motion(tmp_path):
    """Three fixed wheels with non-concurrent axles: no instantaneous centre, rank J = n."""
    text = replace(AMIGOBOT, 'position = [0, "l1"]\n', 'position = [0, "l1"]\norientation = "pi/2"\n')
    text = replace(text, 'independent_speeds = ["alpha1", "alpha2"]\n',
                   'independent_speeds = ["alpha1"]\n')
    text += '''
[[wheel]]
name = "3"
type = "fixed"
position = [0.1, 0]
orientation = "pi/4"
radius = "r"
mass = "m1"
spin_inertia = "Iz1"
diametral_inertia = "Ix1"
angle = "alpha3"
normal_load = "N4"
'''
    with pytest.raises(appell.ModelError, match="leave no motion"):
        appell.derive(appell.load_robot(write(tmp_path, text)))


def test_limits_are_read_and_checked(tmp_path):
    from appell import RobotFileError, load_robot
    assert load_robot("amigobot").limits["max_speed"] == 0.75
    for bad, key, reason in [('max_speed = -1', "limits.max_speed", "must be positive"),
                             ('top_speed = 1', "limits.top_speed", "unknown limit"),
                             ('max_speed = "2*r"\nmax_wheel_torque = "x9"',
                              "limits.max_wheel_torque", "x9")]:
        text = AMIGOBOT.split("[limits]")[0] + "[limits]\n" + bad + "\n"
        path = tmp_path / "robot.toml"
        path.write_text(text, encoding="utf-8")
        with pytest.raises(RobotFileError) as info:
            load_robot(path)
        assert key in str(info.value) and reason in str(info.value) and "robot.toml" in str(info.value)
