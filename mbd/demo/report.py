"""The demo's HTML report: one section per step, linking only files that exist."""

from __future__ import annotations

import platform
import time
from pathlib import Path

from mbd import __version__
from mbd.codegen import toolchain
from mbd.demo.steps import Pipeline

__all__ = ["write_report"]

_IMAGES = (".png", ".svg")


def write_report(pipeline: Pipeline, title: str, quick: bool) -> Path:
    """Write ``index.html`` into the pipeline's output directory; return its path."""
    out = pipeline.out
    rows = []
    for r in pipeline.records:
        images, links = [], []
        for label, rel in r.artefacts.items():
            if not (out / rel).exists():
                continue  # a step that stopped early may name files it never wrote
            (images if rel.endswith(_IMAGES) else links).append((label, rel))
        headline = r.error or ""
        if not headline and r.summary:
            k, v = next(iter(r.summary.items()))
            headline = f"{k}: {v}"
        rows.append({**r.__dict__, "images": images, "links": links, "headline": headline})
    context = {
        "title": title,
        "records": rows,
        "complete": pipeline.complete,
        "total_seconds": pipeline.total_seconds,
        "quick": quick,
        "version": __version__,
        "host": platform.node(),
        "started": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(pipeline.started)),
    }
    return toolchain.render("demo/templates/report.in.html", context, out / "index.html")
