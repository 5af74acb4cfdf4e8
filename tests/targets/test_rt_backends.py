"""The CAN backends of the target: a table of operations (``rt_bus.h``) filled from the
registry ``BUS_BACKENDS``, so that a new backend is one C file and one registry entry."""

from __future__ import annotations

import difflib
import json
import re
import subprocess
from pathlib import Path

import pytest
from rt_support import build_from_copy, copy_with_backend

import mbd
from mbd.targets.posix.backends import BUS_BACKENDS
from mbd.targets.posix.build import RUNTIME_DIR

HERE = Path(__file__).parent
LOOPBACK_C = HERE / "c" / "rt_loopback.c"  # a backend in the shape of the shipped ones


def test_every_registered_backend_is_in_its_file_and_in_the_help(pi_target):
    for backend in BUS_BACKENDS:
        text = (RUNTIME_DIR / backend.source).read_text()
        assert re.search(rf"const rt_bus_backend_t {backend.symbol} = {{", text), backend
        assert f'.name = "{backend.name}"' in text, backend
    proc = subprocess.run(
        [str(pi_target.executable), "--help"], capture_output=True, text=True, check=True
    )
    line = next(s for s in proc.stdout.splitlines() if s.lstrip().startswith("--bus"))
    names = [b.name for b in BUS_BACKENDS]
    listed = re.findall(r"\w+", line.split(None, 2)[2].replace("(default)", ""))
    assert [n for n in listed if n != "or"] == names
    assert f"{names[0]} (default)" in line  # the first entry is the default bus
    bad = subprocess.run(
        [str(pi_target.executable), "--bus", "carrier_pigeon"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "bad value 'carrier_pigeon' for --bus" in bad.stderr


@pytest.mark.slow
def test_a_new_backend_is_one_c_file_and_one_registry_entry(tmp_path):
    """A copy of the package gets the loopback backend's C file and one line in
    BUS_BACKENDS, nothing else; the target built from it runs on that bus, and the
    frames it counts are the ones the backend carried."""
    entry = 'BusBackend("loopback", "rt_loopback.c", "rt_loopback_backend")'
    package = copy_with_backend(tmp_path, "rt_loopback.c", LOOPBACK_C.read_text(), entry)
    before = (Path(mbd.__file__).parent / "targets" / "posix" / "backends.py").read_text()
    after = (package / "targets" / "posix" / "backends.py").read_text()
    changed = [d for d in difflib.ndiff(before.splitlines(), after.splitlines()) if d[:1] in "+-"]
    assert changed == [f"+     {entry},"]

    imported, exe = build_from_copy(
        package,
        "pi_controller()",
        tmp_path / "out",
        imports="from rt_support import pi_controller\n",
        path=(HERE,),
    )
    assert imported.is_relative_to(package)  # the copy was built, not the repository

    stats_path = tmp_path / "stats.json"
    run = subprocess.run(
        [
            exe,
            "--bus",
            "loopback",
            "--duration",
            "0.2",
            "--priority",
            "0",
            "--stats",
            str(stats_path),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr
    assert "ready (loopback on self" in run.stderr
    sent, delivered = map(
        int, re.search(r"loopback: (\d+) sent, (\d+) delivered", run.stderr).groups()
    )
    stats = json.loads(stats_path.read_text())
    assert stats["bus"]["backend"] == "loopback" and stats["bus"]["channel"] == "self"
    frames = stats["frames"]
    assert frames["tx"] == sent > 2 and frames["tx_errors"] == 0
    # each frame sent came back as the target's own output frame, but those of the last
    # cycle and the safe outputs of the stop (one frame each: pi has one), still unread
    assert frames["rx"] == delivered == frames["own_id"] == sent - 2
