"""Co-Simulation FMUs of multi-rate controllers (rate groups of mbd.system.RateGroup).

References: MIL (``ModelController``: the full G and F of each tick, each due group taking
its rows) is the model's own definition of the schedule; the ticks at which each held
output may change are computed by hand from the periods and offsets; the SCARA cascade's
MIL closed loop supplies the inputs the controller FMU sees.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from mbd.catalog import load
from mbd.models import flatten
from mbd.simulation import simulate
from mbd.system import System

sys.path.insert(0, str(Path(__file__).parents[2] / "models"))
from test_multirate_components import Skewed  # noqa: E402

#: Two PIs from components: every 1 ms and every 1.5 ms from 0.25 ms (base 0.25 ms).
PERIODS, OFFSETS = (1e-3, 1.5e-3), (0.0, 2.5e-4)


def _loop() -> System:
    return flatten(Skewed(PERIODS, OFFSETS), "skewed", outputs=["plant.y", "a.u", "b.u"])


def _controller() -> System:
    loop = _loop()
    return System("skewed_controller", parameters=loop.parameters, discrete=loop.discrete)


def _inputs(disc) -> dict:
    return {n: (lambda t, k=k: math.sin(7.0 * t + k)) for k, n in enumerate(disc.input_names)}


@pytest.mark.parametrize("fmi", [2, 3])
def test_controller_fmu_equals_mil_bit_for_bit_tick_by_tick(exported, opener, fmi):
    ctrl = _controller()
    disc = ctrl.discrete
    assert disc.Ts == pytest.approx(2.5e-4, rel=1e-15)
    assert [(g.every, g.offset) for g in disc.groups] == [(4, 0), (6, 1)]
    o = opener(exported("skewed_controller", _controller, fmi), fmi, "CS")
    o.initialize()
    u, n = _inputs(disc), 96  # four hyperperiods of 12 ticks
    names = [*disc.output_names, *disc.state_names]
    got = []
    for k in range(n):
        o.set(**{name: f(k * disc.Ts) for name, f in u.items()})
        got.append(o.get(*names))
        o.do_step(k * disc.Ts, disc.Ts)
    mil = simulate(ctrl, (n - 1) * disc.Ts, dt=disc.Ts, inputs=u)
    got = np.array(got)
    for i, name in enumerate(names):
        np.testing.assert_array_equal(got[:, i], mil[name], err_msg=name)
    # by hand: a's output (every 4) changes only at ticks 4 j, b's held copy only at 6 j + 1
    for name, ticks in (("a_u", range(0, n, 4)), ("b_u_held", range(2, n, 6))):
        changed = {
            k for k in range(1, n) if got[k, names.index(name)] != got[k - 1, names.index(name)]
        }
        assert changed and changed <= set(ticks), name


@pytest.mark.parametrize("fmi", [2, 3])
def test_controller_fmu_steps_whole_base_periods(exported, opener, fmi):
    ctrl = _controller()
    Ts = ctrl.discrete.Ts
    o = opener(exported("skewed_controller", _controller, fmi), fmi, "CS")
    o.initialize()
    o.set(**dict.fromkeys(ctrl.discrete.input_names, 0.5))
    o.do_step(0.0, 12 * Ts)  # one hyperperiod in one call: 12 ticks
    mil = simulate(ctrl, 12 * Ts, dt=Ts, inputs=dict.fromkeys(ctrl.discrete.input_names, 0.5))
    for name in ctrl.discrete.state_names:
        assert o.get(name) == [mil[name][-1]], name
    with pytest.raises(FMICallException):
        o.do_step(12 * Ts, 1.5 * Ts)
    assert any("not a multiple of the sample period" in m for m in o.messages)


@pytest.mark.parametrize("fmi", [2, 3])
def test_closed_loop_fmu_matches_mil(exported, fmi):
    loop = _loop()
    path = exported("skewed_loop", _loop, fmi, part="loop")
    signal = np.array([(0.0, 1.0)], dtype=[("time", float), ("r", float)])
    res = fmpy.simulate_fmu(
        str(path),
        fmi_type="CoSimulation",
        stop_time=0.05,
        output_interval=loop.discrete.Ts,
        input=signal,
        output=list(loop.output_names),
    )
    mil = simulate(loop, 0.05, inputs={"r": 1.0})
    idx = np.searchsorted(mil.t, res["time"] - 1e-12)
    for name in loop.output_names:
        # the controller bit for bit; the plant's RK4 sub-steps differ in the last bits
        np.testing.assert_allclose(res[name], mil[name][idx], rtol=0, atol=1e-12, err_msg=name)
        assert np.ptp(mil[name]) > 0.05


@pytest.mark.slow
def test_scara_cascade_controller_fmu_equals_mil_bit_for_bit(exported, opener):
    """100 base ticks of the 10 kHz / 1 kHz / 500 Hz cascade, inputs from the MIL loop."""
    cascade = load("scara_cascade_multirate")
    disc = cascade.discrete
    ctrl = System("scara_cascade_controller", parameters=cascade.parameters, discrete=disc)
    n = 100
    mil = simulate(cascade, (n - 1) * disc.Ts)
    o = opener(exported("scara_cascade_controller", lambda: ctrl, 2), 2, "CS")
    o.initialize()
    names = [*disc.output_names, *disc.state_names]
    for k in range(n):
        o.set(**{s: mil[s][k] for s in disc.input_names})
        assert o.get(*names) == [mil[s][k] for s in names], k
        o.do_step(k * disc.Ts, disc.Ts)
    assert np.ptp(mil["u3"][:n]) > 1e-3 and np.ptp(mil["tau_ff3"][:n]) > 0
