"""One hostile sensor value in a lock-step HIL session, on the in-process virtual target
and on the real target (udp_multicast in a private network namespace).

The target's decoder saturates a finite sensor value to the DBC range and leaves a
non-finite one to the controller's guard (mbd.guard), which replaces it by its fallback;
the virtual target must do the same (it used to clamp +-inf to the DBC bounds, so its
controller saw 10 rad where the target's saw the fallback 0 rad).  References: the real
target, and the guarded MIL loop (mbd.simulation.ModelController behind the same ranges).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from mbd.hil.bus import parse_bus
from mbd.hil.session import TARGET_DURATION_MAX, HilConfig, SessionError, run_session
from mbd.simulation import ModelController, simulate
from mbd.system import Continuous, Discrete, Parameter, Signal, System

TS, BAD_AT, DURATION = 1e-3, 0.1, 0.3
HOSTILE = [math.inf, -math.inf, math.nan, 1e300, -1e300]


def hostile_servo(bad: float) -> System:
    """The HIL tests' DC servo under a PI-D (command limited to +-12 V) whose angle sensor
    reads ``bad`` once, at t = 0.1 s (a clock state picks the sample); the sensors' range
    are +-10 rad and +-100 rad/s."""
    th, w, clock, u = (ca.SX.sym(n) for n in ("theta", "w", "clock", "u"))
    r, thm, wm, z = (ca.SX.sym(n) for n in ("theta_ref", "theta_meas", "w_meas", "z"))
    J, b, k, kp, ki, kd = (ca.SX.sym(n) for n in ("J", "b", "k", "Kp", "Ki", "Kd"))
    p = [J, b, k, kp, ki, kd]
    rng, speed = {"min": -10.0, "max": 10.0}, {"min": -100.0, "max": 100.0}  # w < k 12 V / b
    faulty = ca.if_else(ca.fabs(clock - BAD_AT) < 0.4 * TS, bad, th)
    plant = Continuous.from_sx(
        states=[Signal("theta", "rad"), Signal("w", "rad/s"), Signal("clock", "s")],
        inputs=[Signal("u", "V")],
        outputs=[Signal("theta_meas", "rad", **rng), Signal("w_meas", "rad/s", **speed)],
        x=[th, w, clock],
        u=[u],
        p=p,
        xdot=[w, (k * u - b * w) / J, 1.0],
        y=[faulty, w],
    )
    e = r - thm
    ctrl = Discrete.from_sx(
        Ts=TS,
        states=[Signal("z", "rad.s")],
        inputs=[
            Signal("theta_ref", "rad", **rng),
            Signal("theta_meas", "rad", **rng),
            Signal("w_meas", "rad/s", **speed),
        ],
        outputs=[Signal("u", "V", min=-12.0, max=12.0, safe=0.0)],
        z=[z],
        u=[r, thm, wm],
        p=p,
        z_next=[z + TS * e],
        y=[ca.fmin(ca.fmax(kp * e + ki * z - kd * wm, -12.0), 12.0)],
    )
    return System(
        "hostile_servo",
        parameters=[
            Parameter("J", 0.01, tunable=False),
            Parameter("b", 0.1, tunable=False),
            Parameter("k", 0.5, tunable=False),
            Parameter("Kp", 20.0),
            Parameter("Ki", 5.0),
            Parameter("Kd", 0.8),
        ],
        continuous=plant,
        discrete=ctrl,
        metadata={"stimuli": {"theta_ref": {"t": [0.0, 10.0], "value": [1.0, 1.0]}}},
    )


def _session(bad: float, bus: str, work) -> tuple[np.ndarray, dict]:
    name = f"{bus}_{bad}"
    cfg = HilConfig(
        bus=parse_bus(bus), duration=DURATION, workdir=work / name, record_dir=work / name / "r"
    )
    result = run_session(hostile_servo(bad), cfg)
    assert result.exit_reason == "duration" and result.samples == round(DURATION / TS)
    stats = result.target_stats
    return np.asarray(result.trace["u"]), {k: stats[k] for k in ("guard", "saturated")}


def _expected_counts(bad: float) -> dict:
    finite = math.isfinite(bad)
    return {
        "guard": {
            "inputs_replaced": int(not finite),  # the fallback: theta_meas' start, 0 rad
            "inputs_clamped": 0,
            "states_held": 0,
            "outputs_replaced": 0,
        },
        "saturated": {"inputs": int(finite), "outputs": 0},  # 1e300: by the decoder
    }


@pytest.mark.parametrize("bad", HOSTILE)
def test_the_virtual_target_treats_a_hostile_frame_as_the_guarded_model(bad, work):
    """The in-process target's commands equal those of the guarded MIL loop (which clamps
    1e300 itself where the target's decoder saturates it first: the same value)."""
    u, counts = _session(bad, "virtual", work)
    system = hostile_servo(bad)
    ctrl = ModelController(system.discrete)
    mil = simulate(system, DURATION, controller=ctrl)
    n = min(len(u), len(mil["u"]))
    np.testing.assert_array_equal(u[:n], mil["u"][:n])
    assert counts == _expected_counts(bad)
    replaced = ctrl.guard.counts.inputs_replaced + ctrl.guard.counts.inputs_clamped
    assert replaced == 1


@pytest.mark.netns
@pytest.mark.parametrize("bad", HOSTILE)
def test_a_hostile_frame_gives_the_same_commands_and_counts_on_both_targets(bad, work):
    virtual = _session(bad, "virtual", work)
    real = _session(bad, "udp_multicast", work)
    np.testing.assert_array_equal(virtual[0], real[0])
    assert virtual[1] == real[1] == _expected_counts(bad)
    assert np.all(np.isfinite(real[0])) and abs(real[0][-1]) < 12.0  # off the rail again


@pytest.mark.parametrize("lockstep", [True, False])
def test_a_session_longer_than_the_target_can_run_is_refused_up_front(lockstep, tmp_path):
    # the target's --duration is the wall-clock cap (40 x duration + 60 s, both modes)
    # + 60 s to get ready + 30 s to be stopped
    longest = (TARGET_DURATION_MAX - 150) / 40
    cfg = HilConfig(bus=parse_bus("virtual"), duration=longest * 1.001, lockstep=lockstep)
    cfg.workdir = tmp_path / "never"
    with pytest.raises(SessionError, match=f"use at most {longest:.10g} s$"):
        run_session(hostile_servo(0.0), cfg)
    assert not cfg.workdir.exists()  # refused before anything was built
