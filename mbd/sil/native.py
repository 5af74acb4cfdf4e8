"""The generated controller tree, built for SIL: as generated or as the user changed it.

A tree is opened from its directory by the documented file names (``<model>.h``,
``<model>.c``, ``<model>_kernels.c/.h``, ``<model>_context.json``), so ``mbd sil --code
DIR`` checks exactly the code in DIR.  It is compiled with :func:`mbd.codegen.build_shared`
(the toolchain's strict flags: a tree that warns does not pass) and driven through
:class:`mbd.codegen.CompiledController`; SIL adds the ``float`` kernel build and gcov
line coverage (counters are flushed by unloading the library).
"""

from __future__ import annotations

import _ctypes
import json
import re
import shutil
import subprocess
from pathlib import Path

from mbd.codegen import BuildError, CompiledController, GeneratedCode, build_shared
from mbd.errors import MbdError

__all__ = ["CodeTreeError", "build_controller", "line_coverage", "open_tree", "unload"]


class CodeTreeError(MbdError, LookupError):
    """A directory that is not a usable generated controller tree."""


def open_tree(code_dir: str | Path, name: str) -> GeneratedCode:
    """Open the generated tree of model ``name`` in ``code_dir`` (searched recursively)."""
    code_dir = Path(code_dir)
    hits = sorted(code_dir.rglob(f"{name}_context.json"))
    if not hits:
        raise CodeTreeError(
            f"'{code_dir}' holds no generated tree of model '{name}' (no {name}_context.json); "
            f"generate one with `mbd codegen {name} -o DIR`"
        )
    root = hits[0].parent
    files = {
        "header": root / f"{name}.h",
        "source": root / f"{name}.c",
        "kernels_c": root / f"{name}_kernels.c",
        "kernels_h": root / f"{name}_kernels.h",
        "context": hits[0],
    }
    absent = [p.name for p in files.values() if not p.is_file()]
    if absent:
        raise CodeTreeError(f"generated tree '{root}' lacks {', '.join(absent)}")
    ctx = json.loads(files["context"].read_text())
    return GeneratedCode(name, root, files, ctx, ctx.get("input_hash", ""), skipped=True)


def build_controller(
    gen: GeneratedCode, build_dir: str | Path, *, real: str = "double", coverage: bool = False
) -> CompiledController:
    """Compile ``gen`` (``real`` kernels, optionally instrumented) and load it."""
    flags = ["-O0", "--coverage"] if coverage else ["-O2"]
    if real != "double":
        flags.append(f"-Dcasadi_real={real}")
    lib = build_shared(gen, build_dir, cflags=tuple(flags))
    return CompiledController(gen, lib)


def unload(ctrl: CompiledController) -> None:
    """Unload the library (its destructors write the gcov counters); ``ctrl`` is dead after."""
    _ctypes.dlclose(ctrl.lib._handle)


def line_coverage(gen: GeneratedCode, build_dir: str | Path) -> dict[str, dict]:
    """Line coverage of each generated source after an instrumented, unloaded run."""
    gcov = shutil.which("gcov")
    if gcov is None:
        raise BuildError("coverage needs gcov (Debian package gcc)")
    build_dir = Path(build_dir)
    out: dict[str, dict] = {}
    for src in gen.sources:
        data = sorted(build_dir.glob(f"*-{src.stem}.gcda"))
        if not data:
            raise BuildError(f"no coverage data for {src.name} in {build_dir}")
        proc = subprocess.run(
            [gcov, "-n", "-o", str(data[0]), str(src)],
            cwd=build_dir,
            capture_output=True,
            text=True,
        )
        m = re.search(r"Lines executed:([\d.]+)% of (\d+)", proc.stdout)
        if not m:
            raise BuildError(f"gcov gave no line count for {src.name}: {proc.stderr.strip()}")
        pct, lines = float(m.group(1)), int(m.group(2))
        out[src.name] = {"lines": lines, "hit": round(lines * pct / 100), "pct": pct}
    return out
