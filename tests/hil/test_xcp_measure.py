"""``mbd hil --measure``: XCP DAQ of A2L MEASUREMENTs during a HIL session, into its
recording.

References: pyxcp (the master whose DAQ decoding produces the samples), asammdf (reads
the session's MF4 back), numpy's CSV reader, cantools (the units of the target's DBC,
which its A2L carries), and the session's own recording of what the
plant sent and applied (``signals.csv``): in lock-step, the controller's step k read the
plant's measurement k and its output k is what the plant applied, so the DAQ sample k of
each signal must equal row k of the recording.  Losses are checked against the target's
own counts (``daq_samples`` per DAQ list, ``dtos``) and the kernel's drop counter of the
master's socket (``/proc/net/udp``).
"""

from __future__ import annotations

import json
from pathlib import Path

import cantools
import numpy as np
import pytest
from stalled_reader import stall_reader

from mbd.calibration.xcp_master import A2lDescription, A2lEvent, A2lItem
from mbd.hil.bus import parse_bus
from mbd.hil.report import summarize
from mbd.hil.session import HilConfig, run_session
from mbd.hil.xcp_measure import (
    MeasureError,
    Measurement,
    XcpConnection,
    XcpMeasurer,
    parse_measure,
)

SIGNALS = ("theta_ref", "theta_meas", "w_meas", "u")


@pytest.mark.netns
@pytest.mark.slow
def test_four_signals_at_1_khz_for_5_s_equal_the_recording(servo, work):
    """The issue's check: 5000 samples per signal, increasing DAQ timestamps, values equal
    to the HIL recording, units from the A2L in the MF4."""
    from asammdf import MDF

    rec = work / "measure" / "rec"
    cfg = HilConfig(
        bus=parse_bus("udp_multicast"),
        duration=5.0,
        workdir=work / "servo",
        record_dir=rec,
        measure=[parse_measure(",".join(SIGNALS))],
        formats=("asc", "mf4"),
    )
    result = run_session(servo, cfg)
    assert result.exit_reason == "duration" and result.samples == 5000
    assert result.measured == {"step": 5000}
    assert result.frames["xcp_received"] >= 5000  # the DAQ packets were on the bus
    assert result.target_stats["xcp"]["dtos"] == 5000 and result.target_stats["xcp"]["errors"] == 0
    assert result.target_stats["xcp"]["daq_samples"] == [5000]
    summary = summarize(result)
    assert summary["measurement"] == {"step": {"measured": 5000, "sampled": 5000, "lost": 0}}
    frames = summary["frames"]  # XCP traffic is not counted as lost frames
    assert frames["sensor_frames_lost"] == 0 and frames["command_frames_lost"] == 0

    recorded = np.genfromtxt(rec / "signals.csv", delimiter=",", names=True)
    csv = np.genfromtxt(rec / "xcp_step.csv", delimiter=",", names=True)
    assert csv.dtype.names == ("target_time", *SIGNALS)
    mdf = MDF(rec / "recording.mf4")
    # the units the A2L gives are the DBC's (cantools reads it)
    dbc = cantools.database.load_file(str(work / "servo" / "target" / "servo.dbc"))
    units = {s.name: s.unit or "" for m in dbc.messages for s in m.signals}
    assert (units["theta_meas"], units["u"]) == ("rad", "V")
    for name in SIGNALS:
        channel = mdf.get(f"xcp_step.{name}")
        assert str(channel.unit) == units[name], name
        assert len(channel.samples) == 5000
        np.testing.assert_array_equal(channel.samples, recorded[name], err_msg=name)
        np.testing.assert_array_equal(channel.samples, result.trace[name], err_msg=name)
        np.testing.assert_array_equal(csv[name], recorded[name], err_msg=name)
        np.testing.assert_array_equal(channel.timestamps, csv["target_time"])
    t = csv["target_time"]
    assert np.all(np.diff(t) > 0)
    assert abs(result.trace["theta"][-1] - 1.0) < 0.05  # the loop really ran


