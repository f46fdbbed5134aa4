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
