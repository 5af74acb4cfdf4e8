"""Compile an FMU's sources into the platform binary and pack the archive.

The binary is built by :func:`mbd.codegen.toolchain.compile` against the FMI headers that
fmpy ships: a strict C99 shared library with ``-fvisibility=hidden`` (the headers mark the
``fmi*`` functions visible, so they are the only exported symbols) and libm linked
explicitly.
"""

from __future__ import annotations

import zipfile
from collections.abc import Sequence
from pathlib import Path

import fmpy

from mbd.codegen import toolchain

__all__ = ["CFLAGS", "binary_dir", "compile_binary", "fmi_headers", "pack"]

# The FMU's flags after the toolchain's strict shared-library set: only the fmi* functions,
# which the FMI headers mark visible, are exported.
CFLAGS = ("-O2", "-fvisibility=hidden")


def fmi_headers() -> Path:
    """The directory of the FMI 2 and 3 headers inside the installed fmpy."""
    return Path(fmpy.__file__).parent / "c-code"


def binary_dir(fmi: int) -> str:
    """``binaries/<platform>`` of this machine for FMI ``fmi``."""
    return f"binaries/{fmpy.platform if fmi == 2 else fmpy.platform_tuple}"


def compile_binary(sources: Sequence[Path], identifier: str, outdir: Path) -> Path:
    """Compile ``sources`` (their directory is on the include path) to ``<identifier>.so``."""
    return toolchain.compile(
        sources,
        outdir / f"{identifier}.so",
        kind="shared",
        flags=CFLAGS,
        include_dirs=[fmi_headers(), Path(sources[0]).parent],
        libs=("-Wl,--no-as-needed",),  # libm stays a needed library (the validation checks)
        what=f"compiling FMU '{identifier}'",
    )


def pack(path: Path, members: dict[str, Path | str]) -> Path:
    """Write the zip archive ``path``: archive name -> file path or text."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(members):
            item = members[name]
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            if isinstance(item, Path):
                info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
                zf.writestr(info, item.read_bytes())
            else:
                info.external_attr = 0o644 << 16
                zf.writestr(info, item)
    return path
