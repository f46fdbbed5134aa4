"""The robot file's [emulator] table: what an emulated robot tells ARIA clients."""
from __future__ import annotations

import math

import pytest

import appell
from appell.robots.aria import MOTION, emulator_of

from test_robot_files import AMIGOBOT, expect_error, replace, section, without, write


def test_the_builtin_robots_say_what_they_are():
    amigo, pioneer = (emulator_of(appell.load_robot(n)) for n in ("amigobot", "pioneer3dx"))
    assert (amigo.type, amigo.subtype, pioneer.subtype) == ("Pioneer", "amigo-sh", "p3dx-sh")
    assert (amigo.max_speed, amigo.acceleration, amigo.deceleration) == (0.75, 0.3, 0.75)
    assert amigo.max_turn_rate == pytest.approx(math.radians(300))
    assert pioneer.max_speed == 1.0 and pioneer.top_speed == 1.2     # its [limits]
    # a laser makes the serial SIM, ARIA's sign of a simulator with a simulated laser
    assert (amigo.laser, amigo.serial) == (None, "appell")
    assert pioneer.laser.x == 0.021 and pioneer.serial == "SIM"


def test_without_the_table_a_robot_announces_its_own_name(tmp_path):
    text = without(AMIGOBOT, "[emulator]")
    spec = appell.load_robot(write(tmp_path, text))
    e = emulator_of(spec)
    assert (e.type, e.subtype, e.serial) == ("Pioneer", "amigobot", "appell")
    assert e.top_speed == spec.limits["max_speed"] and e.max_speed <= e.top_speed
    assert set(MOTION) <= set(vars(e))


@pytest.mark.parametrize("old, new, key, reason", [
    ('subtype = "amigo-sh"', 'subtype = "../../etc/passwd"', "emulator.subtype", "not allowed"),
    ('subtype = "amigo-sh"', 'subtype = "amigo sh"', "emulator.subtype", "not allowed"),
    ('subtype = "amigo-sh"', 'subtype = 3', "emulator.subtype", "must be a string"),
    ('type = "Pioneer"', 'type = ""', "emulator.type", "not allowed"),
    ("deceleration = 0.75", "deceleration = -1", "emulator.deceleration", "must be positive"),
    ("deceleration = 0.75", 'deceleration = "nosuch"', "emulator.deceleration", "unknown"),
    ("deceleration = 0.75", "decelleration = 0.75", "emulator.decelleration", "unknown key"),
    ("max_speed = 0.75           # m/s: MobileSim", "max_speed = 2.0 # ", "emulator.max_speed",
     "above top_speed"),
])
def test_a_wrong_emulator_table_names_the_key(tmp_path, old, new, key, reason):
    assert old in section(AMIGOBOT, "[emulator]")
    expect_error(write(tmp_path, replace(AMIGOBOT, old, new)), key, reason)


@pytest.mark.parametrize("old, new, key", [
    ("cycle = 0.04 ", "cycle = 1e-300 ", "emulator.sonar.cycle"),
    ("cycle = 0.04 ", "cycle = 3600 ", "emulator.sonar.cycle"),
    ("max_range = 4.335 ", "max_range = 1e9 ", "emulator.sonar.max_range"),
    ("deceleration = 0.75 ", "deceleration = 1e-12 ", "emulator.deceleration"),
    ("acceleration = 0.3 ", "acceleration = 1e30 ", "emulator.acceleration"),
    ('max_turn_rate = "5*pi/3"', "max_turn_rate = 1e-9", "emulator.max_turn_rate"),
    ("[0.160, 0.09], [0.11", "[1e7, 0.09], [0.11", "emulator.outline[0]"),
    ('[0.070, 0.100, "90*pi/180"]', "[0.070, 0.100, 1e6]", "emulator.sonar.units[0]"),
])
def test_an_emulator_figure_beyond_a_real_robots_range_names_the_key(tmp_path, old, new, key):
    """Figures the emulator's loop cannot carry (a sonar cycle of 1e-300 s fires 1e297
    transducers a step) or no robot has are refused with their physical range."""
    assert old in AMIGOBOT
    expect_error(write(tmp_path, replace(AMIGOBOT, old, new)), key, "outside", "range")


def test_a_laser_beyond_its_range_names_the_key(tmp_path):
    from importlib import resources
    text = (resources.files("appell.robots") / "data" / "pioneer3dx.toml").read_text()
    for old, new, key in (("max_range = 32.0", "max_range = 1e12", "emulator.laser.max_range"),
                          ("x = 0.021", "x = 1e8", "emulator.laser.x")):
        assert old in text
        expect_error(write(tmp_path, text.replace(old, new, 1)), key, "outside")


def _parameters(text: str) -> dict[str, list[str]]:
    """An ARIA parameter file's entries: name -> the words after it (SonarUnit: a list)."""
    out: dict = {}
    for line in text.splitlines():
        words = line.split(";")[0].split()
        if words and words[0] != "Section":
            if words[0] == "SonarUnit":
                out.setdefault("SonarUnit", []).append([float(w) for w in words[1:]])
            else:
                out[words[0]] = words[1:]
    return out


def test_the_aria_parameter_file_has_amigo_sh_factors_and_sonar():
    """AmigoBot's file against ARIA's amigo-sh figures (the protocol notes)."""
    from appell.robots.aria import parameter_file
    p = _parameters(parameter_file(appell.load_robot("amigobot"), 1 / 11.0, lateral=False))
    assert p["Subclass"] == ["amigo-sh"] and p["HasLatVel"] == ["false"]
    assert float(p["DiffConvFactor"][0]) == pytest.approx(0.011)
    assert float(p["AngleConvFactor"][0]) == pytest.approx(0.001534, rel=1e-3)
    assert [float(p[k][0]) for k in ("DistConvFactor", "VelConvFactor", "Vel2Divisor")] == [
        1.0, 1.0, 20.0]
    assert [u[1:] for u in p["SonarUnit"]] == [
        [70, 100, 90], [125, 75, 41], [144, 30, 15], [144, -30, -15], [120, -75, -41],
        [70, -100, -90], [-146, -58, -145], [-146, 58, 145]]
    assert float(p["RobotWidth"][0]) == pytest.approx(279.0)
    # ARIA's integer parameters: a decimal point makes it reject the whole file
    for key in ("MaxVelocity", "MaxRVelocity", "MaxLatVelocity", "SonarNum"):
        assert p[key][0].lstrip("-").isdigit(), (key, p[key])
    assert float(p["RobotLengthFront"][0]) + float(p["RobotLengthRear"][0]) == pytest.approx(
        float(p["RobotLength"][0]))


def test_a_holonomic_base_tells_aria_it_has_lateral_velocity():
    from appell.robots.aria import parameter_file
    spec = appell.load_robot("mecanum4")
    p = _parameters(parameter_file(spec, 0.158, lateral=True))
    assert p["HasLatVel"] == ["true"] and p["Subclass"] == ["mecanum4"]
    assert float(p["MaxLatVelocity"][0]) == pytest.approx(emulator_of(spec).top_lateral_speed
                                                          * 1000)
    assert p["SonarNum"] == ["0"]
