"""A multi-rate controller on the POSIX target: per-group frames, periods and statistics.

References: the schedule computed by hand from the periods and offsets
(``multirate_systems.HAND``), cantools reading the DBC's cycle times, python-can on the
peer side.
"""

from __future__ import annotations

import json
import os
import signal

import cantools
import numpy as np
import pytest
from multirate_systems import HAND, counting_controller
from rt_support import Peer, start_target

from mbd.catalog import load
from mbd.targets.posix.dbc import DbcError, bus_layout, generate_dbc

INSIDE = "MBD_IN_NETNS"


def test_each_group_has_its_frames_and_their_cycle_time():
    db = cantools.database.load_string(generate_dbc(counting_controller()), database_format="dbc")
    cycle = {m.name: m.cycle_time for m in db.messages}
    assert cycle == {"counting_in0": 1, "counting_out0": 1, "counting_out1": 2,
                     "counting_out2": 5}  # fmt: skip
    carried = {m.name: [s.name for s in m.signals] for m in db.messages}
    assert carried["counting_out1"] == ["y_a"] and carried["counting_out2"] == ["y_b"]
    exact = {m.name: m.dbc.attributes["MbdCycleTimeUs"].value for m in db.messages}
    assert exact["counting_out2"] == 5000


def test_the_cascade_sends_its_voltages_at_10_khz():
    db = cantools.database.load_string(
        generate_dbc(load("scara_cascade_multirate")), database_format="dbc"
    )
    out = [m for m in db.messages if m.senders == ["scara_cascade_multirate"]]
    assert [m.dbc.attributes["MbdCycleTimeUs"].value for m in out] == [100]
    assert [m.cycle_time for m in out] == [1]  # GenMsgCycleTime counts whole milliseconds


MIXED_DBC = """VERSION ""
NS_ :
BS_:
BU_: plant counting

BO_ 16 sensors: 8 plant
 SG_ u : 0|16@1- (0.001,0) [-32|32] "" counting

BO_ 17 fast_and_b: 8 counting
 SG_ y_fast : 0|16@1- (0.01,0) [-300|300] "" plant
 SG_ y_b : 16|16@1- (0.1,0) [-3000|3000] "" plant

BO_ 18 a: 8 counting
 SG_ y_a : 0|16@1- (0.01,0) [-300|300] "" plant
"""


def test_a_frame_mixing_rate_groups_is_refused():
    with pytest.raises(
        DbcError, match="'fast_and_b' .* carries outputs of rate groups 'fast', 'b'"
    ):
        bus_layout(counting_controller(), MIXED_DBC, source="mixed.dbc")


@pytest.fixture(scope="module")
def counting_target(tmp_path_factory):
    from mbd.targets.posix.build import build

    return build(counting_controller(), tmp_path_factory.mktemp("counting_target"))


@pytest.fixture
def counting_peer(counting_target):
    import can

    if os.environ.get(INSIDE) != "1":  # never join a group on the host's network
        yield None
        return
    bus = can.Bus(interface="udp_multicast", channel="239.74.163.2", port=43113)
    try:
        yield Peer(bus, cantools.database.load_file(str(counting_target.dbc)))
    finally:
        bus.shutdown()


@pytest.mark.netns
def test_lockstep_sends_each_group_at_its_ticks(counting_target, counting_peer, tmp_path):
    """Tick k sends out0 (fast), out1 when k mod 2 = 1, out2 when k mod 5 = 2, with the
    values of the hand-computed schedule; nothing else arrives in between."""
    stats = tmp_path / "stats.json"
    proc = start_target(counting_target.executable, "--lockstep", "--stats", str(stats))
    db = counting_peer.db
    names = {db.get_message_by_name(n).frame_id: n for n in ("counting_out0", "counting_out1",
                                                            "counting_out2")}  # fmt: skip
    by_tick = []
    try:
        for k in range(13):
            counting_peer.send("counting_in0", u=0.5)
            want = {"counting_out0"}
            if k % 2 == 1:
                want.add("counting_out1")
            if k % 5 == 2:
                want.add("counting_out2")
            got: dict[str, dict[str, float]] = {}
            while set(got) != want:
                m = counting_peer._recv(2.0)
                assert m is not None, f"tick {k}: only {sorted(got)} of {sorted(want)}"
                if m.arbitration_id in names:
                    name = names[m.arbitration_id]
                    assert name in want and name not in got, f"tick {k}: {name} unexpected"
                    got[name] = db.decode_message(m.arbitration_id, m.data)
            by_tick.append(got)
        counting_peer.drain(0.2)
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 0
    for k, got in enumerate(by_tick):
        assert got["counting_out0"]["y_fast"] == HAND["y_fast"][k]
        if "counting_out1" in got:
            assert got["counting_out1"]["y_a"] == HAND["y_a"][k]
        if "counting_out2" in got:
            assert got["counting_out2"]["y_b"] == HAND["y_b"][k]
    s = json.loads(stats.read_text())
    groups = {g["name"]: g for g in s["groups"]}
    assert [g["name"] for g in s["groups"]] == ["fast", "a", "b"]
    assert {n: g["runs"] for n, g in groups.items()} == {"fast": 13, "a": 6, "b": 3}
    assert [(g["every"], g["offset"]) for g in s["groups"]] == [(1, 0), (2, 1), (5, 2)]
    for g in s["groups"]:  # jitter statistics are reported, never asserted
        assert g["exec_time_us"]["count"] == g["runs"] and g["overruns"] >= 0
    assert np.isfinite(groups["b"]["response_max_us"])


@pytest.mark.netns
def test_realtime_runs_the_groups_from_one_timer_with_their_statistics(
    counting_target, counting_peer, tmp_path
):
    """Real time, single-tasking: over N steps the groups ran N, floor(N / 2) and
    #{k < N : k mod 5 = 2} times (the tick counts steps); the timing is reported, never
    asserted."""
    import time

    stats = tmp_path / "stats.json"
    proc = start_target(counting_target.executable, "--stats", str(stats), "--watchdog", "1000000")
    try:
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            counting_peer.send("counting_in0", u=0.5)
            time.sleep(0.002)
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) == 0
    s = json.loads(stats.read_text())
    n = s["steps"]
    assert n > 20
    runs = {g["name"]: g["runs"] for g in s["groups"]}
    assert runs == {"fast": n, "a": n // 2, "b": sum(1 for k in range(n) if k % 5 == 2)}
    for g in s["groups"]:
        h = g["exec_time_us"]
        assert h["count"] == g["runs"] and sum(c for _, c in h["histogram"]) == h["count"]
        assert 0 <= g["overruns"] <= g["runs"]
        assert g["period_s"] == pytest.approx(g["every"] * s["period_s"])
