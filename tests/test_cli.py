"""The ``mbd`` command: models, info, simulate, through real subprocesses."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from mbd.catalog import load
from mbd.simulation import simulate

SCRIPT = Path(sys.executable).with_name("mbd")


def mbd(*args, check=True):
    cmd = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "mbd.cli"]
    res = subprocess.run(cmd + list(args), capture_output=True, text=True)
    if check:
        assert res.returncode == 0, res.stderr
    return res


def test_version_and_help():
    assert mbd("--version").stdout.startswith("mbd ")
    assert "simulate" in mbd("--help").stdout


def test_models_lists_dc_motor_with_one_line():
    lines = mbd("models").stdout.splitlines()
    [line] = [x for x in lines if x.split()[0] == "dc_motor"]
    assert "gear" in line and "friction" in line


def test_info_shows_variables_units_and_equations():
    out = mbd("info", "dc_motor").stdout
    for text in ("states (3)", "load_w", "[rad/s]", "inputs (1)", "outputs (3)", "motor_R",
                 "[Ohm]", "uncertain", "equations: continuous"):  # fmt: skip
        assert text in out, text
    full = mbd("info", "dc_motor", "--equations").stdout
    assert "index reduction:" in full and "der(load.w) =" in full and "aliases:" in full


def test_simulate_writes_plot_and_csv(tmp_path):
    png, run = tmp_path / "x.png", tmp_path / "run.csv"
    mbd("simulate", "dc_motor", "--stop", "1", "--plot", str(png), "--out", str(run))
    assert png.read_bytes()[:4] == b"\x89PNG"
    rows = list(csv.reader(run.open()))
    assert rows[0][0] == "time" and float(rows[-1][0]) == pytest.approx(1.0)
    ref = simulate(load("dc_motor"), 1.0)
    assert float(rows[-1][rows[0].index("w")]) == pytest.approx(ref["w"][-1], rel=1e-12)


def test_simulate_with_a_parameter_change():
    out = mbd("simulate", "dc_motor", "--stop", "0.5", "--set", "gear_ratio=20").stdout
    w = float(next(x for x in out.splitlines() if x.startswith("w =")).split()[2])
    ref = simulate(load("dc_motor").with_parameters(gear_ratio=20.0), 0.5)["w"][-1]
    assert w == pytest.approx(ref, rel=1e-5)


def test_errors_name_what_was_wrong():
    res = mbd("simulate", "dc_motor", "--stop", "1", "--set", "nope=1", check=False)
    assert res.returncode == 1 and "no parameter 'nope'" in res.stderr
    res = mbd("info", "no_such_model", check=False)
    assert res.returncode == 1 and "no library model 'no_such_model'" in res.stderr
