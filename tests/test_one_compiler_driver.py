"""Exactly one module of ``mbd`` starts a C compiler (issue 16): the toolchain's.

Read from the source of every module: which modules can start a process at all (they
must be listed below with what they run), and which name a C compiler, its strict
flags or the ``CC`` variable (only the toolchain's compiler module may).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import mbd

ROOT = Path(mbd.__file__).parent
COMPILER_MODULE = "codegen/toolchain/compiler.py"

#: Modules that start processes, and what they start: none of them is a C compiler.
STARTS_PROCESSES = {
    COMPILER_MODULE: "the C compiler (and its -E and --version)",
    "codegen/fmu/validation.py": "nm and readelf on the FMU binary",
    "sil/native.py": "gcov on the coverage data of an instrumented run",
    "targets/posix/build.py": "the built target executable, for its --info",
    "hil/bus.py": "ip link (SocketCAN interfaces)",
    "hil/lifecycle.py": "the HIL session re-executed under unshare",
    "hil/session.py": "the target executable and ip link",
    "demo/hil_step.py": "the `mbd hil` command of the demo's HIL step",
    "models/modelica/rumoca_worker.py": "the rumoca worker (this Python, bounded by RLIMIT_AS)",
}

_PROCESS_MODULES = {"subprocess", "pty", "asyncio.subprocess"}
_OS_STARTERS = re.compile(r"^(system|popen|exec\w*|spawn\w*|posix_spawn\w*|fork\w*)$")
_COMPILER_NAME = re.compile(r"^(cc|c89|c99|gcc|clang|tcc|icc|icx|pcc)(-[\d.]+)?$")
_STRICT_FLAGS = {"-std=c99", "-Werror", "-pedantic", "-Wextra"}


def _modules() -> dict[str, ast.Module]:
    return {
        p.relative_to(ROOT).as_posix(): ast.parse(p.read_text(), str(p))
        for p in sorted(ROOT.rglob("*.py"))
    }


def _starts_processes(tree: ast.Module) -> bool:
    for node in ast.walk(tree):
        if isinstance(node, ast.Import) and any(a.name in _PROCESS_MODULES for a in node.names):
            return True
        if isinstance(node, ast.ImportFrom) and (
            node.module in _PROCESS_MODULES
            or (
                node.module in ("os", "asyncio")
                and any(
                    _OS_STARTERS.match(a.name) or a.name.startswith("create_subprocess")
                    for a in node.names
                )
            )
        ):
            return True
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and (
                (node.value.id == "os" and _OS_STARTERS.match(node.attr))
                or (node.value.id == "asyncio" and node.attr.startswith("create_subprocess"))
            )
        ):
            return True
    return False


def _compiler_words(tree: ast.Module) -> list[str]:
    """String constants that name a C compiler, its strict flags or the CC variable."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            if _COMPILER_NAME.match(node.value) or node.value in _STRICT_FLAGS:
                found.append(node.value)
            elif node.value == "CC":
                found.append("CC")
    return found


def test_only_listed_modules_start_processes():
    starting = {name for name, tree in _modules().items() if _starts_processes(tree)}
    unlisted = sorted(starting - set(STARTS_PROCESSES))
    assert unlisted == [], (
        f"{unlisted} start processes; compile through mbd.codegen.toolchain, or list the "
        "module in STARTS_PROCESSES with what it runs if that is not a C compiler"
    )
    assert starting == set(STARTS_PROCESSES), "a listed module no longer starts processes"


def test_exactly_one_module_names_a_c_compiler():
    naming = {name: words for name, tree in _modules().items() if (words := _compiler_words(tree))}
    assert set(naming) == {COMPILER_MODULE}, naming
    assert {"cc", "clang", "CC", "-std=c99", "-Werror"} <= set(naming[COMPILER_MODULE])


def test_the_scan_sees_what_it_looks_for():
    # The detectors themselves, on code that starts a compiler in each way they know.
    for code in (
        "import subprocess\nsubprocess.run(['cc', 'x.c'])",
        "from subprocess import run",
        "import os\nos.system('gcc x.c')",
        "import os\nos.execvp('clang', ['clang'])",
        "from os import posix_spawn",
        "import asyncio\nasyncio.create_subprocess_exec('cc')",
    ):
        assert _starts_processes(ast.parse(code)), code
    assert not _starts_processes(ast.parse("import os\nos.path.join('a', 'b')"))
    assert _compiler_words(ast.parse("x = os.environ.get('CC', 'gcc-14')")) == ["CC", "gcc-14"]
    assert _compiler_words(ast.parse("flags = ['-std=c99']")) == ["-std=c99"]
    assert _compiler_words(ast.parse("x = 'success'")) == []
