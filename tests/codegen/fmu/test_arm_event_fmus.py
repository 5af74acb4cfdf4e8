"""The arm plants with stiction as Model Exchange and Co-Simulation FMUs, FMI 2 and 3.

Each joint of ``scara_stiction`` and ``puma560_stiction`` is stuck or sliding (the MSL
``BearingFriction`` modes).  The FMUs start with some joints sliding (a velocity and the
matching mode set at initialization) and no torque on them, so friction brakes them
until they stick: slip-to-stick events inside the run, in every joint that was set
moving.  The independent reference for mbd's Co-Simulation integrator (Dormand-Prince
with event location) is fmpy's CVode (SUNDIALS) driving the Model Exchange interface of
the same FMU at a tight tolerance: all outputs agree to 1e-6 of their range over 2 s,
with the same mode changes, and a stuck joint stays at rest.
"""

from __future__ import annotations

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from mbd.catalog import load
from mbd.codegen.fmu import validate

pytestmark = pytest.mark.slow  # the arms' kernels take a minute to compile each

STOP = 2.0
#: joint -> (initial velocity, mode) of the joints set sliding
MOVING = {
    "scara_stiction": {1: (0.5, 1.0), 2: (-0.5, -1.0), 4: (1.0, 1.0)},
    "puma560_stiction": {1: (0.5, 1.0), 4: (-0.5, -1.0), 6: (1.0, 1.0)},
}


def _start(name):
    out = {}
    for j, (qd, mode) in MOVING[name].items():
        out[f"qd{j}"], out[f"mode_q{j}"] = qd, mode
    return out


def _on_grid(result, grid):
    t = result["time"]
    return result[[np.flatnonzero(np.abs(t - g) < 1e-12)[-1] for g in grid]]


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", list(MOVING))
def test_arm_with_stiction_co_simulation_agrees_with_model_exchange(name, fmi, exported):
    path = exported(name, lambda: load(name), fmi)
    assert validate_fmu(str(path)) == []
    assert validate(path) == []
    md = fmpy.read_model_description(str(path))
    assert md.modelExchange is not None and md.coSimulation is not None
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    modes = [f"mode_q{j}" for j in MOVING[name]]
    common = {"stop_time": STOP, "output_interval": 1e-2, "output": outputs + modes}
    me = fmpy.simulate_fmu(
        str(path),
        fmi_type="ModelExchange",
        relative_tolerance=1e-12,
        start_values=_start(name),
        **common,
    )
    cs = fmpy.simulate_fmu(
        str(path),
        fmi_type="CoSimulation",
        start_values={"cs_tolerance": 1e-12, **_start(name)},
        **common,
    )
    for j in MOVING[name]:
        mode = f"mode_q{j}"
        for run in (me, cs):  # each moving joint sticks once, and stays stuck
            changes = np.flatnonzero(np.diff(run[mode]) != 0)
            assert len(changes) == 1 and run[mode][-1] == 0.0, (mode, run[mode][changes + 1])
            stuck = run["time"] > run["time"][changes[0] + 1]
            assert np.all(run[f"qd{j}"][stuck] == 0.0)
        t_me = me["time"][np.flatnonzero(np.diff(me[mode]) != 0)[0] + 1]
        t_cs = cs["time"][np.flatnonzero(np.diff(cs[mode]) != 0)[0] + 1]
        assert abs(t_me - t_cs) <= 1e-2 + 1e-12  # the same grid interval (CS: its end)
    grid = np.round(np.arange(0.0, STOP + 1e-9, 1e-2), 12)
    me, cs = _on_grid(me, grid), _on_grid(cs, grid)
    for n in outputs:
        scale = np.max(np.abs(me[n]))
        assert np.max(np.abs(me[n] - cs[n])) <= 1e-6 * max(scale, 1e-12), n
