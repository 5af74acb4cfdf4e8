"""The XCP slave of the built target against pyxcp, a master no one here wrote, over
python-can's udp_multicast in a private network namespace.

References: pyxcp (the master: CONNECT, GET_ID, SHORT_UPLOAD, SET_MTA + DOWNLOAD, dynamic
DAQ), pya2ldb (reads the A2L's names, addresses and limits), the controller's own CasADi
functions F and G (what a step must compute with the parameters it had), the target's CSV
log (what each step read and sent), and the error codes of ASAM MCD-1 XCP as pyxcp names
them (``pyxcp.types.XcpError``).
"""

from __future__ import annotations

import json
import logging
import os
import signal
import struct
import time
import types
from pathlib import Path

import numpy as np
import pya2l
import pytest
from rt_support import Peer, limited_pi, read_log, start_target

from mbd.system import System

pytestmark = pytest.mark.netns

CHANNEL, PORT = "239.74.163.2", 43113
BUILD_DIR = "MBD_XCP_TEST_BUILD"


@pytest.fixture(scope="module")
def xcp_system() -> System:
    return limited_pi()


@pytest.fixture(scope="module")
def xcp_target(xcp_system, tmp_path_factory):
    """``pix_rt`` built once (shared with the namespace re-runs through the environment)."""
    from mbd.targets.posix.build import build

    shared = os.environ.get(BUILD_DIR)
    outdir = Path(shared) if shared else tmp_path_factory.mktemp("pix_target")
    result = build(xcp_system, outdir)
    os.environ[BUILD_DIR] = str(outdir)
    return result


@pytest.fixture
def a2l(xcp_target, capfd):
    """Characteristics and measurements as pya2ldb reads them: name -> (address, lo, hi)."""
    import pya2l.model as model

    session = pya2l.import_a2l(
        str(xcp_target.a2l), in_memory=True, progress_bar=False, loglevel="ERROR"
    )
    chars = {
        c.name: (c.address, c.lowerLimit, c.upperLimit) for c in session.query(model.Characteristic)
    }
    meas = {m.name: m.ecu_address.address for m in session.query(model.Measurement)}
    capfd.readouterr()
    return types.SimpleNamespace(characteristics=chars, measurements=meas)


@pytest.fixture
def peer(xcp_target):
    import can
    import cantools

    if os.environ.get("MBD_IN_NETNS") != "1":
        yield None
        return
    bus = can.Bus(interface="udp_multicast", channel=CHANNEL, port=PORT)
    try:
        yield Peer(bus, cantools.database.load_file(str(xcp_target.dbc)))
    finally:
        bus.shutdown()


def master(policy=None):
    """A pyxcp master on python-can's udp_multicast, XCP on CAN FD with the A2L's ids."""
    from pyxcp.config import General, Transport
    from pyxcp.master import Master
    from traitlets.config import Config

    c = Config()
    c.General.disable_error_handling = True  # an error packet raises, no retries
    c.Transport.layer = "CAN"
    c.Transport.timeout = 2.0
    c.Transport.Can.interface = "udp_multicast"
    c.Transport.Can.channel = CHANNEL
    c.Transport.Can.Udp_Multicast.port = PORT
    c.Transport.Can.can_id_master = 0x7F0
    c.Transport.Can.can_id_slave = 0x7F1
    c.Transport.Can.fd = True
    config = types.SimpleNamespace(general=General(config=c), transport=Transport(config=c))
    return Master("can", config, policy=policy)


def error_name(exc) -> str:
    return str(exc.get_error_code())


def step(peer, r: float, y: float) -> float:
    peer.send("pix_in0", r=r, y=y)
    reply = peer.recv("pix_out0")
    assert reply is not None, "no command frame for a complete sensor set"
    return reply["u"]


def reference(system, inputs, params) -> list[float]:
    """u_k of the model with parameters params[k] at step k."""
    d = system.discrete
    z, out = d.x0, []
    for u, p in zip(inputs, params):
        out.append(float(d.G(z, u, p)[0]))
        z = np.array(d.F(z, u, p)).ravel()
    return out


def stop(proc) -> None:
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(30) == 0


