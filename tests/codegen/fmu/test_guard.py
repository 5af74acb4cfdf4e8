"""The controller guard (mbd.guard) in controller and closed-loop FMUs, through fmpy.

Issue 15, observation 3, for FMUs: a hostile value must not reach the controller's state,
and the FMU must compute what the guarded MIL controller (:class:`ModelController`)
computes, bit for bit, with the same counts (read as the FMU variables ``guard.*``).
Non-finite values cannot enter through ``fmi*SetReal``/``fmi3SetFloat64`` (refused with
``fmi*Error``, observation 6), so finite hostile values (1e300, the largest double) are
what reaches the guard through the interface; an update that overflows is the guard's
rule 3.  Reference: the guarded MIL controller (itself checked against the anti-windup
invariant in tests/test_guard.py).
"""

from __future__ import annotations

import math

import casadi as ca
import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmu_helpers import pi_controller

from mbd.catalog import load
from mbd.guard import GuardCounts
from mbd.simulation import ModelController, simulate
from mbd.system import Continuous, Discrete, Parameter, Signal, System

COUNTERS = [f"guard.{name}" for name in vars(GuardCounts())]
FINITE_HOSTILE = [1e300, -1e300, 1.7976931348623157e308, -1.7976931348623157e308, -1e30, 1e5]


def _counts(o) -> GuardCounts:
    values = o.get(*COUNTERS)
    assert all(float(v).is_integer() for v in values)
    return GuardCounts(*(int(v) for v in values))


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_speed_pi_fmu_equals_the_guarded_mil_controller(exported, opener, fmi):
    """dc_motor_speed_pi's controller FMU under 2000 samples, a third of them carrying a
    finite hostile value: outputs and integrator equal MIL's at every sample, the counts
    equal MIL's, and the integrator stays finite."""
    system = load("dc_motor_speed_pi")
    path = exported("dc_motor_speed_pi", lambda: system, fmi, part="controller")
    md = fmpy.read_model_description(str(path))
    guard_vars = {v.name: v for v in md.modelVariables if v.name.startswith("guard.")}
    assert sorted(guard_vars) == sorted(COUNTERS)
    assert {(v.causality, v.variability) for v in guard_vars.values()} == {("local", "discrete")}
    o = opener(path, fmi, "CS")
    o.initialize()
    d = system.discrete
    mil = ModelController(d)
    mil.reset(d.x0, system.p0)
    (r, w), ts = d.input_names, d.Ts
    rng = np.random.default_rng(3)
    for k in range(2000):
        u = rng.uniform(-150.0, 150.0, size=2)
        if rng.random() < 0.3:
            u[rng.integers(2)] = FINITE_HOSTILE[rng.integers(len(FINITE_HOSTILE))]
        o.set(**{r: u[0], w: u[1]})
        y_fmu, z_fmu = o.get("pi_u", "pi_x_i")
        z_mil, y_mil = mil.step(u)
        assert (y_fmu, z_fmu) == (y_mil[0], z_mil[0]), (k, u)
        o.do_step(k * ts, ts)
    assert math.isfinite(o.get("pi_x_i")[0]) and o.get("pi_x_i")[0] == mil.z[0]
    assert _counts(o) == mil.guard.counts
    assert mil.guard.counts.inputs_clamped > 500


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
def test_non_finite_inputs_are_refused_and_the_state_is_kept(exported, opener, fmi, value):
    system = load("dc_motor_speed_pi")
    o = opener(exported("dc_motor_speed_pi", lambda: system, fmi, part="controller"), fmi, "CS")
    o.initialize()
    o.set(plant_w=5.0)
    o.do_step(0.0, system.discrete.Ts)
    before = o.get("pi_x_i")
    with pytest.raises(FMICallException):
        o.set(plant_w=value)
    assert any("'plant_w'" in m and "must be finite" in m for m in o.messages)
    assert o.get("pi_x_i") == before and math.isfinite(before[0])  # readable in error
    assert _counts(o) == GuardCounts()


