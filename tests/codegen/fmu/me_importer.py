"""A second, tight Model Exchange importer for the tests: DOP853 on the FMU's ME interface.

fmpy's own ME driver integrates with CVode (SUNDIALS), variable order up to 5, which stops
near its step limit at relative tolerances below about 1e-13.  This importer drives the
FMI 2 / FMI 3 Model Exchange calls itself (fmpy's low-level ``FMU2Model``/``FMU3Model``)
with scipy's ``DOP853``, the explicit Runge-Kutta pair of order 8(5,3) of Dormand and
Prince with its 7th-order dense output (Hairer, Norsett and Wanner, *Solving Ordinary
Differential Equations I*, 2nd ed., section II.10), so a non-stiff plant with many events
can be integrated to about 1e-13.  State events are located on the event indicators: a sign
change over an accepted step is bracketed and narrowed by Brent's method
(``scipy.optimize.brentq``) on the indicator evaluated along the dense output, to the
first double at which the sign has changed.  The state at that instant comes from a
DOP853 step cut at the crossing, not from the dense output: the interpolant's error,
carried on through every event, was the largest error of the run (``backlash_drive``, 311
contacts in 2 s: 1e-6 of range from its closed form when restarted from the interpolant,
under 1e-9 with the cut step; fmpy's CVode, whose state at a root is its interpolant too,
CVODE's ``CV_ROOT_RETURN``, is 7e-6 off at 1e-13).  The FMU then runs its event
iteration (``fmi2NewDiscreteStates`` / ``fmi3UpdateDiscreteStates``) and the integrator
restarts from the re-initialised states.  Time events (``nextEventTime``) and the output
grid are step ends of the integrator, never interpolated.  The FMI call sequence follows
FMI 2.0.4 section 3.2.3 and FMI 3.0 sections 2.3 and 3.2 (the state machines).
"""

from __future__ import annotations

import ctypes
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
import numpy as np
from fmpy import fmi2, fmi3
from scipy.integrate import DOP853
from scipy.optimize import brentq

__all__ = ["MeRun", "simulate_me"]

#: event iterations allowed at one instant before the run is refused (FMUs bound theirs too)
MAX_EVENT_ITERATIONS = 100
#: integrator steps allowed per run (a bound, not a budget: a run needing more is refused)
MAX_STEPS = 5_000_000


@dataclass
class MeRun:
    """The result of :func:`simulate_me`.

    ``time`` is the output grid, ``values[name]`` each requested variable on it (its value
    after any event at that instant), ``events`` the instants of the state and time events
    handled (the initial event iteration excluded), ``steps`` the integrator's accepted steps.
    """

    time: np.ndarray
    values: dict[str, np.ndarray]
    events: list[float] = field(default_factory=list)
    steps: int = 0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.time if name == "time" else self.values[name]


