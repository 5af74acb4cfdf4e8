"""The one template environment: strict, one naming scheme, the context beside every
output, HTML escaped exactly in HTML templates."""

from __future__ import annotations

import json
from pathlib import Path

import jinja2
import pytest

from mbd.codegen import toolchain
from mbd.codegen.toolchain.templates import (
    PACKAGE_ROOT,
    context_path,
    environment,
    template_output_name,
)

TEMPLATES = sorted(
    p.relative_to(PACKAGE_ROOT).as_posix()
    for p in PACKAGE_ROOT.rglob("*")
    if p.is_file() and (p.name.endswith(".in") or ".in." in p.name)
)
MAKEFILE = "codegen/templates/Makefile.in"
MAKEFILE_CONTEXT = {
    "model": {"name": "pid"},
    "kernels": {"basename": "pid_kernels"},
    "generator": "mbd test",
}


def test_every_stage_has_its_templates_under_one_scheme():
    stages = {t.split("/templates/")[0].split("/posix/")[0] for t in TEMPLATES}
    assert {"codegen", "codegen/fmu", "sil", "demo", "targets"} <= stages
    for name in TEMPLATES:
        template_output_name(name)
        environment().get_template(name)  # parses
    others = [
        p
        for p in PACKAGE_ROOT.rglob("*")
        if p.suffix in (".j2", ".jinja", ".jinja2", ".tmpl", ".tpl", ".mk")
    ]
    assert others == []


@pytest.mark.parametrize(
    ("template", "output"),
    [
        ("model.in.c", "model.c"),
        ("CMakeLists.in.txt", "CMakeLists.txt"),
        ("Makefile.in", "Makefile"),
        ("sil/templates/index.in.html", "index.html"),
    ],
)
def test_names_map_to_outputs(template, output):
    assert template_output_name(template) == output


@pytest.mark.parametrize("name", ["model.c.j2", "index.html", "config.h", "a.b.in.c"])
def test_other_names_are_refused(name):
    with pytest.raises(ValueError, match="not named"):
        template_output_name(name)


def test_an_undefined_name_fails():
    with pytest.raises(jinja2.UndefinedError, match="kernels"):
        toolchain.render_text(MAKEFILE, {"model": {"name": "pid"}, "generator": "x"})


def test_render_writes_the_output_and_the_context_beside_it(tmp_path):
    out = toolchain.render(MAKEFILE, MAKEFILE_CONTEXT, tmp_path / "build" / "Makefile")
    assert context_path(out) == tmp_path / "build" / "Makefile_context.json"
    dumped = json.loads(context_path(out).read_text())
    assert dumped == MAKEFILE_CONTEXT
    assert out.read_text() == toolchain.render_text(MAKEFILE, dumped)
    assert "libpid.so" in out.read_text()
    mtime = out.stat().st_mtime_ns
    toolchain.render(MAKEFILE, MAKEFILE_CONTEXT, out)
    assert out.stat().st_mtime_ns == mtime  # unchanged: not rewritten
    chosen = tmp_path / "pid_context.json"
    toolchain.render(MAKEFILE, MAKEFILE_CONTEXT, tmp_path / "Makefile", context_file=chosen)
    assert json.loads(chosen.read_text()) == MAKEFILE_CONTEXT


def test_a_context_that_is_not_json_is_refused(tmp_path):
    with pytest.raises(TypeError, match="not JSON"):
        toolchain.render(MAKEFILE, {**MAKEFILE_CONTEXT, "x": object()}, tmp_path / "Makefile")


def test_html_is_escaped_in_html_templates_only(tmp_path):
    env = environment()
    assert env.autoescape("sil/templates/index.in.html") is True
    assert env.autoescape("codegen/templates/model.in.c") is False
    title = "<script>alert('x')</script> & co"
    out = toolchain.render(
        "demo/templates/report.in.html",
        {
            "title": title,
            "records": [],
            "complete": True,
            "total_seconds": 1.0,
            "quick": False,
            "version": "test",
            "host": "h",
            "started": "now",
        },
        tmp_path / "index.html",
    )
    html = out.read_text()
    assert "<script>" not in html and "&lt;script&gt;" in html and "&amp; co" in html
    c = toolchain.render_text(MAKEFILE, {**MAKEFILE_CONTEXT, "generator": "a & <b>"})
    assert "a & <b>" in c


def test_the_c_filters_are_the_literal_helpers():
    env = environment()
    assert env.filters["c_string"] is toolchain.c_string
    assert env.filters["c_double"] is toolchain.c_double
    assert env.filters["c_comment"] is toolchain.c_comment
    assert env.globals["c_prototype"] is toolchain.c_prototype
    out = env.from_string("{{ x | c_double }} {{ s | c_string }}").render(x=0.1, s="??=")
    assert out == '0.1 "?\\?="'


def test_write_atomic_leaves_no_temporary_files(tmp_path):
    path = tmp_path / "f.txt"
    toolchain.write_atomic(path, "one")
    toolchain.write_atomic(path, "two")
    assert path.read_text() == "two" and [p.name for p in tmp_path.iterdir()] == ["f.txt"]
    assert isinstance(PACKAGE_ROOT, Path) and (PACKAGE_ROOT / "__init__.py").is_file()
