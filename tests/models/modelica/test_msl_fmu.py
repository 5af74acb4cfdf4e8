"""FMUs of imported MSL examples with events, against the Modelica Association's
reference results.

Each example is imported from the MSL, exported with ``mbd fmu`` (Model Exchange and
Co-Simulation in one archive), and both are simulated by fmpy: Model Exchange under
fmpy's CVode, Co-Simulation with mbd's Dormand-Prince integrator.  Every comparison
signal must lie inside CSV Compare's tube (relative 2e-3) around the reference result
(Dymola, Dassl, tolerance 1e-6), as in ``test_msl.py`` for MIL.  The examples carry time
events (a ramp's end, a PTP's start; ``initial()``) and state events (a backlash's
contact, the PTP's switching instants), so the FMU's nextEventTime, event indicators and
event iteration, and its Co-Simulation's landing on instants and locating of crossings,
are all on the path.  The Model Exchange run must stop on every time-event instant
(fmpy records the point before and after an event at the same time).
"""

from __future__ import annotations

import re
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from mbd.codegen.fmu import export_fmu
from mbd.models.modelica import import_class
from mbd.models.modelica.compare import read_result_csv, read_signal_list, tube_check

pytestmark = pytest.mark.slow

TUBE = 2e-3
#: example -> (FMI versions to export, the time-event instants in (0, stop) from the
#: example's parameters)
EXAMPLES = {
    # Ramp duration 5 s
    "Modelica.Mechanics.Rotational.Examples.ElasticBearing": ((2,), (5.0,)),
    # initial() at t = 0 only; state events at the backlash's contacts
    "Modelica.Mechanics.Rotational.Examples.Backlash": ((2, 3), ()),
    # KinematicPTP's startTime 0.5 s; its switching instants are state events
    "Modelica.Blocks.Examples.PID_Controller": ((3,), (0.5,)),
}


def _creation(folder: Path) -> dict[str, float]:
    text = (folder / "creation.txt").read_text()
    keys = ("StartTime", "StopTime", "Interval")
    return {k: float(re.search(rf"^{k}=([-+0-9.eE]+)", text, re.MULTILINE).group(1)) for k in keys}


@pytest.fixture(scope="module")
def fmus(msl_path, tmp_path_factory):
    """``fmus(name, fmi)``: (System, path of its FMU), imported and exported once."""
    cache: dict = {}
    out = tmp_path_factory.mktemp("msl-fmu")

    def get(name: str, fmi: int):
        if name not in cache:
            cache[name] = {"system": import_class(name, modelica_path=[msl_path])}
        if fmi not in cache[name]:
            path = out / f"{name.rsplit('.', 1)[-1]}_{fmi}.fmu"
            cache[name][fmi] = export_fmu(cache[name]["system"], path, fmi=fmi)
        return cache[name]["system"], cache[name][fmi]

    return get


CASES = [(name, fmi) for name, (versions, _) in EXAMPLES.items() for fmi in versions]


@pytest.mark.parametrize(
    "name,fmi", CASES, ids=[f"{n.rsplit('.', 1)[-1]}-fmi{v}" for n, v in CASES]
)
def test_fmu_of_an_msl_example_inside_the_reference_tube(name, fmi, fmus, msl_reference):
    system, path = fmus(name, fmi)
    assert system.continuous.events is not None
    assert validate_fmu(str(path)) == []
    folder = msl_reference.joinpath(*name.split("."))
    settings = _creation(folder)
    ir = {modelica: ir for ir, modelica in system.metadata["paths"].items()}
    signals = read_signal_list(folder / "comparisonSignals.txt")
    t_ref, ref = read_result_csv(folder / f"{name.rsplit('.', 1)[-1]}.csv")
    common = {
        "stop_time": settings["StopTime"],
        "output_interval": settings["Interval"],
        "output": [ir[s] for s in signals],
    }
    runs = {
        # fmpy's CVode takes its absolute tolerance equal to the relative one (nominal 1)
        "ME": fmpy.simulate_fmu(
            str(path), fmi_type="ModelExchange", relative_tolerance=1e-11, **common
        ),
        "CS": fmpy.simulate_fmu(
            str(path), fmi_type="CoSimulation", start_values={"cs_tolerance": 1e-9}, **common
        ),
    }
    t_me = runs["ME"]["time"]
    stopped = {float(t) for t in t_me[1:][np.diff(t_me) == 0]}
    for instant in EXAMPLES[name][1]:
        assert any(abs(t - instant) <= 1e-12 for t in stopped), (instant, sorted(stopped))
    failed = []
    for kind, res in runs.items():
        for s in signals:
            verdict = tube_check(s, t_ref, ref[s], res["time"], res[ir[s]], TUBE)
            if not verdict.passed:
                failed.append(f"{kind}: {verdict.line()}")
    assert not failed, f"{name} FMI {fmi}: signals outside the tube:\n" + "\n".join(failed)
