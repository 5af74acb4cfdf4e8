"""Fuzzing (libFuzzer, clang) of the XCP command decoder (``rt_xcp_fuzz.c``: packets within
the standard, parameters within their A2L limits) and of the receive path, from bytes to
controller state: the
udp_multicast decoder, the DBC unpacking, and the controller step with non-finite and
extreme values.  A short, bounded run per model and bus layout; any crash, sanitizer
report, decoded input outside its saturation bounds or non-finite controller state or
output fails it (the harness, ``rt_fuzz.c``, aborts)."""

from __future__ import annotations

import math
import shutil
import struct
import subprocess

import can
import cantools
import pytest
from can.interfaces.udp_multicast.utils import pack_message
from rt_support import USER_DBC, limited_pi, pi_controller

from mbd.models.dc_motor import dc_motor_speed_pi
from mbd.targets.posix.build import build, build_fuzzer

pytestmark = pytest.mark.slow

# the little-endian doubles a float64 signal can carry that a controller must survive
EXTREMES = [math.inf, -math.inf, math.nan, 1e300, -1e300, 1.7976931348623157e308, 5e-324]


def escaped(data: bytes) -> str:
    """Bytes in libFuzzer's dictionary syntax (``\\xNN`` each)."""
    return "".join(f"\\x{b:02x}" for b in data)


def record(tag: int, payload: bytes) -> bytes:
    """One record of the harness's input: tag, length, payload (see rt_fuzz.c)."""
    return bytes([tag, len(payload)]) + payload


def seeds(db) -> dict[str, bytes]:
    """A valid frame of each message (as payload and as datagram), then the same with
    extreme values, and a burst of extreme inputs: the corpus libFuzzer mutates."""
    out = {}
    for k, msg in enumerate(db.messages):
        payload = msg.encode({s.name: 0.5 for s in msg.signals}, strict=False)
        frame = can.Message(
            arbitration_id=msg.frame_id,
            data=payload,
            is_fd=msg.is_fd,
            is_extended_id=msg.is_extended_frame,
        )
        fd = 8 if msg.is_fd else 0
        out[f"payload{k}"] = record(0 + fd, bytes([k]) + payload)
        out[f"datagram{k}"] = record(1, pack_message(frame))
        if all(s.is_float and s.length == 64 for s in msg.signals):
            bad = b"".join(struct.pack("<d", EXTREMES[j % 7]) for j in range(len(msg.signals)))
            out[f"extreme{k}"] = record(0 + fd, bytes([k]) + bad) + out[f"payload{k}"] * 3
    out["inputs"] = record(2, bytes(range(16))) + record(2, bytes([14, 14])) * 4
    return out


