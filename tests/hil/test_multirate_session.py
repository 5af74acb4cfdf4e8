"""Lock-step HIL of multi-rate controllers over udp_multicast in a private namespace:
the target sends each rate group's frames in the steps that group runs, and the session
equals MIL bit for bit (``scara_cascade_multirate``: 10 kHz, 1 kHz, 500 Hz)."""

from __future__ import annotations

import numpy as np
import pytest
from multirate_systems import HAND, counting_loop

from mbd.catalog import load
from mbd.hil.bus import parse_bus
from mbd.hil.session import HilConfig, SessionError, run_session
from mbd.simulation import simulate
from mbd.system import RateGroup

UDP = parse_bus("udp_multicast")


def _config(work, name, **kw) -> HilConfig:
    return HilConfig(bus=UDP, workdir=work / name, record_dir=work / name / "rec", **kw)


@pytest.mark.slow
@pytest.mark.netns
def test_scara_cascade_lockstep_equals_mil_bit_for_bit(work):
    """40 ms: 400 steps of the current loop, 40 of the speed loop, 20 of the position loop;
    commands, plant states and sensors compared exactly with MIL."""
    cascade = load("scara_cascade_multirate")
    result = run_session(cascade, _config(work, "cascade", duration=0.04))
    assert result.exit_reason == "duration" and result.samples == 400
    mil = simulate(cascade, 0.04)
    n = len(result.trace.t)
    for name in ("u1", "u2", "u3", "u4", "q1", "q3", "i2", "qd4", "q2_meas", "i1_meas"):
        np.testing.assert_array_equal(result.trace[name], mil[name][:n], err_msg=name)
    assert np.ptp(mil["u3"][:n]) > 1.0  # the voltages move: the comparison is not of zeros
    groups = {g["name"]: g for g in result.target_stats["groups"]}
    # steps 0..399: current every step, speed at 0, 10, ..., position at 5, 25, ...
    assert {k: g["runs"] for k, g in groups.items()} == {
        "current": 400, "speed": 40, "position": 20
    }  # fmt: skip
    assert all(g["exec_time_us"]["count"] == g["runs"] for g in groups.values())


@pytest.mark.netns
def test_lockstep_session_receives_each_group_at_its_ticks(work):
    """The counting controller under a constant plant: the commands the plant holds are
    those of the hand-computed schedule."""
    system = counting_loop()
    result = run_session(system, _config(work, "counting", duration=0.012))
    assert result.exit_reason == "duration"
    n = len(result.trace.t)
    for name in ("y_fast", "y_a", "y_b"):
        np.testing.assert_array_equal(result.trace[name], np.asarray(HAND[name][:n]), name)


def test_lockstep_without_a_command_every_step_is_refused(work):
    system = counting_loop(
        [
            RateGroup("fast", 1, 0, states=["k"]),
            RateGroup("a", 2, 1, states=["last_a", "runs_a"], outputs=["y_fast", "y_a"]),
            RateGroup("b", 5, 2, states=["last_b", "runs_b"], outputs=["y_b"]),
        ]
    )
    with pytest.raises(SessionError, match="command frame in every step"):
        run_session(system, _config(work, "refused", duration=0.01))
