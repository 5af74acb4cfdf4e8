"""Tolerance options: ``mbd simulate --tolerance/--rtol/--atol`` and ``mbd fmu --tolerance``
(the start value of the Co-Simulation integrator's ``cs_tolerance``).

The reference is the analytic solution of a lag, ``x' = -k x`` from ``x(0) = 1``:
``x(t) = exp(-k t)``; a tighter tolerance must bring the result closer to it.  The FMU is
run by fmpy in Co-Simulation with its start values as exported.
"""

from __future__ import annotations

import csv
import math
import zipfile

import casadi as ca
import fmpy
import pytest

from mbd.cli import main
from mbd.system import Continuous, Parameter, Signal, System

K, STOP = 3.0, 1.0


def lag() -> System:
    x, u, k = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("k")
    plant = Continuous.from_sx(
        states=[Signal("x", start=1.0)], inputs=[Signal("u")], outputs=[Signal("y")],
        x=x, u=u, p=k, xdot=-k * x + u, y=x,
    )  # fmt: skip
    return System("lag", parameters=[Parameter("k", K, unit="1/s")], continuous=plant)


@pytest.fixture(scope="module")
def lag_json(tmp_path_factory):
    path = tmp_path_factory.mktemp("lag") / "lag.json"
    path.write_text(lag().to_json())
    return path


def _final_x(path, capsys, tmp_path, *options) -> float:
    out = tmp_path / "run.csv"
    argv = ["simulate", str(path), "--stop", str(STOP), "--dt", "0.5", "--out", str(out)]
    assert main([*argv, *options]) == 0
    capsys.readouterr()
    with out.open() as f:
        rows = list(csv.DictReader(f))
    assert float(rows[-1]["time"]) == pytest.approx(STOP)
    return float(rows[-1]["x"])


def test_a_tighter_tolerance_brings_the_simulation_closer_to_the_analytic_solution(
    lag_json, capsys, tmp_path
):
    exact = math.exp(-K * STOP)
    loose = abs(_final_x(lag_json, capsys, tmp_path, "--tolerance", "1e-3") - exact)
    tight = abs(_final_x(lag_json, capsys, tmp_path, "--tolerance", "1e-10") - exact)
    by_rtol = _final_x(lag_json, capsys, tmp_path, "--rtol", "1e-10", "--atol", "1e-13")
    assert tight < 1e-8 * exact < loose, (loose, tight)
    assert abs(by_rtol - exact) < 1e-8 * exact


def test_a_tolerance_with_fixed_step_rk4_is_refused_in_one_line(lag_json, capsys):
    assert main(["simulate", str(lag_json), "--method", "rk4", "--tolerance", "1e-6"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rk4 takes the fixed step --dt: use --method cvodes" in err[0]
    assert main(["simulate", str(lag_json), "--rtol", "2"]) == 1
    assert "--rtol = 2 is not a tolerance" in capsys.readouterr().err


def _cs_error(fmu) -> float:
    res = fmpy.simulate_fmu(
        str(fmu), fmi_type="CoSimulation", stop_time=STOP, output_interval=STOP / 2,
        output=["x"],
    )  # fmt: skip
    return abs(float(res["x"][-1]) - math.exp(-K * STOP))


@pytest.mark.slow  # two FMUs compiled
def test_the_fmu_export_tolerance_is_the_start_of_cs_tolerance_and_tightens_the_result(
    lag_json, capsys, tmp_path
):
    errors = {}
    for tol in ("1e-3", "1e-11"):
        fmu = tmp_path / f"lag_{tol}.fmu"
        argv = ["fmu", str(lag_json), "--integrator", "dopri5", "--step", "0.5"]
        assert main([*argv, "--tolerance", tol, "-o", str(fmu)]) == 0
        with zipfile.ZipFile(fmu) as zf:
            md = fmpy.read_model_description(str(fmu))
            assert "modelDescription.xml" in zf.namelist()
        (start,) = [v.start for v in md.modelVariables if v.name == "cs_tolerance"]
        assert float(start) == float(tol)
        errors[tol] = _cs_error(fmu)
    assert errors["1e-11"] < 1e-9 < errors["1e-3"], errors
    capsys.readouterr()
    assert main(["fmu", str(lag_json), "--tolerance", "1e-6", "-o", str(tmp_path / "x.fmu")]) == 1
    assert "'rk4' takes a fixed step" in capsys.readouterr().err
