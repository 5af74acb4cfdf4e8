"""``when sample(start, interval)`` clauses imported as mbd's sampled components (the
``Discrete`` partition, :mod:`mbd.models.modelica.sampled`), checked against independent
references: the exact zero-order-hold recursion of a sampled PI around a first-order
plant, scipy.signal's ``dlsim`` and ``cont2discrete`` for the MSL's
``Modelica.Blocks.Discrete`` blocks at the sample instants, and mbd's own
``msl_dc_motor_speed_pi`` for the MSL drive under a discrete PI written in Modelica
(``DCMotorDrive.SpeedPI``), which ``mbd codegen``, ``build``, ``sil`` and ``hil`` take end
to end."""

from __future__ import annotations

import re
import subprocess
import textwrap
from pathlib import Path

import numpy as np
import pytest
import scipy.signal as signal

from mbd.cli import main
from mbd.models.modelica import UnsupportedConstruct, import_class
from mbd.simulation import simulate

#: A sampled PI (integral state e, gain 2) around the plant x' = -x + u, 10 ms.
SAMPLED_PI = """\
model S
  Real x(start = 1, fixed = true);
  discrete Real u(start = 0, fixed = true);
  discrete Real e(start = 0, fixed = true);
equation
  der(x) = -x + u;
  when sample(0, 0.01) then
    e = pre(e) + 0.01*(1 - x);
    u = 2*(1 - x) + e;
  end when;
end S;
"""

#: Two periods (10 and 20 ms), an Integer tick counter, both read by the plant.
TWO_RATES = """\
model I
  Real x(start = 1, fixed = true);
  discrete Real u(start = 0, fixed = true);
  discrete Real w(start = 0, fixed = true);
  Integer n(start = 0, fixed = true);
equation
  der(x) = -x + u + w;
  when sample(0, 0.01) then
    u = 2*(1 - x);
    n = pre(n) + 1;
  end when;
  when sample(0, 0.02) then
    w = 0.5*(1 - x);
  end when;
end I;
"""

#: The MSL's discrete blocks driven by a 3 Hz sine, sampled at 10 ms.
BLOCKS = """\
package D
  model TF
    Modelica.Blocks.Sources.Sine src(f = 3);
    Modelica.Blocks.Discrete.TransferFunction tf(samplePeriod = 0.01, b = {0.1, 0.05},
      a = {1, -0.8, 0.1});
  equation
    connect(src.y, tf.u);
  end TF;
  model SS
    Modelica.Blocks.Sources.Sine src(f = 3);
    Modelica.Blocks.Discrete.StateSpace ss(samplePeriod = 0.01, A = [0.9, 0.1; 0, 0.8],
      B = [0; 1], C = [1, 0], D = [0.2]);
  equation
    connect(src.y, ss.u[1]);
  end SS;
  model Sampled
    Modelica.Blocks.Sources.Sine src(f = 3);
    Modelica.Blocks.Discrete.Sampler sampler(samplePeriod = 0.01);
  equation
    connect(src.y, sampler.u);
  end Sampled;
  model Held "a zero-order hold in front of a first-order lag"
    Modelica.Blocks.Sources.Sine src(f = 3);
    Modelica.Blocks.Discrete.ZeroOrderHold zoh(samplePeriod = 0.01);
    Modelica.Blocks.Continuous.FirstOrder lag(T = 0.1,
      initType = Modelica.Blocks.Types.Init.InitialState);
  equation
    connect(src.y, zoh.u);
    connect(zoh.y, lag.u);
  end Held;
  model Delayed "a unit delay after a transfer function (a sampled input, MSL #4451)"
    Modelica.Blocks.Sources.Sine src(f = 3);
    Modelica.Blocks.Discrete.TransferFunction tf(samplePeriod = 0.01, b = {0.1, 0.05},
      a = {1, -0.8, 0.1});
    Modelica.Blocks.Discrete.UnitDelay delay(samplePeriod = 0.01);
  equation
    connect(src.y, tf.u);
    connect(tf.y, delay.u);
  end Delayed;
end D;
"""


def _mo(tmp_path: Path, text: str, name: str, cls: str | None = None) -> str:
    path = tmp_path / f"{name}.mo"
    path.write_text(textwrap.dedent(text))
    return f"{path}:{cls or name}"


