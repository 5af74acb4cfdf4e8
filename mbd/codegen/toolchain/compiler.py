"""The C compiler: the one module of mbd that starts it.

Every stage (controller libraries and objects, FMU binaries, the POSIX target, the SIL
loop, sanitizer and fuzzer builds) compiles through :func:`compile`:

- **Which compiler:** the ``cc`` argument, else ``$CC``, else ``cc``, split into words
  as a shell would (``CC="ccache gcc"`` works).
- **Which flags**, in this order: :data:`STRICT_CFLAGS` (C99, every warning an error),
  the kind's (``object``: ``-c``; ``shared``: ``-fPIC -shared``; ``executable``: none),
  the caller's (default ``-O2``), ``$CFLAGS`` (last, so a user's ``-O0 -g`` wins), the
  include directories, the sources, ``-o OUT``; when linking, ``$LDFLAGS``, the caller's
  libraries and ``-lm``.
- **Cache:** the key is the compiler's identity (resolved path, the SHA-256 of that
  file, what ``--version``, ``-dumpmachine`` and ``-dumpversion`` print), the command
  line without its output and every source's
  preprocessed text (``-E``: the headers it includes and the macros in effect), so a
  header that changed is a miss and a rewritten identical file a hit.  The line markers
  of the preprocessed text carry the files' paths, which object files record: a tree
  rebuilt where it was built before hits, the same tree elsewhere compiles again.
  With ``-g``, gcc also writes the working directory into the preprocessed text (and
  into the debug information, where a debugger resolves relative file names against
  it).  It is left out of the key when every source and ``-I`` directory is an absolute
  path, as in every build of mbd's stages: a build started from another directory, as
  the vcan VM's tests are, then hits, and its debug information names the directory of
  the first build, which no file name needs.  With a relative path it stays in the key.
  Builds that write files beside their output (``--coverage``, ``-save-temps``,
  dependency files) are never cached.  Where the cache lives and how it is bounded:
  :mod:`mbd.codegen.toolchain.cache`.
- **Failures:** :class:`~mbd.codegen.errors.CompileError` with the command and the first
  lines of the compiler's output; a missing compiler is one too.
"""

from __future__ import annotations

import enum
import functools
import hashlib
import json
import os
import re
import secrets
import shlex
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

from mbd.codegen.errors import CompileError
from mbd.codegen.toolchain.cache import default_cache

__all__ = [
    "FUZZER_CC",
    "FUZZER_CFLAGS",
    "SANITIZE_CFLAGS",
    "STRICT_CFLAGS",
    "Kind",
    "command",
    "compile",
    "compiler",
    "compiler_identity",
]

STRICT_CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
SANITIZE_CFLAGS = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g")
# libFuzzer ships with clang only; fuzzer builds name it instead of $CC.
FUZZER_CC = "clang"
FUZZER_CFLAGS = ("-O1", "-g", "-fsanitize=fuzzer,address,undefined", "-fno-sanitize-recover=all")

_LINK_LIBS = ("-lm",)
# Flags that make the compiler write files other than the output: never cached.
_SIDE_OUTPUTS = (
    "--coverage",
    "-fprofile-",
    "-ftest-coverage",
    "-save-temps",
    "-MD",
    "-MMD",
    "-MF",
    "-fdump-",
    "-fstack-usage",
    "-fcallgraph-info",
    "-Wl,-Map",
)
_CACHE_FORMAT = "mbd-cc-cache 1"
# gcc -g -E: the line after the first line marker names the working directory ("/cwd//").
_WORKING_DIRECTORY = re.compile(rb'\A(# \d+ "[^"\n]*"\n)# \d+ "[^"\n]*//"\n')


class Kind(enum.Enum):
    """What :func:`compile` makes."""

    OBJECT = "object"
    SHARED = "shared"
    EXECUTABLE = "executable"


_KIND_COMPILE_FLAGS = {Kind.OBJECT: (), Kind.SHARED: ("-fPIC",), Kind.EXECUTABLE: ()}
_KIND_MODE_FLAGS = {Kind.OBJECT: ("-c",), Kind.SHARED: ("-shared",), Kind.EXECUTABLE: ()}


