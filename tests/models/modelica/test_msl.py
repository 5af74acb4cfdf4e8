"""The Modelica Association's reference results for 20 MSL 4.1.0 examples (Dymola,
Dassl, tolerance 1e-6), compared with the Association's own criterion: every comparison
signal inside CSV Compare's tube of relative width 2e-3.

Each example is one test (its id is the class).  The examples that mbd cannot import
yet are expected failures with the reason, strict: one that starts passing fails the
suite until it is moved to the passing set.  rumoca parses the library once per process
(its session is cached), so the examples share that cost.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mbd.models.errors import NonlinearLoop
from mbd.models.modelica import ModelicaSourceError, UnsupportedConstruct, import_class
from mbd.models.modelica.compare import read_result_csv, read_signal_list, tube_check

EVENTS = "needs events, issue 17"
RUMOCA = "rumoca 0.10.2 does not translate it"
EXAMPLES: dict[str, tuple[str, tuple[type[Exception], ...]] | None] = {
    "Modelica.Mechanics.Rotational.Examples.First": None,
    "Modelica.Mechanics.Rotational.Examples.FirstGrounded": None,
    "Modelica.Mechanics.Translational.Examples.Accelerate": None,
    "Modelica.Mechanics.Translational.Examples.Damper": None,
    "Modelica.Mechanics.Translational.Examples.Oscillator": None,
    "Modelica.Mechanics.Translational.Examples.SignConvention": None,
    "Modelica.Blocks.Examples.Filter": (
        f"{RUMOCA} (a while loop in Filter.Utilities.normalizationFactor)",
        (ModelicaSourceError,),
    ),
    "Modelica.Electrical.Analog.Examples.Resistor": (
        "a nonlinear algebraic loop (the heated resistor), and mbd has no tearing yet",
        (NonlinearLoop,),
    ),
    "Modelica.Blocks.Examples.PID_Controller": (EVENTS, (UnsupportedConstruct,)),
    "Modelica.Electrical.Analog.Examples.CauerLowPassAnalog": (EVENTS, (UnsupportedConstruct,)),
    "Modelica.Electrical.Analog.Examples.OpAmps.Integrator": (EVENTS, (UnsupportedConstruct,)),
    "Modelica.Electrical.Analog.Examples.Rectifier": (EVENTS, (UnsupportedConstruct,)),
    "Modelica.Electrical.Analog.Examples.SeriesResonance": (EVENTS, (UnsupportedConstruct,)),
    "Modelica.Electrical.Machines.Examples.DCMachines.DCEE_Start": (
        EVENTS,
        (UnsupportedConstruct,),
    ),
    "Modelica.Electrical.Machines.Examples.DCMachines.DCPM_Start": (
        EVENTS,
        (UnsupportedConstruct,),
    ),
    "Modelica.Mechanics.Rotational.Examples.Backlash": (EVENTS, (UnsupportedConstruct,)),
    "Modelica.Mechanics.Rotational.Examples.ElasticBearing": (EVENTS, (UnsupportedConstruct,)),
    "Modelica.Mechanics.Rotational.Examples.CoupledClutches": (
        f"{EVENTS} ({RUMOCA} either: unbalanced after its when-equations)",
        (ModelicaSourceError, UnsupportedConstruct),
    ),
    "Modelica.Mechanics.Rotational.Examples.Friction": (
        f"{EVENTS} ({RUMOCA} either: unbalanced after its when-equations)",
        (ModelicaSourceError, UnsupportedConstruct),
    ),
    "Modelica.Mechanics.Translational.Examples.Friction": (
        f"{EVENTS} ({RUMOCA} either: it refuses a reference from a nested class)",
        (ModelicaSourceError, UnsupportedConstruct),
    ),
}
TUBE = 2e-3


def _params():
    for name, expected in EXAMPLES.items():
        marks = [pytest.mark.slow]
        if expected is not None:
            reason, raises = expected
            marks.append(pytest.mark.xfail(reason=reason, raises=raises, strict=True))
        yield pytest.param(name, marks=marks, id=name)


def _creation(folder: Path) -> dict[str, float]:
    text = (folder / "creation.txt").read_text()
    keys = ("StartTime", "StopTime", "Interval", "Tolerance")
    return {k: float(re.search(rf"^{k}=([-+0-9.eE]+)", text, re.MULTILINE).group(1)) for k in keys}


def test_the_reference_set_is_the_twenty_examples(msl_reference):
    found = {
        ".".join(p.parent.relative_to(msl_reference).parts)
        for p in msl_reference.rglob("comparisonSignals.txt")
    }
    assert found == set(EXAMPLES)


@pytest.mark.parametrize("name", list(_params()))
def test_example_inside_the_reference_tube(name, msl_path, msl_reference):
    folder = msl_reference.joinpath(*name.split("."))
    settings = _creation(folder)
    system = import_class(name, modelica_path=[msl_path])
    assert system.metadata["modelica"]["experiment"].get("StopTime") == settings["StopTime"]
    res = system.simulate(
        settings["StopTime"], dt=settings["Interval"], method="cvodes", rtol=1e-8, atol=1e-10
    )
    ir = {modelica: ir for ir, modelica in system.metadata["paths"].items()}
    t_ref, ref = read_result_csv(folder / f"{name.rsplit('.', 1)[-1]}.csv")
    signals = read_signal_list(folder / "comparisonSignals.txt")
    verdicts = [tube_check(s, t_ref, ref[s], res.t, res[ir[s]], TUBE) for s in signals]
    failed = "\n".join(v.line() for v in verdicts if not v.passed)
    assert not failed, f"{name}: signals outside the tube:\n{failed}"
