"""The compile cache: built files stored under the hash of what they were built from.

:mod:`mbd.codegen.toolchain.compiler` computes the key (compiler identity, command line,
preprocessed sources); this module only stores and fetches files by key.

- **Where:** ``$MBD_CACHE_DIR/compile`` if that variable is set, else
  ``$XDG_CACHE_HOME/mbd/compile``, else ``~/.cache/mbd/compile`` (created with mode 0700: the
  cache is one user's, since a shared one could be poisoned).
- **How big:** at most ``$MBD_CC_CACHE_MB`` megabytes (default 512); after each store
  the least recently used entries (by modification time, which a hit refreshes) are
  removed until the cache is below three quarters of that.  ``MBD_CC_CACHE_MB=0`` turns
  the cache off.
- **Concurrency:** any number of processes share it.  An entry is written to a
  temporary file in the cache directory and renamed into place, so a reader sees a
  whole entry or none; a fetch copies the entry to a temporary file beside the output
  and renames it over the output.  An entry removed by another process's eviction
  between lookup and copy is a miss, never an error.
- **Read-only:** a cache that cannot be written (a read-only file system, as inside the
  vcan VM, a full disk) still serves its entries; a store that fails is skipped with one
  warning per cache, and the build goes on: the cache never fails a build.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import time
import warnings
from pathlib import Path

from mbd.codegen.errors import BuildError
from mbd.codegen.toolchain.templates import write_atomic

__all__ = ["DEFAULT_LIMIT_MB", "CompileCache", "cache_dir", "default_cache"]

DEFAULT_LIMIT_MB = 512.0
_STALE_TMP_SECONDS = 3600.0  # a temporary file this old belongs to a process that died
_UNWRITABLE_WARNED: set[Path] = set()  # caches whose failed store was reported already


def cache_dir() -> Path:
    """The directory of the compile cache (see the module docstring)."""
    if os.environ.get("MBD_CACHE_DIR"):
        return Path(os.environ["MBD_CACHE_DIR"]) / "compile"
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "mbd" / "compile"


def _limit_bytes() -> int:
    raw = os.environ.get("MBD_CC_CACHE_MB", "")
    try:
        mb = float(raw) if raw.strip() else DEFAULT_LIMIT_MB
    except ValueError:
        mb = -1.0
    if not 0 <= mb < 1e9:
        raise BuildError(
            f"MBD_CC_CACHE_MB={raw!r} is not a size in megabytes; set a number >= 0 "
            "(0 turns the compile cache off)"
        )
    return int(mb * 1e6)


class CompileCache:
    """A directory of built files named by their key, bounded to ``limit`` bytes."""

    def __init__(self, root: Path, limit: int) -> None:
        self.root = Path(root)
        self.limit = int(limit)

    def _entry(self, key: str) -> Path:
        return self.root / key[:2] / key

    def fetch(self, key: str, out: Path) -> bool:
        """Copy the entry ``key`` to ``out``; False when there is none.  ``out`` is left
        untouched when it already holds the entry's bytes (a loaded library stays)."""
        entry = self._entry(key)
        try:
            data = entry.read_bytes()
            mode = entry.stat().st_mode & 0o777
        except FileNotFoundError:  # none, or evicted between the read and the mode
            return False
        with contextlib.suppress(OSError):  # a read-only cache keeps its order of use
            os.utime(entry)  # recently used: evicted last
        write_atomic(out, data, mode=mode)
        return True

    def store(self, key: str, built: Path) -> None:
        """Add ``built`` as the entry ``key``, then evict down to the bound."""
        entry = self._entry(key)
        tmp = self.root / f".tmp-{os.getpid()}-{secrets.token_hex(8)}"
        try:
            try:
                entry.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
                shutil.copy(built, tmp)
                os.replace(tmp, entry)
            finally:
                tmp.unlink(missing_ok=True)
            self.evict()
        except OSError as exc:
            if self.root not in _UNWRITABLE_WARNED:
                _UNWRITABLE_WARNED.add(self.root)
                warnings.warn(
                    f"compile cache '{self.root}' cannot be written "
                    f"({exc.strerror or exc}); building without storing "
                    "(set MBD_CACHE_DIR to a writable directory)",
                    stacklevel=3,
                )

    def evict(self) -> None:
        """Remove the least recently used entries until the cache holds at most three
        quarters of its bound (when it holds more than the bound); drop stale
        temporary files of processes that died."""
        entries = []
        now = time.time()
        for path in self.root.glob("*/*"):
            try:
                st = path.stat()
            except FileNotFoundError:
                continue
            entries.append((st.st_mtime, st.st_size, path))
        for tmp in self.root.glob(".tmp-*"):
            try:
                if now - tmp.stat().st_mtime > _STALE_TMP_SECONDS:
                    tmp.unlink()
            except FileNotFoundError:
                continue
        total = sum(size for _, size, _ in entries)
        if total <= self.limit:
            return
        for _, size, path in sorted(entries, key=lambda e: e[0]):
            if total <= self.limit * 3 // 4:
                break
            path.unlink(missing_ok=True)
            total -= size


def default_cache() -> CompileCache | None:
    """The user's compile cache, or None when it is turned off or cannot be created
    (then every build compiles, with one warning)."""
    limit = _limit_bytes()
    if limit == 0:
        return None
    root = cache_dir()
    try:
        root.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as exc:
        warnings.warn(
            f"compile cache '{root}' cannot be created ({exc.strerror}); compiling without "
            "it (set MBD_CACHE_DIR to a writable directory)",
            stacklevel=3,
        )
        return None
    return CompileCache(root, limit)