def compiler(cc: str | None = None) -> list[str]:
    """The compiler command as a list of words: ``cc``, else ``$CC``, else ``cc``."""
    words = shlex.split(cc or os.environ.get("CC") or "cc")
    return words or ["cc"]


def _env_flags(name: str) -> list[str]:
    return shlex.split(os.environ.get(name, ""))


class _Command:
    """One compiler invocation, kept in parts so that its preprocessing command and its
    cache key are derived from the same flags as the build itself."""

    def __init__(
        self,
        sources: Sequence[str | Path],
        kind: Kind,
        flags: Sequence[str],
        include_dirs: Sequence[str | Path],
        libs: Sequence[str],
        cc: str | None,
    ) -> None:
        self.cc = compiler(cc)
        self.kind = kind
        self.sources = [str(s) for s in sources]
        self.compile_flags = [
            *STRICT_CFLAGS,
            *_KIND_COMPILE_FLAGS[kind],
            *flags,
            *_env_flags("CFLAGS"),
            *(f"-I{d}" for d in include_dirs),
        ]
        link = kind is not Kind.OBJECT
        # Whether what the compiler reads is independent of the working directory.
        self.absolute_paths = all(os.path.isabs(s) for s in self.sources) and all(
            os.path.isabs(f[2:]) for f in self.compile_flags if f.startswith("-I")
        )
        self.link_flags = [*_env_flags("LDFLAGS"), *libs, *_LINK_LIBS] if link else []

    def argv(self, out: str | Path) -> list[str]:
        return [
            *self.cc,
            *self.compile_flags,
            *_KIND_MODE_FLAGS[self.kind],
            *self.sources,
            "-o",
            str(out),
            *self.link_flags,
        ]

    def preprocess_argv(self, source: str) -> list[str]:
        return [*self.cc, *self.compile_flags, "-E", source]


def command(
    sources: Sequence[str | Path],
    out: str | Path,
    *,
    kind: Kind | str,
    flags: Sequence[str] = ("-O2",),
    include_dirs: Sequence[str | Path] = (),
    libs: Sequence[str] = (),
    cc: str | None = None,
) -> list[str]:
    """The command line :func:`compile` runs (for build files that repeat it)."""
    return _Command(sources, Kind(kind), flags, include_dirs, libs, cc).argv(out)


def _executable(cc: Sequence[str], argv: Sequence[str], what: str) -> str:
    path = shutil.which(cc[0])
    if path is None:
        raise CompileError(
            what,
            argv,
            f"C compiler '{cc[0]}' not found; install gcc or clang, or set CC to a C99 compiler",
        )
    return os.path.realpath(path)


# What the compiler prints about itself: a wrapper that runs another compiler, or one
# updated in place under the same driver, says so here.
_SELF_DESCRIPTIONS = ("--version", "-dumpmachine", "-dumpversion")


@functools.lru_cache(maxsize=32)
def _identity(cc: tuple[str, ...], path: str, file_state: tuple[int, ...]) -> str:
    """The identity of ``cc`` resolved to ``path``, computed once per process and file
    state (``file_state`` only tells when to compute it again: it is not part of it)."""
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    printed = []
    for flag in _SELF_DESCRIPTIONS:
        try:
            proc = subprocess.run([*cc, flag], capture_output=True, text=True, timeout=60)
            printed.append(proc.stdout)
        except (OSError, subprocess.TimeoutExpired):
            printed.append("")
    return json.dumps([list(cc), path, digest, printed])


