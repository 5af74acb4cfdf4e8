"""SIL back to back: generated C against the model, and the check failing when it must."""

import json
import re
import shutil
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from mbd.catalog import CATALOG, load
from mbd.codegen import generate
from mbd.sil.native import CodeTreeError, open_tree
from mbd.sil.report import write_report
from mbd.sil.runner import run_sil
from mbd.sil.scenario import Scenario, Step, Tolerance
from mbd.sil.sweep import parse_sweep, run_sweep
from mbd.system import Continuous, Discrete, Parameter, System


def pi_loop() -> System:
    """First-order plant under a discrete PI controller with a saturating output."""
    k, kp, ki = ca.SX.sym("k"), ca.SX.sym("kp"), ca.SX.sym("ki")
    p = ca.vertcat(k, kp, ki)
    x, u = ca.SX.sym("x"), ca.SX.sym("u")
    plant = Continuous.from_sx(
        states=["x"], inputs=["u"], outputs=["y"], x=x, u=u, p=p, xdot=-k * x + u, y=x
    )
    i, r, y = ca.SX.sym("i"), ca.SX.sym("r"), ca.SX.sym("y")
    e = r - y
    ctrl = Discrete.from_sx(
        Ts=0.01,
        states=["i"],
        inputs=["r", "y"],
        outputs=["u"],
        z=i,
        u=ca.vertcat(r, y),
        p=p,
        z_next=i + 0.01 * ki * e,
        y=ca.fmin(ca.fmax(kp * e + i, -5.0), 5.0),
    )
    return System(
        "pi_loop",
        parameters=[Parameter("k", 2.0), Parameter("kp", 3.0), Parameter("ki", 4.0)],
        continuous=plant,
        discrete=ctrl,
    )


@pytest.fixture(scope="module")
def pi_tree(tmp_path_factory):
    system = pi_loop()
    return system, generate(system, tmp_path_factory.mktemp("pi") / "code")


def scenario(duration=3.0, **tol):
    return Scenario(duration=duration, stimuli={"r": Step(0.1, 2.0)}, tolerance=Tolerance(**tol))


def test_generated_pi_equals_model_and_report_is_complete(pi_tree, tmp_path):
    system, gen = pi_tree
    res = run_sil(system, scenario(), gen=gen, workdir=tmp_path, with_coverage=True)
    assert res.passed, res.failures()
    assert {v.name for v in res.verdicts} == {"u", "i"}
    assert max(v.max_rel for v in res.verdicts) <= 1e-12
    # The loop really moved: the controller saturated and the plant followed.
    assert res.mil["u"].max() == pytest.approx(5.0) and res.mil["y"][-1] > 1.8
    assert 0 < res.coverage["pi_loop.c"]["pct"] <= 100
    index = write_report(res, tmp_path / "report")
    html = index.read_text()
    for ref in re.findall(r'(?:src|href)="([^"]+)"', html):
        assert (index.parent / ref).is_file(), ref
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    assert summary["passed"] is True
    junit = (tmp_path / "report" / "junit.xml").read_text()
    # 3 parameters, 2 signals, 4 guard counters
    assert 'tests="9"' in junit and 'failures="0"' in junit
    assert [p["name"] for p in summary["parameters"]] == ["k", "kp", "ki"]
    assert all(p["passed"] and p["code"] == p["model"] for p in summary["parameters"])


def perturbed_tree(gen, dest, pattern, replace):
    """A copy of the generated tree with the first match of ``pattern`` in the kernels changed."""
    shutil.copytree(gen.outdir, dest)
    kern = dest / f"{gen.name}_kernels.c"
    text = kern.read_text()
    new, n = re.subn(pattern, replace, text, count=1)
    assert n == 1, f"nothing matched {pattern}"
    kern.write_text(new)
    return dest


@pytest.mark.parametrize("engine", ["python", "c"])
@pytest.mark.parametrize(
    "pattern, replace",
    [
        (r"1\.0000000000000000e-02", "1.0000000010000000e-02"),  # a constant, by 1e-9 rel
        (r"(a\d+)=\((a\d+)-(a\d+)\);", r"\1=(\2+\3);"),  # one operator
    ],
    ids=["constant", "operator"],
)
def test_sil_fails_on_changed_code_and_names_the_signal(
    pi_tree, tmp_path, pattern, replace, engine
):
    system, gen = pi_tree
    changed = perturbed_tree(gen, tmp_path / "code", pattern, replace)
    res = run_sil(system, scenario(), code_dir=changed, workdir=tmp_path, engine=engine)
    assert not res.passed
    assert res.parameter_failures() == []  # the kernels changed, not the defaults
    failing = {v.name for v in res.failures()}
    assert failing and failing <= {"u", "i"}
    worst = max(res.failures(), key=lambda v: v.max_abs)
    assert worst.max_abs > worst.bound
    assert worst.sil_at_worst != worst.mil_at_worst


