"""System to a buildable C99 controller tree: kernels, API, build files, context dump.

:func:`generate` writes, for the discrete partition of a model ``<model>``::

    <model>.h  <model>.c              the API (init, step, terminate, safe outputs, tuning)
    <model>_kernels.h  <model>_kernels.c   CasADi kernels G (outputs) and F (update)
    Makefile  CMakeLists.txt          build files
    <model>_context.json              the template context (all the templates saw)

The same model gives byte-identical files.  An input hash (model content, options, the
generator's own sources and versions) is stored in a stamp with the digests of the files
written, so an unchanged, untouched tree is not rewritten.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca

from mbd import __version__
from mbd.codegen import context as _context
from mbd.codegen import kernels as _kernels
from mbd.codegen import names as _names
from mbd.codegen import toolchain
from mbd.codegen.context import controller_context, controller_functions, controller_partition
from mbd.codegen.errors import CodegenError
from mbd.codegen.kernels import generate_kernels
from mbd.codegen.toolchain import c_literals as _c_literals
from mbd.codegen.toolchain import templates as _templates
from mbd.system import System

__all__ = ["GeneratedCode", "generate", "input_hash", "render"]

_TEMPLATES = Path(__file__).parent / "templates"
_RENDERED = {  # role -> (template, output file name pattern)
    "header": ("codegen/templates/model.in.h", "{name}.h"),
    "source": ("codegen/templates/model.in.c", "{name}.c"),
    "makefile": ("codegen/templates/Makefile.in", "Makefile"),
    "cmake": ("codegen/templates/CMakeLists.in.txt", "CMakeLists.txt"),
}
REALS = ("double", "float")


@dataclass(frozen=True)
class GeneratedCode:
    """A generated controller tree.

    Attributes
    ----------
    name:
        The model name, prefix of every C identifier.
    outdir:
        The directory holding the tree.
    files:
        Role (``header``, ``source``, ``kernels_c``, ``kernels_h``, ``makefile``, ``cmake``,
        ``context``) to path.
    context:
        The template context (as in ``<model>_context.json``).
    input_hash:
        Hash of everything the tree was generated from.
    skipped:
        True when the tree was already up to date and nothing was written.
    """

    name: str
    outdir: Path
    files: dict[str, Path]
    context: dict[str, Any]
    input_hash: str
    skipped: bool

    @property
    def sources(self) -> list[Path]:
        """The C files to compile."""
        return [self.files["source"], self.files["kernels_c"]]

    @property
    def memory(self) -> dict[str, Any]:
        """Static memory of one instance in bytes (see ``context["memory"]``)."""
        return self.context["memory"]


def input_hash(system: System, *, part: str = "controller", real: str = "double") -> str:
    """Hash of what a generated tree depends on: model, options, generator sources."""
    code = hashlib.sha256()
    for path in sorted(_TEMPLATES.iterdir()) + [
        Path(m.__file__) for m in (_context, _kernels, _names, _c_literals, _templates)
    ]:
        code.update(path.name.encode() + b"\0" + path.read_bytes())
    code.update(Path(__file__).read_bytes())
    key = {
        "system": system.hash,
        "part": part,
        "real": real,
        "mbd": __version__,
        "casadi": ca.__version__,
        "code": code.hexdigest(),
    }
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()


def render(context: dict[str, Any]) -> dict[str, str]:
    """Render the templates from ``context``: role -> file text."""
    return {role: toolchain.render_text(tpl, context) for role, (tpl, _) in _RENDERED.items()}


def _digest(path: Path) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def _paths(name: str, outdir: Path) -> dict[str, Path]:
    files = {role: outdir / pattern.format(name=name) for role, (_, pattern) in _RENDERED.items()}
    files["kernels_c"] = outdir / f"{name}_kernels.c"
    files["kernels_h"] = outdir / f"{name}_kernels.h"
    files["context"] = outdir / f"{name}_context.json"
    return files


def generate(
    system: System,
    outdir: str | Path,
    part: str = "controller",
    *,
    real: str = "double",
    force: bool = False,
) -> GeneratedCode:
    """Generate the C99 tree of ``system``'s ``part`` into ``outdir``.

    Parameters
    ----------
    system:
        The model; its name prefixes every C identifier.
    outdir:
        Directory to write (created if needed); other files in it are left alone.
    part:
        ``"controller"``: the discrete partition.
    real:
        Default of ``casadi_real`` in the kernels, ``"double"`` or ``"float"`` (the
        compiler flag ``-Dcasadi_real=float`` overrides it too).  The API structs stay
        ``double``.
    force:
        Rewrite even when the tree is up to date.

    Returns
    -------
    GeneratedCode
        Paths, context and hash; ``skipped`` tells whether the tree was already current.
    """
    if real not in REALS:
        raise CodegenError(f"real={real!r}: the kernels' scalar type is one of {REALS}")
    controller_partition(system, part)  # names checked before anything is written
    outdir = Path(outdir)
    name = system.name
    key = input_hash(system, part=part, real=real)
    files = _paths(name, outdir)
    stamp = outdir / f".{name}.codegen-stamp"
    if not force and stamp.is_file():
        try:
            recorded = json.loads(stamp.read_text())
        except ValueError:
            recorded = {}
        current = {p.name: _digest(p) for p in files.values()}
        if recorded.get("input_hash") == key and recorded.get("files") == current:
            ctx = json.loads(files["context"].read_text())
            return GeneratedCode(name, outdir, files, ctx, key, skipped=True)

    # the step (model.in.c) passes z, u and p on every call: plain reads, no NULL checks
    kernels = generate_kernels(
        name, controller_functions(system, part), real=real, nonnull_inputs=True
    )
    ctx = controller_context(system, kernels_header=kernels.h, real=real, input_hash=key, part=part)
    # everything rendered before anything is written: a refused value leaves no half tree
    texts = {**render(ctx), "kernels_c": kernels.c, "kernels_h": kernels.h}
    outdir.mkdir(parents=True, exist_ok=True)
    for role, text in texts.items():
        toolchain.write_atomic(files[role], text)
    toolchain.dump_context(ctx, files["context"])
    record = {"input_hash": key, "files": {p.name: _digest(p) for p in files.values()}}
    toolchain.write_atomic(stamp, json.dumps(record, indent=1, sort_keys=True) + "\n")
    return GeneratedCode(name, outdir, files, ctx, key, skipped=False)