def test_pyxcp_reads_every_characteristic_and_a_write_acts_at_the_next_step(
    xcp_target, xcp_system, a2l, peer, tmp_path
):
    stats = tmp_path / "stats.json"
    proc = start_target(xcp_target.executable, "--lockstep", "--stats", str(stats))
    rng = np.random.default_rng(3)
    inputs = [[float(rng.uniform(-2, 2)), float(rng.uniform(-3, 3))] for _ in range(20)]
    got = []
    try:
        with master() as x:
            x.connect()
            assert x.identifier(1) == "pix"  # GET_ID 1: the A2L's name
            defaults = {p.name: p.value for p in xcp_system.parameters}
            assert set(a2l.characteristics) == set(defaults)
            for name, (address, _, _) in a2l.characteristics.items():
                value = struct.unpack("<d", bytes(x.shortUpload(8, address, 0)))[0]
                assert value == defaults[name], name
            for k, (r, y) in enumerate(inputs):
                if k == 10:  # between step 9 and step 10
                    x.setMta(a2l.characteristics["Kp"][0])
                    x.download(struct.pack("<d", 3.25))
                got.append(step(peer, r, y))
            kp = struct.unpack("<d", bytes(x.shortUpload(8, a2l.characteristics["Kp"][0], 0)))
            assert kp == (3.25,)
            x.disconnect()
    finally:
        stop(proc)
    params = [[2.0, 0.5]] * 10 + [[3.25, 0.5]] * 10
    np.testing.assert_allclose(got, reference(xcp_system, inputs, params), rtol=0, atol=1e-12)
    old = reference(xcp_system, inputs, [[2.0, 0.5]] * 20)
    assert got[:10] == pytest.approx(old[:10], abs=1e-12) and got[10] != pytest.approx(old[10])
    s = json.loads(stats.read_text())
    assert s["xcp"]["writes"] == 1 and s["xcp"]["errors"] == 0
    assert s["frames"]["unknown_id"] == 0


def test_download_outside_the_limits_is_refused_and_changes_nothing(
    xcp_target, xcp_system, a2l, peer, tmp_path
):
    from pyxcp.types import XcpResponseError

    stats = tmp_path / "stats.json"
    proc = start_target(xcp_target.executable, "--lockstep", "--stats", str(stats))
    kp_address, lo, hi = a2l.characteristics["Kp"]
    assert (lo, hi) == (0.0, 10.0)
    inputs = [[1.0, 0.25], [0.5, -0.5], [-1.0, 0.0]]
    got = []
    try:
        with master() as x:
            x.connect()
            got.append(step(peer, *inputs[0]))
            for bad in (10.000000000000002, -1e-300, 1e308, float("nan"), float("inf")):
                x.setMta(kp_address)
                with pytest.raises(XcpResponseError) as refused:
                    x.download(struct.pack("<d", bad))
                assert error_name(refused.value) == "ERR_OUT_OF_RANGE", bad
            # a SHORT_DOWNLOAD of Kp and Ki together: Ki out of range, so neither changes
            both = struct.pack("<dd", 4.0, 6.0)
            ki_address = a2l.characteristics["Ki"][0]
            assert ki_address == kp_address + 8  # adjacent in the parameter struct
            with pytest.raises(XcpResponseError) as refused:
                x.shortDownload(kp_address, 0, both)
            assert error_name(refused.value) == "ERR_OUT_OF_RANGE"
            got.append(step(peer, *inputs[1]))
            for address in (kp_address, ki_address):
                value = struct.unpack("<d", bytes(x.shortUpload(8, address, 0)))[0]
                assert value == {kp_address: 2.0, ki_address: 0.5}[address]
            x.setMta(kp_address)  # the limits themselves are allowed
            x.download(struct.pack("<d", 10.0))
            got.append(step(peer, *inputs[2]))
            x.disconnect()
    finally:
        stop(proc)
    params = [[2.0, 0.5], [2.0, 0.5], [10.0, 0.5]]
    np.testing.assert_allclose(got, reference(xcp_system, inputs, params), rtol=0, atol=1e-12)
    s = json.loads(stats.read_text())
    assert s["xcp"]["writes"] == 1 and s["xcp"]["errors"] == 6


def test_memory_outside_the_a2l_is_denied(xcp_target, a2l, peer, tmp_path):
    from pyxcp.types import XcpResponseError

    proc = start_target(xcp_target.executable, "--lockstep", "--stats", str(tmp_path / "s.json"))
    kp = a2l.characteristics["Kp"][0]
    u = a2l.measurements["u"]
    described = {a for a, _, _ in a2l.characteristics.values()} | set(a2l.measurements.values())
    outside = next(a for a in range(kp - 64, kp, 8) if a not in described)
    last = max(described)  # a read from its second half on runs past what is described
    try:
        with master() as x:
            x.connect()
            assert bytes(x.shortUpload(4, kp + 4, 0)) == struct.pack("<d", 2.0)[4:]  # a part
            assert struct.unpack("<d", bytes(x.shortUpload(8, u, 0))) == (0.0,)
            for address, size in ((outside, 8), (0, 1), (0xFFFFFFF8, 8), (last + 4, 8)):
                with pytest.raises(XcpResponseError) as denied:
                    x.shortUpload(size, address, 0)
                assert error_name(denied.value) == "ERR_ACCESS_DENIED", hex(address)
            for address in (u, outside):  # a MEASUREMENT is read-only; other memory is not ours
                x.setMta(address)
                with pytest.raises(XcpResponseError) as denied:
                    x.download(struct.pack("<d", 1.0))
                assert error_name(denied.value) == "ERR_ACCESS_DENIED", hex(address)
            assert struct.unpack("<d", bytes(x.shortUpload(8, u, 0))) == (0.0,)
            x.disconnect()
    finally:
        stop(proc)