class _Model:
    """The FMI calls of one ME instance, FMI 2 or 3 spelled the same."""

    def __init__(self, path: Path, fmi: int):
        self.md = fmpy.read_model_description(str(path))
        self.dir = fmpy.extract(str(path))
        self.fmi = fmi
        cls = fmi2.FMU2Model if fmi == 2 else fmi3.FMU3Model
        self.fmu = cls(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.modelExchange.modelIdentifier,
            instanceName="me_importer",
        )
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.nx = len(self.md.derivatives)
        self.nz = self.md.numberOfEventIndicators or 0
        self.x = np.zeros(self.nx)
        self.dx = np.zeros(self.nx)
        self.z = np.zeros(self.nz)
        self._px = self.x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._pdx = self.dx.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._pz = self.z.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def set(self, values: dict[str, float]) -> None:
        if values:
            vrs = [self.vr[n] for n in values]
            setter = self.fmu.setReal if self.fmi == 2 else self.fmu.setFloat64
            setter(vrs, [float(v) for v in values.values()])

    def get(self, names: list[str]) -> list[float]:
        vrs = [self.vr[n] for n in names]
        return list(self.fmu.getReal(vrs) if self.fmi == 2 else self.fmu.getFloat64(vrs))

    def initialize(self, start: dict[str, float]) -> tuple[bool, float]:
        """Instantiate, set ``start``, initialize, run the initial event iteration."""
        if self.fmi == 2:
            self.fmu.instantiate()
            self.fmu.setupExperiment(startTime=0.0)
            self.set(start)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.instantiate()
            self.set(start)
            self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()  # ME: now in event mode
        return self.event_iteration()

    def event_iteration(self) -> tuple[bool, float]:
        """Iterate the discrete states to a fixed point, back to continuous-time mode.

        Returns whether a next time event is defined, and its time.
        """
        for _ in range(MAX_EVENT_ITERATIONS):
            if self.fmi == 2:
                needed, terminate, _, _, defined, t_next = self.fmu.newDiscreteStates()
            else:
                needed, terminate, _, _, defined, t_next = self.fmu.updateDiscreteStates()
            if terminate:
                raise RuntimeError("the FMU asked to terminate at an event")
            if not needed:
                self.fmu.enterContinuousTimeMode()
                return bool(defined), float(t_next)
        raise RuntimeError(f"event iteration did not converge in {MAX_EVENT_ITERATIONS} rounds")

    def at(self, t: float, x: np.ndarray) -> None:
        self.fmu.setTime(t)
        self.x[:] = x
        self.fmu.setContinuousStates(self._px, self.nx)

    def states(self) -> np.ndarray:
        self.fmu.getContinuousStates(self._px, self.nx)
        return self.x.copy()

    def nominals(self) -> np.ndarray:
        out = np.zeros(self.nx)
        self.fmu.getNominalsOfContinuousStates(
            out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), self.nx
        )
        return out

    def derivatives(self, t: float, x: np.ndarray) -> np.ndarray:
        self.at(t, x)
        if self.fmi == 2:
            self.fmu.getDerivatives(self._pdx, self.nx)
        else:
            self.fmu.getContinuousStateDerivatives(self._pdx, self.nx)
        return self.dx.copy()

    def indicators(self, t: float, x: np.ndarray) -> np.ndarray:
        self.at(t, x)
        if self.nz:
            self.fmu.getEventIndicators(self._pz, self.nz)
        return self.z.copy()

    def completed_step(self) -> bool:
        enter_event_mode, terminate = self.fmu.completedIntegratorStep()
        if terminate:
            raise RuntimeError("the FMU asked to terminate after a step")
        return bool(enter_event_mode)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def _first_crossing(model: _Model, dense, t0: float, t1: float, z0: np.ndarray, z1: np.ndarray):
    """The earliest instant in (t0, t1] at which an indicator has changed sign, or None.

    Brent's method narrows each crossing to a bracket of a few ulp; the instant returned is
    the bracket's right end, where the FMU sees the indicator on its new side.
    """
    crossed = np.flatnonzero(np.signbit(z0) != np.signbit(z1))
    if crossed.size == 0:
        return None
    best = t1
    for i in crossed:
        side = np.signbit(z0[i])

        def zi(s, i=i):
            return model.indicators(s, dense(s))[i]

        a, b = t0, t1
        za, zb = zi(a), zi(b)
        if np.signbit(za) != side or np.signbit(zb) == side:
            continue  # the dense output disagrees with the step's ends: the end it is
        if za != 0.0 and zb != 0.0:
            root = brentq(zi, a, b, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=200)
            a, b = (root, b) if np.signbit(zi(root)) == side else (a, root)
        for _ in range(64):  # bisect the last few ulp: b is the first double past the crossing
            if b - a <= 2 * np.spacing(b):
                break
            m = 0.5 * (a + b)
            a, b = (m, b) if np.signbit(zi(m)) == side else (a, m)
        best = min(best, b)
    return best


def _step_to(model, t0, y0, t1, solver):
    """The state at ``t1`` by DOP853 steps from ``(t0, y0)`` (the step the crossing was found
    in, cut at the crossing): the method's own order, not the dense output's, carries on."""
    if t1 >= solver.t:
        return solver.y.copy()
    cut = DOP853(
        model.derivatives, t0, y0, t1, rtol=solver.rtol, atol=solver.atol, first_step=t1 - t0
    )
    while cut.status == "running":
        cut.step()
    if cut.status == "failed":
        raise RuntimeError(f"DOP853 failed at t = {cut.t}: {cut.message}")
    return cut.y.copy()


