"""Fuzzing (libFuzzer, clang) of the receive path, from bytes to controller state: the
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
from rt_support import USER_DBC, pi_controller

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