@pytest.mark.parametrize(
    "model, dbc", [("pi", "generated"), ("pi", "user"), ("dc_motor_speed_pi", "generated")]
)
def test_fuzz_receive_path_keeps_the_controller_finite(tmp_path, model, dbc):
    if shutil.which("clang") is None:
        pytest.skip("clang is not installed (apt-get install clang libclang-rt-14-dev)")
    system = pi_controller() if model == "pi" else dc_motor_speed_pi()
    user = None
    if dbc == "user":
        user = tmp_path / "user.dbc"
        user.write_text(USER_DBC)
    result = build(system, tmp_path / "out", dbc=user)
    try:
        fuzzer = build_fuzzer(result)
    except Exception as exc:  # no libFuzzer runtime: say so rather than pass
        if "fuzzer" in str(exc):
            pytest.skip(f"clang cannot link libFuzzer here: {exc}")
        raise
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    db = cantools.database.load_string(result.layout.dbc_text, "dbc")
    for name, data in seeds(db).items():
        (corpus / name).write_bytes(data)
    dictionary = tmp_path / "extremes.dict"
    dictionary.write_text("".join(f'"{escaped(struct.pack("<d", v))}"\n' for v in EXTREMES))
    proc = subprocess.run(
        # leak detection off: the harness allocates nothing, and LeakSanitizer's exit-time
        # tracer is what fails on a loaded shared machine, not the decoder
        [
            str(fuzzer),
            "-runs=200000",
            "-max_total_time=20",
            "-seed=1",
            "-detect_leaks=0",
            # libFuzzer's RSS limit reads getrusage's peak RSS, which Linux carries over
            # from the forking parent: a full pytest run of 3.5 GB made every run "out of
            # memory" at its first check; one allocation above 2 GB still fails it
            "-rss_limit_mb=0",
            "-malloc_limit_mb=2048",
            f"-dict={dictionary}",
            f"-artifact_prefix={tmp_path}/",  # a crash input is kept there, not in the cwd
            str(corpus),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Done" in proc.stderr


def xcp_record(command: bytes, *, point: bool = False) -> bytes:
    """One record of rt_xcp_fuzz.c: length, mode (bit 0: aim the address at a region)."""
    return bytes([len(command), int(point)]) + command


def xcp_seeds() -> dict[str, bytes]:
    """Sessions a master runs: connect and read, calibrate, configure and start DAQ."""
    connect = xcp_record(bytes([0xFF, 0]))
    read = xcp_record(bytes([0xF4, 8, 0, 0]) + bytes([0, 4, 0, 0]), point=True)
    mta = xcp_record(bytes([0xF6, 0, 0, 0]) + bytes([0, 4, 0, 0]), point=True)
    write = xcp_record(bytes([0xF0, 8]) + struct.pack("<d", 1.5))
    bad = xcp_record(bytes([0xF0, 8]) + struct.pack("<d", math.inf))
    short_write = xcp_record(
        bytes([0xED, 8, 0, 0]) + bytes([1, 4, 0, 0]) + struct.pack("<d", 1e300), point=True
    )
    daq = b"".join(
        xcp_record(c, point=p)
        for c, p in (
            (bytes([0xDA]), False),
            (bytes([0xD9]), False),
            (bytes([0xD6]), False),
            (bytes([0xD5, 0, 1, 0]), False),
            (bytes([0xD4, 0, 0, 0, 2]), False),
            (bytes([0xD3, 0, 0, 0, 0, 2]), False),
            (bytes([0xD3, 0, 0, 0, 1, 1]), False),
            (bytes([0xE2, 0, 0, 0, 0, 0]), False),
            (bytes([0xE1, 0xFF, 8, 0, 2, 4, 0, 0]), True),
            (bytes([0xE1, 0xFF, 16, 0, 3, 4, 0, 0]), True),
            (bytes([0xE2, 0, 0, 0, 1, 0]), False),
            (bytes([0xE1, 0xFF, 8, 0, 0, 4, 0, 0]), True),
            (bytes([0xE0, 0x10, 0, 0, 0, 0, 1, 0]), False),
            (bytes([0xDE, 2, 0, 0]), False),
            (bytes([0xDD, 1]), False),
        )
    )
    ident = xcp_record(bytes([0xFA, 1])) + xcp_record(bytes([0xF5, 3]))
    events = xcp_record(bytes([0xD7, 0, 0, 0])) + xcp_record(bytes([0xF5, 4]))
    stop = xcp_record(bytes([0xDD, 0])) + xcp_record(bytes([0xFE]))
    session = connect + read + mta + write + bad + short_write + ident + events
    return {
        "fd_session": b"\x01" + session + daq + xcp_record(b"") * 4 + stop,
        "classic_session": b"\x00" + session + daq + stop,
        "fd_daq": b"\x01" + connect + daq + xcp_record(bytes([0xFD])) * 8 + stop,
        "disconnected": b"\x01" + read + mta + write + connect + xcp_record(bytes([0x00])),
    }


@pytest.mark.parametrize("model", ["limited_pi", "dc_motor_speed_pi"])
def test_fuzz_xcp_command_decoder(tmp_path, model):
    if shutil.which("clang") is None:
        pytest.skip("clang is not installed (apt-get install clang libclang-rt-14-dev)")
    # limited_pi: gains with A2L limits, which a DOWNLOAD must not get past
    system = limited_pi() if model == "limited_pi" else dc_motor_speed_pi()
    result = build(system, tmp_path / "out")
    try:
        fuzzer = build_fuzzer(result, harness="rt_xcp_fuzz.c")
    except Exception as exc:  # no libFuzzer runtime: say so rather than pass
        if "fuzzer" in str(exc):
            pytest.skip(f"clang cannot link libFuzzer here: {exc}")
        raise
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    for name, data in xcp_seeds().items():
        (corpus / name).write_bytes(data)
    dictionary = tmp_path / "xcp.dict"
    words = [bytes([c]) for c in (0xFF, 0xFE, 0xF6, 0xF5, 0xF4, 0xF0, 0xED, 0xE2, 0xE1, 0xE0)]
    words += [bytes([c]) for c in (0xDE, 0xDD, 0xDA, 0xD9, 0xD7, 0xD6, 0xD5, 0xD4, 0xD3)]
    words += [struct.pack("<d", v) for v in EXTREMES]
    dictionary.write_text("".join(f'"{escaped(w)}"\n' for w in words))
    proc = subprocess.run(
        [
            str(fuzzer),
            "-runs=200000",
            "-max_total_time=20",
            "-seed=1",
            "-detect_leaks=0",
            "-rss_limit_mb=0",  # see test_fuzz_receive_path_keeps_the_controller_finite
            "-malloc_limit_mb=2048",
            f"-dict={dictionary}",
            f"-artifact_prefix={tmp_path}/",
            str(corpus),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Done" in proc.stderr
