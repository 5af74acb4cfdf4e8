"""Template rendering: one strict Jinja environment for every file mbd generates.

Templates are named by their path inside the ``mbd`` package
(``"codegen/templates/model.in.c"``) and after the file they render, with ``.in``
before its last suffix, as acados_template and autotools name theirs: ``model.in.c``,
``config.in.h``, ``CMakeLists.in.txt``, ``index.in.html``, and ``Makefile.in`` for a name
without one.

The environment is the same for every stage: an undefined name fails
(``StrictUndefined``), block tags take their line with them (``trim_blocks``,
``lstrip_blocks``), the final newline is kept, and output is HTML-escaped exactly when
the template renders HTML or XML (``*.in.html``, ``*.in.xml``), never for C, Make or CMake.
The C filters and the prototype helper come from :mod:`mbd.codegen.toolchain.c_literals`.

:func:`render` writes the output and, beside it, the context as JSON: what the template
saw is always on disk next to what it wrote, and renders the same file again
(:func:`render_text`).  Files are replaced atomically and left alone when unchanged, so
concurrent generators never see a half-written file and timestamps mean something.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import re
import secrets
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jinja2

from mbd.codegen.toolchain.c_literals import (
    c_comment,
    c_double,
    c_member_comment,
    c_prototype,
    c_string,
)

__all__ = [
    "PACKAGE_ROOT",
    "context_path",
    "dump_context",
    "environment",
    "render",
    "render_text",
    "template_output_name",
    "write_atomic",
]

PACKAGE_ROOT = Path(__file__).resolve().parents[2]
_TEMPLATE_NAME = re.compile(r"^(?P<stem>[^.]+)\.in(?P<suffix>\.[^.]+)?$")


@functools.cache
def environment() -> jinja2.Environment:
    """The one Jinja environment of mbd (templates loaded from the ``mbd`` package)."""
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(PACKAGE_ROOT),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=jinja2.select_autoescape(
            enabled_extensions=("html", "xml"), default_for_string=False, default=False
        ),
    )
    env.filters.update(
        c_string=c_string,
        c_double=c_double,
        c_comment=c_comment,
        member_comment=c_member_comment,
    )
    env.globals["c_prototype"] = c_prototype
    return env


def template_output_name(template: str) -> str:
    """The file name a template renders by default: ``model.in.c`` -> ``model.c``."""
    m = _TEMPLATE_NAME.match(Path(template).name)
    if m is None:  # template names are mbd's own: a programmer's ValueError
        raise ValueError(
            f"template '{template}' is not named <name>.in.<suffix> or <name>.in "
            "(mbd.codegen.toolchain.templates)"
        )
    return m["stem"] + (m["suffix"] or "")


def render_text(template: str, context: Mapping[str, Any]) -> str:
    """The text ``template`` renders from ``context`` (nothing is written)."""
    template_output_name(template)  # the naming scheme is checked on every use
    return environment().get_template(template).render(context)


def context_path(out: str | Path) -> Path:
    """Where :func:`render` dumps the context of ``out`` by default:
    ``<name>_context.json`` beside it, ``<name>`` being ``out``'s name up to its first dot."""
    out = Path(out)
    return out.with_name(f"{out.name.split('.', 1)[0]}_context.json")


def _plain(value: Any) -> Any:
    """JSON for the few non-JSON types report contexts hold."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return value.tolist()
    # contexts are built by mbd's stages: anything else is a programmer's TypeError
    raise TypeError(f"a template context holds {type(value).__name__} {value!r}, not JSON")


def dump_context(context: Mapping[str, Any], path: str | Path) -> Path:
    """Write ``context`` as JSON (sorted keys, one-space indent) to ``path``."""
    return write_atomic(
        Path(path), json.dumps(context, indent=1, sort_keys=True, default=_plain) + "\n"
    )


def render(
    template: str,
    context: Mapping[str, Any],
    out: str | Path,
    *,
    context_file: str | Path | None = None,
) -> Path:
    """Render ``template`` from ``context`` into ``out`` and dump the context beside it.

    Parameters
    ----------
    template:
        Path of the template inside the ``mbd`` package, e.g.
        ``"codegen/fmu/templates/config.in.h"``.
    context:
        The plain dict the template sees (JSON types; dataclasses, paths and numpy values
        are dumped as their JSON form).
    out:
        The file to write (its directory is created).
    context_file:
        Where the context goes (default :func:`context_path` of ``out``); several outputs
        rendered from one context name one file.

    Returns
    -------
    Path
        ``out``.
    """
    out = Path(out)
    text = render_text(template, context)
    out.parent.mkdir(parents=True, exist_ok=True)
    dump_context(context, context_file if context_file is not None else context_path(out))
    return write_atomic(out, text)


def write_atomic(path: Path, text: str | bytes, *, mode: int | None = None) -> Path:
    """Write ``text`` (a str as UTF-8) to ``path`` through a temporary file and a rename,
    with permission bits ``mode`` when given, unless ``path`` already holds exactly it."""
    data = text.encode("utf-8") if isinstance(text, str) else text
    try:
        if path.read_bytes() == data:
            return path
    except FileNotFoundError:
        pass
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        tmp.write_bytes(data)
        if mode is not None:
            os.chmod(tmp, mode)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
