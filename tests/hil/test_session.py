"""HIL sessions: the servo loop's target executable against the plant simulator over
udp_multicast in a private network namespace (lock-step = SIL, real time, tuning, the
recording), and the SCARA cell's 10 s lock-step session against SIL."""

from __future__ import annotations

import json
import shutil
import subprocess

import can
import numpy as np
import pytest

from mbd.hil import session
from mbd.hil.bus import BusError, parse_bus
from mbd.hil.report import sil_reference, summarize
from mbd.hil.session import HilConfig, prepare_target, run_session, target_defaults
from mbd.hil.tuning import Tune
from mbd.simulation import ModelController

UDP = parse_bus("udp_multicast")


def _config(work, name, **kw) -> HilConfig:
    return HilConfig(
        bus=UDP, workdir=work / name, record_dir=work / name / kw.pop("rec", "rec"), **kw
    )


@pytest.mark.netns
def test_lockstep_session_matches_sil_and_records_everything(servo, work):
    result = run_session(servo, _config(work, "servo", duration=1.0))
    assert result.exit_reason == "duration" and result.target_returncode == 0
    assert result.samples == 1000
    sil = sil_reference(servo, 1.0, workdir=work / "servo" / "sil")
    summary = summarize(result, sil)
    assert summary["sil"]["passed"], summary["sil"]
    assert summary["sil"]["max_abs_error"] <= 1e-9
    checks = summary["parameters"]["checks"]
    assert summary["parameters"]["passed"] and [c["name"] for c in checks] == ["Kp", "Ki", "Kd"]
    assert all(c["code"] == c["model"] and c["source"] == "servo_rt --info" for c in checks)
    names = {s["name"] for s in summary["sil"]["signals"]}
    assert {"u", "theta", "w", "theta_meas", "w_meas"} <= names
    # a step response that settles: the closed loop really ran
    assert abs(result.trace["theta"][-1] - 1.0) < 0.05
    f = summary["frames"]
    assert f["sensor_frames_lost"] == 0 and f["command_frames_lost"] == 0
    assert result.frames["sensor_sent"] == 1000 and f["target"]["rx"] >= 1000
    assert summary["frames"]["end_to_end_latency_us"]["count"] >= 1000

    rec = result.record_dir
    meta = json.loads((rec / "session.json").read_text())
    assert meta["complete"] and meta["model_hash"] == servo.hash
    assert meta["parameters"]["Kp"] == 20.0 and "python-can" in meta["versions"]
    frames = list(can.ASCReader(str(rec / "frames.asc")))
    assert len(frames) == meta["frames"]
    sensors = [m for m in frames if m.arbitration_id == 0x100]
    assert len(sensors) == 1000 and all(not m.is_rx for m in sensors)
    commands = [m for m in frames if m.arbitration_id == 0x200]
    assert len(commands) == result.frames["command_received"] and all(m.is_rx for m in commands)
    rows = np.genfromtxt(rec / "signals.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(rows["u"], result.trace["u"])
    target_log = np.genfromtxt(rec / "target_log.csv", delimiter=",", names=True)
    # the target's own cycle log: its output u at step k is what the plant applied
    steps = target_log[target_log["watchdog"] == 0]
    np.testing.assert_array_equal(steps["u"][:1000], result.trace["u"])


def _edit_and_make(target_dir, name: str, old: str, new: str) -> None:
    """Change a default in the target tree's <model>_init() and rebuild the executable
    with the tree's own Makefile, as a user who edits a deployed tree would."""
    src = target_dir / "controller" / "servo.c"
    text = src.read_text()
    line = f"m->params.{name} = {old};"
    assert text.count(line) == 1, line
    src.write_text(text.replace(line, f"m->params.{name} = {new};"))
    subprocess.run(["make", "-s", "-C", str(target_dir)], check=True, capture_output=True)


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_the_target_reports_the_defaults_its_init_leaves(servo, work):
    target = prepare_target(servo, work / "defaults" / "target")
    assert target_defaults(target.executable) == {"Kp": 20.0, "Ki": 5.0, "Kd": 0.8}
    assert target.info["params"] == {"Kp": 20.0, "Ki": 5.0, "Kd": 0.8}
    _edit_and_make(target.outdir, "Kd", "0.8", "0.84")
    assert target_defaults(target.executable) == {"Kp": 20.0, "Ki": 5.0, "Kd": 0.84}


@pytest.mark.netns
@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_lockstep_session_fails_on_a_changed_target_default(servo, work, monkeypatch):
    def edited_target(system, target_dir):
        target = prepare_target(system, target_dir)
        _edit_and_make(target.outdir, "Kp", "20.0", "21.0")  # 5 %
        return target

    monkeypatch.setattr(session, "prepare_target", edited_target)
    result = run_session(servo, _config(work, "servo_edited", duration=0.5))
    assert result.exit_reason == "duration"
    s = summarize(result, sil_reference(servo, 0.5, workdir=work / "servo" / "sil"))
    bad = [c for c in s["parameters"]["checks"] if not c["passed"]]
    assert not s["parameters"]["passed"]
    assert [(c["name"], c["code"], c["model"]) for c in bad] == [("Kp", 21.0, 20.0)]
    assert "servo_rt --info holds 21.0, the model's value is 20.0" in bad[0]["message"]
    assert any("parameter check failed" in e["text"] for e in result.events)
    assert not s["sil"]["passed"]  # the target ran with its own default


def _assert_kp_tuned_at_0_4_s(result, servo):
    """Reference: the model's controller on the inputs the target saw, with Kp = 45 from
    0.4 s on, equals the target's commands; returns the trace and the step of the change."""
    tr, k_change = result.trace, round(0.4 / 0.001)
    ctrl = ModelController(servo.discrete)
    ctrl.reset(servo.discrete.x0, servo.p0)
    expected = []
    for k in range(len(tr.t)):
        if k == k_change:
            ctrl.p = servo.parameter_vector({"Kp": 45.0})
        u = np.array([tr["theta_ref"][k], tr["theta_meas"][k], tr["w_meas"][k]])
        expected.append(ctrl.step(u)[1][0])
    np.testing.assert_allclose(tr["u"], np.clip(expected, -12, 12), rtol=1e-12, atol=1e-12)
    return tr, k_change


@pytest.mark.netns
def test_live_tuning_takes_effect_at_the_next_step(servo, work):
    tune = Tune("Kp", 45.0, 0.4)
    result = run_session(servo, _config(work, "servo", rec="tune", duration=0.8, tuning=[tune]))
    assert result.exit_reason == "duration"
    (entry,) = result.tuning
    ack = entry["acknowledged"]
    assert ack is not None and ack["status"] == 0 and ack["value"] == 45.0
    assert result.target_stats["frames"]["calibration"] == 1
    tr, k_change = _assert_kp_tuned_at_0_4_s(result, servo)
    untuned = sil_reference(servo, 0.8, workdir=work / "servo" / "sil")
    assert np.array_equal(tr["u"][:k_change], untuned["u"][:k_change])
    assert not np.allclose(tr["u"][k_change + 1 :], untuned["u"][k_change + 1 : len(tr.t)])


@pytest.mark.netns
def test_live_tuning_over_xcp_takes_effect_at_the_next_step(servo, work):
    tune = Tune("Kp", 45.0, 0.4)
    cfg = _config(work, "servo", rec="xcp", duration=0.8, tuning=[tune], calibration="xcp")
    result = run_session(servo, cfg)
    assert result.exit_reason == "duration"
    (entry,) = result.tuning
    ack = entry["acknowledged"]
    assert entry["via"] == "xcp" and ack["status"] == 0 and ack["value"] == 45.0  # read back
    stats = result.target_stats
    assert stats["frames"]["calibration"] == 0 and stats["xcp"]["writes"] == 1
    assert stats["xcp"]["errors"] == 0
    _assert_kp_tuned_at_0_4_s(result, servo)


@pytest.mark.netns
def test_lockstep_session_with_the_plant_fmu_matches_sil(servo, work):
    result = run_session(servo, _config(work, "servo", rec="fmu", duration=0.5, plant="fmu"))
    assert result.exit_reason == "duration" and result.samples == 500
    assert result.trace.meta["source"].startswith("fmu ")
    s = summarize(result, sil_reference(servo, 0.5, workdir=work / "servo" / "sil"))
    assert s["sil"]["passed"] and s["sil"]["max_abs_error"] <= 1e-9, s["sil"]


@pytest.mark.slow
@pytest.mark.netns
def test_realtime_session_at_1khz_reports_statistics(servo, work):
    result = run_session(servo, _config(work, "servo", rec="rt", duration=10.0, lockstep=False))
    assert result.exit_reason == "duration"
    s = summarize(result, sil_reference(servo, 10.0, workdir=work / "servo" / "sil"))
    plant, target = s["timing"]["plant"], s["timing"]["target"]
    assert plant["wake_latency_us"]["count"] == 10000
    assert plant["exec_time_us"]["count"] == 10000
    assert target["wake_latency_us"]["count"] > 0  # its cycles: fewer when it skipped some
    assert target["overruns"] is not None and target["skipped_cycles"] is not None
    for stat in (plant["wake_latency_us"], target["wake_latency_us"]):
        assert stat["p50"] <= stat["p99"] <= stat["max"]
    assert s["frames"]["end_to_end_latency_us"]["count"] > 0
    assert s["frames"]["bus"]["can_fd_load"] > 0
    assert s["tracking"]["theta_meas"]["max_abs"] > 0
    assert "real time" in s["sil"]["tolerance"] and s["sil"]["samples"] == 10000
    json.dumps(s, default=float)  # the summary is plain data


@pytest.mark.slow
@pytest.mark.netns
def test_scara_10s_lockstep_session_matches_sil(work):
    from mbd.catalog import load

    scara = load("scara_pick_place")
    result = run_session(scara, _config(work, "scara", duration=10.0))
    assert result.exit_reason == "duration" and result.samples == 10000
    s = summarize(result, sil_reference(scara, 10.0, workdir=work / "scara" / "sil"))
    assert s["sil"]["passed"] and s["sil"]["max_abs_error"] <= 1e-9, s["sil"]
    assert {"u1", "u4", "q1_meas", "i4_meas"} <= {v["name"] for v in s["sil"]["signals"]}
    assert set(s["tracking"]) >= {"q1_meas", "q2_meas", "q3_meas", "q4_meas"}


def test_udp_multicast_is_refused_outside_a_private_namespace(servo, work, monkeypatch):
    monkeypatch.delenv("MBD_IN_NETNS", raising=False)
    with pytest.raises(BusError, match="private network namespace"):
        run_session(servo, _config(work, "servo", rec="refused", duration=0.1))


def test_missing_socketcan_interface_is_named(servo, work):
    with pytest.raises(BusError, match="'vcan9' does not exist.*ip link add dev vcan9"):
        run_session(servo, HilConfig(bus=parse_bus("socketcan:vcan9"), workdir=work / "servo"))


@pytest.mark.slow
@pytest.mark.netns
@pytest.mark.parametrize(
    "model", ["puma560_computed_torque", "diff_drive_tracking", "eps", "eps_lane_keeping"]
)
def test_library_loops_in_lockstep_match_sil(model, work):
    from mbd.catalog import load

    system = load(model)
    result = run_session(system, _config(work, model, duration=0.2))
    assert result.exit_reason == "duration"
    assert result.samples == round(0.2 / system.discrete.Ts)
    s = summarize(result, sil_reference(system, 0.2, workdir=work / model / "sil"))
    assert s["sil"]["passed"] and s["sil"]["max_abs_error"] <= 1e-9, s["sil"]
