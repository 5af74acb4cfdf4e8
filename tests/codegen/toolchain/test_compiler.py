"""The toolchain's compiler driver: $CC, $CFLAGS and $LDFLAGS in every stage, the strict
flag set per kind, the content-hash cache, and one error with the command and its first
lines.  The reference is the real compiler: what it was called with (a recording wrapper
as $CC) and what the built code does when loaded."""

from __future__ import annotations

import ctypes
import os
import pickle
import re
import subprocess
import sys
from pathlib import Path

import pytest

from mbd.codegen import CompileError, toolchain
from mbd.codegen.errors import BuildError

SOURCE = '#include "answer.h"\nint answer(void) { return ANSWER + EXTRA; }\n'


@pytest.fixture
def tree(tmp_path) -> Path:
    """A source and the header it includes."""
    src = tmp_path / "src"
    src.mkdir()
    (src / "answer.h").write_text("#define ANSWER 42\n#ifndef EXTRA\n#define EXTRA 0\n#endif\n")
    (src / "answer.c").write_text(SOURCE)
    return src


def _shared(tree: Path, out: Path, **kw) -> Path:
    return toolchain.compile([tree / "answer.c"], out, kind="shared", include_dirs=[tree], **kw)


def _answer(lib: Path) -> int:
    return ctypes.CDLL(str(lib)).answer()


def _output(call: list[str]) -> str:
    return call[call.index("-o") + 1]


# ---------------------------------------------------------------- compiler and flags
def test_cc_from_the_environment_builds_with_the_strict_flags(tree, tmp_path, recorder):
    lib = _shared(tree, tmp_path / "out" / "libanswer.so")
    assert _answer(lib) == 42
    (build,) = recorder.builds()
    n = len(toolchain.STRICT_CFLAGS)
    assert build[:n] == list(toolchain.STRICT_CFLAGS)
    assert build[n : n + 2] == ["-fPIC", "-O2"] and "-shared" in build
    assert Path(_output(build)).parent == lib.parent  # a temporary file renamed into place
    assert build[-1] == "-lm"
    assert not any(p.name.endswith(".tmp") for p in lib.parent.iterdir())


def test_the_cc_argument_wins_over_the_environment(tree, tmp_path, recorder, make_recorder):
    other = make_recorder(tmp_path / "other")
    _shared(tree, tmp_path / "libanswer.so", cc=str(other.path))
    assert len(other.builds()) == 1 and recorder.calls() == []


def test_cflags_come_after_the_callers_and_ldflags_only_when_linking(
    tree, tmp_path, recorder, monkeypatch
):
    monkeypatch.setenv("CFLAGS", "-DEXTRA=7 -O1")
    monkeypatch.setenv("LDFLAGS", "-Wl,-z,now")
    lib = _shared(tree, tmp_path / "libanswer.so", flags=("-O3",))
    assert _answer(lib) == 49
    toolchain.compile([tree / "answer.c"], tmp_path / "answer.o", kind="object")
    shared, obj = recorder.builds()
    assert shared.index("-O3") < shared.index("-DEXTRA=7") < shared.index("-O1")
    assert shared.index("-o") < shared.index("-Wl,-z,now") < shared.index("-lm")
    assert "-c" in obj and "-Wl,-z,now" not in obj and "-lm" not in obj
    assert "-DEXTRA=7" in obj


def test_kinds_make_what_they_say(tree, tmp_path):
    main = tmp_path / "main.c"
    main.write_text("int answer(void);\nint main(void) { return answer() == 42 ? 0 : 1; }\n")
    obj = toolchain.compile([tree / "answer.c"], tmp_path / "answer.o", kind="object")
    exe = toolchain.compile([main, obj], tmp_path / "main", kind=toolchain.Kind.EXECUTABLE)
    assert subprocess.run([str(exe)]).returncode == 0
    with pytest.raises(ValueError, match="one source"):
        toolchain.compile([main, tree / "answer.c"], tmp_path / "two.o", kind="object")


