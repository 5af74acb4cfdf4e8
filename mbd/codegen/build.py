"""Compile a generated controller tree (through :mod:`mbd.codegen.toolchain`).

:func:`build_shared` makes ``lib<model>.so`` for ctypes (SIL, tests, benchmarks);
:func:`compile_objects` makes the object files the quality gates inspect.  Both compile
with the toolchain's strict flags and its cache, and raise
:class:`~mbd.codegen.errors.CompileError` with the compiler's diagnostics.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from mbd.codegen import toolchain
from mbd.codegen.controller import GeneratedCode

__all__ = ["build_shared", "compile_objects"]


def build_shared(
    gen: GeneratedCode,
    builddir: str | Path | None = None,
    *,
    cc: str | None = None,
    cflags: Sequence[str] = ("-O2",),
) -> Path:
    """Compile ``gen`` into ``lib<model>.so`` and return its path.

    Parameters
    ----------
    gen:
        A generated tree (:func:`mbd.codegen.generate`).
    builddir:
        Where the library goes (default ``<outdir>/build``).
    cc:
        Compiler command (default ``$CC`` or ``cc``).
    cflags:
        Flags after the strict set, e.g. ``("-O2", "-Dcasadi_real=float")``.
    """
    builddir = Path(builddir) if builddir is not None else gen.outdir / "build"
    return toolchain.compile(
        gen.sources,
        builddir / f"lib{gen.name}.so",
        kind="shared",
        flags=cflags,
        include_dirs=[gen.outdir],
        cc=cc,
    )


def compile_objects(
    gen: GeneratedCode,
    builddir: str | Path,
    *,
    cc: str | None = None,
    cflags: Sequence[str] = ("-O2",),
) -> list[Path]:
    """Compile each source of ``gen`` to an object file in ``builddir``; return their paths."""
    builddir = Path(builddir)
    return [
        toolchain.compile(
            [src],
            builddir / (src.stem + ".o"),
            kind="object",
            flags=cflags,
            include_dirs=[gen.outdir],
            cc=cc,
            what=f"compiling {src.name}",
        )
        for src in gen.sources
    ]
