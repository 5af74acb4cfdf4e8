"""``mbd sil --sweep`` of a parameter a start value is bound to (``x(start = x0)``): each
value runs from its own start, on both sides of the comparison.  Checked against the
closed form of the lag ``x0 exp(-t/tau)`` and of the controller's held sample."""

from __future__ import annotations

import numpy as np
import pytest
from lag_loop import LAG, TS, LagLoop

from mbd.codegen import generate
from mbd.sil import Scenario, run_sweep
from mbd.sil.native import build_controller
from mbd.sil.sweep import ModelicaVariant, sweep_point
from mbd.system import ModelError

TAU = 0.5


@pytest.fixture(scope="module")
def lag(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lag")
    (folder / "Lag.mo").write_text(LAG)
    loop = LagLoop(folder / "Lag.mo")
    system = loop.build()
    return loop, system, generate(system, folder / "code", part="controller")


def test_every_sweep_value_starts_at_its_x0_in_the_model_and_in_the_code(lag, tmp_path):
    loop, system, gen = lag
    values = [0.5, 2.0, 3.0]
    rows = run_sweep(system, Scenario(duration=0.5), gen, "x0", values, workdir=tmp_path,
                     workers=2, rebuild=loop)  # fmt: skip
    assert [r["value"] for r in rows] == values and all(r["passed"] for r in rows), rows
    for r, x0 in zip(rows, values):
        assert r["starts"] == {"x": {"model": x0, "code": x0}}


@pytest.mark.parametrize("x0", [0.5, 3.0])
def test_both_runs_of_a_sweep_value_are_the_analytic_decay(lag, tmp_path, x0):
    """What a worker runs for one value: the plant's x is x0 exp(-t/tau) in the model's
    run and in the code's (RK4, global error below 1e-9 at this step), and the code's
    held sample z[k] = x((k - 1) Ts) from z[1] on."""
    loop, system, gen = lag
    build_controller(gen, tmp_path / "build_double")
    res, moved = sweep_point(system, Scenario(duration=0.5), gen, "x0", x0, workdir=tmp_path,
                             rebuild=loop)  # fmt: skip
    assert res.passed and moved == ("x",)
    for run in (res.mil, res.sil):
        np.testing.assert_allclose(run["x"], x0 * np.exp(-run.t / TAU), rtol=1e-9)
    t = res.sil.t[res.sample_index][1:]
    k = np.arange(1, len(t) + 1)
    np.testing.assert_allclose(t, k * TS, rtol=1e-12)
    z = res.sil["z"][res.sample_index][1:]
    np.testing.assert_allclose(z, x0 * np.exp(-(k - 1) * TS / TAU), rtol=1e-9)


def test_an_imported_system_cannot_be_swept_over_a_start_binding(lag, tmp_path):
    """The import recorded that x's start was computed from x0; without the class to import
    again, the sweep is refused instead of run from the nominal start."""
    loop, system, gen = lag
    imported = loop.build().replace(metadata={"modelica": {"start_parameters": {"x": ["x0"]}}})
    refusal = r"the start of 'x' in model 'lag_loop' was computed from 'x0'.*class itself"
    with pytest.raises(ModelError, match=refusal):
        run_sweep(imported, Scenario(duration=0.5), gen, "x0", [2.0], workdir=tmp_path)


def test_mbd_sil_refuses_the_sweep_of_a_start_binding_of_a_system_json(lag, tmp_path, capsys):
    """The import's own record (``mbd import``'s metadata) says x starts at x0: the
    command refuses in one line, before it generates code."""
    from mbd.cli import main
    from mbd.models.modelica import import_class

    loop, system, _ = lag
    recorded = import_class(f"{loop.path}:Lag").metadata
    assert list(recorded["modelica"]["start_parameters"]["x"]) == ["x0"]
    model = tmp_path / "lag_loop.json"
    model.write_text(system.replace(metadata=recorded).to_json())
    report = tmp_path / "sil"
    args = ["sil", str(model), "--sweep", "x0=1:2:2", "--duration", "0.1", "--report"]
    assert main([*args, str(report)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("mbd sil: error: sweep x0: the start of 'x' in model 'lag_loop'")
    assert len(err.splitlines()) == 1 and not (report / "code").exists()


def test_a_class_is_imported_again_with_the_swept_value_over_the_commands_settings(lag):
    """What ``mbd sil CLASS --sweep`` rebuilds with: the swept value replaces a setting of
    the same parameter given under its Modelica or its IR name; the other settings stay."""
    loop, _, _ = lag
    spec = f"{loop.path}:Lag"
    variant = ModelicaVariant(spec, given={"x0": 5.0, "tau": 0.25})("x0", 2.0)
    assert variant.continuous.x0.tolist() == [2.0]
    assert variant.parameter("tau").value == 0.25 and variant.parameter("x0").value == 2.0
