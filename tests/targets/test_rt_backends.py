"""The CAN backends of the target: a table of operations (``rt_bus.h``) filled from the
registry ``BUS_BACKENDS``, so that a new backend is one C file and one registry entry."""

from __future__ import annotations

import difflib
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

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
    package = tmp_path / "pkg" / "mbd"
    shutil.copytree(
        Path(mbd.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__")
    )
    shutil.copy(LOOPBACK_C, package / "targets" / "posix" / "rt_loopback.c")
    registry = package / "targets" / "posix" / "backends.py"
    before = registry.read_text()
    entry = '    BusBackend("loopback", "rt_loopback.c", "rt_loopback_backend"),\n'
    after = before.rstrip().removesuffix(")") + entry + ")\n"
    registry.write_text(after)
    changed = [d for d in difflib.ndiff(before.splitlines(), after.splitlines()) if d[:1] in "+-"]
    assert changed == ["+ " + entry.rstrip("\n")]

    out = tmp_path / "out"
    script = (
        "import sys, mbd\n"
        "from rt_support import pi_controller\n"
        "from mbd.targets.posix.build import build\n"
        "print(mbd.__file__)\n"
        "print(build(pi_controller(), sys.argv[1]).executable)\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(package.parent), str(HERE)])}
    built = subprocess.run(
        [sys.executable, "-c", script, str(out)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=600,
    )
    assert built.returncode == 0, built.stderr
    imported, exe = built.stdout.split()
    assert Path(imported).is_relative_to(package)  # the copy was built, not the repository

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
