"""The exit status of ``mbd hil`` in both modes (:data:`mbd.hil.report.EXIT_CODES`).

A plant that is not the model's (its FMU measures the angle with a 3 rad bias) must fail
the comparison with SIL in lock-step and in real time alike: the SIL trace of the model
is the reference, computed by the generated controller in the MIL loop.  The sessions
run on python-can's in-process ``virtual`` bus, so no namespace is needed; nothing here
depends on timing (the bias is far beyond any latency-derived tolerance)."""

from __future__ import annotations

import json
import subprocess
import sys

import casadi as ca
import pytest

from mbd.hil.plant import plant_fmu
from mbd.hil.report import EXIT_CODES
from mbd.system import Continuous, System


def _biased_plant(servo: System, bias: float) -> System:
    """The servo loop whose angle sensor reads ``bias`` rad high (same names)."""
    cont = servo.continuous
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u")
    p = ca.SX.sym("p", len(servo.parameters))
    xdot, y = cont.f(x, u, p), cont.g(x, u, p)
    plant = Continuous.from_sx(
        states=list(cont.states),
        inputs=list(cont.inputs),
        outputs=list(cont.outputs),
        x=x,
        u=u,
        p=p,
        xdot=xdot,
        y=ca.vertcat(y[0] + bias, y[1]),
    )
    return System(
        "servo",
        parameters=list(servo.parameters),
        continuous=plant,
        discrete=servo.discrete,
        metadata=dict(servo.metadata),
    )


def _hil(model, work, rec, *args: str) -> tuple[int, dict]:
    cmd = [sys.executable, "-m", "mbd.cli", "hil", str(model), "--bus", "virtual"]
    cmd += ["--duration", "0.4", "--workdir", str(work), "--record", str(rec), "--no-plots"]
    proc = subprocess.run(cmd + ["--json", *args], capture_output=True, text=True, timeout=600)
    summary = json.loads(proc.stdout) if proc.stdout.strip() else {}
    assert summary or proc.returncode == 1, proc.stderr
    return proc.returncode, summary


@pytest.mark.slow
def test_a_plant_that_differs_from_sil_fails_with_3_in_both_modes(servo, work, tmp_path):
    model = tmp_path / "servo.json"
    model.write_text(servo.to_json())
    fmu = plant_fmu(_biased_plant(servo, 3.0), tmp_path / "biased_plant.fmu")
    for mode in ("--lockstep", "--realtime"):
        rec = tmp_path / f"rec{mode}"
        code, s = _hil(model, work / "servo", rec, mode, "--plant", "fmu", "--fmu", str(fmu))
        assert code == 3, s
        assert s["ended"]["how"] == "completed" and s["ended"]["as_asked"]
        assert not s["sil"]["passed"] and s["sil"]["max_abs_error"] > 1.0
        assert s["exit_code"] == {"value": 3, "meaning": EXIT_CODES[3]}
        assert json.loads((rec / "summary.json").read_text())["exit_code"]["value"] == 3
    code, s = _hil(model, work / "servo", tmp_path / "rec_ok", "--lockstep")
    assert code == 0 and s["sil"]["passed"] and s["sil"]["max_abs_error"] <= 1e-9
    assert s["exit_code"] == {"value": 0, "meaning": EXIT_CODES[0]}


@pytest.mark.slow
def test_an_end_that_a_fault_asked_for_is_0_and_bad_output_paths_are_one_line(
    servo, work, tmp_path
):
    model = tmp_path / "servo.json"
    model.write_text(servo.to_json())
    rec = tmp_path / "rec"
    code, s = _hil(model, work / "servo", rec, "--realtime", "--fault", "stop-plant:0.2")
    assert code == 0 and s["ended"] == {
        "how": "completed",
        "exit_reason": "duration (plant stopped)",
        "signal": None,
        "detail": s["ended"]["detail"],
        "as_asked": True,
    }
    assert "sil" not in s  # faults: nothing to compare
    # J = 0: the plant state becomes non-finite at the first step; the session still
    # stops both sides and says so
    code, s = _hil(model, work / "servo_j0", tmp_path / "rec_j0", "--lockstep", "--set", "J=0")
    assert code == 3 and s["ended"]["how"] == "error" and not s["ended"]["as_asked"]
    assert "non-finite" in s["ended"]["detail"] and s["target_returncode"] == 0
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    for flag, path, what in [
        ("--record", a_file, "is a file, a directory is expected"),
        ("--workdir", a_file, "is a file, a directory is expected"),
        ("--record", a_file / "sub", f"'{a_file}' is a file, not a directory"),
    ]:
        cmd = [sys.executable, "-m", "mbd.cli", "hil", str(model), "--bus", "virtual"]
        cmd += ["--duration", "0.1", flag, str(path)]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert proc.stderr.strip().count("\n") == 0 and f"{flag} '{path}': {what}" in proc.stderr
