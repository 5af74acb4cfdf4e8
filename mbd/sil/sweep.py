"""Batch SIL: one compiled controller, many parameter values, run in parallel.

Locally in a process pool; on a Dask cluster when a scheduler address is given.  Each
task rebuilds the System from its JSON (CasADi functions serialise), loads the same
shared library and returns a small summary, so nothing large crosses process borders.
A sweep has at most :data:`MAX_RUNS` values, shows its progress on a terminal, and on
Ctrl-C raises :class:`SweepInterrupted` with the rows finished until then.

A parameter that a start value is bound to (``x(start = x0)`` in a Modelica class) moves
that start only where the model is built again with it: :func:`run_sweep` takes a
``rebuild`` (:class:`ModelicaVariant` for a class, as ``--set`` imports it) and runs every
value on its own System, both sides from its starts; a System whose import recorded such a
binding (``metadata["modelica"]["start_parameters"]``) cannot be swept over that parameter
without one.
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

import numpy as np

from mbd.codegen import GeneratedCode
from mbd.sil.runner import SilResult
from mbd.sil.scenario import Scenario
from mbd.system import ModelError, System

__all__ = [
    "MAX_RUNS",
    "ModelicaVariant",
    "SweepInterrupted",
    "check_start_bindings",
    "parse_sweep",
    "run_sweep",
    "sweep_point",
]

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


@dataclass(frozen=True)
class ModelicaVariant:
    """A Modelica class imported again with the parameters of one sweep value, as
    ``--set`` imports it (:func:`mbd.catalog.load_model`): starts bound to them follow.

    ``given`` are the command's own settings (``--set``, the scenario's), which the
    swept value joins; picklable, so a worker imports the class itself.
    """

    spec: str
    modelica_path: tuple[str, ...] = ()
    given: Mapping[str, float] = field(default_factory=dict)

    def __call__(self, name: str, value: float) -> System:
        from mbd.catalog import load_model, with_modelica_setting

        return load_model(
            self.spec,
            modelica_path=list(self.modelica_path),
            modelica_parameters=with_modelica_setting(self.given, name, value),
        )


def _signal_names(system: System) -> tuple:
    parts = [system.continuous, system.discrete]
    return tuple(
        (part.state_names, part.input_names, part.output_names) if part else None for part in parts
    ) + (system.parameter_names,)


def _moved_starts(part, nominal) -> dict[str, float]:
    """The states of partition ``part`` whose start differs from ``nominal``'s."""
    if part is None:
        return {}
    return {s.name: s.start for s, n in zip(part.states, nominal.states) if s.start != n.start}


def _variant(
    system: System, rebuild: Callable[[str, float], System], name: str, value: float
) -> tuple[System, dict[str, float], dict[str, float]]:
    """The System of one sweep value with ``system``'s parameter values (those the code
    was generated with; the swept one is set as a scenario override), and the starts that
    moved with the value: of the plant's states, and of the controller's."""
    built = rebuild(name, value)
    if _signal_names(built) != _signal_names(system):
        raise ModelError(
            f"sweep {name} = {value:g}: model '{system.name}' is built with other states, "
            f"signals or parameters at this value than at its nominal one, so one generated "
            f"code cannot run both; sweep a range where its structure stays the same"
        )
    built = built.with_parameters(**{p.name: p.value for p in system.parameters})
    return (
        built,
        _moved_starts(built.continuous, system.continuous),
        _moved_starts(built.discrete, system.discrete),
    )


def sweep_point(
    system: System,
    scenario: Scenario,
    gen: GeneratedCode,
    name: str,
    value: float,
    *,
    workdir: str | Path,
    rebuild: Callable[[str, float], System] | None = None,
) -> tuple[SilResult, tuple[str, ...]]:
    """The SIL run of one sweep value (what :func:`run_sweep` runs for each), and the
    states whose start moved with it (``rebuild`` as there; the library must be built
    in ``workdir/build_double``)."""
    from mbd.sil.runner import run_sil

    sc = replace(scenario, parameters={**scenario.parameters, name: float(value)})
    plant_starts: dict[str, float] = {}
    code_starts: dict[str, float] = {}
    if rebuild is not None:
        system, plant_starts, code_starts = _variant(system, rebuild, name, value)
    res = run_sil(system, sc, gen=gen, workdir=workdir, code_starts=code_starts)
    return res, (*plant_starts, *code_starts)


def _one(
    system_json: str,
    scenario: Scenario,
    gen: GeneratedCode,
    workdir: str,
    rebuild: Callable[[str, float], System] | None,
    name: str,
    value: float,
) -> dict:
    system = System.from_json(system_json)
    res, moved = sweep_point(system, scenario, gen, name, value, workdir=workdir, rebuild=rebuild)
    worst = max(res.verdicts, key=lambda v: v.max_rel)
    return {
        "parameter": name,
        "value": float(value),
        "passed": res.passed,
        "max_rel_error": worst.max_rel,
        "worst_signal": worst.name,
        "failures": [v.name for v in (*res.parameter_failures(), *res.failures())]
        + [f"guard:{g.name}" for g in res.guard_failures()],
        # each moved start at t = 0 in the model's run and in the code's (a plant state
        # is the model's plant in both, a controller state the code's own)
        "starts": {s: {"model": float(res.mil[s][0]), "code": float(res.sil[s][0])} for s in moved},
    }


def check_start_bindings(system: System, name: str) -> None:
    """Refuse a sweep of ``name`` without a rebuild where ``system``'s import recorded a
    start computed from it (it would stay where it is): :class:`ModelError` naming the
    state and what to sweep instead."""
    bound = system.metadata.get("modelica", {}).get("start_parameters", {})
    states = [s for s, reads in bound.items() if name in reads]
    if states:
        raise ModelError(
            f"sweep {name}: the start of '{states[0]}' in model '{system.name}' was computed "
            f"from '{name}' when the class was imported, and this System cannot compute it "
            f"again; sweep the Modelica class itself (mbd sil Package.Class or File.mo:Class "
            f"--sweep ...) so that the starts follow"
        )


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
    rebuild: Callable[[str, float], System] | None = None,
) -> list[dict]:
    """SIL for every value of parameter ``name``; results in the order of ``values``.

    ``rebuild(name, value)`` builds the model at each value (e.g. :class:`ModelicaVariant`),
    so that start values bound to the parameter follow; it must be picklable, and give
    ``system``'s states, signals and parameters.  Both runs start from its starts: the
    model's, and the code's, whose controller states ``init()`` would put at the nominal
    starts are set to the moved ones (as code generated at that value would hold them).
    Each row's ``starts`` holds, for every state moved, its value at t = 0 on both sides.

    The library is built once here; the tasks load it (on Dask, ``workdir`` must be on a
    file system the workers share).  ``progress`` shows the runs done on a terminal.
    Ctrl-C cancels the runs not started and raises :class:`SweepInterrupted` with the
    finished ones (in the order of ``values``).
    """
    from mbd.progress import Progress
    from mbd.sil.native import build_controller

    system.parameter(name)  # raises with the list of names
    if rebuild is None:
        check_start_bindings(system, name)
    values = list(values)
    if len(values) > MAX_RUNS:
        raise ModelError(f"a sweep of {len(values)} values is more than {MAX_RUNS} runs")
    build_controller(gen, Path(workdir) / "build_double")
    text = system.to_json(indent=None)
    task = partial(_one, text, scenario, gen, str(workdir), rebuild, name)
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