def test_command_is_what_compile_runs(tree, tmp_path, recorder):
    out = tmp_path / "libanswer.so"
    cc, *expected = toolchain.command([tree / "answer.c"], out, kind="shared", include_dirs=[tree])
    assert cc == str(recorder.path)
    _shared(tree, out)
    (build,) = recorder.builds()
    assert [str(out) if a == _output(build) else a for a in build] == expected


def _built_into(path: Path, builds: list[list[str]]) -> bool:
    """Whether one of ``builds`` wrote ``path`` (through a temporary file beside it)."""
    path = path.resolve()
    return any(
        Path(_output(b)).parent.resolve() == path.parent
        and Path(_output(b)).name.startswith(f".{path.name}.")
        for b in builds
    )


@pytest.mark.slow
def test_every_stage_compiles_with_cc_from_the_environment(tmp_path, recorder):
    from mbd.catalog import load
    from mbd.codegen import build_shared, generate
    from mbd.codegen.fmu import export_fmu
    from mbd.sil.compiled_loop import CompiledLoop
    from mbd.targets.posix.build import build

    system = load("dc_motor_speed_pi")
    gen = generate(system, tmp_path / "gen")
    made = {
        "controller library": build_shared(gen, tmp_path / "lib"),
        "SIL loop": CompiledLoop(system, gen, tmp_path / "loop", 1e-3).library,
        "target": build(system, tmp_path / "target").executable,
    }
    export_fmu(system, tmp_path / "pi.fmu", part="controller")
    builds = recorder.builds()
    for stage, path in made.items():
        assert _built_into(path, builds), stage
    assert any("-fvisibility=hidden" in b for b in builds)  # the FMU binary
    strict = list(toolchain.STRICT_CFLAGS)
    assert all(b[: len(strict)] == strict for b in builds)


# ---------------------------------------------------------------- cache
def test_same_content_hits_the_cache(tree, tmp_path, recorder, private_cache):
    first = _shared(tree, tmp_path / "a" / "libanswer.so")
    assert len(recorder.builds()) == 1 and any(private_cache.glob("*/*"))
    (tree / "answer.c").write_text(SOURCE)  # rewritten, same bytes
    os.utime(tree / "answer.h")
    second = _shared(tree, tmp_path / "b" / "libanswer.so")
    assert len(recorder.builds()) == 1  # fetched, not compiled
    assert second.read_bytes() == first.read_bytes() and _answer(second) == 42
    inode = second.stat().st_ino
    _shared(tree, second)
    assert second.stat().st_ino == inode  # an up-to-date output is left alone


def test_a_changed_header_flag_or_compiler_misses(
    tree, tmp_path, recorder, monkeypatch, make_recorder
):
    out = tmp_path / "libanswer.so"
    _shared(tree, out)
    header = (tree / "answer.h").read_text()
    (tree / "answer.h").write_text(header.replace("42", "43"))
    assert _answer(_shared(tree, tmp_path / "h" / "libanswer.so")) == 43
    assert len(recorder.builds()) == 2
    (tree / "answer.h").write_text(header)  # back: the first entry again
    _shared(tree, tmp_path / "back" / "libanswer.so")
    assert len(recorder.builds()) == 2
    _shared(tree, tmp_path / "o1" / "libanswer.so", flags=("-O1",))
    assert len(recorder.builds()) == 3
    other = make_recorder(tmp_path / "other", name="other-cc")
    monkeypatch.setenv("CC", str(other.path))
    _shared(tree, tmp_path / "cc" / "libanswer.so")
    assert len(other.builds()) == 1