def edited_default(gen, dest, name: str, factor: float = 1.05):
    """A copy of the tree whose ``<model>_init()`` writes parameter ``name`` times
    ``factor``; returns the tree, the generated and the edited value."""
    shutil.copytree(gen.outdir, dest)
    src = dest / f"{gen.name}.c"
    text = src.read_text()
    (m,) = re.finditer(rf"m->params\.{name} = ([-+.0-9eE]+);", text)  # in init()
    old = float(m.group(1))
    new = old * factor
    src.write_text(text[: m.start(1)] + repr(new) + text[m.end(1) :])
    return dest, old, new


@pytest.mark.parametrize("engine", ["python", "c"])
def test_sil_fails_on_a_changed_init_default_and_names_it(pi_tree, tmp_path, engine):
    system, gen = pi_tree
    code, old, new = edited_default(gen, tmp_path / "code", "ki")
    res = run_sil(system, scenario(), code_dir=code, workdir=tmp_path, engine=engine)
    assert not res.passed
    (bad,) = res.parameter_failures()
    assert (bad.name, bad.model, bad.code) == ("ki", old, new) and old == 4.0
    assert f"holds {new!r}, the model's value is 4.0" in bad.message
    assert [p.name for p in res.parameters] == ["k", "kp", "ki"]
    # run as deployed: the code integrates with the default it holds, not the model's
    assert "i" in {v.name for v in res.failures()}
    junit = write_report(res, tmp_path / "report", plots=False).parent / "junit.xml"
    case = re.search(r'name="parameter:ki">\s*<failure message="([^"]+)"', junit.read_text())
    assert case and repr(new) in case.group(1) and "4.0" in case.group(1)


@pytest.mark.parametrize("engine", ["python", "c"])
def test_only_scenario_overrides_are_set_and_defaults_are_still_checked(pi_tree, tmp_path, engine):
    system, gen = pi_tree
    code, _, new = edited_default(gen, tmp_path / "code", "ki")
    sc = scenario()
    sc.parameters = {"ki": new}  # the model runs with it too: the trajectories agree
    res = run_sil(system, sc, code_dir=code, workdir=tmp_path, engine=engine)
    assert all(v.passed for v in res.verdicts), res.failures()
    assert [p.name for p in res.parameter_failures()] == ["ki"] and not res.passed
    nominal = run_sil(system, scenario(), gen=gen, workdir=tmp_path, engine=engine)
    sc.parameters = {"kp": 1.5}  # an override of the unchanged tree goes through set_param
    res = run_sil(system, sc, gen=gen, workdir=tmp_path, engine=engine)
    assert res.passed and np.max(np.abs(res.sil["u"] - nominal.sil["u"])) > 0.1


@pytest.fixture(scope="module")
def scara_tree(tmp_path_factory):
    """``mbd codegen scara_pick_place --part controller -o DIR``, as the issue did."""
    if "scara_pick_place" not in CATALOG:
        pytest.fail("library model scara_pick_place is missing")
    out = tmp_path_factory.mktemp("scara") / "gen"
    cmd = [sys.executable, "-m", "mbd.cli", "codegen", "scara_pick_place", "--part"]
    subprocess.run([*cmd, "controller", "-o", str(out)], check=True, capture_output=True)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["python", "c"])
