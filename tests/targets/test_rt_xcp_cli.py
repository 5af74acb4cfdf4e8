"""``mbd xcp`` (pyxcp underneath) against the built target in lock-step on udp_multicast,
in a private network namespace.

References: the model's defaults and limits, the target's own CSV log (what each step
read and sent), its statistics (the DAQ samples it took) and asammdf, which reads the MF4
that ``daq`` writes.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from rt_support import Peer, limited_pi, read_log, start_target
from stalled_reader import stall_reader

pytestmark = pytest.mark.netns
BUILD_DIR = "MBD_XCP_CLI_TEST_BUILD"


@pytest.fixture(scope="module")
def target(tmp_path_factory):
    from mbd.targets.posix.build import build

    shared = os.environ.get(BUILD_DIR)
    outdir = Path(shared) if shared else tmp_path_factory.mktemp("pix_cli")
    result = build(limited_pi(), outdir)
    os.environ[BUILD_DIR] = str(outdir)
    return result


def mbd(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mbd.cli", "xcp", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "MBD_IN_NETNS": "1"},
    )


def test_info_upload_download(target, tmp_path):
    proc = start_target(target.executable, "--lockstep", "--stats", str(tmp_path / "s.json"))
    try:
        out = mbd(str(target.outdir), "--bus", "udp_multicast", "info")
        assert out.returncode == 0, out.stderr
        assert "GET_ID 'pix'" in out.stdout
        assert "Kp = 2.0 N m/rad [0.0, 10.0]" in out.stdout
        assert "Ki = 0.5 [0.0, 5.0]" in out.stdout
        out = mbd(str(target.a2l), "--bus", "udp_multicast", "download", "Kp=7.5")
        assert out.returncode == 0, out.stderr
        out = mbd(str(target.a2l), "--bus", "udp_multicast", "upload", "Kp")
        assert out.stdout.strip() == "Kp = 7.5 N m/rad"
        out = mbd(str(target.a2l), "--bus", "udp_multicast", "download", "Kp=12")
        assert out.returncode == 1
        assert "ERR_OUT_OF_RANGE" in out.stderr and "[0.0, 10.0]" in out.stderr
        assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1
        out = mbd(str(target.a2l), "--bus", "udp_multicast", "upload", "Kp")
        assert out.stdout.strip() == "Kp = 7.5 N m/rad"  # unchanged by the refused write
        out = mbd(str(target.a2l), "--bus", "udp_multicast", "download", "u=1")
        assert out.returncode == 1 and "no CHARACTERISTIC 'u'" in out.stderr
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 0


def _feeding_peer(target, done):
    """A peer that sends the target's sensor frames and waits for its outputs, until
    ``done()``: (start, stop) of its thread."""
    import can
    import cantools

    bus = can.Bus(interface="udp_multicast", channel="239.74.163.2", port=43113)
    peer = Peer(bus, cantools.database.load_file(str(target.dbc)))
    stop = threading.Event()

    def feed():
        k = 0
        while not stop.is_set() and not done():
            peer.send("pix_in0", r=1.0, y=0.001 * k)
            peer.recv("pix_out0", timeout=1.0)
            k += 1
            stop.wait(0.002)

    thread = threading.Thread(target=feed)

    def end():
        stop.set()
        thread.join()
        bus.shutdown()

    return thread.start, end


def _daq_against_the_target(target, tmp_path, duration: float, interrupt_after=None):
    """Run ``mbd xcp daq`` of r, y, u and integral while a peer steps the lock-step
    target; with ``interrupt_after`` (s), Ctrl-C it once its MF4 exists and that much
    time has passed.  Returns (process, stdout, stderr, MF4 path, the target's log rows)."""
    log = tmp_path / "log.csv"
    stats = str(tmp_path / "s.json")
    proc = start_target(target.executable, "--lockstep", "--log", str(log), "--stats", stats)
    mf4 = tmp_path / "daq.mf4"
    daq = subprocess.Popen(
        [sys.executable, "-m", "mbd.cli", "xcp", str(target.outdir), "--bus", "udp_multicast"]
        + ["--timeout", "5"]
        + ["daq", "r,y,u,integral", "--duration", str(duration), "--out", str(mf4)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "MBD_IN_NETNS": "1"},
    )
    start, end_feeding = _feeding_peer(target, lambda: daq.poll() is not None)
    try:
        start()
        if interrupt_after is not None:
            end = time.monotonic() + 120
            while not mf4.exists() and daq.poll() is None and time.monotonic() < end:
                time.sleep(0.1)
            time.sleep(interrupt_after)
            daq.send_signal(signal.SIGINT)
        out, err = daq.communicate(timeout=120)
    finally:
        end_feeding()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 0
    return daq, out, err, mf4, [r for r in read_log(log) if r["watchdog"] == 0]


def _assert_consecutive_steps_of_the_log(mdf, rows) -> int:
    """The DAQ samples are consecutive steps of the log (it starts after the connect)."""
    u = mdf.get("u")
    assert str(u.unit) == "N m"
    n = len(u.samples)
    assert np.all(np.diff(u.timestamps) > 0)
    first = next(i for i, r in enumerate(rows) if r["y"] == mdf.get("y").samples[0])
    window = rows[first : first + n]
    assert len(window) == n
    for name in ("r", "y", "u"):
        np.testing.assert_array_equal(mdf.get(name).samples, [r[name] for r in window])
    return n


def test_daq_writes_an_mf4_equal_to_the_log(target, tmp_path):
    from asammdf import MDF

    daq, out, err, mf4, rows = _daq_against_the_target(target, tmp_path, duration=6)
    assert daq.returncode == 0, err
    n = _assert_consecutive_steps_of_the_log(MDF(mf4), rows)
    assert n > 100 and f"daq: measured {n} samples, losses unknown (the timestamps" in out
    # a lock-step target steps when the peer sends, not on its 10 ms period: the packets
    # cannot tell a lost sample, and the MF4 says so too
    assert f"mbd xcp daq: measured {n} samples, losses unknown" in MDF(mf4).header.comment


def test_an_interrupted_daq_keeps_what_it_measured(target, tmp_path):
    """Ctrl-C in the middle of a 60 s DAQ: exit 130, and the MF4 holds the samples up
    to the interrupt, equal to the target's log."""
    from asammdf import MDF

    daq, _, err, mf4, rows = _daq_against_the_target(
        target, tmp_path, duration=60, interrupt_after=2.0
    )
    assert daq.returncode == 130, err
    assert "Traceback" not in err
    assert _assert_consecutive_steps_of_the_log(MDF(mf4), rows) > 100
    assert not list(tmp_path.glob(".daq*"))  # no temporary file left beside it


def _stall_the_masters_reader(monkeypatch, stall: float) -> None:
    """Once the DAQ runs, give the master's socket the kernel's default receive buffer
    (what it had before mbd enlarged it) and hold its reader ``stall`` seconds in its next
    read: the kernel drops what does not fit, as on a loaded machine."""
    import mbd.hil.bus
    from mbd.calibration.xcp_master import XcpSession

    opened, buses = mbd.hil.bus.open_bus, []

    def open_bus(spec):
        buses.append(opened(spec))
        return buses[-1]

    started = XcpSession.start_daq

    def start_daq(self, lists):
        measured = started(self, lists)
        (bus,) = buses
        stall_reader(bus, stall)
        return measured

    monkeypatch.setattr(mbd.hil.bus, "open_bus", open_bus)
    monkeypatch.setattr(XcpSession, "start_daq", start_daq)


@pytest.mark.slow
def test_daq_of_a_real_time_target_counts_what_a_stalled_reader_lost(
    target, tmp_path, monkeypatch, capsys
):
    """The target on its 10 ms clock, the master's reader held 1.5 s with a small receive
    buffer: the kernel drops DTOs, and the gaps in the target's timestamps count them.
    Measured + lost is the samples the target took (its statistics' daq_samples: the
    buffer keeps the first ones, nothing is stalled at the end), and at most the ticks an
    overrun passed over; the MF4 holds the measured ones and its header says the same line."""
    from asammdf import MDF

    from mbd.cli import main

    _stall_the_masters_reader(monkeypatch, 1.5)
    monkeypatch.setenv("MBD_IN_NETNS", "1")
    stats = tmp_path / "s.json"
    proc = start_target(target.executable, "--stats", str(stats))
    mf4 = tmp_path / "daq.mf4"
    finished = threading.Event()
    start, end_feeding = _feeding_peer(target, finished.is_set)
    try:
        start()
        time.sleep(0.3)  # sensor frames present: control, and with it DAQ, runs
        args = ["xcp", str(target.outdir), "--bus", "udp_multicast", "--timeout", "5"]
        status = main(args + ["daq", "r,y,u,integral", "--duration", "4", "--out", str(mf4)])
    finally:
        finished.set()
        end_feeding()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 0
    out = capsys.readouterr().out
    assert status == 0, out
    stats = json.loads(stats.read_text())
    sampled = stats["xcp"]["daq_samples"][0]
    measured = len(MDF(mf4).get("u").samples)
    said = re.search(r"daq: (measured (\d+) of (\d+) samples \((\d+) lost\)) of r, y, u", out)
    assert said, out
    assert int(said[2]) == measured and int(said[3]) == measured + int(said[4])
    # the gaps are the samples that did not come, and the ticks an overrun passed over
    # (the target's default policy), which sampled nothing
    lost = int(said[4])
    assert 0 < sampled - measured <= lost <= sampled - measured + stats["skipped_cycles"]
    assert f"<TX>mbd xcp daq: {said[1]}</TX>" in MDF(mf4).header.comment
