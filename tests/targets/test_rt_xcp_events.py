"""One XCP DAQ event per rate group: the A2L declares them (read by pya2ldb), and a DAQ
list on a group's event samples at that group's ticks (pyxcp's DAQ decoding, on the
counting controller whose schedule is computed by hand in ``multirate_systems.HAND``).

Also the transport layer in the A2L: the ``CAN_FD`` block on a CAN FD bus and none on
classic CAN, where a float64 DAQ is refused by the slave with ERR_OUT_OF_RANGE (its ODT
entry exceeds MAX_ODT_ENTRY_SIZE_DAQ) and by mbd's master before any DAQ traffic.
"""

from __future__ import annotations

import logging
import os
import signal
import time
from pathlib import Path

import cantools
import pytest
from multirate_systems import counting_controller
from rt_support import USER_DBC, Peer, pi_controller, start_target

from mbd.calibration.a2l import CAN_FD_DATA_BAUDRATE

INSIDE = "MBD_IN_NETNS"
CHANNEL, PORT = "239.74.163.2", 43113
COUNTING_BUILD = "MBD_XCP_EVENTS_TEST_BUILD"
CLASSIC_BUILD = "MBD_XCP_CLASSIC_TEST_BUILD"


def _shared_build(system, env: str, tmp_path_factory, **kw):
    """Build once, shared with the namespace re-runs through the environment."""
    from mbd.targets.posix.build import build

    shared = os.environ.get(env)
    outdir = Path(shared) if shared else tmp_path_factory.mktemp(env.lower())
    result = build(system, outdir, **kw)
    os.environ[env] = str(outdir)
    return result


@pytest.fixture(scope="module")
def counting_target(tmp_path_factory):
    return _shared_build(counting_controller(), COUNTING_BUILD, tmp_path_factory)


@pytest.fixture(scope="module")
def classic_target(tmp_path_factory):
    dbc = tmp_path_factory.mktemp("classic_dbc") / "pi.dbc"
    dbc.write_text(USER_DBC)
    return _shared_build(pi_controller(), CLASSIC_BUILD, tmp_path_factory, dbc=dbc)


def _if_data(a2l: Path, capfd) -> tuple[dict, str]:
    """pya2ldb's reading of the A2L's IF_DATA XCP, and what its loggers said."""
    import pya2l
    import pya2l.model as model

    capfd.readouterr()
    logging.getLogger("pya2l").setLevel(logging.INFO)
    session = pya2l.import_a2l(str(a2l), in_memory=True, progress_bar=False, loglevel="INFO")
    ifdata = session.parse_ifdata(session.query(model.Module).one().if_data)
    out, err = capfd.readouterr()
    return ifdata[0]["XCP"][0], out + err


def _complaints(log: str) -> list[str]:
    return [ln for ln in log.splitlines() if "warn" in ln.lower() or "error" in ln.lower()]


def _can_parameters(xcp: dict) -> dict:
    version, tagged = xcp["XCP_ON_CAN"]
    assert version == 0x0100
    return tagged


@pytest.mark.slow
def test_the_a2l_declares_one_event_per_rate_group_and_the_can_fd_block(counting_target, capfd):
    xcp, log = _if_data(counting_target.a2l, capfd)
    assert "Number of keywords" in log and _complaints(log) == []
    daq = xcp["DAQ"]
    assert daq[:4] == ["DYNAMIC", 0, 3, 0]  # MAX_EVENT_CHANNEL: one per group
    assert daq[8] == 63  # MAX_ODT_ENTRY_SIZE_DAQ: a CAN FD DTO without its PID
    # Ts = 1 ms: fast every tick, a every 2, b every 5 (cycle, unit 6 = 1 ms)
    assert daq[-1]["EVENT"] == [
        ["fast", "fast", 0, "DAQ", 255, 1, 6, 0],
        ["a", "a", 1, "DAQ", 255, 2, 6, 0],
        ["b", "b", 2, "DAQ", 255, 5, 6, 0],
    ]
    can = _can_parameters(xcp)
    assert can["CAN_FD"] == [{"MAX_DLC": 64, "CAN_FD_DATA_TRANSFER_BAUDRATE": CAN_FD_DATA_BAUDRATE}]


@pytest.mark.slow
def test_the_cascade_declares_its_10_khz_1_khz_and_500_hz_events(tmp_path, capfd):
    from mbd.catalog import load
    from mbd.targets.posix.build import build

    target = build(load("scara_cascade_multirate"), tmp_path)
    xcp, log = _if_data(target.a2l, capfd)
    assert _complaints(log) == []
    # 100 us = 1 x 100 us (unit 5), 1 ms = 1 x 1 ms, 2 ms = 2 x 1 ms (unit 6)
    assert [e[:3] + e[5:7] for e in xcp["DAQ"][-1]["EVENT"]] == [
        ["current", "current", 0, 1, 5],
        ["speed", "speed", 1, 1, 6],
        ["position", "position", 2, 2, 6],
    ]


@pytest.mark.slow
def test_a_classic_can_a2l_has_no_can_fd_block(classic_target, capfd):
    xcp, log = _if_data(classic_target.a2l, capfd)
    assert _complaints(log) == []
    assert "CAN_FD" not in _can_parameters(xcp)
    assert xcp["PROTOCOL_LAYER"][8:10] == [8, 8]  # MAX_CTO, MAX_DTO
    assert xcp["DAQ"][8] == 7  # MAX_ODT_ENTRY_SIZE_DAQ
    assert [e[:3] for e in xcp["DAQ"][-1]["EVENT"]] == [["step", "step", 0]]


