"""FMUs simulate like the MIL reference (mbd.simulation), in fmpy's ME (CVode) and CS.

Tolerances: Co-Simulation runs the same fixed-step RK4 as MIL's ``rk4`` method, so with
equal steps and constant inputs the two agree to rounding (1e-12 relative).  Model
Exchange is integrated by fmpy's CVode at rtol 1e-10, compared with MIL RK4 at a step
whose own error is far below (1 ms for the oscillator, 0.1 ms for the stiffer library
models): 1e-6 of the signal's range.  Input steps are compared
with MIL's ``cvodes`` method, which holds inputs over each interval like a CS master.
"""

from __future__ import annotations

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmu_helpers import gain, oscillator

from mbd.catalog import CATALOG, load
from mbd.simulation import simulate

KINDS = {"ME": "ModelExchange", "CS": "CoSimulation"}


def _constant(names, values):
    dtype = [("time", float)] + [(n, float) for n in names]
    return np.array([(0.0, *values)], dtype=dtype)


def _close(res, mil, names, rtol):
    for n in names:
        ref = np.interp(res["time"], mil.t, mil[n])
        scale = max(np.ptp(mil[n]), np.max(np.abs(mil[n])), 1e-12)
        err = np.max(np.abs(res[n] - ref)) / scale
        assert err < rtol, f"{n}: relative error {err:.3g} > {rtol:g}"


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("kind", ["ME", "CS"])
def test_oscillator_matches_mil_with_input_and_parameter(exported, fmi, kind):
    sys_ = oscillator()
    path = exported("oscillator", oscillator, fmi)
    stop = 3.0
    mil = simulate(sys_, stop, dt=1e-3, inputs={"force": 0.7}, params={"k": 6.0})
    res = fmpy.simulate_fmu(
        str(path),
        fmi_type=KINDS[kind],
        stop_time=stop,
        output_interval=0.01,
        input=_constant(["force"], [0.7]),
        start_values={"k": 6.0},
        relative_tolerance=1e-10,
        output=["pos", "vel", "energy"],
    )
    _close(res, mil, ["pos", "vel", "energy"], 1e-12 if kind == "CS" else 1e-6)
    # the input and the parameter did something: the default run is far away
    default = simulate(sys_, stop, dt=1e-3)
    assert np.max(np.abs(np.interp(res["time"], default.t, default["pos"]) - res["pos"])) > 0.1


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("kind", ["ME", "CS"])
def test_an_input_step_takes_effect(exported, fmi, kind):
    sys_ = oscillator()
    path = exported("oscillator", oscillator, fmi)
    signal = np.array(
        [(0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (3.0, 2.0)], dtype=[("time", float), ("force", float)]
    )
    mil = simulate(
        sys_, 3.0, dt=1e-3, inputs={"force": lambda t: 2.0 if t >= 1.0 else 0.0}, method="cvodes"
    )
    res = fmpy.simulate_fmu(
        str(path),
        fmi_type=KINDS[kind],
        stop_time=3.0,
        output_interval=1e-3,
        input=signal,
        relative_tolerance=1e-10,
        output=["pos", "vel"],
    )
    _close(res, mil, ["pos", "vel"], 1e-6)


@pytest.mark.parametrize("fmi", [2, 3])
def test_cs_sub_steps_and_the_step_parameter(exported, fmi):
    sys_ = oscillator()
    path = exported("oscillator", oscillator, fmi)
    # 2.5 ms communication steps with rk4_step = 1 ms: three equal sub-steps of 0.833 ms
    res = fmpy.simulate_fmu(
        str(path),
        fmi_type="CoSimulation",
        stop_time=1.0,
        output_interval=2.5e-3,
        output=["pos", "vel"],
    )
    mil = simulate(sys_, 1.0, dt=2.5e-3 / 3)
    _close(res, mil, ["pos", "vel"], 1e-12)
    # rk4_step = 10 ms at 10 ms communication steps: MIL RK4 at 10 ms, not at 1 ms
    coarse = fmpy.simulate_fmu(
        str(path),
        fmi_type="CoSimulation",
        stop_time=1.0,
        output_interval=1e-2,
        start_values={"rk4_step": 1e-2},
        output=["pos"],
    )
    _close(coarse, simulate(sys_, 1.0, dt=1e-2), ["pos"], 1e-12)
    assert abs(coarse["pos"][-1] - mil["pos"][-1]) > 1e-9  # the step parameter mattered


@pytest.mark.parametrize("fmi", [2, 3])
def test_tunable_parameter_change_between_steps(exported, opener, fmi):
    sys_ = oscillator()
    o = opener(exported("oscillator", oscillator, fmi), fmi, "CS")
    o.initialize()
    h, t = 0.01, 0.0
    for _ in range(100):
        o.do_step(t, h)
        t += h
    o.set(k=6.0)
    for _ in range(100):
        o.do_step(t, h)
        t += h
    first = simulate(sys_, 1.0, dt=1e-3)
    x1 = {n: first[n][-1] for n in ("pos", "vel")}
    second = simulate(sys_, 1.0, dt=1e-3, params={"k": 6.0}, x0=x1)
    got = o.get("pos", "vel", "energy")
    want = [second["pos"][-1], second["vel"][-1], second["energy"][-1]]
    np.testing.assert_allclose(got, want, rtol=1e-11)
    with pytest.raises(FMICallException):
        o.set(mass=3.0)
    assert any("'mass'" in m and "fixed parameter" in m for m in o.messages)


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_guid_is_checked_at_instantiation(exported, opener, fmi):
    o = opener(
        exported("oscillator", oscillator, fmi),
        fmi,
        "CS",
        guid="{00000000-0000-0000-0000-000000000000}",
    )
    with pytest.raises(Exception, match="nstantiate"):
        o.instantiate()
    assert any("does not match" in m for m in o.messages)


@pytest.mark.parametrize("fmi", [2, 3])
def test_unsupported_calls_fail_with_a_logged_reason(exported, opener, fmi):
    o = opener(exported("oscillator", oscillator, fmi), fmi, "CS")
    o.initialize()
    energy = o.vr["energy"]
    with pytest.raises(FMICallException):
        if fmi == 2:
            o.fmu.getRealOutputDerivatives([energy], [1])
        else:
            o.fmu.getOutputDerivatives([energy], [1])
    assert any("not supported" in m and "maxOutputDerivativeOrder" in m for m in o.messages)
    # an error ends the run (FMI 2.0.4 section 2.1.3, FMI 3.0 section 2.3.1); Reset leads out
    with pytest.raises(FMICallException):
        o.do_step(0.0, 0.1)
    assert "not allowed in state" in o.messages[-1]
    o.fmu.reset()
    o.start()
    with pytest.raises(FMICallException):
        o.set(energy=1.0)
    assert any("'energy'" in m and "output" in m for m in o.messages)


@pytest.mark.parametrize("fmi", [2, 3])
def test_communication_points_are_checked_with_tolerance(exported, opener, fmi):
    o = opener(exported("oscillator", oscillator, fmi), fmi, "CS")
    o.initialize()
    o.do_step(0.0, 0.1)
    o.do_step(0.1 + 1e-12, 0.1)  # accumulated rounding is tolerated
    with pytest.raises(FMICallException):
        o.do_step(0.5, 0.1)
    assert any("does not match the FMU's time" in m for m in o.messages)


def _library_inputs(sys_):
    """A constant, non-trivial value for every input (10 % of its range, or 0.1)."""
    out = {}
    for s in sys_.inputs:
        if s.min is not None and s.max is not None:
            out[s.name] = s.min + 0.55 * (s.max - s.min)
        else:
            out[s.name] = 0.1
    return out


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", ["dc_motor", "scara", "car"])
def test_library_models_match_mil(exported, name, fmi):
    if name not in CATALOG:
        pytest.skip(f"library model '{name}' has not landed in the catalog")
    sys_ = load(name)
    path = exported(name, lambda: load(name), fmi)
    md = fmpy.read_model_description(str(path))
    u = _library_inputs(sys_)
    stop = 0.5
    outputs = sys_.output_names
    for kind in ("CS", "ME"):
        if kind == "ME" and md.modelExchange is None:
            assert name == "scara"  # Coulomb friction switches: CS only, by design
            continue
        # CS: the same RK4 steps; ME: a reference accurate enough for CVode
        mil = simulate(sys_, stop, dt=1e-3 if kind == "CS" else 1e-4, inputs=u)
        res = fmpy.simulate_fmu(
            str(path),
            fmi_type=KINDS[kind],
            stop_time=stop,
            output_interval=1e-2,
            input=_constant(list(u), list(u.values())),
            relative_tolerance=1e-10,
            output=outputs,
        )
        _close(res, mil, outputs, 1e-10 if kind == "CS" else 1e-6)


@pytest.mark.parametrize("fmi", [2, 3])
def test_model_exchange_is_refused_for_switching_plants(exported, opener, fmi):
    if "scara" not in CATALOG:
        pytest.skip("library model 'scara' has not landed in the catalog")
    o = opener(exported("scara", lambda: load("scara"), fmi), fmi, "ME")
    with pytest.raises(Exception, match="nstantiate"):
        o.instantiate()
    assert any("switch discontinuously" in m and "if_else" in m for m in o.messages)


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("kind", ["ME", "CS"])
def test_a_plant_without_states_feeds_through(exported, fmi, kind):
    path = exported("gain", gain, fmi)
    signal = np.array(
        [(0.0, 2.0), (0.5, 2.0), (0.5, -1.0), (1.0, -1.0)], dtype=[("time", float), ("u", float)]
    )
    res = fmpy.simulate_fmu(
        str(path),
        fmi_type=KINDS[kind],
        stop_time=1.0,
        output_interval=0.1,
        input=signal,
        start_values={"k": 4.0},
        output=["y"],
    )
    away = np.abs(res["time"] - 0.5) > 1e-9  # fmpy records both sides of the input event
    want = np.where(res["time"] < 0.5, 8.0, -4.0)
    np.testing.assert_allclose(res["y"][away], want[away], rtol=1e-15)
    assert set(res["y"][~away]) <= {8.0, -4.0}  # CS records the held value at 0.5


@pytest.mark.parametrize("fmi", [2, 3])
def test_fmu_state_rolls_back_and_serializes(exported, opener, fmi):
    o = opener(exported("oscillator", oscillator, fmi), fmi, "CS")
    o.initialize()
    o.set(force=0.3)
    o.do_step(0.0, 0.5)
    state = o.fmu.getFMUState()
    o.do_step(0.5, 0.5)
    first = o.get("pos", "vel", "energy")
    o.fmu.setFMUState(state)
    assert o.get("pos", "vel") != first[:2]  # really back at t = 0.5
    o.do_step(0.5, 0.5)
    assert o.get("pos", "vel", "energy") == first
    if fmi == 2:
        blob = o.fmu.serializeFMUstate(state)
        copy = o.fmu.deSerializeFMUstate(blob)
    else:
        blob = o.fmu.serializeFMUState(state)
        copy = o.fmu.deserializeFMUState(blob)
    o.fmu.setFMUState(copy)
    o.do_step(0.5, 0.5)
    assert o.get("pos", "vel", "energy") == first
    with pytest.raises(FMICallException):
        (o.fmu.deSerializeFMUstate if fmi == 2 else o.fmu.deserializeFMUState)(b"x" * len(blob))
    assert any("not a serialized state of this FMU" in m for m in o.messages)
    for st in (state, copy):
        (o.fmu.freeFMUstate if fmi == 2 else o.fmu.freeFMUState)(st)
