"""The MSL's heated resistor (``Modelica.Electrical.Analog.Examples.Resistor``, a
nonlinear loop: ``R_actual(T) i`` with T from the resistor's losses) through generated C.

The loop is torn and solved by the Newton iteration of :mod:`mbd.models.tearing` in the
plant's C code; the compiled MIL engine runs that code, and the result must lie inside the
Modelica Association's reference tube (relative 2e-3) on every comparison signal, as the
MIL run in ``test_msl.py`` does.
"""

from __future__ import annotations

import pytest

from mbd.codegen.compiled_loop import simulate_compiled
from mbd.models.modelica import import_class
from mbd.models.modelica.compare import read_result_csv, read_signal_list, tube_check

NAME = "Modelica.Electrical.Analog.Examples.Resistor"


@pytest.mark.slow
def test_heated_resistor_in_generated_c_inside_the_reference_tube(msl_path, msl_reference):
    folder = msl_reference.joinpath(*NAME.split("."))
    system = import_class(NAME, modelica_path=[msl_path])
    assert system.metadata.nonlinear_loops[0][0] == "resistor_T_heatPort"
    res = simulate_compiled(system, 5.0, dt=1e-3)
    ir = {modelica: name for name, modelica in system.metadata["paths"].items()}
    t_ref, ref = read_result_csv(folder / "Resistor.csv")
    signals = read_signal_list(folder / "comparisonSignals.txt")
    verdicts = [tube_check(s, t_ref, ref[s], res.t, res[ir[s]], 2e-3) for s in signals]
    assert signals and all(v.passed for v in verdicts), [v.line() for v in verdicts]
