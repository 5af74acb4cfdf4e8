"""SIL reports: JSON and JUnit XML for CI, PNG plots and an HTML index for people, and
both runs as data: ``mil.csv`` and ``sil.csv`` (:meth:`~mbd.simulation.SimulationResult.
to_csv`) and ``results.mf4`` (ASAM MDF 4, channel groups ``MIL`` and ``SIL`` with every
signal and its unit, :func:`mbd.mdf_export.write_results_mf4`).

Each report has the signal verdicts, the parameter checks and the counts of the
controller's guard (:mod:`mbd.guard`) in the model and in the code, one JUnit test case
per counter (``guard:inputs_clamped``, ...), which fails when the counts differ.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np

from mbd.codegen import toolchain
from mbd.mdf_export import write_results_mf4

if TYPE_CHECKING:
    from mbd.sil.runner import SilResult

__all__ = ["write_report"]


def _plot(result: SilResult, name: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    idx = result.sample_index
    t, a, b = result.mil.t[idx], result.mil[name][idx], result.sil[name][idx]
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 4.6))
    ax1.plot(t, a, lw=2.2, label="MIL (model)", color="#999")
    ax1.plot(t, b, lw=1.0, ls="--", label="SIL (generated C)", color="#c0392b")
    unit = result.mil.units.get(name, "")
    ax1.set_ylabel(f"{name} [{unit}]" if unit else name)
    ax1.legend(loc="best", fontsize=8)
    ax1.grid(True, alpha=0.3)
    ax2.plot(t, b - a, lw=1.0, color="#2c3e50")
    ax2.set_ylabel("SIL - MIL")
    ax2.set_xlabel("time [s]")
    ax2.grid(True, alpha=0.3)
    fig.suptitle(f"{result.model}: {name}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _junit(result: SilResult) -> str:
    tests = len(result.parameters) + len(result.verdicts) + len(result.guard)
    failures = (
        len(result.parameter_failures()) + len(result.failures()) + len(result.guard_failures())
    )
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<testsuite name={quoteattr("sil." + result.model)} tests="{tests}" '
        f'failures="{failures}" time="{result.sil_seconds:.3f}">',
    ]
    for p in result.parameters:  # the defaults, checked before the first step
        lines.append(
            f"  <testcase classname={quoteattr('sil.' + result.model)} "
            f"name={quoteattr('parameter:' + p.name)}>"
        )
        if not p.passed:
            lines.append(f"    <failure message={quoteattr(p.message)}/>")
        lines.append("  </testcase>")
    for v in result.verdicts:
        lines.append(
            f"  <testcase classname={quoteattr('sil.' + result.model)} "
            f"name={quoteattr(v.kind + ':' + v.name)}>"
        )
        if not v.passed:
            msg = (
                f"max |error| {v.max_abs:.3e} > bound {v.bound:.3e} at t = {v.worst_time:.6g} s "
                f"(MIL {v.mil_at_worst:.12g}, SIL {v.sil_at_worst:.12g})"
            )
            lines.append(f"    <failure message={quoteattr(msg)}/>")
        lines.append("  </testcase>")
    for g in result.guard:  # what the controller's guard did, model against code
        lines.append(
            f"  <testcase classname={quoteattr('sil.' + result.model)} "
            f"name={quoteattr('guard:' + g.name)}>"
        )
        if not g.passed:
            lines.append(f"    <failure message={quoteattr(g.message)}/>")
        lines.append("  </testcase>")
    lines.append("</testsuite>")
    return "\n".join(lines) + "\n"


def write_report(result: SilResult, outdir: str | Path, *, plots: bool = True) -> Path:
    """Write summary.json, junit.xml, the runs (mil.csv, sil.csv, results.mf4), plots and
    index.html into ``outdir``; return the index."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    summary = result.summary()
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    (out / "junit.xml").write_text(_junit(result))
    result.mil.to_csv(out / "mil.csv")
    result.sil.to_csv(out / "sil.csv")
    write_results_mf4(
        {"MIL": result.mil, "SIL": result.sil},
        out / "results.mf4",
        comment=f"mbd SIL of model '{result.model}': the model (MIL) and its generated code (SIL)",
    )
    figures = []
    if plots:
        # Failing signals first, then the rest, at most 12 figures.
        order = sorted(result.verdicts, key=lambda v: (v.passed, -v.max_rel))
        for v in order[:12]:
            file = f"sil_{v.name}.png"
            _plot(result, v.name, out / file)
            figures.append({"file": file, "title": f"{v.name}: MIL against SIL and difference"})
    context = {
        **summary,
        "verdicts": result.verdicts,
        "parameter_checks": result.parameters,
        "guard_checks": result.guard,
        "plots": figures,
        "realtime_factor": result.duration / max(result.sil_seconds, 1e-9),
        "samples": int(np.size(result.sample_index)),
    }
    return toolchain.render("sil/templates/index.in.html", context, out / "index.html")