def _csv(path: Path) -> np.ndarray:
    """A result CSV of ``mbd simulate``: its columns by name (the units row left out)."""
    return np.genfromtxt(path, delimiter=",", names=True, deletechars="")[1:]


def _at_ticks(result, Ts: float, count: int) -> list[int]:
    """Indices of the sample instants k Ts in a result on a finer grid."""
    index = [int(np.argmin(np.abs(result.t - k * Ts))) for k in range(count)]
    assert np.allclose(result.t[index], Ts * np.arange(count), atol=1e-12)
    return index


def test_a_sampled_pi_around_a_first_order_plant_is_the_exact_discrete_closed_loop(tmp_path):
    """The plant under a zero-order hold is x_(k+1) = a x_k + (1 - a) u_k with
    a = exp(-Ts) exactly (Franklin, Powell, Workman, Digital Control, section 4.3.3);
    the PI's e_k = e_(k-1) + Ts (1 - x_k), u_k = 2 (1 - x_k) + e_k."""
    spec = _mo(tmp_path, SAMPLED_PI, "S")
    system = import_class(spec)
    assert system.discrete.Ts == 0.01 and system.discrete.state_names == ("controller_pre_e",)
    assert system.discrete.input_names == ("plant_x",)
    # the controller's outputs: what the plant reads; e is internal unless recorded
    assert system.discrete.output_names == ("controller_u",)
    recorded = import_class(spec, record_internal=["e"])
    assert set(recorded.discrete.output_names) == {"controller_u", "controller_e"}
    res = simulate(system, 1.0, dt=1e-3)
    a, x, e = np.exp(-0.01), 1.0, 0.0
    xs, us = [], []
    for _ in range(101):
        e = e + 0.01 * (1 - x)
        u = 2 * (1 - x) + e
        xs.append(x)
        us.append(u)
        x = a * x + (1 - a) * u
    ticks = _at_ticks(res, 0.01, 101)
    np.testing.assert_allclose(res["x"][ticks], xs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["controller_u"][ticks], us, rtol=0, atol=1e-12)
    assert np.ptp(xs) > 0.1 and max(us) > 0.5  # the loop moved (x dips, the PI pulls back)
    assert system.metadata["paths"]["controller_u"] == "u"
    assert system.metadata["paths"]["controller_pre_e"] == "pre(e)"


