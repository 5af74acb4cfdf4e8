"""Fixtures of the toolchain tests: a private compile cache and a compiler that records
how it was called."""

from __future__ import annotations

import shutil
import stat
from pathlib import Path

import pytest

REAL_CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")


class RecordingCompiler:
    """A shell script that appends its arguments to a log and runs the real compiler."""

    def __init__(self, path: Path, log: Path) -> None:
        self.path, self.log = path, log

    def calls(self) -> list[list[str]]:
        """Every call so far, as argument lists."""
        if not self.log.exists():
            return []
        return [call.split("\n")[:-1] for call in self.log.read_text().split("\0") if call]

    def builds(self) -> list[list[str]]:
        """The calls that compile (not ``-E``, nor the compiler describing itself:
        ``--version``, ``-dumpmachine``, ``-dumpversion``)."""
        about = (["--version"], ["-dumpmachine"], ["-dumpversion"])
        return [c for c in self.calls() if "-E" not in c and c not in about]


def recording_compiler(directory: Path, name: str = "recording-cc") -> RecordingCompiler:
    directory.mkdir(parents=True, exist_ok=True)
    log = directory / f"{name}.log"
    script = directory / name
    script.write_text(
        "#!/bin/sh\n"
        f'for a in "$@"; do printf "%s\\n" "$a"; done >> "{log}"\n'
        f'printf "\\0" >> "{log}"\n'
        f'exec "{REAL_CC}" "$@"\n'
    )
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return RecordingCompiler(script, log)


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch) -> Path:
    """Each test its own compile cache, and no compiler settings from the environment."""
    if REAL_CC is None:
        pytest.fail("no C compiler installed (.ci/setup installs gcc and clang)")
    for name in ("CC", "CFLAGS", "LDFLAGS", "MBD_CC_CACHE_MB"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MBD_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache" / "compile"


@pytest.fixture
def make_recorder():
    """``make_recorder(directory, name)``: another recording compiler."""
    return recording_compiler


@pytest.fixture
def recorder(tmp_path, monkeypatch) -> RecordingCompiler:
    """A recording compiler installed as ``$CC``."""
    cc = recording_compiler(tmp_path / "bin")
    monkeypatch.setenv("CC", str(cc.path))
    return cc
