"""The SocketCAN backend against a real vcan0 (run inside the VM of tools/vcan-vm by
tests/run_socketcan.sh): the same exchange as on udp_multicast, with a python-can
socketcan peer.  Guest CPUs are emulated, so only behaviour is checked, never timing."""

from __future__ import annotations

import json
import os
import signal
import time

import numpy as np
import pytest
from rt_support import Peer, read_log, reference_outputs, start_target

pytestmark = pytest.mark.socketcan
CHANNEL = os.environ.get("MBD_VCAN", "vcan0")


@pytest.fixture
def can_peer(pi_target):
    import can
    import cantools

    if not os.path.exists(f"/sys/class/net/{CHANNEL}"):
        pytest.skip(f"no {CHANNEL}: run tests/run_socketcan.sh (boots a VM with vcan)")
    bus = can.Bus(interface="socketcan", channel=CHANNEL, fd=True)
    try:
        yield Peer(bus, cantools.database.load_file(str(pi_target.dbc)))
    finally:
        bus.shutdown()


def test_socketcan_lockstep_matches_model(pi_target, pi_system, can_peer, tmp_path):
    stats = tmp_path / "stats.json"
    proc = start_target(
        pi_target.executable,
        "--bus",
        "socketcan",
        "--channel",
        CHANNEL,
        "--lockstep",
        "--stats",
        str(stats),
        ready_timeout=120,
    )
    inputs = [[0.3 * k - 1.0, 0.1 * k] for k in range(10)]
    got = []
    try:
        can_peer.send_raw(0x7FF, b"\x01", is_extended_id=False)  # unknown ID
        for r, y in inputs:
            can_peer.send("pi_in0", r=r, y=y)
            reply = can_peer.recv("pi_out0", timeout=30)
            assert reply is not None
            got.append(reply["u"])
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(120) == 0
    np.testing.assert_allclose(got, reference_outputs(pi_system, inputs), rtol=0, atol=1e-12)
    s = json.loads(stats.read_text())
    assert s["bus"]["backend"] == "socketcan" and s["bus"]["can_fd"] is True
    assert s["steps"] == len(inputs) and s["frames"]["unknown_id"] == 1
    assert s["exit"]["signal"] == "SIGTERM"


def test_socketcan_realtime_exchange_and_statistics(pi_target, pi_system, can_peer, tmp_path):
    stats, log = tmp_path / "stats.json", tmp_path / "log.csv"
    proc = start_target(
        pi_target.executable,
        "--bus",
        "socketcan",
        "--channel",
        CHANNEL,
        "--period",
        "0.05",
        "--watchdog",
        "1000",
        "--stats",
        str(stats),
        "--log",
        str(log),
        ready_timeout=120,
    )
    got = []
    try:
        end = time.monotonic() + 5.0
        while time.monotonic() < end:
            can_peer.send("pi_in0", r=1.0, y=0.25)
            reply = can_peer.recv("pi_out0", timeout=0.5)
            if reply is not None:
                got.append(reply["u"])
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(120) == 0
    control = [u for u in got if u != 0.25]
    assert len(control) >= 3
    want = reference_outputs(pi_system, [[1.0, 0.25]] * len(control))
    np.testing.assert_allclose(control, want, rtol=0, atol=1e-12)
    s = json.loads(stats.read_text())
    assert s["wake_latency_us"]["count"] == s["cycles"] > 0
    assert s["frames"]["tx"] == s["cycles"] + 1 and s["exit"]["signal"] == "SIGINT"
    rows = read_log(log)
    assert len(rows) == s["log"]["records"] and rows[-1]["u"] == 0.25


def test_socketcan_classic_bus_refuses_an_fd_dbc(pi_target, can_peer):
    import subprocess

    proc = subprocess.run(
        [str(pi_target.executable), "--bus", "socketcan", "--channel", CHANNEL, "--no-fd"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1
    assert "the DBC sends CAN FD frames (0x200, 8 bytes) but the bus has CAN FD off" in proc.stderr


def test_socketcan_xcp_calibration_and_daq_with_pyxcp(pi_target, pi_system, can_peer, tmp_path):
    """pyxcp as the master over python-can's socketcan: GET_ID, SHORT_UPLOAD of every
    CHARACTERISTIC (the model's defaults), a DOWNLOAD that acts at the next step, a DAQ
    list of the step's output and state."""
    import logging
    import struct
    import types

    from pyxcp.config import General, Transport
    from pyxcp.daq_stim import DaqList, DaqOnlinePolicy
    from pyxcp.master import Master
    from traitlets.config import Config

    from mbd.calibration.a2l import a2l_entries
    from mbd.calibration.elf import ElfImage

    with ElfImage(pi_target.executable) as image:
        where = {e.name: e.address for e in a2l_entries(pi_system, pi_target.layout, image)}

    class Collect(DaqOnlinePolicy):
        def initialize(self):
            self.rows = []

        def on_daq_list(self, daq_list, timestamp0, timestamp1, payload):
            self.rows.append(list(payload))

        def finalize(self):
            pass

    collect = Collect(
        [DaqList("step", 0, False, True, [(n, where[n], 0, "F64") for n in ("u", "integral")])],
        logger=logging.getLogger("pyxcp.daq_stim"),
    )
    collect.pid_off = False
    c = Config()
    c.General.disable_error_handling = True
    c.Transport.layer = "CAN"
    c.Transport.timeout = 10.0  # emulated guest CPUs
    c.Transport.Can.interface = "socketcan"
    c.Transport.Can.channel = CHANNEL
    c.Transport.Can.can_id_master = 0x7F0
    c.Transport.Can.can_id_slave = 0x7F1
    c.Transport.Can.fd = True
    config = types.SimpleNamespace(general=General(config=c), transport=Transport(config=c))
    stats = tmp_path / "stats.json"
    proc = start_target(
        pi_target.executable,
        *("--bus", "socketcan", "--channel", CHANNEL, "--lockstep", "--stats", str(stats)),
        ready_timeout=120,
    )
    inputs = [[0.3 * k - 1.0, 0.1 * k] for k in range(8)]
    got = []
    try:
        with Master("can", config, policy=collect) as x:
            x.connect()
            assert x.identifier(1) == "pi"
            for name, value in (("Kp", 2.0), ("Ki", 0.5)):
                assert struct.unpack("<d", bytes(x.shortUpload(8, where[name], 0))) == (value,)
            collect.setup()
            collect.start()
            for k, (r, y) in enumerate(inputs):
                if k == 4:
                    x.setMta(where["Kp"])
                    x.download(struct.pack("<d", 3.0))
                can_peer.send("pi_in0", r=r, y=y)
                reply = can_peer.recv("pi_out0", timeout=30)
                assert reply is not None
                got.append(reply["u"])
            end = time.monotonic() + 30
            while len(collect.rows) < len(inputs) and time.monotonic() < end:
                time.sleep(0.1)
            collect.stop()
            x.disconnect()
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(120) == 0
    d = pi_system.discrete
    z, want = d.x0, []
    for k, u in enumerate(inputs):
        p = [2.0 if k < 4 else 3.0, 0.5]
        want.append(min(max(float(d.G(z, u, p)[0]), -5.0), 5.0))
        z = np.array(d.F(z, u, p)).ravel()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert [row[0] for row in collect.rows] == got
    s = json.loads(stats.read_text())
    assert s["bus"]["backend"] == "socketcan" and s["xcp"]["writes"] == 1