def simulate_me(
    path: str | Path,
    fmi: int,
    stop: float,
    interval: float,
    outputs: list[str],
    start_values: dict[str, float] | None = None,
    rtol: float = 1e-13,
    atol: float | None = None,
    max_step: float = 1e-3,
) -> MeRun:
    """Integrate the ME interface of the FMU at ``path`` from 0 to ``stop`` with DOP853.

    Parameters
    ----------
    path, fmi:
        The FMU and its FMI version (2 or 3).
    stop, interval:
        Stop time and output grid spacing [s]; the grid points are step ends.
    outputs:
        Names of the variables recorded on the grid.
    start_values:
        Start values set before initialization.
    rtol, atol:
        DOP853's tolerances; ``atol`` defaults to ``rtol`` times each state's nominal.
    max_step:
        The largest step [s] of a model with event indicators, as the FMUs' Co-Simulation
        default ``cs_max_step``: signs are compared at step ends, so an indicator that
        crosses twice inside one step goes unseen (a short contact after a free flight,
        whose polynomial motion DOP853 would step over in one step); a pair of crossings
        closer than ``max_step`` can still be missed, as by any importer that checks signs.
    """
    model = _Model(Path(path), fmi)
    try:
        return _run(model, stop, interval, outputs, start_values or {}, rtol, atol, max_step)
    finally:
        model.close()


def _run(model, stop, interval, outputs, start, rtol, atol, max_step) -> MeRun:
    has_time_event, t_event = model.initialize(start)
    n_grid = int(round(stop / interval))
    grid = np.round(np.arange(n_grid + 1) * interval, 12)
    recorded = {n: np.zeros(n_grid + 1) for n in outputs}
    run = MeRun(grid, recorded)
    atol = rtol * model.nominals() if atol is None else atol
    largest = max_step if model.nz else np.inf  # without indicators nothing can be missed
    t, x = 0.0, model.states()
    model.at(t, x)
    for n, v in zip(outputs, model.get(outputs)):
        recorded[n][0] = v
    k = 1
    while k <= n_grid:
        t_end = grid[k]
        time_event = has_time_event and t_event <= t_end + 1e-12
        if time_event:
            t_end = t_event
        solver = DOP853(model.derivatives, t, x, t_end, rtol=rtol, atol=atol, max_step=largest)
        z = model.indicators(t, x)
        state_event = cut = False
        while solver.status == "running":
            if run.steps >= MAX_STEPS:
                raise RuntimeError(f"more than {MAX_STEPS} steps")
            t_prev, y_prev = solver.t, solver.y.copy()
            solver.step()
            run.steps += 1
            if solver.status == "failed":
                raise RuntimeError(f"DOP853 failed at t = {t_prev}: {solver.message}")
            z_new = model.indicators(solver.t, solver.y)
            hit = None
            if np.any(np.signbit(z) != np.signbit(z_new)):  # dense output: 3 more stages
                hit = _first_crossing(model, solver.dense_output(), t_prev, solver.t, z, z_new)
            if hit is not None:
                t, x = hit, _step_to(model, t_prev, y_prev, hit, solver)
                # the cut step's state may lie an ulp short of the interpolant's crossing:
                # then restart from it, and the next step finds the crossing ulps later
                state_event = bool(np.any(np.signbit(model.indicators(t, x)) != np.signbit(z)))
                cut = True
                break
            z = z_new
            model.at(solver.t, solver.y)
            if model.completed_step():  # the FMU asks for an event at this step's end
                t, x = solver.t, solver.y.copy()
                state_event = True
                break
        if not (state_event or cut):
            t, x = solver.t, solver.y.copy()
        model.at(t, x)
        if state_event or (time_event and t >= t_end):
            model.fmu.enterEventMode()
            has_time_event, t_event = model.event_iteration()
            x = model.states()
            model.at(t, x)
            run.events.append(t)
        if t >= grid[k] - 1e-12:  # a grid point: record after the event there
            for n, v in zip(outputs, model.get(outputs)):
                recorded[n][k] = v
            k += 1
    return run
