"""``--set`` on a Modelica class reaches the import in every command that takes a MODEL
(:func:`mbd.catalog.load_command_model`): start values bound to a parameter follow it, a
parameter evaluated into the model (``Evaluate = true``) can be set, Modelica names
(``lag.x0``) are accepted.  Checked against analytic results: the exponential decay
``x0 exp(-(a + k) t)`` and the Hurwitz condition ``a + k > 0`` of that first-order system."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from mbd.catalog import load_command_model
from mbd.cli import build_parser, main

DECAY = """\
model Decay
  model Lag
    parameter Real k(min = 0.5, max = 4) = 1 "feedback gain";
    parameter Real a = 1 annotation(Evaluate = true);
    parameter Real x0 = 1;
    Real x(start = x0, fixed = true);
  equation
    der(x) = -(a + k)*x;
  end Lag;
  Lag lag;
  output Real y;
equation
  y = lag.x;
end Decay;
"""


@pytest.fixture(scope="module")
def decay(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("decay") / "Decay.mo"
    path.write_text(textwrap.dedent(DECAY))
    return f"{path}:Decay"


def test_the_shared_loader_gives_settings_to_the_import_under_the_systems_names(decay):
    args = build_parser().parse_args(["fmu", decay, "--set", "lag.x0=3", "--set", "lag.a=0.5"])
    system, params = load_command_model(args)
    # x(start = x0) follows; a is a constant of the model now, not a System parameter
    assert system.states[0].start == 3.0
    assert params == {"lag_x0": 3.0} and "lag_a" not in system.parameter_names
    assert system.metadata["modelica"]["constants"]["lag.a"] == 0.5
    args = build_parser().parse_args(["fmu", decay, "--set", "lag.k=9"])
    with pytest.raises(ValueError, match=r"lag_k = 9 is outside its declared range \[0.5, 4\]"):
        load_command_model(args)


def test_an_fmu_of_a_class_starts_where_set_puts_it(decay, tmp_path, capsys):
    """``mbd fmu --set lag.x0=3 --set lag.a=0.5``: the FMU's x starts at 3 and decays as
    3 exp(-1.5 t) (fmpy's own CVODE on the Model Exchange interface)."""
    from fmpy import simulate_fmu

    fmu = tmp_path / "decay.fmu"
    args = ["fmu", decay, "-o", str(fmu), "--set", "lag.x0=3", "--set", "lag.a=0.5"]
    assert main(args) == 0, capsys.readouterr().err
    res = simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=2.0, output=["y"],
                       relative_tolerance=1e-10, output_interval=0.01)  # fmt: skip
    np.testing.assert_allclose(res["y"], 3.0 * np.exp(-1.5 * res["time"]), rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize(
    ("a", "status", "margin"),
    [(None, 0, 3.0), ("0.5", 0, 2.5), ("-0.5", 0, 1.5), ("-2.5", 3, None)],
)
def test_gamma_of_a_class_follows_a_parameter_set_before_flattening(decay, a, status, margin,
                                                                      capsys):  # fmt: skip
    """P(s) = s + a + k, k in [1, 3]: Hurwitz on the box iff a + 1 > 0; the box scaled by
    r about k = 2 stays Hurwitz while 2 + a - r > 0, so the margin is 2 + a."""
    args = ["gamma", decay, "--uncertain", "lag_k=1:3", "--json"]
    assert main(args + (["--set", f"lag.a={a}"] if a else [])) == status
    out = json.loads(capsys.readouterr().out)
    if margin is None:
        assert out["stable"] is False and out["witness"]["lag_k"] < 2.5
    else:
        assert out["stable"] is True and out["margin"] <= margin <= out["margin_upper"]
        assert out["margin_upper"] - out["margin"] < 1e-6


@pytest.mark.parametrize(
    "command",
    [
        ["codegen", "-o", "{tmp}/code"],
        ["build", "-o", "{tmp}/build"],
        ["sil", "--report", "{tmp}/sil"],
        ["hil", "--bus", "socketcan:vcan9", "--workdir", "{tmp}/hil"],
        ["fmu", "-o", "{tmp}/m.fmu"],
        ["gamma", "--uncertain", "lag_k=1:3"],
        ["simulate", "--stop", "1"],
        ["info"],
    ],
)
def test_every_command_gives_set_to_the_import(decay, command, tmp_path, capsys):
    """The import names a parameter the class does not have (the System could not: the
    check after loading would name the System's parameters instead)."""
    name, *options = command
    options = [o.format(tmp=tmp_path) for o in options]
    assert main([name, decay, *options, "--set", "lag.nope=1"]) == 1
    err = capsys.readouterr().err
    assert f"mbd {name}: error: class Decay has no parameter 'lag.nope' to set" in err, err


def test_the_decay_is_the_analytic_exponential_under_mbd_simulate(decay, tmp_path, capsys):
    """Modelica and IR names together; RK4 at the class's Interval (4 ms): its global error
    at this rate is below 1e-8 relative."""
    out = tmp_path / "decay.csv"
    args = ["simulate", decay, "--stop", "2", "--method", "rk4", "--out", str(out)]
    args += ["--set", "lag.x0=3", "--set", "lag.a=0.5", "--set", "lag_k=2"]
    assert main(args) == 0, capsys.readouterr().err
    table = np.genfromtxt(out, delimiter=",", names=True)[1:]  # the units row first
    np.testing.assert_allclose(table["y"], 3.0 * np.exp(-2.5 * table["time"]), rtol=1e-8)
    assert table["y"][0] == 3.0 and table["lagx"][0] == 3.0


def test_info_shows_the_start_and_the_value_set(decay, capsys):
    assert main(["info", decay, "--set", "lag.x0=3", "--set", "lag_k=2"]) == 0
    out = capsys.readouterr().out
    assert "start=3" in out and "lag_k           2 " in out