def compiler_identity(cc: str | None = None) -> str:
    """What identifies the compiler in cache keys: its words, its resolved path, the
    SHA-256 of that file and what it prints for ``--version``, ``-dumpmachine`` and
    ``-dumpversion`` (a rebuilt or updated compiler, or a changed wrapper script, is a
    different one).

    The content, not the modification time, identifies the file: an identical compiler
    copied, reinstalled or seen through another mount (the vcan VM sees the host's
    ``/usr`` through an overlay, on another device) is the same one.  It is read once per
    process and file state (device, inode, size, modification and change times), so a
    build pays one ``stat``.
    """
    words = compiler(cc)
    path = _executable(words, words, "finding the C compiler")
    st = os.stat(path)
    state = (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
    return _identity(tuple(words), path, state)


def _digest_source(cmd: _Command, source: str) -> str | None:
    """The digest of what the compiler reads for ``source``: its preprocessed text for C,
    its bytes otherwise (objects, archives); None when preprocessing fails (the build
    then runs uncached and reports the error)."""
    if not source.endswith(".c"):
        return hashlib.sha256(Path(source).read_bytes()).hexdigest()
    proc = subprocess.run(cmd.preprocess_argv(source), capture_output=True)
    if proc.returncode != 0:
        return None
    text = proc.stdout
    if cmd.absolute_paths:
        text = _WORKING_DIRECTORY.sub(rb"\1", text, count=1)
    return hashlib.sha256(text).hexdigest()


def _cache_key(cmd: _Command) -> str | None:
    digests = []
    for source in cmd.sources:
        digest = _digest_source(cmd, source)
        if digest is None:
            return None
        digests.append(digest)
    material = {
        "format": _CACHE_FORMAT,
        "compiler": compiler_identity(shlex.join(cmd.cc)),
        "argv": cmd.argv("<out>"),
        "sources": digests,
    }
    return hashlib.sha256(json.dumps(material, sort_keys=True).encode()).hexdigest()


def _cacheable(argv: Sequence[str]) -> bool:
    return not any(a.startswith(_SIDE_OUTPUTS) for a in argv)


def _run(cmd: _Command, out: Path, what: str) -> None:
    """Build ``out`` through a temporary file renamed into place (concurrent builds of
    one output never see a half-written file)."""
    tmp = out.with_name(f".{out.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    argv = cmd.argv(tmp)
    try:
        try:
            proc = subprocess.run(argv, capture_output=True, text=True, errors="replace")
        except OSError as exc:
            raise CompileError(what, cmd.argv(out), f"cannot run the compiler: {exc}") from None
        if proc.returncode != 0:
            raise CompileError(what, cmd.argv(out), proc.stderr or proc.stdout)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)


def compile(
    sources: Sequence[str | Path],
    out: str | Path,
    *,
    kind: Kind | str,
    flags: Sequence[str] = ("-O2",),
    include_dirs: Sequence[str | Path] = (),
    libs: Sequence[str] = (),
    cc: str | None = None,
    cache: bool = True,
    what: str | None = None,
) -> Path:
    """Compile ``sources`` into ``out`` (see the module docstring for the command).

    Parameters
    ----------
    sources:
        C files (objects and archives too, when linking); ``object`` takes one.
    out:
        The file to make (its directory is created).
    kind:
        ``"object"``, ``"shared"`` or ``"executable"`` (or a :class:`Kind`).
    flags:
        The caller's flags, replacing the default ``-O2`` (``-Dcasadi_real=float``,
        sanitizers, ``-fvisibility=hidden``, ...).
    include_dirs:
        ``-I`` directories.
    libs:
        Libraries and linker options after ``$LDFLAGS`` (``-lpthread``); ``-lm`` is always
        linked.
    cc:
        The compiler, overriding ``$CC``.
    cache:
        Use the compile cache (builds with side outputs never do).
    what:
        What is built, for the error message (default ``building <out's name>``).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    CompileError
        The compiler is missing or failed.
    """
    kind = Kind(kind)
    if kind is Kind.OBJECT and len(sources) != 1:  # a stage's mistake, not a user's
        raise ValueError(f"an object file is compiled from one source, got {len(sources)}")
    out = Path(out)
    what = what or f"building {out.name}"
    cmd = _Command(sources, kind, flags, include_dirs, libs, cc)
    _executable(cmd.cc, cmd.argv(out), what)
    out.parent.mkdir(parents=True, exist_ok=True)
    store = default_cache() if cache and _cacheable(cmd.argv(out)) else None
    key = _cache_key(cmd) if store is not None else None
    if key is not None and store.fetch(key, out):
        return out
    _run(cmd, out, what)
    if key is not None:
        store.store(key, out)
    return out