@pytest.fixture
def buses():
    """Two python-can udp_multicast buses: the plant's peer and the XCP master each read
    their own (pyxcp's listener thread takes every frame of its bus)."""
    import can

    if os.environ.get(INSIDE) != "1":  # never join a group on the host's network
        yield None, None
        return
    opened = [can.Bus(interface="udp_multicast", channel=CHANNEL, port=PORT) for _ in "pm"]
    try:
        yield opened
    finally:
        for b in opened:
            b.shutdown()


def _xcp(target, bus):
    from mbd.calibration.xcp_master import XcpSession, read_a2l

    return XcpSession(read_a2l(target.a2l), bus, interface="udp_multicast", label="test bus")


@pytest.mark.netns
def test_each_daq_list_samples_at_its_groups_ticks(counting_target, buses, tmp_path):
    """Lists on the events fast, a and b: 20 ticks give 20, 10 and 4 samples, at the
    hand-computed ticks (a: 1, 3, ..; b: 2, 7, 12, 17) with the values of those ticks
    and the timestamps of the fast list at the same ticks."""
    proc = start_target(
        counting_target.executable, "--lockstep", "--stats", str(tmp_path / "s.json")
    )
    peer = Peer(buses[0], cantools.database.load_file(str(counting_target.dbc)))
    try:
        with _xcp(counting_target, buses[1]) as x:
            a2l = x.a2l
            assert [(e.name, e.period) for e in a2l.events] == [
                ("fast", 1e-3),
                ("a", 2e-3),
                ("b", 5e-3),
            ]
            x.start_daq(
                [(a2l.event("fast"), ["y_fast"]), (a2l.event("a"), ["y_a"]),
                 (a2l.event("b"), ["y_b"])]
            )  # fmt: skip
            for _ in range(20):
                peer.send("counting_in0", u=0.5)
                assert peer.recv("counting_out0") is not None
            time.sleep(0.3)
            x.stop_daq(1e-3)
            fast, a, b = (x.columns(i) for i in range(3))
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 0
    ticks_a = list(range(1, 20, 2))
    ticks_b = [2, 7, 12, 17]
    assert fast["y_fast"] == [float(k) for k in range(20)]
    assert a["y_a"] == [10.0 * k + 0.5 for k in ticks_a]
    runs_a = [sum(1 for j in ticks_a if j < k) for k in ticks_b]  # at the tick's start
    assert b["y_b"] == [k + 100.0 * r for k, r in zip(ticks_b, runs_a)]
    # the target's timestamps, in us (each list's from its first sample): one per tick
    us = {name: [round(t * 1e6) for t in lst["time"]] for name, lst in zip("fab", (fast, a, b))}
    assert all(t1 > t0 for t0, t1 in zip(us["f"], us["f"][1:]))
    for name, ticks in (("a", ticks_a), ("b", ticks_b)):
        assert us[name][0] == 0
        assert us[name] == [us["f"][k] - us["f"][ticks[0]] for k in ticks], name


@pytest.mark.netns
def test_float64_daq_on_classic_can_is_refused_with_the_standard_error(
    classic_target, buses, tmp_path
):
    """The slave: WRITE_DAQ of an 8-byte entry gets ERR_OUT_OF_RANGE (0x22), a 7-byte
    one is accepted; mbd's master refuses before any DAQ command, in one line."""
    from mbd.calibration.xcp_master import XcpError, read_a2l

    a2l = read_a2l(classic_target.a2l)
    u = a2l.item("u").address
    proc = start_target(classic_target.executable, "--lockstep", "--stats", str(tmp_path / "s"))
    peer = Peer(buses[0], cantools.database.load_file(str(classic_target.dbc)))

    def ask(data: bytes) -> bytes:
        peer.send_raw(a2l.can_id_master, data, is_fd=False, is_extended_id=False)
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            m = peer._recv(0.5)
            if m is not None and m.arbitration_id == a2l.can_id_slave:
                return bytes(m.data)
        raise AssertionError(f"no answer to {data.hex()}")

    try:
        assert ask(b"\xff\x00")[0] == 0xFF  # CONNECT
        assert ask(b"\xd9")[:3] == b"\xff\x01\x07"  # GET_DAQ_RESOLUTION_INFO: entries <= 7
        assert ask(b"\xd6")[0] == 0xFF  # FREE_DAQ
        assert ask(b"\xd5\x00\x01\x00")[0] == 0xFF  # ALLOC_DAQ 1
        assert ask(b"\xd4\x00\x00\x00\x01")[0] == 0xFF  # ALLOC_ODT list 0: 1
        assert ask(b"\xd3\x00\x00\x00\x00\x01")[0] == 0xFF  # ALLOC_ODT_ENTRY 0/0: 1
        assert ask(b"\xe2\x00\x00\x00\x00\x00")[0] == 0xFF  # SET_DAQ_PTR 0/0/0
        address = u.to_bytes(4, "little")
        assert ask(b"\xe1\xff\x08\x00" + address)[:2] == b"\xfe\x22"  # ERR_OUT_OF_RANGE
        assert ask(b"\xe1\xff\x07\x00" + address)[0] == 0xFF  # 7 bytes fit
        assert ask(b"\xfe")[0] == 0xFF  # DISCONNECT
        with _xcp(classic_target, buses[1]) as x, pytest.raises(XcpError) as info:
            x.start_daq([(a2l.event(), ["u", "y"])])
        message = str(info.value)
        assert "classic CAN" in message and "ERR_OUT_OF_RANGE" in message
        assert "CAN FD" in message and "\n" not in message
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 0
