"""``mbd xcp`` (pyxcp underneath) against the built target in lock-step on udp_multicast,
in a private network namespace.

References: the model's defaults and limits, the target's own CSV log (what each step
read and sent) and asammdf, which reads the MF4 that ``daq`` writes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from rt_support import Peer, limited_pi, read_log, start_target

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


def _daq_against_the_target(target, tmp_path, duration: float, interrupt_after=None):
    """Run ``mbd xcp daq`` of r, y, u and integral while a peer steps the lock-step
    target; with ``interrupt_after`` (s), Ctrl-C it once its MF4 exists and that much
    time has passed.  Returns (process, stdout, stderr, MF4 path, the target's log rows)."""
    import can
    import cantools

    log = tmp_path / "log.csv"
    stats = str(tmp_path / "s.json")
    proc = start_target(target.executable, "--lockstep", "--log", str(log), "--stats", stats)
    bus = can.Bus(interface="udp_multicast", channel="239.74.163.2", port=43113)
    peer = Peer(bus, cantools.database.load_file(str(target.dbc)))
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
    stop = threading.Event()

    def feed():
        k = 0
        while not stop.is_set() and daq.poll() is None:
            peer.send("pix_in0", r=1.0, y=0.001 * k)
            peer.recv("pix_out0", timeout=1.0)
            k += 1
            stop.wait(0.002)

    thread = threading.Thread(target=feed)
    try:
        thread.start()
        if interrupt_after is not None:
            end = time.monotonic() + 120
            while not mf4.exists() and daq.poll() is None and time.monotonic() < end:
                time.sleep(0.1)
            time.sleep(interrupt_after)
            daq.send_signal(signal.SIGINT)
        out, err = daq.communicate(timeout=120)
    finally:
        stop.set()
        thread.join()
        bus.shutdown()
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
    assert n > 100 and f"daq: {n} samples" in out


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
