"""The catalog's planned closed loop: the robot follows the RRT path to the goal."""

import numpy as np

from mbd.catalog import load
from mbd.planning.maps import standard_map
from mbd.simulation import simulate


def test_diff_drive_planned_reaches_the_goal(collision_free):
    sys_ = load("diff_drive_planned")
    m = standard_map(sys_.metadata["map"])
    collision_free(m.world, sys_.metadata["planned_path"], m.start, m.goal)
    res = simulate(sys_, sys_.metadata["duration"], dt=0.01)
    assert np.hypot(res["x"][-1] - m.goal[0], res["y"][-1] - m.goal[1]) < 0.01
    # the robot stays within 2 cm of the reference robot, which drives the planned path
    err = np.hypot(res["x"] - res["x_r"], res["y"] - res["y_r"])
    assert err.max() < 0.02