def test_cli_fails_on_a_5_percent_change_of_a_scara_default(scara_tree, tmp_path, engine):
    """Issue 14: one default written by scara_pick_place_init() changed by 5 %."""
    gen = open_tree(scara_tree, "scara_pick_place")
    code, old, new = edited_default(gen, tmp_path / "code", "K_pv_q1")
    rep = tmp_path / "rep"
    proc = subprocess.run(
        [sys.executable, "-m", "mbd.cli", "sil", "scara_pick_place", "--code", str(code)]
        + ["--duration", "0.5", "--no-plots", "--engine", engine, "--report", str(rep)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 1, proc.stdout + proc.stderr
    fails = [ln for ln in proc.stdout.splitlines() if ln.startswith("FAIL")]
    assert len(fails) == 1 and fails[0].split()[1:3] == ["K_pv_q1", "parameter"], fails
    assert f"holds {new!r}, the model's value is {old!r}" in fails[0]
    assert "SIL FAILED for scara_pick_place: parameter(s) K_pv_q1 differ" in proc.stdout
    summary = json.loads((rep / "summary.json").read_text())
    bad = [p for p in summary["parameters"] if not p["passed"]]
    assert summary["passed"] is False and len(summary["parameters"]) == 34
    assert [(p["name"], p["model"], p["code"]) for p in bad] == [("K_pv_q1", old, new)]
    assert 'name="parameter:K_pv_q1">\n    <failure' in (rep / "junit.xml").read_text()


def test_cli_fails_on_changed_code_naming_the_signal(tmp_path):
    if "diff_drive_tracking" not in CATALOG:
        pytest.skip("diff_drive_tracking is not in the library")
    system = load("diff_drive_tracking")
    gen = generate(system, tmp_path / "orig")
    changed = perturbed_tree(gen, tmp_path / "code", r"(a\d+)=\((a\d+)\*(a\d+)\);", r"\1=(\2+\3);")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mbd.cli",
            "sil",
            "diff_drive_tracking",
            "--code",
            str(changed),
            "--duration",
            "2",
            "--no-plots",
            "--report",
            str(tmp_path / "rep"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 1, proc.stderr
    assert "SIL FAILED" in proc.stdout
    failing = [ln.split()[1] for ln in proc.stdout.splitlines() if ln.startswith("FAIL")]
    assert failing and set(failing) <= {s.name for s in system.discrete.outputs}


def test_float32_build_reports_its_real_error(pi_tree, tmp_path):
    system, gen = pi_tree
    res = run_sil(system, scenario(), gen=gen, workdir=tmp_path, real="float")
    assert res.real == "float" and not res.passed
    worst = max(v.max_rel for v in res.verdicts)
    assert 1e-9 < worst < 1e-4  # single precision: visible, but it is the same controller
    loose = run_sil(system, scenario(rel=1e-4), gen=gen, workdir=tmp_path, real="float")
    assert loose.passed


def test_open_loop_replays_recorded_inputs(pi_tree, tmp_path):
    system, gen = pi_tree
    t = np.linspace(0, 2, 201)
    sc = Scenario(
        duration=2.0,
        mode="open-loop",
        recording={"r": (t, np.sin(3 * t)), "y": (t, 0.5 * np.cos(2 * t))},
    )
    res = run_sil(system, sc, gen=gen, workdir=tmp_path)
    assert res.passed and len(res.sample_index) == 201
    # The model's own functions, step by step, give the same outputs.
    disc, p, z = system.discrete, system.p0, np.zeros(1)
    for k in range(201):
        u = [np.sin(3 * res.mil.t[k]), 0.5 * np.cos(2 * res.mil.t[k])]
        y = float(disc.G(z, u, p))
        assert res.sil["u"][k] == pytest.approx(y, rel=1e-12, abs=1e-14)
        z = np.asarray(disc.F(z, u, p)).ravel()


def test_sweep_runs_every_value_locally(pi_tree, tmp_path):
    system, gen = pi_tree
    name, values = parse_sweep("kp=1:4:3")
    rows = run_sweep(system, scenario(1.0), gen, name, values, workdir=tmp_path, workers=2)
    assert [r["value"] for r in rows] == [1.0, 2.5, 4.0]
    assert all(r["passed"] for r in rows)


@pytest.mark.slow
def test_sweep_on_a_dask_local_cluster(pi_tree, tmp_path):
    distributed = pytest.importorskip("distributed")
    system, gen = pi_tree
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        rows = run_sweep(
            system,
            scenario(1.0),
            gen,
            "ki",
            [1.0, 8.0],
            workdir=tmp_path,
            scheduler=cluster.scheduler_address,
        )
    assert [r["value"] for r in rows] == [1.0, 8.0] and all(r["passed"] for r in rows)


def test_bad_inputs_are_refused(tmp_path):
    with pytest.raises(CodeTreeError, match="no generated tree of model 'pi_loop'"):
        open_tree(tmp_path, "pi_loop")
    with pytest.raises(Exception, match="NAME=LO:HI:N"):
        parse_sweep("kp=1:2")


@pytest.mark.slow
@pytest.mark.parametrize(
    "model", ["scara_pick_place", "puma560_computed_torque", "diff_drive_tracking"]
)
def test_library_controllers_pass_sil_over_10_s(model, tmp_path):
    if model not in CATALOG:
        pytest.fail(f"library model {model} is missing")
    system = load(model)
    for engine in ("python", "c"):
        res = run_sil(system, Scenario(duration=10.0), workdir=tmp_path, engine=engine)
        assert res.passed, (engine, [(v.name, v.max_rel) for v in res.failures()])
        assert max(v.max_rel for v in res.verdicts) <= 1e-12
        assert res.mil.t[-1] == pytest.approx(10.0)


def test_compiled_loop_reproduces_the_model_loop(pi_tree, tmp_path):
    system, gen = pi_tree
    res = run_sil(system, scenario(), gen=gen, workdir=tmp_path, engine="c")
    assert res.passed and res.engine == "c"
    # Not only the controller: the compiled plant follows the model's RK4 trajectory.
    np.testing.assert_allclose(res.sil["x"], res.mil["x"], rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(res.sil["r"], res.mil["r"])
    with pytest.raises(Exception, match="engine 'python'"):
        run_sil(system, scenario(), gen=gen, workdir=tmp_path, engine="c", real="float")
