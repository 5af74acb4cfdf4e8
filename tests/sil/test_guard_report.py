"""The SIL verdict and report on the controller's guard (mbd.guard).

The model and the generated code apply the same rules to the same inputs, so a SIL run
passes only when each of the guard's counters has the same count in both; the JSON,
JUnit and HTML reports show the counts, and a counter that differs fails the run with its
name.  Reference: the guarded MIL controller, whose counts are known from the stimulus
(a reference outside its range is clamped at every sample).
"""

from __future__ import annotations

import json
from xml.etree import ElementTree

import casadi as ca
import pytest

from mbd.codegen import generate
from mbd.guard import GuardCounts
from mbd.models.dc_motor import dc_motor_speed_pi
from mbd.sil.report import write_report
from mbd.sil.runner import run_sil
from mbd.sil.scenario import Scenario, Tolerance
from mbd.system import Continuous, Discrete, Parameter, Signal, System

COUNTERS = list(vars(GuardCounts()))


@pytest.mark.parametrize("engine", ["python", "c"])
def test_a_clamped_reference_is_counted_alike_and_reported(engine, tmp_path):
    """dc_motor_speed_pi with w_ref = 150 rad/s, beyond its +-100 rad/s: the guard clamps it
    at every one of the 501 samples in the model and in the code, and the run passes."""
    system = dc_motor_speed_pi()
    scenario = Scenario(duration=0.5, stimuli={"w_ref": 150.0})
    res = run_sil(system, scenario, workdir=tmp_path, engine=engine)
    assert res.passed, [g.message for g in res.guard_failures()]
    counts = {g.name: (g.mil, g.sil) for g in res.guard}
    assert counts == {**dict.fromkeys(COUNTERS, (0, 0)), "inputs_clamped": (501, 501)}
    write_report(res, tmp_path / "report", plots=False)
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    assert [(g["name"], g["mil"], g["sil"], g["passed"]) for g in summary["guard"]] == [
        (name, *counts[name], True) for name in COUNTERS
    ]
    cases = ElementTree.parse(tmp_path / "report" / "junit.xml").getroot()
    assert {c.get("name") for c in cases} >= {f"guard:{name}" for name in COUNTERS}
    html = (tmp_path / "report" / "index.html").read_text()
    assert '<td class="name">inputs_clamped</td>' in html and "<td>501</td>" in html


def _loop(code_range: bool) -> System:
    """x' = -x + u under u = k (r - y) + 0 * b: the input b is not used by the control
    law, so clamping it changes no signal; with ``code_range`` it has the range [-1, 1]."""
    x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("k")
    plant = Continuous.from_sx(
        states=["x"], inputs=["u"], outputs=["y"], x=x, u=u, p=p, xdot=-x + u, y=x
    )
    r, y, b = ca.SX.sym("r"), ca.SX.sym("y"), ca.SX.sym("b")
    rng = {"min": -1.0, "max": 1.0} if code_range else {}
    ctrl = Discrete.from_sx(
        Ts=0.01,
        states=[],
        inputs=[Signal("r"), Signal("y"), Signal("b", **rng)],
        outputs=["u"],
        z=None,
        u=ca.vertcat(r, y, b),
        p=p,
        z_next=None,
        y=p * (r - y) + 0 * b,
    )
    return System("unused_input", parameters=[Parameter("k", 2.0)], continuous=plant,
                  discrete=ctrl)  # fmt: skip


@pytest.mark.parametrize("where", ["code", "model"])
def test_a_guard_that_fires_on_one_side_only_fails_the_run_naming_the_counter(where, tmp_path):
    """The code generated with a range the model lacks (or the other way round): every
    signal agrees to the bit, yet the run fails, naming inputs_clamped and both counts."""
    code_sys, model_sys = (_loop(True), _loop(False))[:: 1 if where == "code" else -1]
    gen = generate(code_sys, tmp_path / "code")
    scenario = Scenario(duration=0.2, stimuli={"r": 1.0, "b": 5.0}, tolerance=Tolerance(0, 0))
    res = run_sil(model_sys, scenario, gen=gen, workdir=tmp_path)
    assert not res.failures() and not res.parameter_failures()
    assert not res.passed
    (bad,) = res.guard_failures()
    counts = (21, 0) if where == "code" else (0, 21)
    assert (bad.name, bad.sil, bad.mil) == ("inputs_clamped", *counts)
    assert bad.message == (
        f"guard counter 'inputs_clamped' (finite inputs outside their range [min, max] "
        f"clamped to it): {counts[0]} in the generated code, {counts[1]} in the model"
    )
    write_report(res, tmp_path / "report", plots=False)
    suite = ElementTree.parse(tmp_path / "report" / "junit.xml").getroot()
    failed = {c.get("name"): c.find("failure") for c in suite if c.find("failure") is not None}
    assert list(failed) == ["guard:inputs_clamped"]
    assert failed["guard:inputs_clamped"].get("message") == bad.message
    assert suite.get("failures") == "1"
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    assert summary["passed"] is False
    html = (tmp_path / "report" / "index.html").read_text()
    assert "1 differ" in html and "FAIL" in html


def test_the_cli_names_the_counter(tmp_path, monkeypatch, capsys):
    """``mbd sil --code`` on such a tree prints the failing counter and exits 1."""
    from mbd.cli import main

    gen = generate(_loop(True), tmp_path / "code")
    monkeypatch.setattr("mbd.catalog.load", lambda name: _loop(False))
    scenario = Scenario(duration=0.2, stimuli={"r": 1.0, "b": 5.0})
    monkeypatch.setattr("mbd.sil.scenario.load_scenario", lambda path: scenario)
    args = ["sil", "unused_input", "--scenario", "s.toml", "--code", str(gen.outdir)]
    code = main([*args, "--report", str(tmp_path / "r"), "--no-plots"])
    out = capsys.readouterr().out
    assert code == 1
    assert "FAIL  guard counter 'inputs_clamped'" in out
    assert "guard counter(s) inputs_clamped differ" in out