@pytest.mark.parametrize("fmi", [2, 3])
def test_an_update_that_overflows_is_not_taken(exported, opener, fmi):
    """The PI without ranges: ref - meas = 1e308 + 1e308 overflows, so its outputs leave as
    the safe value 0 and its integrator keeps its value, as in MIL; the next good sample
    is taken as usual."""
    o = opener(exported("pi", pi_controller, fmi), fmi, "CS")
    o.initialize()
    system = pi_controller()
    d = system.discrete
    mil = ModelController(d)
    mil.reset(d.x0, system.p0)
    ts = d.Ts
    for k, u in enumerate([(1.0, 0.5), (1e308, -1e308), (1.0, 0.25)]):
        o.set(ref=u[0], meas=u[1])
        got = o.get("cmd", "integral")
        z_mil, y_mil = mil.step(np.array(u))
        assert got == [y_mil[0], z_mil[0]], (k, u)
        o.do_step(k * ts, ts)
    assert o.get("integral") == [mil.z[0]] == [ts * (0.5 + 0.75)]
    assert _counts(o) == mil.guard.counts == GuardCounts(states_held=1, outputs_replaced=1)


def guarded_servo() -> System:
    """angle' = -a angle + cmd under a PI on ref - meas whose inputs have ranges (+-2 rad)
    and whose command has the safe value 0."""
    x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p", 3)
    rng = {"min": -2.0, "max": 2.0}
    plant = Continuous.from_sx(
        states=[Signal("angle", unit="rad")],
        inputs=[Signal("cmd", unit="V")],
        outputs=[Signal("meas", unit="rad", **rng)],
        x=x,
        u=u,
        p=p,
        xdot=-p[2] * x + u,
        y=x,
    )
    z, uc, ts = ca.SX.sym("z"), ca.SX.sym("uc", 2), 0.01
    e = uc[0] - uc[1]
    ctrl = Discrete.from_sx(
        Ts=ts,
        states=[Signal("integral", unit="rad.s")],
        inputs=[Signal("ref", unit="rad", **rng), Signal("meas", unit="rad", **rng)],
        outputs=[Signal("cmd", unit="V", safe=0.0)],
        z=z,
        u=uc,
        p=p,
        z_next=z + ts * e,
        y=p[0] * e + p[1] * z,
    )
    parameters = [Parameter("kp", 2.0), Parameter("ki", 5.0), Parameter("a", 1.0)]
    return System("guarded_servo", parameters=parameters, continuous=plant, discrete=ctrl)


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_closed_loop_fmu_clamps_like_mil_and_recovers(exported, opener, fmi):
    """A reference of 1e300 for five samples: the loop FMU's controller sees +-2 rad, as
    MIL's does, outputs and states agree to rounding at every sample, the counts equal
    MIL's, and afterwards the loop settles at the reference (integral action)."""
    system = guarded_servo()
    ts, n = system.discrete.Ts, 300
    bad = range(50, 55)

    def ref(t: float) -> float:
        k = int(round(t / ts))
        return 1e300 if k in bad else (-1e300 if k == 55 else 0.5)

    o = opener(exported("guarded_servo", guarded_servo, fmi, part="loop"), fmi, "CS")
    o.initialize(ref=ref(0.0))  # the sample at t = 0 is taken at initialization
    got = []
    for k in range(n):
        o.set(ref=ref(k * ts))  # the sample at t_k waits for the master's inputs
        got.append(o.get("cmd", "angle"))
        o.do_step(k * ts, ts)
    ctrl = ModelController(system.discrete)
    mil = simulate(system, (n - 1) * ts, dt=1e-3, inputs={"ref": ref}, controller=ctrl)
    got, samples = np.array(got), slice(None, None, 10)  # the FMU's RK4 sub-step is 1 ms
    np.testing.assert_allclose(got[:, 0], mil["cmd"][samples], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got[:, 1], mil["angle"][samples], rtol=1e-12, atol=1e-12)
    assert _counts(o) == ctrl.guard.counts == GuardCounts(inputs_clamped=6)
    assert np.all(np.isfinite(got)) and abs(got[-1, 1] - 0.5) < 0.02
