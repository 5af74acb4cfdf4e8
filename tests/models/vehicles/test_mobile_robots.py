"""Unicycle and differential drive against closed-form motion."""

import numpy as np
import pytest

from mbd.catalog import load
from mbd.models.vehicles.mobile_robots import DIFF_DRIVE_DATA, wheel_speeds
from mbd.simulation import simulate


def test_unicycle_constant_inputs_follow_a_circle_arc():
    v, w, T = 0.4, 0.5, 3.0
    res = simulate(load("unicycle"), T, dt=1e-3, inputs={"v": v, "w": w})
    # closed form from the origin, heading 0
    assert res["x"][-1] == pytest.approx(v / w * np.sin(w * T), abs=1e-10)
    assert res["y"][-1] == pytest.approx(v / w * (1 - np.cos(w * T)), abs=1e-10)
    assert res["theta"][-1] == pytest.approx(w * T, abs=1e-12)


def test_diff_drive_wheel_speeds_give_the_turning_radius():
    R, b = DIFF_DRIVE_DATA["R"], DIFF_DRIVE_DATA["b"]
    wl, wr, T = 4.0, 8.0, 2.0
    res = simulate(load("diff_drive"), T, dt=1e-3, inputs={"omega_l_cmd": wl, "omega_r_cmd": wr})
    radius = b / 2 * (wr + wl) / (wr - wl)
    w = R * (wr - wl) / b
    assert res["theta"][-1] == pytest.approx(w * T, abs=1e-12)
    assert res["x"][-1] == pytest.approx(radius * np.sin(w * T), abs=1e-10)
    assert res["y"][-1] == pytest.approx(radius * (1 - np.cos(w * T)), abs=1e-10)


def test_diff_drive_saturates_the_wheels():
    R, wmax = DIFF_DRIVE_DATA["R"], DIFF_DRIVE_DATA["omega_max"]
    res = simulate(
        load("diff_drive"), 1.0, dt=1e-3, inputs={"omega_l_cmd": 3 * wmax, "omega_r_cmd": 3 * wmax}
    )
    assert res["x"][-1] == pytest.approx(R * wmax, rel=1e-12)


def test_wheel_speeds_invert_the_kinematics():
    R, b = 0.07, 0.4
    wl, wr = wheel_speeds(0.5, -1.2, R, b)
    assert R * (wl + wr) / 2 == pytest.approx(0.5)
    assert R * (wr - wl) / b == pytest.approx(-1.2)


def test_unknown_robot_data_is_named():
    from mbd.models.vehicles.mobile_robots import diff_drive
    from mbd.system import ModelError

    with pytest.raises(ModelError, match="'radius'.*R, b, omega_max"):
        diff_drive(radius=0.1)