def test_the_compiler_is_known_by_its_content_not_its_modification_time(tree, tmp_path, recorder):
    """A reinstall or a copy of the compiler, or another mount of it: an identical file
    with another modification time and inode is the same compiler; a changed file (one
    more line in the wrapper script) is another one."""
    _shared(tree, tmp_path / "a" / "libanswer.so")
    script = recorder.path.read_bytes()
    copy = recorder.path.with_name("copy")
    copy.write_bytes(script)
    copy.chmod(recorder.path.stat().st_mode)
    os.utime(copy, ns=(1_000_000_000, 1_000_000_000))  # 1970: another modification time
    os.replace(copy, recorder.path)  # the same path, an identical file
    _shared(tree, tmp_path / "b" / "libanswer.so")
    assert len(recorder.builds()) == 1  # a hit
    recorder.path.write_bytes(script + b"# rebuilt\n")
    _shared(tree, tmp_path / "c" / "libanswer.so")
    assert len(recorder.builds()) == 2  # a miss
    assert _answer(tmp_path / "c" / "libanswer.so") == 42


def test_a_debug_build_from_another_directory_hits_when_its_paths_are_absolute(
    tree, tmp_path, recorder, monkeypatch
):
    """gcc -g puts the working directory into the preprocessed text: the targets built on
    the host from tests/targets were compiled again in the vcan VM, started from the
    checkout.  Absolute paths make it irrelevant; a relative source keeps it in the key
    (the debug information resolves that name against it)."""
    for cwd in ("one", "two"):
        (tmp_path / cwd).mkdir()
        monkeypatch.chdir(tmp_path / cwd)
        _shared(tree, tmp_path / "abs" / "libanswer.so", flags=("-O2", "-g"))
    assert len(recorder.builds()) == 1  # the second directory hit
    for cwd in ("one", "two"):
        monkeypatch.chdir(tmp_path / cwd)
        relative = os.path.relpath(tree / "answer.c")
        toolchain.compile(
            [relative],
            tmp_path / "rel" / "libanswer.so",
            kind="shared",
            include_dirs=[tree],
            flags=("-O2", "-g"),
        )
    assert len(recorder.builds()) == 3  # each directory compiled
    assert _answer(tmp_path / "rel" / "libanswer.so") == 42


def test_builds_with_side_outputs_and_a_zero_bound_are_not_cached(
    tree, tmp_path, recorder, monkeypatch, private_cache
):
    for d in ("c1", "c2"):
        _shared(tree, tmp_path / d / "libanswer.so", flags=("-O0", "--coverage"))
    assert len(recorder.builds()) == 2 and not any(private_cache.glob("*/*"))
    assert list((tmp_path / "c2").glob("*.gcno"))  # the notes file is where gcov looks
    monkeypatch.setenv("MBD_CC_CACHE_MB", "0")
    for _ in range(2):
        _shared(tree, tmp_path / "z" / "libanswer.so")
    assert len(recorder.builds()) == 4 and not any(private_cache.glob("*/*"))


def test_a_bad_cache_bound_is_named(tree, tmp_path, monkeypatch):
    monkeypatch.setenv("MBD_CC_CACHE_MB", "lots")
    with pytest.raises(BuildError, match="MBD_CC_CACHE_MB='lots'"):
        _shared(tree, tmp_path / "libanswer.so")


def test_the_cache_is_bounded_least_recently_used_first(tmp_path):
    from mbd.codegen.toolchain.cache import CompileCache

    cache = CompileCache(tmp_path / "c", limit=3000)
    blob = tmp_path / "blob"
    blob.write_bytes(b"x" * 1000)
    for i, key in enumerate(("aa1", "bb2", "cc3")):
        cache.store(key, blob)
        os.utime(cache.root / key[:2] / key, (1000 + i, 1000 + i))
    assert cache.fetch("aa1", tmp_path / "got")  # used: now the newest
    cache.store("dd4", blob)  # 4000 bytes > 3000: down to <= 2250
    left = sorted(p.name for p in cache.root.glob("*/*"))
    assert left == ["aa1", "dd4"]
    assert not cache.fetch("bb2", tmp_path / "gone")


