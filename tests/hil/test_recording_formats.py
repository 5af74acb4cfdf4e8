"""BLF and MF4 recordings, read back by readers no one here wrote.

python-can's ASCReader and BLFReader, asammdf's MDF (and python-can's MF4Reader on the
bus logging group), cantools for the decoded values; a session killed with SIGKILL
leaves files that load and hold a prefix of the ASC log.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time

import asammdf
import can
import cantools
import numpy as np
import pytest

from mbd.hil.bus import NETNS_ENV, netns_command, parse_bus
from mbd.hil.recording_formats import BlfLog, Mf4Log, RecordingFormatError, parse_formats
from mbd.hil.session import HilConfig, run_session

DBC = """VERSION ""
NS_ :
BS_:
BU_: plant ctrl
BO_ 256 sensors: 16 plant
 SG_ angle : 0|64@1- (1,0) [-3.5|3.5] "rad" ctrl
 SG_ speed : 64|64@1- (1,0) [-100|100] "rad/s" ctrl
BO_ 2147484160 status: 8 ctrl
 SG_ count : 0|16@1+ (1,0) [0|65535] "" plant
 SG_ volts : 16|16@1- (0.01,0) [-300|300] "V" plant
SIG_VALTYPE_ 256 angle : 2;
SIG_VALTYPE_ 256 speed : 2;
"""


def _same_frames(got, want, *, t_tol=2e-6) -> None:
    """Frame for frame: identifier, format, direction, data, and time since the first."""
    assert len(got) == len(want)
    g0, w0 = got[0].timestamp, want[0].timestamp
    for i, (g, w) in enumerate(zip(got, want)):
        assert g.arbitration_id == w.arbitration_id, i
        assert g.is_extended_id == w.is_extended_id, i
        assert g.is_fd == w.is_fd and g.bitrate_switch == w.bitrate_switch, i
        assert g.is_rx == w.is_rx, i
        assert bytes(g.data) == bytes(w.data), i
        assert abs((g.timestamp - g0) - (w.timestamp - w0)) <= t_tol, i


def _mdf_frames(path) -> list[can.Message]:
    """The raw frames of an MF4 file, through asammdf's channel API only."""
    mdf = asammdf.MDF(str(path))
    try:
        get = {
            f: mdf.get(f"CAN_DataFrame.{f}", raw=True)
            for f in ("ID", "IDE", "DataLength", "DataBytes", "Dir", "EDL", "BRS")
        }
        ts = get["ID"].timestamps
        start = mdf.header.start_time.timestamp()
        return [
            can.Message(
                timestamp=start + ts[i],
                arbitration_id=int(get["ID"].samples[i]),
                is_extended_id=bool(get["IDE"].samples[i]),
                data=bytes(get["DataBytes"].samples[i][: get["DataLength"].samples[i]]),
                is_rx=get["Dir"].samples[i] == 0,
                is_fd=bool(get["EDL"].samples[i]),
                bitrate_switch=bool(get["BRS"].samples[i]),
            )
            for i in range(len(ts))
        ]
    finally:
        mdf.close()


def test_parse_formats_always_keeps_asc_and_names_a_bad_one():
    assert parse_formats("mf4,blf") == ("asc", "blf", "mf4")
    assert parse_formats("ASC") == ("asc",)
    with pytest.raises(RecordingFormatError, match=r"recording formats 'asc,csvx': csvx; choose"):
        parse_formats("asc,csvx")


