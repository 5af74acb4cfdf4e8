"""The Modelica Association's reference results for 20 MSL 4.1.0 examples (Dymola,
Dassl, tolerance 1e-6), compared with the Association's own criterion: every comparison
signal inside CSV Compare's tube of relative width 2e-3.

Each example is one test (its id is the class).  The examples that mbd cannot import
yet are expected failures with their reason, checked: the import must fail with the
exception and the construct named in :data:`EXPECTED`, so one that starts passing (or
fails for another reason) fails the suite until the table is updated.  The import turns
relations of time into time events of :mod:`mbd.events` (:data:`TIME_EVENTS`) and
relations of variables into state events, ``when`` clauses with ``pre`` and ``reinit``
into fired flags, mode updates and re-initialisations.  An expected failure may come from
the import or from the run (:func:`_reproduce` is checked as a whole).
rumoca parses the library once per process (its session is cached), so the examples
share that cost.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mbd.models.modelica import ModelicaSourceError, import_class
from mbd.models.modelica.compare import read_result_csv, read_signal_list, tube_check
from mbd.simulation import simulate

#: The examples mbd cannot reproduce yet: (reason, exception type, a pattern of its message
#: naming the construct).  Each is checked: the import must fail with that exception and
#: that construct, so a changed reason fails the suite as a passing example does.
Expected = tuple[str, type[Exception], str]
#: Why rumoca refuses the MSL's Clutch and Brake, narrowed by test_rumoca_gaps (a
#: declaration bound to a table function counts the table's elements less one too many
#: equations; the call in an equation section counts right) and test_tables_friction
#: (the examples with only mu0's binding changed, against their reference results).
#: rumoca 0.10.0 and 0.10.1 refuse them alike; no older rumoca has a wheel for Linux.
_MU0_FROM_TABLE = (
    "rumoca 0.10.2 counts, for a declaration bound to a table function, the table's "
    "elements less one as equations too many: Clutch.mo:37 and Brake.mo:46 bind final "
    "mu0 = getTable1DValue*(tableID, 1, 0) with mu_pos = [0, 0.5], one too many each, and "
    "the model is refused as unbalanced before mbd sees the DAE"
)
EXPECTED: dict[str, Expected] = {
    "Modelica.Blocks.Examples.Filter": (
        "rumoca 0.10.2 has no DAE form for a while loop in a function body "
        "(test_rumoca_gaps), and Filter.Utilities.normalizationFactor.findInterval has one: "
        "the model is refused before mbd sees the DAE",
        ModelicaSourceError,
        r"normalizationFactor.findInterval. contains a statement without a checked DAE owner"
        r".*lowers no while loop of a function",
    ),
    "Modelica.Mechanics.Rotational.Examples.CoupledClutches": (
        _MU0_FROM_TABLE + " (three Clutches: 115 equations, 112 unknowns); with mu0 a "
        "number it passes the tube (test_tables_friction)",
        ModelicaSourceError,
        r"unbalanced model: 115 equations, 112 unknowns.*declaration bound to a table function",
    ),
    "Modelica.Mechanics.Rotational.Examples.Friction": (
        _MU0_FROM_TABLE + " (a Clutch and a Brake: 104 equations, 102 unknowns); with mu0 "
        "a number it passes the tube (test_tables_friction)",
        ModelicaSourceError,
        r"unbalanced model: 104 equations, 102 unknowns",
    ),
    "Modelica.Mechanics.Translational.Examples.Friction": (
        "rumoca 0.10.2's check of MLS 5.3.1 (ER130) takes the equations of "
        "MassWithStopAndFriction.PartialFrictionWithStop, a class nested in the class that "
        "extends it, naming its own variables (s, mode, sa, ...) for references into the "
        "enclosing class, and refuses the model before mbd sees the DAE (test_rumoca_gaps)",
        ModelicaSourceError,
        r"reference to non-constant variable 's' from a lexically nested class"
        r".*declare such a base class beside",
    ),
}
#: The examples with time events (relations of time and parameters in their sources):
#: the instants at which the run must log one, from the examples' own parameters.
TIME_EVENTS: dict[str, tuple[float, ...]] = {
    "Modelica.Electrical.Analog.Examples.CauerLowPassAnalog": (1.0,),  # Step startTime
    "Modelica.Electrical.Analog.Examples.SeriesResonance": (1.0,),  # Ramp duration
    "Modelica.Mechanics.Rotational.Examples.ElasticBearing": (5.0,),  # Ramp duration
    # Ramp voltage from 0.2 s for 0.8 s, TorqueStep load at tStep = 1.5 s
    "Modelica.Electrical.Machines.Examples.DCMachines.DCEE_Start": (0.2, 1.0, 1.5),
    "Modelica.Electrical.Machines.Examples.DCMachines.DCPM_Start": (0.2, 1.0, 1.5),
    # KinematicPTP's startTime; its later switching instants are computed variables in
    # rumoca's DAE (Ta1, Ta2, Tv, Te), so they are state events, located in time
    "Modelica.Blocks.Examples.PID_Controller": (0.5,),
}
#: The examples with state events (relations of variables, initial()): the fewest state
#: events their runs log (the first contact of the backlash, PTP's switching instants).
STATE_EVENTS: dict[str, int] = {
    "Modelica.Mechanics.Rotational.Examples.Backlash": 1,
    "Modelica.Blocks.Examples.PID_Controller": 4,
    # six ideal diodes on a 50 Hz three-phase source for 0.1 s: each turns on and off
    # once a period, an event iteration with a cycle of modes at each commutation
    "Modelica.Electrical.Analog.Examples.Rectifier": 60,
}
#: The examples with nonlinear algebraic loops, torn and solved by Newton's method
#: (mbd.models.tearing): the unknowns of each loop, the tearing variable first.
NONLINEAR_LOOPS: dict[str, tuple[tuple[str, ...], ...]] = {
    "Modelica.Electrical.Analog.Examples.Resistor": (
        (
            "resistor_T_heatPort",
            "resistor_R_actual",
            "resistor_i",
            "thermalConductor_dT",
            "resistor_LossPower",
        ),
    ),
    "Modelica.Electrical.Analog.Examples.OpAmps.Integrator": (("integrator_c_n_v", "vOut_v"),),
}
PASSING = (
    *TIME_EVENTS,
    "Modelica.Electrical.Analog.Examples.Resistor",  # a nonlinear loop, torn (NONLINEAR_LOOPS)
    # when-clauses with pre() (its Trapezoid source) and a torn loop (the limited op amp)
    "Modelica.Electrical.Analog.Examples.OpAmps.Integrator",
    "Modelica.Mechanics.Rotational.Examples.Backlash",
    # ideal diodes, a mixed Boolean/Real event iteration (mbd.event_simulation cycles)
    "Modelica.Electrical.Analog.Examples.Rectifier",
    "Modelica.Mechanics.Rotational.Examples.First",
    "Modelica.Mechanics.Rotational.Examples.FirstGrounded",
    "Modelica.Mechanics.Translational.Examples.Accelerate",
    "Modelica.Mechanics.Translational.Examples.Damper",
    "Modelica.Mechanics.Translational.Examples.Oscillator",
    "Modelica.Mechanics.Translational.Examples.SignConvention",
)
EXAMPLES = (*PASSING, *EXPECTED)
TUBE = 2e-3
#: The step-by-step solver of an example with events, where not DOP853 (stiff circuits).
SOLVER = {"Modelica.Electrical.Analog.Examples.Rectifier": "radau"}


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


def _reproduce(name: str, msl_path: Path, folder: Path) -> None:
    """Import, simulate and compare one example; raise where it fails."""
    settings = _creation(folder)
    system = import_class(name, modelica_path=[msl_path])
    assert system.metadata["modelica"]["experiment"].get("StopTime") == settings["StopTime"]
    assert system.metadata.nonlinear_loops == NONLINEAR_LOOPS.get(name, ())
    events = system.continuous.events
    res = simulate(
        system,
        settings["StopTime"],
        dt=settings["Interval"],
        # CVODES through CasADi reports no events: an error-controlled step-by-step solver
        method=SOLVER.get(name, "dop853") if events else "cvodes",
        rtol=1e-8,
        atol=1e-10,
    )
    assert events is not None or name not in (*TIME_EVENTS, *STATE_EVENTS)
    logged = sorted({e.t for e in res.events if e.kind == "time"})
    assert logged == pytest.approx(TIME_EVENTS.get(name, ()), abs=1e-12)
    if name in STATE_EVENTS:
        assert sum(e.kind == "state" for e in res.events) >= STATE_EVENTS[name]
    ir = {modelica: ir for ir, modelica in system.metadata["paths"].items()}
    t_ref, ref = read_result_csv(folder / f"{name.rsplit('.', 1)[-1]}.csv")
    signals = read_signal_list(folder / "comparisonSignals.txt")
    verdicts = [tube_check(s, t_ref, ref[s], res.t, res[ir[s]], TUBE) for s in signals]
    failed = "\n".join(v.line() for v in verdicts if not v.passed)
    assert not failed, f"{name}: signals outside the tube:\n{failed}"


@pytest.mark.slow
@pytest.mark.parametrize("name", EXAMPLES)
def test_example_inside_the_reference_tube(name, msl_path, msl_reference):
    folder = msl_reference.joinpath(*name.split("."))
    if name in EXPECTED:
        reason, raises, pattern = EXPECTED[name]
        with pytest.raises(raises, match=pattern):
            _reproduce(name, msl_path, folder)
        pytest.xfail(reason)
    _reproduce(name, msl_path, folder)