def test_concurrent_processes_share_one_cache_and_one_output(tree, tmp_path):
    out = tmp_path / "shared" / "libanswer.so"
    script = (
        "import sys; from pathlib import Path; from mbd.codegen import toolchain;"
        "t = Path(sys.argv[1]); toolchain.compile([t / 'answer.c'], Path(sys.argv[2]),"
        " kind='shared', include_dirs=[t])"
    )
    procs = [
        subprocess.Popen([sys.executable, "-c", script, str(tree), str(out)]) for _ in range(6)
    ]
    assert [p.wait(timeout=300) for p in procs] == [0] * 6
    assert _answer(out) == 42
    cache = Path(os.environ["MBD_CACHE_DIR"]) / "compile"
    assert len(list(cache.glob("*/*"))) == 1
    leftovers = [p for p in (*out.parent.iterdir(), *cache.iterdir()) if ".tmp" in p.name]
    assert leftovers == []


def test_a_read_only_cache_serves_its_entries_and_never_fails_a_build(
    tree, tmp_path, recorder, private_cache
):
    """The cache inside the vcan VM is on the host's root file system, mounted read-only:
    a hit is served, a miss compiles and warns once, and neither fails the build."""
    _shared(tree, tmp_path / "host" / "libanswer.so")
    script = (
        "import sys, warnings; from pathlib import Path; from mbd.codegen import toolchain;"
        "warnings.simplefilter('always'); t = Path(sys.argv[1]); o = Path(sys.argv[2]);"
        "[toolchain.compile([t / 'answer.c'], o / d / 'libanswer.so', kind='shared',"
        " include_dirs=[t], flags=f) for d, f in"
        " (('hit', ('-O2',)), ('miss', ('-O1',)), ('miss2', ('-O0',)))]"
    )
    mount = 'mount --bind -o ro "$1" "$1" && shift && exec "$@"'
    argv = ["unshare", "-rm", "sh", "-c", mount, "sh", str(private_cache)]
    if subprocess.run([*argv, "true"], capture_output=True).returncode != 0:
        pytest.skip("unshare -rm (a private mount namespace) is not permitted here")
    proc = subprocess.run(
        [*argv, sys.executable, "-c", script, str(tree), str(tmp_path / "ro")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.count("cannot be written (Read-only file system)") == 1, proc.stderr
    assert len(recorder.builds()) == 3  # the host's build and the two misses
    for d in ("hit", "miss", "miss2"):
        assert _answer(tmp_path / "ro" / d / "libanswer.so") == 42
    assert len(list(private_cache.glob("*/*"))) == 1  # nothing was stored


# ---------------------------------------------------------------- errors
def test_a_compiler_error_names_the_command_and_its_first_lines(tree, tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("int f(void) { int unused; return 0; }\n" + "int g(void) { return nope; }\n")
    out = tmp_path / "libbad.so"
    with pytest.raises(CompileError) as info:
        toolchain.compile([bad], out, kind="shared", what="building the test library")
    err = info.value
    assert str(bad) in err.command and str(out) in err.command  # the output, not a temp
    text = str(err)
    assert text.startswith(f"building the test library failed: {err.command[0]} -std=c99")
    assert "unused variable" in text and "-Werror" in text  # a warning is an error
    assert re.search(r"nope\W* undeclared|undeclared identifier \Wnope", text)  # gcc, clang
    assert err.diagnostics == err.output.strip().splitlines()[: len(err.diagnostics)]
    assert not out.exists() and not any(".tmp" in p.name for p in tmp_path.iterdir())
    again = pickle.loads(pickle.dumps(err))  # crosses process boundaries (SIL sweeps)
    assert str(again) == text and again.command == err.command


def test_a_long_error_shows_its_first_lines_and_how_many_more(tmp_path):
    bad = tmp_path / "many.c"
    bad.write_text("".join(f"int f{i}(void) {{ return x{i}; }}\n" for i in range(40)))
    with pytest.raises(CompileError) as info:
        toolchain.compile([bad], tmp_path / "many.o", kind="object")
    err = info.value
    assert len(err.diagnostics) == 20
    more = len(err.output.strip().splitlines()) - 20
    assert str(err).endswith(f"... ({more} more lines)") and more > 0


def test_a_missing_compiler_is_a_compile_error(tree, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(CompileError, match="C compiler '.*no-such-cc' not found; install gcc"):
        _shared(tree, tmp_path / "libanswer.so")
