"""Closed-loop library models: SCARA pick-and-place and Puma 560 computed torque."""

import numpy as np
import pytest

from mbd.catalog import CATALOG, load
from mbd.models.robots import scara
from mbd.models.robots.library import SCARA_D1
from mbd.models.robots.pick_place import PUMA560_TAU_MAX, SCARA_TRACKING_BOUND
from mbd.simulation import simulate


@pytest.fixture(scope="module")
def cell():
    return load("scara_pick_place")


@pytest.fixture(scope="module")
def cell_run(cell):
    return simulate(cell, cell.metadata["duration"])  # default stimuli: the planned motion


@pytest.fixture(scope="module")
def puma():
    return load("puma560_computed_torque")


def joints(res, pre, n):
    return np.stack([res[f"{pre}{j + 1}"] for j in range(n)], axis=1)


def test_cell_interface_for_codegen_and_targets(cell):
    assert {"scara_pick_place", "puma560_computed_torque"} <= set(CATALOG)
    assert cell.discrete.Ts == 1e-3
    for s in cell.discrete.outputs:
        assert s.name.startswith("u") and s.safe == 0.0 and s.min == -s.max and s.max > 0
    ext = {s.name for s in cell.inputs}
    assert ext == {f"{p}{j}_ref" for j in range(1, 5) for p in ("q", "qd", "qdd")}
    assert set(cell.metadata["stimuli"]) == ext
    params = {p.name: p for p in cell.parameters}
    assert params["payload"].uncertain and params["F_c_q1"].uncertain
    assert params["K_pp_q1"].tunable and params["payload_hat"].tunable
    assert not (set(cell.discrete.input_names) & set(cell.discrete.output_names))


def test_cell_tracks_its_plan_within_the_stated_bound(cell, cell_run):
    res = cell_run
    err = np.abs(np.stack([res[f"q{j}_ref"] - res[f"q{j}"] for j in range(1, 5)], axis=1))
    assert np.all(err.max(axis=0) <= SCARA_TRACKING_BOUND)
    assert np.all(err.max(axis=0) > 0)  # a real loop, not a replay of the plan
    # in the workspace: the tool stays within 1 mm of the planned tool path
    arm = scara(armature=False, friction=False)
    q, q_ref = joints(res, "q", 4), np.stack([res[f"q{j}_ref"] for j in range(1, 5)], axis=1)
    dev = [
        np.linalg.norm(arm.forward_kinematics(a)[:3, 3] - arm.forward_kinematics(b)[:3, 3])
        for a, b in zip(q[::20], q_ref[::20])
    ]
    assert max(dev) < 1e-3
    for j in range(1, 5):
        assert np.max(np.abs(res[f"u{j}"])) <= cell.discrete.outputs[j - 1].max


def test_plan_visits_pick_and_place_exactly(cell):
    st = cell.metadata["stimuli"]
    q = np.stack([st[f"q{j}_ref"]["value"] for j in range(1, 5)], axis=1)
    z = SCARA_D1 + q[:, 2]
    arm = scara(armature=False, friction=False)
    low = np.flatnonzero(np.abs(z - z.min()) < 1e-12)
    assert z.min() == pytest.approx(SCARA_D1 - 0.18, abs=1e-12)
    xy = {tuple(np.round(arm.forward_kinematics(q[k])[:2, 3], 9)) for k in low}
    assert xy == {(0.35, -0.25), (0.30, 0.35)}


def test_rk4_at_1ms_is_accurate_for_the_cell(cell):
    a = simulate(cell, 0.6, dt=1e-3)  # the first descent, at full speed
    b = simulate(cell, 0.6, dt=5e-4)
    for j in range(1, 5):
        assert np.max(np.abs(a[f"q{j}"] - b[f"q{j}"][::2])) < 1e-6


@pytest.mark.slow
def test_heavier_payload_than_assumed_degrades_tracking(cell, cell_run):
    heavy = simulate(cell, cell.metadata["duration"], params={"payload": 5.5})
    e_nom = np.abs(cell_run["q3_ref"] - cell_run["q3"]).max()
    e_heavy = np.abs(heavy["q3_ref"] - heavy["q3"]).max()
    assert e_heavy > 1.5 * e_nom  # the feed-forward no longer cancels the dynamics
    assert e_heavy < 1e-2  # the cascades still hold the quill within a centimetre


@pytest.mark.slow
def test_puma_tracks_its_joint_motion_within_torque_limits(puma):
    res = simulate(puma, puma.metadata["duration"])
    err = np.stack([res[f"q{j}_ref"] - res[f"q{j}"] for j in range(1, 7)], axis=1)
    assert np.max(np.abs(err)) < 1e-4
    assert np.max(np.abs(joints(res, "qd", 6))) > 0.5  # it really moves
    for j, lim in enumerate(PUMA560_TAU_MAX, start=1):
        assert np.max(np.abs(res[f"tau{j}"])) <= lim
        s = puma.discrete.outputs[j - 1]
        assert (s.min, s.max, s.safe) == (-lim, lim, 0.0)


@pytest.mark.slow
def test_puma_payload_mismatch_shows_in_the_error(puma):
    stop = puma.metadata["duration"]
    exact = simulate(puma, stop)
    wrong = simulate(puma, stop, params={"payload": 2.5})  # controller assumes 0.5 kg
    e = [np.max(np.abs(r["q2_ref"] - r["q2"])) for r in (exact, wrong)]
    assert e[1] > 3 * e[0]