def _stall_the_masters_reader(monkeypatch, stall: float) -> None:
    """Once the DAQ runs, give the master's socket the kernel's default receive buffer
    (what it had before mbd enlarged it) and hold pyxcp's reader thread ``stall`` seconds
    in its next read: the kernel drops what does not fit, as on a loaded machine."""
    started = XcpMeasurer.start

    def start(self) -> None:
        started(self)
        stall_reader(self.connection.bus, stall)

    monkeypatch.setattr(XcpMeasurer, "start", start)


@pytest.mark.netns
@pytest.mark.slow
def test_daq_samples_lost_in_real_time_are_counted_and_reported(servo, work, monkeypatch, capsys):
    """A real-time session whose XCP master's reader is held 0.5 s with a default-sized
    receive buffer: the kernel drops DAQ packets (its own counter of the socket says so),
    and the session reports the samples the target took and did not arrive: measured +
    lost equals the target's count of samples and of DTOs (one ODT per sample here); the
    recording holds the measured ones; summary.json and the report line say it."""
    from mbd.hil.cli import _print_text
    from mbd.hil.report import write_report

    _stall_the_masters_reader(monkeypatch, 0.5)
    rec = work / "measure_lost" / "rec"
    cfg = HilConfig(
        bus=parse_bus("udp_multicast"),
        duration=2.0,
        lockstep=False,
        workdir=work / "servo",
        record_dir=rec,
        measure=[parse_measure(",".join(SIGNALS))],
    )
    result = run_session(servo, cfg)
    assert result.exit_reason == "duration"
    assert result.frames["xcp_receive_drops"] > 0  # the kernel dropped frames: a real loss
    xcp = result.target_stats["xcp"]
    measured, lost = result.measured["step"], result.measured_lost["step"]
    assert lost > 0 and measured > 0
    assert measured + lost == xcp["daq_samples"][0] == xcp["dtos"] + xcp["dto_lost"]
    assert lost <= result.frames["xcp_receive_drops"]  # the kernel dropped other frames too
    assert len(np.genfromtxt(rec / "xcp_step.csv", delimiter=",", names=True)) == measured
    said = f"measured {measured} of {measured + lost} samples ({lost} lost)"
    assert any(said in e["text"] for e in result.events)
    summary = write_report(result, rec, plots=False)
    expected = {"step": {"measured": measured, "sampled": measured + lost, "lost": lost}}
    assert json.loads((rec / "summary.json").read_text())["measurement"] == expected
    capsys.readouterr()
    _print_text(summary)
    line = f"measured over XCP: {measured} of {measured + lost} DAQ samples ({lost} lost)"
    assert line in capsys.readouterr().out