def test_unknown_and_malformed_commands_get_the_standard_error_packets(xcp_target, peer, tmp_path):
    from pyxcp.types import XcpError

    proc = start_target(xcp_target.executable, "--lockstep", "--stats", str(tmp_path / "s.json"))

    def ask(data: bytes, timeout: float = 1.0) -> bytes | None:
        peer.send_raw(0x7F0, data, is_fd=True, is_extended_id=False)
        end = time.monotonic() + timeout
        while (left := end - time.monotonic()) > 0:
            m = peer._recv(left)
            if m is not None and m.arbitration_id == 0x7F1:
                return bytes(m.data)
        return None

    def code(reply: bytes) -> str:
        assert reply[0] == 0xFE, reply.hex()
        return str(XcpError.parse(reply[1:2]))

    try:
        assert ask(bytes([0xFD]), timeout=0.3) is None  # disconnected: CONNECT only
        reply = ask(bytes([0xFF, 0x00]))
        assert reply[:4] == bytes([0xFF, 0x05, 0x80, 64]) and reply[4:6] == b"\x40\x00"
        assert code(ask(bytes([0x00]))) == "ERR_CMD_UNKNOWN"
        assert code(ask(bytes([0xEF, 0x02, 1, 2]))) == "ERR_CMD_UNKNOWN"  # DOWNLOAD_NEXT
        assert code(ask(bytes([0xF6, 0, 0]))) == "ERR_CMD_SYNTAX"  # SET_MTA without address
        assert code(ask(bytes([0xF0, 8, 1, 2]))) == "ERR_CMD_SYNTAX"  # fewer bytes than said
        assert code(ask(bytes([0xF5, 64]))) == "ERR_OUT_OF_RANGE"  # more than a response
        assert code(ask(bytes([0xF6, 0, 0, 1, 0, 0, 0, 0]))) == "ERR_OUT_OF_RANGE"  # ext 1
        assert code(ask(bytes([0xFC]))) == "ERR_CMD_SYNCH"
        assert code(ask(bytes([0xD4, 0, 0, 0, 1]))) == "ERR_SEQUENCE"  # ALLOC_ODT first
        assert ask(bytes([0xFE])) == b"\xff"  # DISCONNECT
        assert ask(bytes([0xFD]), timeout=0.3) is None
    finally:
        stop(proc)


@pytest.mark.slow
def test_daq_of_four_signals_matches_the_log(xcp_target, xcp_system, a2l, peer, tmp_path):
    from pyxcp.daq_stim import DaqList, DaqOnlinePolicy

    class Collect(DaqOnlinePolicy):
        def initialize(self):
            self.rows = []

        def on_daq_list(self, daq_list, timestamp0, timestamp1, payload):
            self.rows.append((timestamp1, list(payload)))

        def finalize(self):
            pass

    names = ["r", "y", "u", "integral"]
    daq = DaqList(
        name="step",
        event_num=0,
        stim=False,
        enable_timestamps=True,
        measurements=[(n, a2l.measurements[n], 0, "F64") for n in names],
    )
    # with a logger of its own pyxcp's DAQ processor does not look for a command line
    # application (it would parse pytest's); pid_off is what it would have read there
    collect = Collect([daq], logger=logging.getLogger("pyxcp.daq_stim"))
    collect.pid_off = False
    log, stats = tmp_path / "log.csv", tmp_path / "stats.json"
    proc = start_target(
        xcp_target.executable, "--lockstep", "--log", str(log), "--stats", str(stats)
    )
    rng = np.random.default_rng(11)
    n = 300
    inputs = [[float(rng.uniform(-2, 2)), float(rng.uniform(-3, 3))] for _ in range(n)]
    try:
        with master(policy=collect) as x:
            x.connect()
            collect.setup()
            collect.start()
            for r, y in inputs:
                step(peer, r, y)
                # paced: pyxcp's listener thread shares the GIL, and a udp_multicast socket
                # that it does not drain drops datagrams on a loaded machine
                time.sleep(0.003)
            end = time.monotonic() + 10.0  # pyxcp's listener thread catches up
            while len(collect.rows) < n and time.monotonic() < end:
                time.sleep(0.05)
            collect.stop()
            x.disconnect()
    finally:
        stop(proc)
    rows = collect.rows
    assert len(rows) == n
    stamps = [t for t, _ in rows]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    logged = [row for row in read_log(log) if row["watchdog"] == 0][:n]
    assert len(logged) == n
    for (_, values), row in zip(rows, logged):
        assert values[:3] == [row["r"], row["y"], row["u"]]
    d = xcp_system.discrete
    z = d.x0
    for (_, values), u in zip(rows, inputs):
        z = np.array(d.F(z, u, [2.0, 0.5])).ravel()
        assert values[3] == pytest.approx(float(z[0]), abs=1e-12)
    s = json.loads(stats.read_text())
    assert s["xcp"]["dtos"] == n and s["xcp"]["dto_lost"] == 0