def test_two_sample_periods_are_two_rate_groups_on_the_hand_computed_ticks(tmp_path):
    system = import_class(_mo(tmp_path, TWO_RATES, "I"), record_internal=["n"])
    rates = {g.name: g for g in system.discrete.rates}
    assert system.discrete.Ts == 0.01 and set(rates) == {"controller_1", "controller_2"}
    assert (rates["controller_1"].every, rates["controller_2"].every) == (1, 2)
    assert rates["controller_2"].offset == 0
    res = simulate(system, 0.5, dt=1e-3)
    a, x, w = np.exp(-0.01), 1.0, 0.0
    xs, ws, ns = [], [], []
    for k in range(51):
        u = 2 * (1 - x)
        if k % 2 == 0:  # the 20 ms clause: w held in between
            w = 0.5 * (1 - x)
        xs.append(x)
        ws.append(w)
        ns.append(k + 1)
        x = a * x + (1 - a) * (u + w)
    ticks = _at_ticks(res, 0.01, 51)
    np.testing.assert_allclose(res["x"][ticks], xs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["controller_2_w"][ticks], ws, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(res["controller_1_n"][ticks], ns)


def test_an_algorithm_in_a_sample_clause_is_its_sequence_of_assignments(tmp_path):
    """Modelica spec 3.6, section 11.1.2: a name not yet assigned in the algorithm reads
    its pre() value, a name assigned twice ends with the second value.  The PI as an
    algorithm is the PI as equations, and the sequence below is computed by hand."""
    as_algorithm = SAMPLED_PI.replace("equation\n  der(x) = -x + u;\n", "algorithm\n")
    as_algorithm = as_algorithm.replace(" = pre(e)", " := pre(e)").replace("u = 2", "u := 2")
    as_algorithm = as_algorithm.replace("end S;", "equation\n  der(x) = -x + u;\nend S;")
    assert ":=" in as_algorithm and "algorithm" in as_algorithm
    a = simulate(import_class(_mo(tmp_path, as_algorithm, "S")), 0.5, dt=1e-3)
    (tmp_path / "equations").mkdir()
    b = simulate(import_class(_mo(tmp_path / "equations", SAMPLED_PI, "S")), 0.5, dt=1e-3)
    np.testing.assert_array_equal(a["x"], b["x"])
    sequence = """\
    model A
      Real x(start = 1, fixed = true);
      discrete Real u(start = 0, fixed = true);
      discrete Real e(start = 0, fixed = true);
    algorithm
      when sample(0, 0.01) then
        u := 2*e;
        e := pre(e) + 0.01*(1 - x);
        e := e + 1;
      end when;
    equation
      der(x) = -x + u;
    end A;
    """
    res = simulate(import_class(_mo(tmp_path, sequence, "A"), record_internal=["e"]), 0.1, dt=1e-3)
    a_, x, e = np.exp(-0.01), 1.0, 0.0
    us, es = [], []
    for _ in range(11):
        u = 2 * e  # e before its assignment: pre(e)
        e = e + 0.01 * (1 - x) + 1
        us.append(u)
        es.append(e)
        x = a_ * x + (1 - a_) * u
    ticks = _at_ticks(res, 0.01, 11)
    np.testing.assert_allclose(res["controller_u"][ticks], us, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["controller_e"][ticks], es, rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def blocks(tmp_path_factory, msl_path) -> Path:
    path = tmp_path_factory.mktemp("blocks") / "D.mo"
    path.write_text(textwrap.dedent(BLOCKS))
    return path


def _sine_at_ticks(block: str, path: Path, msl: Path, count: int = 60):
    system = import_class(f"{path}:D.{block}", modelica_path=[msl], record_internal=["*"])
    res = simulate(system, count * 0.01, dt=1e-3)
    ticks = _at_ticks(res, 0.01, count)
    return system, res, ticks, np.sin(2 * np.pi * 3 * res.t[ticks])


@pytest.mark.slow
def test_the_msl_transfer_function_is_dlsim_at_the_sample_instants(blocks, msl_path):
    """b(z)/a(z) in descending powers of z, as the MSL documents and dlsim reads it."""
    system, res, ticks, u = _sine_at_ticks("TF", blocks, msl_path)
    _, y = signal.dlsim(([0.1, 0.05], [1, -0.8, 0.1], 0.01), u)
    np.testing.assert_allclose(res["controller_tf_y"][ticks], y[:, 0], rtol=0, atol=1e-12)
    assert np.abs(y).max() > 0.1
    # every tick of the block is one tick of the controller, no event is located
    assert not system.continuous.has_events or not system.continuous.events.time_events


@pytest.mark.slow
def test_the_msl_state_space_block_is_dlsim_at_the_sample_instants(blocks, msl_path):
    _, res, ticks, u = _sine_at_ticks("SS", blocks, msl_path)
    A, B = np.array([[0.9, 0.1], [0.0, 0.8]]), np.array([[0.0], [1.0]])
    C, D = np.array([[1.0, 0.0]]), np.array([[0.2]])
    _, y, x = signal.dlsim((A, B, C, D, 0.01), u)
    np.testing.assert_allclose(res["controller_ss_y_1"][ticks], y[:, 0], rtol=0, atol=1e-12)
    # ss.x at tick k is the next state x_(k+1) (x = A pre(x) + B u)
    np.testing.assert_allclose(res["controller_ss_x_2"][ticks][:-1], x[1:, 1], atol=1e-12)


@pytest.mark.slow
def test_the_msl_sampler_holds_the_input_of_each_instant(blocks, msl_path):
    _, res, ticks, u = _sine_at_ticks("Sampled", blocks, msl_path)
    np.testing.assert_allclose(res["controller_sampler_y"][ticks], u, rtol=0, atol=1e-12)
    between = [k + 5 for k in ticks[:-1]]  # half a period later: still the sample's value
    np.testing.assert_allclose(res["controller_sampler_y"][between], u[:-1], atol=1e-12)


@pytest.mark.slow
def test_a_zero_order_hold_into_a_lag_is_scipys_zoh_discretisation(blocks, msl_path):
    """The lag T y' = u - y under the hold, at the instants: cont2discrete(..., 'zoh')."""
    _, res, ticks, u = _sine_at_ticks("Held", blocks, msl_path)
    lag = tuple(np.array([[v]]) for v in (-1 / 0.1, 1 / 0.1, 1.0, 0.0))  # y' = (u - y) / T
    *discrete, _ = signal.cont2discrete(lag, 0.01, method="zoh")
    _, y, _ = signal.dlsim((*discrete, 0.01), u)
    # RK4 at 1 ms inside each hold: its error, far below the signal
    np.testing.assert_allclose(res["lag_y"][ticks], y[:, 0], rtol=0, atol=1e-9)
    assert np.abs(y).max() > 0.1


@pytest.mark.slow
def test_the_msl_unit_delay_delays_a_sampled_input_by_one_period(blocks, msl_path):
    _, res, ticks, u = _sine_at_ticks("Delayed", blocks, msl_path)
    _, y = signal.dlsim(([0.1, 0.05], [1, -0.8, 0.1], 0.01), u)
    delayed = res["controller_delay_y"][ticks]
    np.testing.assert_allclose(delayed[1:], y[:-1, 0], rtol=0, atol=1e-12)
    assert delayed[0] == 0.0  # pre(tf.y) at the first instant: tf.y's start


# ---------------------------------------------------------------- the MSL drive under a PI
@pytest.fixture(scope="module")
def drive_pi(msl_path) -> tuple[str, list[str]]:
    """``DCMotorDrive.SpeedPI`` (mbd/models/modelica/DCMotorDrive.mo: the MSL drive under
    the discrete speed PI of mbd's DiscretePI, mbd/models/library/blocks.py, written in
    Modelica with the same gains and limits) and its Modelica path (the MSL)."""
    from mbd.models.modelica.msl_drive import DRIVE_CLASS

    return DRIVE_CLASS.replace("DCMotorDrive.Drive", "DCMotorDrive.SpeedPI"), [str(msl_path)]


def _path_options(folders: list[str]) -> list[str]:
    return [o for f in folders for o in ("--modelica-path", f)]


@pytest.mark.slow
def test_a_discrete_pi_in_modelica_equals_msl_dc_motor_speed_pi(drive_pi, msl_path, monkeypatch):
    """The same loop as the library model that writes the PI in mbd: same schedule, same
    simulation to 1e-10, into the voltage limit and back (anti-windup exercised)."""
    from mbd.models.modelica.msl_drive import msl_dc_motor_speed_pi

    spec, folders = drive_pi
    monkeypatch.setenv("MODELICAPATH", str(msl_path))
    mbd_loop = msl_dc_motor_speed_pi()
    mo_loop = import_class(spec, modelica_path=folders)
    assert mo_loop.discrete.Ts == mbd_loop.discrete.Ts == 1e-3
    assert mo_loop.discrete.state_names == ("controller_pre_x_i",)
    assert [s.name for s in mo_loop.inputs] == ["w_ref"]
    ref = {"w_ref": lambda t: 20.0 if t < 0.25 else -30.0}
    a = simulate(mbd_loop, 0.5, inputs=ref)
    b = simulate(mo_loop, 0.5, inputs=ref)
    for name in ("w", "i"):
        scale = max(1.0, np.abs(a[name]).max())
        np.testing.assert_allclose(b[name], a[name], rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(b["controller_u"], a["pi_u"], rtol=0, atol=1e-10 * 24)
    assert np.abs(a["pi_u"]).max() == 24.0


@pytest.mark.slow
def test_mbd_sil_of_the_modelica_pi_passes_with_its_compared_values(drive_pi, tmp_path, capsys):
    spec, folders = drive_pi
    report = tmp_path / "sil"
    args = ["sil", spec, "--duration", "0.3", "--report", str(report), *_path_options(folders)]
    assert main(args) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert re.search(r"SIL PASSED for SpeedPI: \d+/\d+ signals within tolerance", out), out
    for name in ("controller_u", "controller_pre_x_i"):  # the output and the state
        line = next(x for x in out.splitlines() if re.match(rf"pass\s+{name}\s", x))
        assert "max abs" in line and "max rel" in line
    compared = {x.split()[1] for x in out.splitlines() if re.match(r"(pass|FAIL)\s", x)}
    assert not compared & {"controller_e", "controller_v", "controller_x_i"}  # internal


@pytest.mark.slow
def test_mbd_simulate_records_the_internal_variables_of_the_modelica_pi(drive_pi, tmp_path):
    """MIL records e, v and x_i under their Modelica names (as outputs of that run's
    System only); at each tick e = w_ref - w of the tick and x_i is pre(x_i) of the next
    tick (the recorded state), so both are checked against the recorded loop."""
    spec, folders = drive_pi
    out = tmp_path / "pi.csv"
    args = ["simulate", spec, "--stop", "0.05", "--out", str(out), "--variables", "e",
            "--variables", "x_i", "--variables", "drive.w", *_path_options(folders)]  # fmt: skip
    assert main(args) == 0
    data = _csv(out)
    assert set(data.dtype.names) == {"time", "e", "x_i", "drive.w"}
    ticks = [int(np.argmin(np.abs(data["time"] - k * 1e-3))) for k in range(50)]
    np.testing.assert_allclose(data["e"][ticks], 20.0 - data["drive.w"][ticks], atol=1e-9)
    assert np.abs(data["x_i"]).max() > 0.1  # the integral moved


def test_a_top_level_output_a_clause_assigns_is_an_output_of_the_class(tmp_path):
    """``y`` is assigned in the clause and read by nothing continuous: it is the class's
    output (held between ticks), the controller's second output beside u."""
    text = """\
    model O
      discrete output Real y(start = 0, fixed = true);
      Real x(start = 1, fixed = true);
      discrete Real u(start = 0, fixed = true);
    equation
      der(x) = -x + u;
      when sample(0, 0.01) then
        y = 3*x;
        u = 2*(1 - x);
      end when;
    end O;
    """
    system = import_class(_mo(tmp_path, text, "O"))
    assert system.output_names == ("y",)
    assert set(system.discrete.output_names) == {"controller_u", "controller_y"}
    res = simulate(system, 0.1, dt=1e-3)
    ticks = _at_ticks(res, 0.01, 11)
    np.testing.assert_allclose(res["y"][ticks], 3 * res["x"][ticks], rtol=0, atol=1e-12)


@pytest.mark.slow
def test_mbd_codegen_of_the_modelica_pi_compiles_strictly(drive_pi, tmp_path, capsys):
    spec, folders = drive_pi
    out = tmp_path / "code"
    assert main(["codegen", spec, "-o", str(out), *_path_options(folders)]) == 0
    assert "controller: Ts = 0.001 s, 2 inputs" in capsys.readouterr().out
    flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c"]
    for source in ("SpeedPI.c", "SpeedPI_kernels.c"):
        done = subprocess.run(["cc", *flags, source, "-o", str(tmp_path / f"{source}.o")],
                              cwd=out, capture_output=True, text=True, check=False)  # fmt: skip
        assert done.returncode == 0, done.stderr
    header = (out / "SpeedPI.h").read_text()
    outputs = re.search(r"\{([^{}]*)\} SpeedPI_outputs_t;", header)[1]
    assert re.findall(r"double (\w+);", outputs) == ["controller_u"]  # what the plant reads
    assert "plant_drive_w" in header


@pytest.mark.slow
def test_mbd_build_of_the_modelica_pi_gives_the_target(drive_pi, tmp_path, capsys):
    spec, folders = drive_pi
    out = tmp_path / "build"
    assert main(["build", spec, "-o", str(out), *_path_options(folders)]) == 0
    assert (out / "SpeedPI_rt").exists() and (out / "SpeedPI.a2l").exists()
    import cantools

    dbc = cantools.database.load_file(str(out / "SpeedPI.dbc"))
    sent = [s.name for m in dbc.messages if "SpeedPI" in m.senders for s in m.signals]
    assert sent == ["controller_u"]  # the controller's frames carry its output only


@pytest.mark.slow
@pytest.mark.netns
def test_mbd_hil_lockstep_of_the_modelica_pi_equals_sil(drive_pi, tmp_path, capfd):
    spec, folders = drive_pi
    args = ["hil", spec, "--duration", "0.2", "--lockstep", "--workdir", str(tmp_path / "hil"),
            "--no-plots", *_path_options(folders)]  # fmt: skip
    assert main(args) == 0, capfd.readouterr().err
    out = capfd.readouterr().out
    assert re.search(r"vs SIL: PASS over 200 samples, max abs error", out), out


# ---------------------------------------------------------------- refusals
_PLANT = """\
  Real x(start = 1, fixed = true);
  discrete Real u(start = 0, fixed = true);
"""

REFUSED = {
    "start outside [0, interval)": (
        "equation\n  der(x) = -x + u;\n  when sample(0.02, 0.01) then\n    u = -x;\n  end when;\n",
        r"M\.mo:6: class M has sample\(0\.02, 0\.01\), whose start is outside \[0, interval\)",
    ),
    "sample with a relation": (
        "equation\n  der(x) = -x + u;\n  when {sample(0, 0.01), x < 0.5} then\n    u = -x;\n"
        "  end when;\n",
        r"M\.mo:6: class M has a when-condition that combines sample\(\) with other",
    ),
    "initial() besides a shifted sample": (
        "equation\n  der(x) = -x + u;\n  when {sample(0.005, 0.01), initial()} then\n"
        "    u = -x;\n  end when;\n",
        r"M\.mo:6: class M has when \{sample\(start, interval\), initial\(\)\} with start > 0",
    ),
    "initial() clause that accumulates": (
        "equation\n  der(x) = -x + u;\n  when {sample(0, 0.01), initial()} then\n"
        "    u = pre(u) + 1;\n  end when;\n",
        r"M\.mo:7: class M has a when \{sample\(0, T\), initial\(\)\} clause whose first tick",
    ),
    "reinit": (
        "equation\n  der(x) = -x + u;\n  when sample(0, 0.01) then\n    u = -x;\n"
        "    reinit(x, 1);\n  end when;\n",
        r"M\.mo:8: class M has the action 'reinitialize' in a when sample\(\) clause",
    ),
    "an Integer assigned in an algorithm": (
        "  Integer n(start = 0, fixed = true);\nalgorithm\n  when sample(0, 0.01) then\n"
        "    n := pre(n) + 1;\n  end when;\nequation\n  der(x) = -x + u + n;\n",
        r"M\.mo:7: class M has an assignment to a discrete_value in an algorithm",
    ),
    "assigned elsewhere too": (
        "equation\n  der(x) = -x + u;\n  when sample(0, 0.01) then\n    u = -x;\n"
        "  elsewhen x < 0.5 then\n    u = 1;\n  end when;\n",
        r"M\.mo:\d+: class M has 'u' assigned both in a when sample\(\) clause and elsewhere",
    ),
    "der in a clause": (
        "equation\n  der(x) = -x + u;\n  when sample(0, 0.01) then\n    u = -der(x);\n"
        "  end when;\n",
        r"M\.mo:7: class M has der\(x\) in a when sample\(\) clause",
    ),
    "algebraic loop at the tick": (
        "  Real y;\nequation\n  der(x) = -x + u;\n  y = x + u;\n  when sample(0, 0.01) then\n"
        "    u = -y;\n  end when;\n",
        r"M\.mo:8: class M: the continuous value the sampled part reads as 'plant_y' depends "
        r"on 'u'.*read pre\(u\)",
    ),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_what_a_sampled_component_cannot_be_is_refused_with_file_and_line(tmp_path, case, capsys):
    body, pattern = REFUSED[case]
    spec = _mo(tmp_path, "model M\n" + _PLANT + body + "end M;\n", "M")
    with pytest.raises(UnsupportedConstruct, match=pattern):
        import_class(spec)
    assert main(["info", spec]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "M.mo:" in err and "Traceback" not in err


def test_the_loop_is_accepted_when_the_plant_reads_the_held_value(tmp_path):
    """``pre(u)`` in the continuous equation: the value before the tick, as a sampled
    controller sees its plant (the refusal above names this way out)."""
    body = ("  Real y;\nequation\n  der(x) = -x + pre(u);\n  y = x + pre(u);\n"
            "  when sample(0, 0.01) then\n    u = -y;\n  end when;\n")  # fmt: skip
    system = import_class(_mo(tmp_path, "model M\n" + _PLANT + body + "end M;\n", "M"))
    res = simulate(system, 0.1, dt=1e-3)
    a, x, u = np.exp(-0.01), 1.0, 0.0
    xs = []
    for _ in range(11):
        u = -(x + u)  # y at the tick reads the held u
        xs.append(x)
        x = a * x + (1 - a) * u
    np.testing.assert_allclose(res["x"][_at_ticks(res, 0.01, 11)], xs, rtol=0, atol=1e-12)


def test_the_parameters_of_a_sample_schedule_are_constants_and_cannot_be_set(tmp_path):
    """rumoca fixes the schedule when it loads the class: its parameters (and those their
    bindings read) are folded, and a value given for one before flattening is refused."""
    text = """\
    model P
      parameter Real T0 = 0.005;
      parameter Real T = 2*T0 "the sample period, from T0";
      parameter Real g = 2 "the controller gain";
      Real x(start = 1, fixed = true);
      discrete Real u(start = 0, fixed = true);
    equation
      der(x) = -x + u;
      when sample(0, T) then
        u = g*(1 - x);
      end when;
    end P;
    """
    spec = _mo(tmp_path, text, "P")
    system = import_class(spec)
    assert system.discrete.Ts == 0.01 and [p.name for p in system.parameters] == ["g"]
    assert system.metadata["modelica"]["constants"] == {"T0": 0.005, "T": 0.01}
    assert import_class(spec, parameters={"g": 3.0}).parameters[0].value == 3.0
    for name in ("T", "T0"):
        with pytest.raises(UnsupportedConstruct, match=rf"P\.mo:9: .*the parameter '{name}'"):
            import_class(spec, parameters={name: 0.02})


#: A schedule sample(startTime, Ts) beside a step whose own parameter is named startTime.
SAME_NAME = """\
model Q
  block Step "a unit step at startTime"
    parameter Real startTime = 0.3 "unrelated to the schedule";
    output Real y;
  equation
    y = if time >= startTime then 1 else 0;
  end Step;
  parameter Real startTime = 0 "the first sample";
  parameter Real Ts = 0.01 "the sample period";
  Step step;
  Real z(start = 0, fixed = true) "a lag behind the step";
  Real x(start = 1, fixed = true);
  discrete Real u(start = 0, fixed = true);
equation
  der(z) = -z + step.y;
  der(x) = -x + u;
  when sample(startTime, Ts) then
    u = 2*(1 - x);
  end when;
end Q;
"""


def test_the_schedule_parameters_are_found_by_scope_not_by_short_name(tmp_path, capsys):
    """The sample() reads the class's startTime and Ts; the step's startTime is another
    parameter: setting it moves the step (z(t) = 1 - exp(-(t - t0)) after the step at t0,
    the lag's analytic response) and leaves the schedule; setting the schedule's own
    startTime or Ts is refused in one line."""
    spec = _mo(tmp_path, SAME_NAME, "Q")
    assert import_class(spec).metadata["modelica"]["constants"] == {"Ts": 0.01, "startTime": 0.0}
    out = tmp_path / "q.csv"
    args = ["simulate", spec, "--stop", "1", "--dt", "1e-3", "--method", "dop853",
            "--set", "step.startTime=0.5", "--out", str(out)]  # fmt: skip
    assert main(args) == 0, capsys.readouterr().err
    data = _csv(out)
    t, z = data["time"], data["z"]
    np.testing.assert_allclose(z[t <= 0.5], 0.0, atol=1e-12)
    late = t >= 0.5
    np.testing.assert_allclose(z[late], 1 - np.exp(-(t[late] - 0.5)), rtol=0, atol=1e-8)
    # the schedule kept its ticks: u at the tick is 2 (1 - x) of the exact discrete loop
    a, x, us = np.exp(-0.01), 1.0, []
    for _ in range(20):
        us.append(2 * (1 - x))
        x = a * x + (1 - a) * us[-1]
    ticks = [int(np.argmin(np.abs(t - k * 0.01))) for k in range(20)]
    np.testing.assert_allclose(data["u"][ticks], us, rtol=0, atol=1e-9)
    capsys.readouterr()
    for name in ("startTime", "Ts"):
        assert main([*args[:-4], "--set", f"{name}=0.002"]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err, err
        assert re.search(rf"Q\.mo:17: .*sample\(\) that reads the parameter '{name}'", err), err