@pytest.mark.netns
@pytest.mark.slow
def test_a_lockstep_measurement_is_lossless_with_its_reader_stalled(servo, work, monkeypatch):
    """Lock-step with the same stalled reader and default receive buffer: the plant waits
    for each step's DAQ sample, so nothing is dropped: every sample of every step, equal
    to the recording."""
    _stall_the_masters_reader(monkeypatch, 0.5)
    rec = work / "measure_stalled" / "rec"
    cfg = HilConfig(
        bus=parse_bus("udp_multicast"),
        duration=1.0,
        workdir=work / "servo",
        record_dir=rec,
        measure=[parse_measure("u")],
    )
    result = run_session(servo, cfg)
    assert result.exit_reason == "duration" and result.samples == 1000
    assert result.measured == {"step": 1000} and result.measured_lost == {"step": 0}
    assert result.frames["xcp_receive_drops"] == 0
    csv = np.genfromtxt(rec / "xcp_step.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(csv["u"], result.trace["u"])


def _a2l() -> A2lDescription:
    items = {
        "u": A2lItem("u", 0x1000, -12.0, 12.0, "V", False),
        "Kp": A2lItem("Kp", 0x2000, 0.0, 100.0, "", True),
    }
    events = (A2lEvent(0, "current", 1e-4), A2lEvent(1, "speed", 1e-3))
    return A2lDescription(Path("m.a2l"), "m", items, 0x7F0, 0x7F1, 64, 1e-4, events)


def test_measurements_are_checked_against_the_a2l_before_any_traffic():
    xcp = XcpConnection(_a2l(), parse_bus("virtual"))  # never opened by these checks
    m = XcpMeasurer("m", xcp, [parse_measure("u,Kp"), parse_measure("u@speed")], 1.0, 1e-4)
    assert m.daq == {"current": ("u", "Kp"), "speed": ("u",)}  # one list per event
    assert m.units == {"u": "V", "Kp": ""}
    with pytest.raises(MeasureError, match=r"model 'm': 'm.a2l' has no .* 'w'; it has Kp, u"):
        XcpMeasurer("m", xcp, [Measurement(("w",))], 1.0, 1e-4)
    with pytest.raises(MeasureError, match=r"no DAQ event 'fast'; it has current, speed"):
        XcpMeasurer("m", xcp, [parse_measure("u@fast")], 1.0, 1e-4)
    with pytest.raises(MeasureError, match="more than 50000000"):
        XcpMeasurer("m", xcp, [parse_measure("u,Kp")], 1e5, 1e-4)


@pytest.mark.parametrize("text", ["", "@speed", "u@", ",,"])
def test_a_malformed_measure_is_refused_in_one_line(text):
    with pytest.raises(MeasureError, match=r"expected NAME\[,NAME...\]\[@EVENT\]"):
        parse_measure(text)


@pytest.mark.netns
@pytest.mark.slow
def test_each_rate_group_of_the_cascade_is_measured_at_its_rate(work):
    """40 ms of ``scara_cascade_multirate`` in lock-step: the list on the 10 kHz current
    loop has 400 samples (its voltage u1 equal to what the plant applied), the one on the
    1 kHz speed loop 40, the one on the 500 Hz position loop 20, as the groups ran."""
    from mbd.catalog import load

    cascade = load("scara_cascade_multirate")
    cfg = HilConfig(
        bus=parse_bus("udp_multicast"),
        duration=0.04,
        workdir=work / "cascade",
        record_dir=work / "cascade" / "measure",
        measure=[parse_measure(m) for m in ("u1,u3@current", "i_ref1@speed", "v_ref1@position")],
    )
    result = run_session(cascade, cfg)
    assert result.exit_reason == "duration" and result.samples == 400
    runs = {g["name"]: g["runs"] for g in result.target_stats["groups"]}
    assert runs == {"current": 400, "speed": 40, "position": 20}
    assert result.measured == runs
    rec = result.record_dir
    current = np.genfromtxt(rec / "xcp_current.csv", delimiter=",", names=True)
    for name in ("u1", "u3"):
        np.testing.assert_array_equal(current[name], result.trace[name], err_msg=name)
    assert np.ptp(current["u3"]) > 1.0  # the voltages move: not a comparison of zeros
    speed = np.genfromtxt(rec / "xcp_speed.csv", delimiter=",", names=True)
    assert len(speed) == 40 and np.all(np.diff(speed["target_time"]) > 0)
    assert len(np.genfromtxt(rec / "xcp_position.csv", delimiter=",", names=True)) == 20


def test_xcp_on_the_virtual_bus_is_refused_in_one_line(servo, work):
    from mbd.hil.session import SessionConfigError

    cfg = HilConfig(
        bus=parse_bus("virtual"),
        duration=0.1,
        workdir=work / "servo",
        record_dir=work / "virtual_measure",
        measure=[parse_measure("u")],
    )
    with pytest.raises(SessionConfigError, match="virtual bus runs the controller in process"):
        run_session(servo, cfg)
