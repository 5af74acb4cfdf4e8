"""Benchmark of state events in the FMU and of the error-controlled Co-Simulation step.

Run:  .venv/bin/python bench/bench_fmu_events.py [--repeats N]

1. Events per second: ``stick_slip`` over 60 s (about 180 stick/slip switches), driven
   through the raw FMI 2 Co-Simulation interface (fmpy's ``FMU2Slave``), and under
   fmpy's CVode in Model Exchange (where fmpy's Python loop dominates).
   Co-Simulation is timed with 10 ms and with 1 s communication steps (the latter is
   the C code's own rate; the event count comes from the 10 ms run, which sees every
   switch).
2. The cost of the event-aware Co-Simulation step against the fixed RK4 step, same run:
   the smooth ``dc_motor`` plant exported with ``integrator="rk4"`` (1 ms sub-step) and
   ``"dopri5"`` (tolerance 1e-8, largest step 1 ms), over 10 s in 1 ms communication
   steps (one RK4 sub-step each, the ctypes call included) and in 1 s steps (the
   integration alone); CPU time per communication step and the ratio; with the error of
   each against fmpy's CVode at 1e-12.
3. The EPS plant (``eps``, plant part; current loop time constant about 1 ms) under
   constant inputs: the largest difference CS - ME (CVode at 1e-10) over 0.5 s relative
   to each output's range, for RK4 at the 1 ms sub-step and for Dormand-Prince at
   tolerance 1e-8.

Times are thread CPU time (``time.thread_time``), the best of ``--repeats`` runs, so
preemption on a shared machine does not count; nothing here is asserted.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Slave

from mbd.catalog import load
from mbd.codegen.fmu import export_fmu


def best(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.thread_time()
        out = fn()
        times.append(time.thread_time() - t0)
    return min(times), out


def run_cs(path: Path, stop: float, h: float, watch: str, start: dict[str, float]):
    """Step the FMI 2 CS instance to ``stop``; returns the number of changes of ``watch``."""
    md = fmpy.read_model_description(str(path))
    unzip = fmpy.extract(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzip,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bench",
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    if start:
        fmu.setReal([vr[n] for n in start], list(start.values()))
    fmu.exitInitializationMode()
    n = round(stop / h)
    changes, last = 0, fmu.getReal([vr[watch]])[0]
    t0 = time.thread_time()
    for k in range(n):
        fmu.doStep(k * h, h)
        now = fmu.getReal([vr[watch]])[0]
        changes += now != last
        last = now
    cpu = time.thread_time() - t0
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(unzip, ignore_errors=True)
    return cpu, changes, n


def events_per_second(tmp: Path, repeats: int) -> None:
    path = export_fmu(load("stick_slip"), tmp / "stick_slip.fmu", fmi=2)
    # 10 ms steps see every switch (each phase lasts > 0.2 s); 1 s steps time the C code
    _, events, _ = run_cs(path, 60.0, 0.01, "friction_mode", {})
    for h in (0.01, 1.0):
        cpu = min(run_cs(path, 60.0, h, "friction_mode", {})[0] for _ in range(repeats))
        print(
            f"stick_slip CS (Dormand-Prince, tol 1e-8), communication step {h:g} s: "
            f"{events} events in 60 s, {cpu * 1e3:.1f} ms CPU, {events / cpu:,.0f} events/s"
        )
    t_me, res = best(
        lambda: fmpy.simulate_fmu(
            str(path),
            fmi_type="ModelExchange",
            stop_time=60.0,
            output_interval=0.01,
            relative_tolerance=1e-8,
            output=["friction_mode"],
        ),
        repeats,
    )
    n_me = int(np.count_nonzero(np.diff(res["friction_mode"])))
    print(
        f"stick_slip ME under fmpy CVode (rtol 1e-8): {n_me} events, {t_me * 1e3:.1f} ms CPU, "
        f"{n_me / t_me:,.0f} events/s (fmpy's Python loop included)"
    )


def _me_reference(path: Path, stop: float, outputs, start, interval):
    return fmpy.simulate_fmu(
        str(path),
        fmi_type="ModelExchange",
        stop_time=stop,
        output_interval=interval,
        relative_tolerance=1e-12,
        start_values=start,
        output=outputs,
    )


def _cs(path: Path, stop: float, outputs, start, interval, step=None):
    return fmpy.simulate_fmu(
        str(path),
        fmi_type="CoSimulation",
        stop_time=stop,
        output_interval=interval,
        step_size=step,
        start_values=start,
        output=outputs,
    )


def _rel_diff(a, b, outputs) -> float:
    return max(
        float(np.max(np.abs(a[n] - b[n])) / max(np.ptp(a[n]), np.max(np.abs(a[n])), 1e-300))
        for n in outputs
    )


def step_cost(tmp: Path, repeats: int) -> None:
    system = load("dc_motor")
    inputs = {s.name: 1.0 for s in system.continuous.inputs}
    outputs = list(system.continuous.output_names)
    rk4 = export_fmu(system, tmp / "dc_rk4.fmu", integrator="rk4")
    dp = export_fmu(system, tmp / "dc_dopri5.fmu", integrator="dopri5")
    watch = outputs[0]
    ref = _me_reference(rk4, 1.0, outputs, inputs, 1e-3)
    e_rk4 = _rel_diff(ref, _cs(rk4, 1.0, outputs, inputs, 1e-3), outputs)
    e_dp = _rel_diff(ref, _cs(dp, 1.0, outputs, inputs, 1e-3), outputs)
    # 1 ms steps: one RK4 sub-step per call (fmpy's ctypes call included); 1 s steps: the
    # integration alone (1000 RK4 sub-steps, or as many steps as the tolerance needs)
    for h in (1e-3, 1.0):
        n = round(10.0 / h)
        t_rk4 = min(run_cs(rk4, 10.0, h, watch, inputs)[0] for _ in range(repeats))
        t_dp = min(run_cs(dp, 10.0, h, watch, inputs)[0] for _ in range(repeats))
        print(
            f"dc_motor CS, {n} steps of {h:g} s: RK4 {t_rk4 / n * 1e6:.2f} us/step, "
            f"Dormand-Prince (event-aware, tol 1e-8) {t_dp / n * 1e6:.2f} us/step, "
            f"ratio {t_dp / t_rk4:.2f}"
        )
    print(
        f"dc_motor CS error vs CVode 1e-12 over 1 s (of the range): RK4 (1 ms) {e_rk4:.1e}, "
        f"Dormand-Prince (tol 1e-8) {e_dp:.1e}"
    )


def eps_difference(tmp: Path) -> None:
    system = load("eps")
    outputs = list(system.continuous.output_names)
    inputs = {"T_driver": 2.0, "i_ref": 5.0, "F_yf": 0.0}
    for integrator in ("rk4", "dopri5"):
        path = export_fmu(
            system, tmp / f"eps_{integrator}.fmu", part="plant", integrator=integrator
        )
        me = _me_reference(path, 0.5, outputs, inputs, 1e-3)
        cs = _cs(path, 0.5, outputs, inputs, 1e-3)
        worst = {n: _rel_diff(me, cs, [n]) for n in outputs}
        name = max(worst, key=worst.get)
        print(
            f"eps plant CS ({integrator}) - ME (CVode 1e-12), constant inputs {inputs}, "
            f"0.5 s: largest {worst[name]:.1e} of the range ('{name}')"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="mbd-bench-fmu-events-"))
    try:
        events_per_second(tmp, args.repeats)
        step_cost(tmp, args.repeats)
        eps_difference(tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
