"""Batch SIL: one compiled controller, many parameter values, run in parallel.

Locally in a process pool; on a Dask cluster when a scheduler address is given.  Each
task rebuilds the System from its JSON (CasADi functions serialise), loads the same
shared library and returns a small summary, so nothing large crosses process borders.
A sweep has at most :data:`MAX_RUNS` values, shows its progress on a terminal, and on
Ctrl-C raises :class:`SweepInterrupted` with the rows finished until then.
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np

from mbd.codegen import GeneratedCode
from mbd.sil.scenario import Scenario
from mbd.system import ModelError, System

__all__ = ["MAX_RUNS", "SweepInterrupted", "parse_sweep", "run_sweep"]

#: Most values one sweep runs: each is a whole SIL run (seconds of work), so beyond this
#: a sweep is a batch job to split, not one command.
MAX_RUNS = 10_000


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_sweep`; ``rows`` are the runs finished until then."""

    def __init__(self, rows: list[dict]) -> None:
        super().__init__(f"sweep interrupted after {len(rows)} runs")
        self.rows = rows


def parse_sweep(text: str) -> tuple[str, np.ndarray]:
    """Parse ``NAME=LO:HI:N`` into the name and N evenly spaced values (N <= MAX_RUNS)."""
    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or not name.strip() or len(parts) != 3:
        raise ModelError(f"sweep {text!r}: expected NAME=LO:HI:N")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ModelError(f"sweep {text!r}: LO and HI must be numbers, N an integer") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and math.isfinite(hi - lo)):
        raise ModelError(
            f"sweep {text!r}: LO, HI and HI - LO must be finite numbers (doubles end at 1.8e308)"
        )
    if n < 1 or hi < lo:
        raise ModelError(f"sweep {text!r}: needs N >= 1 and LO <= HI")
    if n > MAX_RUNS:  # checked before the values are allocated
        raise ModelError(
            f"sweep {text!r}: {n} values are {n} SIL runs, more than the {MAX_RUNS} one sweep "
            f"runs; use a smaller N (e.g. {name.strip()}={parts[0]}:{parts[1]}:{MAX_RUNS // 100}) "
            "or split the range into several sweeps"
        )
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
    progress: bool = False,
) -> list[dict]:
    """SIL for every value of parameter ``name``; results in the order of ``values``.

    The library is built once here; the tasks load it (on Dask, ``workdir`` must be on a
    file system the workers share).  ``progress`` shows the runs done on a terminal.
    Ctrl-C cancels the runs not started and raises :class:`SweepInterrupted` with the
    finished ones (in the order of ``values``).
    """
    from mbd.progress import Progress
    from mbd.sil.native import build_controller

    system.parameter(name)  # raises with the list of names
    values = list(values)
    if len(values) > MAX_RUNS:
        raise ModelError(f"a sweep of {len(values)} values is more than {MAX_RUNS} runs")
    build_controller(gen, Path(workdir) / "build_double")
    text = system.to_json(indent=None)
    task = partial(_one, text, scenario, gen, str(workdir), name)
    bar = Progress(len(values), f"sweep {name}", unit="runs") if progress else None
    if scheduler:
        from distributed import as_completed as dask_completed

        from mbd.dask_client import connect

        with connect(scheduler) as client:
            futures = client.map(task, values, pure=False)
            return _gather(futures, dask_completed, bar, lambda: client.cancel(futures))
    # forkserver: a worker forked from a process with threads (a Dask client, a timer)
    # can inherit a lock held by one of them and never run
    pool = ProcessPoolExecutor(
        max_workers=workers or min(len(values), os.cpu_count() or 1),
        mp_context=multiprocessing.get_context("forkserver"),
    )
    try:
        return _gather([pool.submit(task, v) for v in values], as_completed, bar, lambda: None)
    finally:
        # after Ctrl-C the runs not started are dropped; the running ones end (they got
        # the terminal's SIGINT too, or finish their one run)
        pool.shutdown(wait=True, cancel_futures=True)


def _gather(futures: list, completed, bar, cancel) -> list[dict]:
    """Results of ``futures`` in their order, as ``completed`` yields them; see run_sweep."""
    index = {f: i for i, f in enumerate(futures)}
    rows: list[dict | None] = [None] * len(futures)
    try:
        for done, fut in enumerate(completed(futures), start=1):
            rows[index[fut]] = fut.result()
            if bar is not None:
                bar.update(done)
    except KeyboardInterrupt as stop:
        cancel()
        raise SweepInterrupted([r for r in rows if r is not None]) from stop
    finally:
        if bar is not None:
            bar.close()
    return rows  # type: ignore[return-value]
