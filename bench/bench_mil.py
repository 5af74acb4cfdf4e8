"""MIL speed: the compiled engine against the Python MIL loop and the compiled SIL loop.

    .venv/bin/python bench/bench_mil.py [--duration 10] [--model scara_pick_place]
    .venv/bin/python bench/bench_mil.py --model stick_slip --duration 100   # with events

Same model, same run: wall times of MIL in the Python loop (the reference), MIL on the
compiled engine (:mod:`mbd.codegen.compiled_loop`, the model's own CasADi functions in C)
and SIL on the same engine with the generated controller (:mod:`mbd.sil.compiled_loop`),
each against real time and against the Python loop, and the largest difference of the two
MIL results (relative to each signal's range).  The compiled runs are timed at their best
of ``--repeat`` (after a first run that builds or fetches the library from the compile
cache, timed apart).  The goal of issue 17 for the SCARA cell: compiled MIL >= 300x real time.

A model with state or time events runs the Python event loop (DOP853 with event location,
the reference) against the compiled event engine (:mod:`mbd.codegen.event_loop`, RK4 with
event location inside the step) and reports events per second of each, the largest
difference of their event times and whether their event logs name the same events; and
the cost of the compiled engine's local error estimate: the same loop built without it
(``EventLoopEngine(local_error=False)``, the engine as it was before the estimate), at its
best of ``--repeat`` in the same run.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from mbd.catalog import load
from mbd.codegen import generate
from mbd.codegen.compiled_loop import simulate_compiled
from mbd.codegen.event_loop import EventLoopEngine
from mbd.sil.compiled_loop import CompiledLoop
from mbd.simulation import initial_state, simulate


def _timed(fn, repeat: int = 1) -> tuple[float, float]:
    """Best wall time and best CPU time of this process over ``repeat`` calls of ``fn``
    (CPU time says what the run costs on a machine that other jobs share)."""
    wall = cpu = float("inf")
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = min(wall, time.perf_counter() - w0), min(cpu, time.process_time() - c0)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--model", default="scara_pick_place")
    ap.add_argument("--repeat", type=int, default=10, help="repetitions of the compiled runs")
    args = ap.parse_args()
    system, d = load(args.model), args.duration
    _ = system.hash  # computed once (it is cached), outside every timing
    if getattr(system.continuous, "events", None) is not None:
        _bench_events(system, args)
        return
    runs = {}
    runs["MIL, Python loop (reference)"] = _timed(
        lambda: runs.setdefault("ref", simulate(system, d))
    )
    reference = runs.pop("ref")
    first, _ = _timed(lambda: runs.setdefault("compiled", simulate_compiled(system, d)))
    compiled = runs.pop("compiled")
    label = f"best of {args.repeat}"
    runs[f"MIL, compiled ({label})"] = _timed(lambda: simulate_compiled(system, d), args.repeat)
    worst = max(
        float(np.max(np.abs(compiled[n] - reference[n])) / (np.ptp(reference[n]) or 1.0))
        for n in reference.signals
    )
    if system.discrete is not None and system.continuous is not None:
        with tempfile.TemporaryDirectory() as tmp:
            gen = generate(system, f"{tmp}/code")
            loop = CompiledLoop(system, gen, f"{tmp}/loop", reference.meta["dt"])
            runs[f"SIL, compiled ({label})"] = _timed(lambda: loop.run(d), args.repeat)
    python_wall, python_cpu = runs["MIL, Python loop (reference)"]
    print(f"{args.model}, {d:g} s simulated, dt = {reference.meta['dt']:g} s; wall | CPU time")
    for name, (wall, cpu) in runs.items():
        print(
            f"  {name:<34} {wall:8.4f} s {d / wall:7.1f}x real time {python_wall / wall:7.1f}x "
            f"Python | {cpu:8.4f} s {d / cpu:7.1f}x real time {python_cpu / cpu:7.1f}x Python"
        )
    print(f"  compiled MIL, first run (build or cache hit): {first:.2f} s")
    print(f"  compiled MIL against the Python loop: max |difference| / range = {worst:.3e}")
    print("  goal (issue 17): compiled MIL of the SCARA cell >= 300x real time")


def _bench_events(system, args) -> None:
    """The Python event loop against the compiled event engine: events per second."""
    d, runs = args.duration, {}
    runs["MIL, Python event loop (reference)"] = _timed(
        lambda: runs.setdefault("ref", simulate(system, d))
    )
    reference = runs.pop("ref")
    first, _ = _timed(lambda: runs.setdefault("compiled", simulate_compiled(system, d)))
    compiled = runs.pop("compiled")
    runs[f"MIL, compiled (best of {args.repeat})"] = _timed(
        lambda: simulate_compiled(system, d), args.repeat
    )
    # the estimate's cost: the engine's own run, with and without it (no result wrapping)
    cont, disc = system.continuous, system.discrete
    x0 = initial_state(system, cont, None, "state")
    z0 = initial_state(system, disc, None, "discrete state") if disc else np.zeros(0)
    loops = {}
    for checked in (True, False):
        engine = EventLoopEngine(system, compiled.meta["dt"], local_error=checked)
        name = f"  engine loop {'with' if checked else 'without'} estimate"
        loops[checked] = runs[name] = _timed(
            lambda engine=engine: (engine.start(x0, z0), engine.run(d)), args.repeat
        )
    n_ref, n_compiled = len(reference.events), len(compiled.events)
    same = [(e.kind, e.causes) for e in compiled.events] == [
        (e.kind, e.causes) for e in reference.events
    ]
    python_wall, python_cpu = runs["MIL, Python event loop (reference)"]
    print(
        f"{args.model}, {d:g} s simulated, dt = {compiled.meta['dt']:g} s, events: Python "
        f"{n_ref}, compiled {n_compiled}; wall | CPU time"
    )
    for name, (wall, cpu) in runs.items():
        events = n_ref if "Python" in name else n_compiled
        print(
            f"  {name:<36} {wall:8.4f} s {d / wall:8.1f}x real time {events / wall:10.0f} "
            f"events/s {python_wall / wall:7.1f}x Python | {cpu:8.4f} s "
            f"{python_cpu / cpu:7.1f}x Python"
        )
    print(f"  compiled MIL, first run (build or cache hit): {first:.2f} s")
    error = compiled.meta["local_error"]
    print(
        f"  local error estimate: the loop takes {loops[True][0] / loops[False][0]:.2f}x the "
        f"wall time (CPU {loops[True][1] / loops[False][1]:.2f}x) of the loop without it; largest "
        f"estimate {error['ratio']:.3g} of its tolerance (rtol {error['rtol']:g}, atol "
        f"{error['atol']:g}) at t = {error['t']:g} s ({error['state']})"
    )
    if same:
        worst = max((abs(a.t - b.t) for a, b in zip(compiled.events, reference.events)),
                    default=0.0)  # fmt: skip
        print(f"  the same events in both logs; max |event time difference| = {worst:.3e} s")
    else:
        print("  the two event logs differ (the RK4 step is too coarse for this model: use --dt)")


if __name__ == "__main__":
    main()
