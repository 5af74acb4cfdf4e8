"""Batch SIL: one compiled controller, many parameter values, run in parallel.

Locally in a process pool; on a Dask cluster when a scheduler address is given.  Each
task rebuilds the System from its JSON (CasADi functions serialise), loads the same
shared library and returns a small summary, so nothing large crosses process borders.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np

from mbd.codegen import GeneratedCode
from mbd.sil.scenario import Scenario
from mbd.system import ModelError, System

__all__ = ["parse_sweep", "run_sweep"]


def parse_sweep(text: str) -> tuple[str, np.ndarray]:
    """Parse ``NAME=LO:HI:N`` into the name and N evenly spaced values."""
    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or not name or len(parts) != 3:
        raise ModelError(f"--sweep {text!r}: expected NAME=LO:HI:N")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ModelError(f"--sweep {text!r}: LO and HI must be numbers, N an integer") from None
    if n < 1 or hi < lo:
        raise ModelError(f"--sweep {text!r}: needs N >= 1 and LO <= HI")
    return name.strip(), np.linspace(lo, hi, n)


def _one(
    system_json: str,
    scenario: Scenario,
    gen: GeneratedCode,
    workdir: str,
    name: str,
    value: float,
) -> dict:
    from mbd.sil.runner import run_sil

    system = System.from_json(system_json)
    sc = replace(scenario, parameters={**scenario.parameters, name: float(value)})
    res = run_sil(system, sc, gen=gen, workdir=workdir)
    worst = max(res.verdicts, key=lambda v: v.max_rel)
    return {
        "parameter": name,
        "value": float(value),
        "passed": res.passed,
        "max_rel_error": worst.max_rel,
        "worst_signal": worst.name,
        "failures": [v.name for v in (*res.parameter_failures(), *res.failures())]
        + [f"guard:{g.name}" for g in res.guard_failures()],
    }


def run_sweep(
    system: System,
    scenario: Scenario,
    gen: GeneratedCode,
    name: str,
    values: Sequence[float],
    *,
    workdir: str | Path,
    scheduler: str | None = None,
    workers: int | None = None,
) -> list[dict]:
    """SIL for every value of parameter ``name``; results in the order of ``values``.

    The library is built once here; the tasks load it (on Dask, ``workdir`` must be on a
    file system the workers share).
    """
    from mbd.sil.native import build_controller

    system.parameter(name)  # raises with the list of names
    build_controller(gen, Path(workdir) / "build_double")
    text = system.to_json(indent=None)
    task = partial(_one, text, scenario, gen, str(workdir), name)
    if scheduler:
        from distributed import Client

        with Client(scheduler) as client:
            return client.gather(client.map(task, list(values), pure=False))
    workers = workers or min(len(values), os.cpu_count() or 1)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(task, list(values)))