def test_blf_and_mf4_writers_read_back_frame_for_frame(tmp_path):
    db = cantools.database.load_string(DBC, "dbc")
    rng = np.random.default_rng(3)
    t0 = time.time()
    frames = []
    for k in range(300):
        if k % 3 == 2:
            fid, ext, fd = 0x7F1, False, False  # no DBC message: raw only
            data = bytes(rng.integers(0, 256, 8, dtype=np.uint8))
        elif k % 3:
            fid, ext, fd = 0x200, True, False
            data = db.encode_message(
                "status", {"count": k, "volts": round(float(rng.uniform(-300, 300)), 2)}
            )
        else:
            fid, ext, fd = 0x100, False, True
            values = {"angle": float(rng.uniform(-3, 3)), "speed": float(rng.normal())}
            data = db.encode_message("sensors", values)
        frames.append(
            can.Message(
                timestamp=t0 + 1e-3 * k + 1e-7,
                arbitration_id=fid,
                is_extended_id=ext,
                is_fd=fd,
                bitrate_switch=fd,
                is_rx=bool(k % 2),
                data=data,
            )
        )
    rows = [(1e-3 * k, rng.normal(size=2)) for k in range(120)]
    blf = BlfLog(tmp_path / "frames.blf")
    mf4 = Mf4Log(tmp_path / "rec.mf4", db, ["x", "v"], {"x": "m", "v": "m/s"}, min_interval=0)
    for k, m in enumerate(frames):
        blf.frame(m)
        mf4.frame(m)
        if k < len(rows):
            mf4.row(*rows[k])
        if k % 50 == 49:
            blf.flush()
            mf4.flush()
    blf.close()
    mf4.close()
    assert mf4.error is None
    _same_frames(list(can.BLFReader(str(tmp_path / "frames.blf"))), frames)
    _same_frames(_mdf_frames(tmp_path / "rec.mf4"), frames)
    _same_frames(list(can.MF4Reader(str(tmp_path / "rec.mf4"))), frames)  # a second reader

    mdf = asammdf.MDF(str(tmp_path / "rec.mf4"))
    try:
        for name, unit, pick in (("x", "m", 0), ("v", "m/s", 1)):
            s = mdf.get(name)
            assert s.unit == unit
            np.testing.assert_array_equal(s.samples, [r[1][pick] for r in rows])
            np.testing.assert_array_equal(s.timestamps, [r[0] for r in rows])
        for msg_name, fid in (("sensors", 0x100), ("status", 0x200)):
            msg = db.get_message_by_name(msg_name)
            mine = [m for m in frames if m.arbitration_id == fid]
            for sig in msg.signals:
                s = mdf.get(f"{msg_name}.{sig.name}")
                assert s.unit == (sig.unit or "")
                want = [msg.decode(m.data, decode_choices=False)[sig.name] for m in mine]
                np.testing.assert_allclose(s.samples, want, rtol=0, atol=0)
                start = mdf.header.start_time.timestamp()
                got = s.timestamps + start  # on the recording's wall clock
                np.testing.assert_allclose(got, [m.timestamp for m in mine], rtol=0, atol=1e-5)
    finally:
        mdf.close()


def _csv_rows(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(v) for v in r] for r in rows[1:]])


@pytest.mark.netns
def test_session_blf_equals_asc_and_mf4_holds_every_signal(servo, work):
    cfg = HilConfig(
        bus=parse_bus("udp_multicast"),
        duration=0.5,
        workdir=work / "servo",
        record_dir=work / "servo" / "formats",
        formats=("asc", "blf", "mf4"),
    )
    result = run_session(servo, cfg)
    assert result.exit_reason == "duration"
    rec = result.record_dir
    asc = list(can.ASCReader(str(rec / "frames.asc")))
    assert len(asc) > 1000
    _same_frames(list(can.BLFReader(str(rec / "frames.blf"))), asc)
    _same_frames(_mdf_frames(rec / "recording.mf4"), asc, t_tol=2e-6)
    header, data = _csv_rows(rec / "signals.csv")
    db = cantools.database.load_file(str(work / "servo" / "target" / "hil_bus.dbc"))
    mdf = asammdf.MDF(str(rec / "recording.mf4"))
    try:
        plant = next(g for g in mdf.groups if g.channel_group.acq_name == "plant")
        index = mdf.groups.index(plant)
        names = [c.name for c in plant.channels if c.name != "time"]
        assert names == header[1:]
        units = {s.name: s.unit for s in (*servo.continuous.states, *servo.continuous.outputs)}
        units |= {s.name: s.unit for s in (*servo.discrete.outputs, *servo.inputs)}
        for j, name in enumerate(header[1:], start=1):
            s = mdf.get(name, group=index)
            assert s.unit == units[name], name
            np.testing.assert_array_equal(s.samples, data[:, j])  # every sample, exactly
            np.testing.assert_array_equal(s.timestamps, data[:, 0])
        for msg in db.messages:
            mine = [m for m in asc if m.arbitration_id == msg.frame_id]
            for sig in msg.signals:
                s = mdf.get(f"{msg.name}.{sig.name}")
                assert s.unit == (sig.unit or "")
                want = [msg.decode(m.data, decode_choices=False)[sig.name] for m in mine]
                np.testing.assert_array_equal(s.samples, np.array(want, dtype=float))
    finally:
        mdf.close()


