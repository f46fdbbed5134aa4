"""The emulator's drive: the driven wheels' rates from the chassis velocity, read off the
model, against each platform's textbook inverse kinematics."""
from __future__ import annotations

import math

import numpy as np
import pytest

import appell
from appell.emulator.drive import drive_of
from appell.errors import AppellError
from appell.numeric import compile_model


def _drive(name):
    spec = appell.load_robot(name)
    values = {str(k): float(v) for k, v in spec.values().items()}
    return drive_of(spec, compile_model(appell.derive(spec))), values


def test_a_differential_drive_turns_v_and_w_into_its_two_wheels_and_cannot_strafe():
    drive, p = _drive("amigobot")
    r, b = p["r"], p["l1"]
    # right wheel (1): (v + w b) / r, left (2): (v - w b) / r
    assert np.allclose(drive.to_wheels, [[1 / r, 0, b / r], [1 / r, 0, -b / r]],
                       rtol=1e-12, atol=1e-12)
    assert not drive.holonomic and drive.right_side == (True, False)
    assert drive.half_track == pytest.approx(b, rel=1e-12)
    v, w = 0.3, -0.7
    assert drive.sides(v, w) == pytest.approx((v + w * b, v - w * b))
    # the encoders give (v, 0, w) back
    assert np.allclose(drive.body_velocity(drive.wheel_rates((v, 0.0, w))), (v, 0.0, w),
                       atol=1e-14)


def test_a_mecanum_base_has_the_textbook_inverse_kinematics():
    drive, p = _drive("mecanum4")
    r, k = p["r"], p["lx"] + p["ly"]
    textbook = np.array([[1, -1, -k], [1, 1, k], [1, 1, -k], [1, -1, k]]) / r  # FL FR RL RR
    assert np.allclose(drive.to_wheels, textbook, rtol=1e-12, atol=1e-12)
    assert drive.holonomic and drive.right_side == (False, True, False, True)
    body = np.array([0.2, -0.1, 0.6])
    assert np.allclose(drive.body_velocity(drive.wheel_rates(body)), body, atol=1e-14)


def test_a_kiwi_robot_has_the_textbook_inverse_kinematics():
    drive, p = _drive("kiwi3")
    r, L = p["r"], p["L"]
    textbook = np.array([[-math.sin(t), math.cos(t), L] for t in np.radians([0, 120, 240])]) / r
    assert np.allclose(drive.to_wheels, textbook, rtol=1e-12, atol=1e-12)
    assert drive.holonomic


@pytest.mark.parametrize("name", ["car", "tricycle"])
def test_a_steered_robot_is_refused_with_the_reason(name):
    spec = appell.load_robot(name)
    with pytest.raises(AppellError, match="'tauS' is wheel .*'s steering torque"):
        drive_of(spec, compile_model(appell.derive(spec)))
