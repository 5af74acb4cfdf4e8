"""Quality gates of the runtime's C: strict C99 build, cppcheck, ASan+UBSan C tests, the
wire format against python-can's own packing, and the symbols the executable uses."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import can
import pytest
from can.interfaces.udp_multicast.utils import pack_message, unpack_message
from hypothesis import given, settings
from hypothesis import strategies as st

from mbd.codegen import toolchain
from mbd.targets.posix.build import RUNTIME_DIR, RUNTIME_SOURCES, TARGET_CFLAGS

UNITS = Path(__file__).parent / "c" / "test_rt_units.c"
RUNTIME = [RUNTIME_DIR / s for s in RUNTIME_SOURCES]


def compile_units(tmp_path: Path, flags: list[str]) -> Path:
    return toolchain.compile(
        [UNITS, *RUNTIME],
        tmp_path / "test_rt_units",
        kind="executable",
        flags=[*TARGET_CFLAGS, *flags],
        include_dirs=[RUNTIME_DIR],
        libs=("-lpthread",),
    )


@pytest.mark.parametrize(
    "flags", [["-O2"], list(toolchain.SANITIZE_CFLAGS)], ids=["plain", "asan_ubsan"]
)
def test_c_unit_tests_pass_strict_and_sanitized(tmp_path, flags):
    exe = compile_units(tmp_path, flags)
    proc = subprocess.run(
        [str(exe), str(tmp_path / "log.csv")], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "ok (0 failed checks)" in proc.stdout
    assert "runtime error" not in proc.stderr and "Sanitizer" not in proc.stderr


def test_cppcheck_reports_nothing(pi_target):
    if shutil.which("cppcheck") is None:
        pytest.skip("cppcheck is not installed (Debian package cppcheck)")
    out = pi_target.outdir
    files = [*RUNTIME, RUNTIME_DIR / "rt_main.c", out / "pi_rt_glue.c", out / "pi_can.c", UNITS]
    proc = subprocess.run(
        [
            "cppcheck",
            "--enable=warning,style,performance,portability",
            "--std=c99",
            "--error-exitcode=1",
            "-q",
            "-D__linux__",
            f"-I{RUNTIME_DIR}",
            f"-I{out}",
            f"-I{out / 'controller'}",
            *map(str, files),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0 and not proc.stderr.strip(), proc.stderr


def test_help_lists_the_options(pi_target):
    proc = subprocess.run(
        [str(pi_target.executable), "--help"], capture_output=True, text=True, check=True
    )
    for option in (
        "--period",
        "--bus",
        "--channel",
        "--duration",
        "--log",
        "--priority",
        "--cpu",
        "--watchdog",
        "--overrun",
        "--stats",
        "--lockstep",
    ):
        assert option in proc.stdout
    bad = subprocess.run(
        [str(pi_target.executable), "--overrun", "sometimes"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "bad value 'sometimes' for --overrun" in bad.stderr


def test_loop_objects_call_no_allocator_or_printf(pi_target, tmp_path):
    """The glue and the controller (everything the step reaches) link no malloc/printf."""
    forbidden = {"malloc", "calloc", "realloc", "free", "printf", "fprintf", "puts", "fputs"}
    for src in pi_target.sources:
        obj = toolchain.compile(
            [src],
            tmp_path / (src.stem + ".o"),
            kind="object",
            flags=TARGET_CFLAGS,
            include_dirs=pi_target.include_dirs,
        )
        nm = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True)
        undefined = {line.split()[-1] for line in nm.stdout.splitlines() if line.strip()}
        assert not undefined & forbidden, (src.name, undefined & forbidden)


# ---------------------------------------------------------------------- wire format
@pytest.fixture(scope="module")
def codec(tmp_path_factory):
    lib = toolchain.compile(
        [RUNTIME_DIR / "rt_msgpack.c"],
        tmp_path_factory.mktemp("codec") / "librt_msgpack.so",
        kind="shared",
        flags=[*TARGET_CFLAGS, "-O1"],
    )
    return ctypes.CDLL(str(lib))


class Frame(ctypes.Structure):
    _fields_ = [
        ("id", ctypes.c_uint32),
        ("len", ctypes.c_uint8),
        ("flags", ctypes.c_uint8),
        ("timestamp", ctypes.c_double),
        ("data", ctypes.c_uint8 * 64),
    ]


FLAGS = {"is_extended_id": 1, "is_fd": 2, "bitrate_switch": 4, "error_state_indicator": 8}


@st.composite
def messages(draw):
    fd = draw(st.booleans())
    ext = draw(st.booleans())
    n = draw(st.sampled_from([0, 1, 2, 7, 8, 12, 16, 20, 24, 32, 48, 64] if fd else range(9)))
    return can.Message(
        timestamp=draw(st.floats(0, 1e10, allow_nan=False)),
        arbitration_id=draw(st.integers(0, 0x1FFFFFFF if ext else 0x7FF)),
        is_extended_id=ext,
        data=draw(st.binary(min_size=n, max_size=n)),
        is_fd=fd,
        bitrate_switch=fd and draw(st.booleans()),
        error_state_indicator=fd and draw(st.booleans()),
    )


@settings(max_examples=300, deadline=None)
@given(messages())
def test_encoder_matches_python_can_byte_for_byte(codec, msg):
    f = Frame(
        msg.arbitration_id,
        msg.dlc,
        sum(v for k, v in FLAGS.items() if getattr(msg, k)),
        msg.timestamp,
    )
    f.data[: msg.dlc] = list(msg.data)
    buf = ctypes.create_string_buffer(256)
    n = codec.rt_msgpack_encode(ctypes.byref(f), buf, ctypes.c_size_t(256))
    assert buf.raw[:n] == pack_message(msg)


@settings(max_examples=300, deadline=None)
@given(messages(), st.data())
def test_decoder_agrees_with_python_can_on_mutations(codec, msg, data):
    """Bytes python-can accepts decode to the same frame; malformed ones never crash."""
    raw = bytearray(pack_message(msg))
    for _ in range(data.draw(st.integers(0, 3))):
        i = data.draw(st.integers(0, len(raw) - 1))
        raw[i] = data.draw(st.integers(0, 255))
    raw = bytes(raw[: data.draw(st.integers(0, len(raw)))])
    f = Frame()
    ok = codec.rt_msgpack_decode(raw, ctypes.c_size_t(len(raw)), ctypes.byref(f)) == 0
    if not ok:
        return
    ref = unpack_message(raw, check=True)  # what we accept, python-can accepts
    assert (f.id, f.len) == (ref.arbitration_id, ref.dlc)
    assert bytes(f.data[: f.len]) == bytes(ref.data)
    for key, bit in FLAGS.items():
        assert bool(f.flags & bit) == bool(getattr(ref, key))