def _descendants(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-e", "-o", "pid=,ppid=,comm="], capture_output=True, text=True)
    children: dict[int, list[tuple[int, str]]] = {}
    for line in out.stdout.splitlines():
        p, pp, comm = line.split(None, 2)
        children.setdefault(int(pp), []).append((int(p), comm))
    found, todo = [], [pid]
    while todo:
        for child, comm in children.get(todo.pop(), []):
            found.append((child, comm))
            todo.append(child)
    return found


@pytest.mark.slow
def test_a_session_killed_by_sigkill_leaves_blf_and_mf4_that_load(servo, work, tmp_path):
    if netns_command() is None:
        pytest.skip("unshare -n is not permitted here")
    model = tmp_path / "servo.json"
    model.write_text(servo.to_json())
    rec = tmp_path / "rec"
    env = {k: v for k, v in os.environ.items() if k != NETNS_ENV}  # it makes its namespace
    cmd = [sys.executable, "-m", "mbd.cli", "hil", str(model), "--bus", "udp_multicast"]
    cmd += ["--duration", "600", "--workdir", str(work / "servo_kill"), "--record", str(rec)]
    cmd += ["--format", "asc,blf,mf4", "--no-plots", "--no-sil"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        end = time.monotonic() + 300
        while time.monotonic() < end and proc.poll() is None:
            mf4 = rec / "recording.mf4"
            if mf4.exists() and mf4.stat().st_size > 200_000:  # several rewrites done
                break
            time.sleep(0.2)
        else:
            pytest.fail(f"the session did not record: {proc.communicate(timeout=60)}")
        session = next(p for p, comm in _descendants(proc.pid) if comm.startswith("python"))
        os.kill(session, signal.SIGKILL)
        proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    asc = list(can.ASCReader(str(rec / "frames.asc")))
    blf = list(can.BLFReader(str(rec / "frames.blf")))
    frames = _mdf_frames(rec / "recording.mf4")
    assert 0 < len(frames) <= len(asc) and 0 < len(blf) <= len(asc)
    _same_frames(blf, asc[: len(blf)])  # up to the last flush, frame for frame
    _same_frames(frames, asc[: len(frames)])
    header, data = _csv_rows(rec / "signals.csv")
    mdf = asammdf.MDF(str(rec / "recording.mf4"))
    try:
        s = mdf.get(header[1], group=len(mdf.groups) - 1)
        assert 0 < len(s.samples) <= len(data)
        np.testing.assert_array_equal(s.samples, data[: len(s.samples), 1])
    finally:
        mdf.close()


def test_opening_a_bus_leaves_asammdf_out_and_mf4_still_records(tmp_path):
    """python-can's own MF4 support would import asammdf (with pandas and SymPy) into every
    process that opens a bus; :func:`mbd.hil.bus.python_can` keeps it out until an MF4
    recording needs it, and the recording is then complete (asammdf reads it back)."""
    script = f"""
import sys
from mbd.hil.bus import open_bus, parse_bus
bus = open_bus(parse_bus("virtual"))
bus.shutdown()
loaded = sorted(m for m in ("asammdf", "pandas", "sympy") if m in sys.modules)
assert loaded == [], loaded
import can, cantools
from mbd.hil.recording_formats import Mf4Log
db = cantools.database.load_string({DBC!r}, "dbc")
log = Mf4Log({str(tmp_path / "rec.mf4")!r}, db, ["x"], {{"x": "m"}}, min_interval=0)
log.frame(can.Message(timestamp=1.0, arbitration_id=0x7F1, is_extended_id=False, data=b"12345678"))
log.row(0.0, [0.5])
log.row(1e-3, [0.25])
log.close()
assert log.error is None, log.error
"""
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    mdf = asammdf.MDF(tmp_path / "rec.mf4")
    x = mdf.get("x")
    assert list(x.samples) == [0.5, 0.25] and str(x.unit) == "m"
