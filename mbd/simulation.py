"""Simulation of a System for model-in-the-loop runs (MIL).

Theory and sources: docs/THEORY.md §1.3-1.4.

Two integrators for the continuous partition:

- ``"rk4"``: fixed-step classical Runge-Kutta, deterministic, the reference that SIL
  compares generated code against.  One CasADi call per step.
- ``"cvodes"``: CasADi's adaptive BDF/Adams integrator (SUNDIALS), for accuracy checks.
  Inputs are held constant over each output interval ``dt`` (zero-order hold).

The discrete partition (if any) is updated every ``Ts``; its outputs are held between
samples.  At a sample instant ``t_k`` the plant outputs are evaluated with the previously
held controller outputs, then ``y_k = G(z_k, u_k)`` and ``z_(k+1) = F(z_k, u_k)``; the
recorded ``z`` at ``t_k`` is ``z_k`` (the state that produced ``y_k``).  The controller
step is guarded as the generated code's is (:mod:`mbd.guard`): non-finite inputs are
replaced, out-of-range ones clamped, non-finite outputs and updates not used.

Inputs are given by name as a number, a callable ``u(t)`` (scalar), or a time series
``(t_array, value_array)`` (linear interpolation, held beyond its ends).  An input not
given takes the system's default stimulus, ``system.metadata.stimuli[name]`` (a
:class:`~mbd.metadata.Stimulus`, for example a planned reference trajectory), else its
``start`` value.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import casadi as ca
import numpy as np

from mbd.guard import StepGuard
from mbd.system import Continuous, Discrete, InconsistentSystem, ModelError, Signal, System

__all__ = [
    "ControllerImplementation",
    "InputSpec",
    "ModelController",
    "initial_state",
    "input_function",
    "input_sources",
    "input_specs",
    "step_size",
    "rk4_step_function",
    "SimulationError",
    "SimulationResult",
    "simulate",
]

InputSpec = float | Callable[[float], float] | tuple[Sequence[float], Sequence[float]]


class SimulationError(ModelError):
    """A simulation request that cannot be carried out as asked."""


@dataclass
class SimulationResult:
    """Time grid ``t`` and one array per signal (states, inputs, outputs, discrete states)."""

    model: str
    t: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    #: The event log of a model with events (:class:`mbd.event_simulation.EventRecord`).
    events: list[Any] = field(default_factory=list)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(
                f"simulation of '{self.model}' has no signal '{name}'; "
                f"it has: {', '.join(self.signals)}"
            ) from None

    def to_csv(self, path: str | Path) -> Path:
        path = Path(path)
        names = list(self.signals)
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["time"] + names)
            w.writerow(["s"] + [self.units.get(n, "") for n in names])
            cols = [self.signals[n] for n in names]
            for i, t in enumerate(self.t):
                w.writerow([repr(float(t))] + [repr(float(c[i])) for c in cols])
        return path

    def plot(self, path: str | Path, signals: Sequence[str] | None = None) -> Path:
        """Write a PNG with one subplot per signal (default: all outputs and states)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        names = list(signals) if signals else list(self.signals)
        fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 1.6 * len(names) + 1))
        axes = np.atleast_1d(axes)
        for ax, n in zip(axes, names):
            ax.plot(self.t, self[n], lw=1.2)
            unit = self.units.get(n, "")
            ax.set_ylabel(f"{n}\n[{unit}]" if unit else n, fontsize=8)
            ax.grid(True, alpha=0.3)
        axes[-1].set_xlabel("time [s]")
        fig.suptitle(f"{self.model}")
        fig.tight_layout()
        path = Path(path)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path


class ControllerImplementation(Protocol):
    """What evaluates the discrete partition: the model itself, or generated code (SIL)."""

    def reset(self, z0: np.ndarray, p: np.ndarray) -> None:
        """Start from discrete state ``z0`` with parameter vector ``p``."""

    def step(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One sample: return ``(z_k, y_k)`` with ``y_k = G(z_k, u)``, then advance ``z``."""


class ModelController:
    """The discrete partition evaluated through its CasADi functions (MIL), behind the
    same guard as the generated step (:mod:`mbd.guard`; counts in ``guard.counts``)."""

    def __init__(self, disc: Discrete) -> None:
        self.disc = disc
        self.guard = StepGuard.of(disc)

    def reset(self, z0: np.ndarray, p: np.ndarray) -> None:
        self.z, self.p = np.asarray(z0, dtype=float), np.asarray(p, dtype=float)
        self.guard = StepGuard.of(self.disc)

    def step(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z_k = self.z
        u = self.guard.inputs(u)
        y = np.asarray(self.disc.G(z_k, u, self.p), dtype=float).ravel()
        z_next = np.asarray(self.disc.F(z_k, u, self.p), dtype=float).ravel()
        self.z = self.guard.state(z_k, z_next)
        return z_k, self.guard.outputs(y)


def input_function(name: str, spec: InputSpec) -> Callable[[float], float]:
    """Turn an input specification (number, callable, time series) into ``u(t)``."""
    if callable(spec):
        return lambda t: float(spec(t))
    if isinstance(spec, tuple) and len(spec) == 2:
        ts, vs = (np.asarray(a, dtype=float) for a in spec)
        if ts.ndim != 1 or ts.shape != vs.shape or ts.size == 0 or np.any(np.diff(ts) < 0):
            raise SimulationError(
                f"input '{name}': a time series needs two equal-length 1-D arrays with "
                f"non-decreasing time"
            )
        return lambda t: float(np.interp(t, ts, vs))
    try:
        v = float(spec)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SimulationError(
            f"input '{name}': expected a number, a callable u(t) or (t, values), got {spec!r}"
        ) from None
    return lambda t: v


def simulate(
    system: System,
    stop: float,
    *,
    dt: float | None = None,
    inputs: Mapping[str, InputSpec] | None = None,
    params: Mapping[str, float] | None = None,
    x0: Sequence[float] | Mapping[str, float] | None = None,
    z0: Sequence[float] | Mapping[str, float] | None = None,
    method: str = "rk4",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    controller: ControllerImplementation | None = None,
) -> SimulationResult:
    """Simulate ``system`` from 0 to ``stop`` seconds on a grid of step ``dt``.

    ``dt`` defaults to ``Ts`` (discrete) divided so that it is at most 1 ms, or 1 ms.
    With a discrete partition ``Ts`` must be an integer multiple of ``dt``.
    ``controller`` replaces the evaluation of the discrete partition (default: the
    model's own functions), which is how SIL runs generated code in the same loop.
    A model with state or time events is simulated by
    :func:`mbd.event_simulation.simulate_events` (error-controlled steps, event location);
    ``method`` then names its solver, and the default ``"rk4"`` means ``"dop853"``.
    """
    if system.continuous is not None and getattr(system.continuous, "events", None) is not None:
        from mbd.event_simulation import simulate_events

        return simulate_events(
            system, stop, dt=dt, inputs=inputs, params=params, x0=x0, z0=z0, method=method,
            rtol=rtol, atol=atol, controller=controller,
        )  # fmt: skip
    if not (math.isfinite(stop) and stop > 0):
        raise SimulationError(f"model '{system.name}': stop time must be > 0, got {stop}")
    if method not in ("rk4", "cvodes"):
        raise SimulationError(f"unknown method '{method}'; use 'rk4' or 'cvodes'")
    disc, cont = system.discrete, system.continuous
    dt, sub = step_size(system, dt)
    n = int(round(stop / dt))
    t = np.arange(n + 1) * dt
    ext_fns = [
        input_function(s.name, spec) for s, spec in zip(system.inputs, input_specs(system, inputs))
    ]
    p = system.parameter_vector(params)

    x = initial_state(system, cont, x0, "state") if cont else np.zeros(0)
    z = initial_state(system, disc, z0, "discrete state") if disc else np.zeros(0)
    ext_at = lambda tt: np.array([fn(tt) for fn in ext_fns], dtype=float)  # noqa: E731
    recorder = _Recorder()

    yd = np.array([s.start for s in disc.outputs], dtype=float) if disc else np.zeros(0)
    if cont:
        src_c = input_sources(system, cont)
        stepper = (
            rk4_step_function(cont, dt) if method == "rk4" else _cvodes_step(cont, dt, rtol, atol)
        )
    if disc:
        src_d = input_sources(system, disc)
        controller = controller or ModelController(disc)
        controller.reset(z, p)

    yc = np.zeros(len(cont.outputs)) if cont else np.zeros(0)
    for k in range(n + 1):
        tk = t[k]
        e0 = ext_at(tk)
        if cont:
            uc = _gather(src_c, e0, yd, yc)
            yc = np.asarray(cont.g(x, uc, p), dtype=float).ravel()
        if disc and k % sub == 0:
            z_k, yd = controller.step(_gather(src_d, e0, yd, yc))
        if cont:
            uc = _gather(src_c, e0, yd, yc)
            yc = np.asarray(cont.g(x, uc, p), dtype=float).ravel()
            recorder.add(k, cont.states, x)
            recorder.add(k, cont.outputs, yc)
        if disc:
            recorder.add(k, disc.states, z_k)
            recorder.add(k, disc.outputs, yd)
        recorder.add(k, system.inputs, e0)
        if cont and k < n:
            um = _gather(src_c, ext_at(tk + dt / 2), yd, yc)
            u1 = _gather(src_c, ext_at(tk + dt), yd, yc)
            x = np.asarray(stepper(x, uc, um, u1, p), dtype=float).ravel()
            if not np.all(np.isfinite(x)):
                raise SimulationError(
                    f"model '{system.name}': the state became non-finite at t = {tk + dt:.6g} s"
                )
    return SimulationResult(
        system.name,
        t,
        recorder.signals(),
        recorder.units,
        {"method": method, "dt": dt, "hash": system.hash},
    )


def initial_state(
    system: System,
    part: Continuous | Discrete,
    given: Sequence[float] | Mapping[str, float] | None,
    label: str,
) -> np.ndarray:
    """The initial state of ``part``: its ``x0``, with the values ``given`` by name or as a
    whole vector (``label`` names the state in errors: "state", "discrete state")."""
    v = part.x0.copy()
    if given is None:
        return v
    if isinstance(given, Mapping):
        for k, val in given.items():
            if k not in part.state_names:
                raise SimulationError(f"model '{system.name}' has no {label} '{k}'")
            v[part.state_names.index(k)] = float(val)
        return v
    g = np.asarray(given, dtype=float)
    if g.shape != v.shape:
        raise SimulationError(f"model '{system.name}': {label} needs {v.size} values")
    return g


def _gather(
    src: list[tuple[str, int]], ext: np.ndarray, yd: np.ndarray, yc: np.ndarray
) -> np.ndarray:
    """The input vector of a partition from its sources (:func:`input_sources`)."""
    pools = {"ext": ext, "disc": yd, "cont": yc}
    return np.array([pools[k][i] for k, i in src], dtype=float)


class _Recorder:
    """The recorded columns of a run, one value per grid point and signal name."""

    def __init__(self) -> None:
        self.columns: dict[str, list[float]] = {}
        self.units: dict[str, str] = {}

    def add(self, k: int, signals: Sequence[Signal], values: Sequence[float]) -> None:
        """Record the ``values`` of ``signals`` at grid point ``k``."""
        for s, value in zip(signals, values):
            col = self.columns.setdefault(s.name, [])
            if len(col) > k:  # a state that is also an output of the same name: one column
                col[k] = float(value)
            else:
                col.append(float(value))
            self.units.setdefault(s.name, s.unit)

    def signals(self) -> dict[str, np.ndarray]:
        return {name: np.asarray(col) for name, col in self.columns.items()}


def step_size(system: System, dt: float | None = None) -> tuple[float, int]:
    """The integration step and the steps per controller sample: ``(dt, Ts / dt)``.

    ``dt`` defaults to ``Ts`` divided so that it is at most 1 ms, or 1 ms without a
    controller; ``Ts`` must be an integer multiple of it.
    """
    disc = system.discrete
    if dt is None:
        dt = disc.Ts / math.ceil(disc.Ts / 1e-3 - 1e-9) if disc else 1e-3
    if not dt > 0:
        raise SimulationError(f"model '{system.name}': dt must be > 0, got {dt}")
    if disc is None:
        return float(dt), 1
    sub = round(disc.Ts / dt)
    if sub < 1 or abs(sub * dt - disc.Ts) > 1e-9 * disc.Ts:
        raise SimulationError(
            f"model '{system.name}': Ts = {disc.Ts} s is not an integer multiple of dt = {dt} s"
        )
    return float(dt), sub


def input_specs(system: System, inputs: Mapping[str, InputSpec] | None) -> list[InputSpec]:
    """The specification of every external input: given, else default stimulus, else start.

    Unknown names raise, listing the system's inputs.
    """
    ext_names = [s.name for s in system.inputs]
    inputs = dict(inputs or {})
    unknown = set(inputs) - set(ext_names)
    if unknown:
        raise SimulationError(
            f"model '{system.name}' has no input(s) {sorted(unknown)}; "
            f"its inputs are: {', '.join(ext_names) or '(none)'}"
        )
    stimuli = {k: v.series() for k, v in system.metadata.stimuli.items()}
    return [inputs.get(s.name, stimuli.get(s.name, s.start)) for s in system.inputs]


def input_sources(system: System, part: Continuous | Discrete) -> list[tuple[str, int]]:
    """Where each input of ``part`` comes from: ``("ext", i)``, ``("disc", j)`` or ``("cont", j)``.

    ``i`` indexes the system's external inputs, ``j`` the other partition's outputs.
    """
    disc, cont = system.discrete, system.continuous
    ext_names = [s.name for s in system.inputs]
    src = []
    for s in part.inputs:
        if disc and part is not disc and s.name in disc.output_names:
            src.append(("disc", disc.output_names.index(s.name)))
        elif cont and part is not cont and s.name in cont.output_names:
            src.append(("cont", cont.output_names.index(s.name)))
        elif s.name in ext_names:
            src.append(("ext", ext_names.index(s.name)))
        else:
            raise InconsistentSystem(f"model '{system.name}': input '{s.name}' is unwired")
    return src


def rk4_step_function(cont: Continuous, dt: float) -> ca.Function:
    """One classical RK4 step of length ``dt`` as a CasADi function.

    ``(x, u(t), u(t + dt/2), u(t + dt), p) -> x(t + dt)``; the same function serves MIL
    and, through generated C, the compiled SIL loop.
    """
    nx, nu = len(cont.states), len(cont.inputs)
    x = ca.SX.sym("x", nx)
    u0, um, u1 = (ca.SX.sym(n, nu) for n in ("u0", "um", "u1"))
    p = ca.SX.sym("p", cont.f.size1_in(2))
    k1 = cont.f(x, u0, p)
    k2 = cont.f(x + dt / 2 * k1, um, p)
    k3 = cont.f(x + dt / 2 * k2, um, p)
    k4 = cont.f(x + dt * k3, u1, p)
    xn = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("rk4_step", [x, u0, um, u1, p], [xn], ["x", "u0", "um", "u1", "p"], ["xf"])


def _cvodes_step(cont: Continuous, dt: float, rtol: float, atol: float):
    """One CVODES step of length ``dt`` with the inputs held at their start value."""
    nu = len(cont.inputs)
    x = ca.SX.sym("x", len(cont.states))
    up = ca.SX.sym("up", nu + cont.f.size1_in(2))
    dae = {"x": x, "p": up, "ode": cont.f(x, up[:nu], up[nu:])}
    integ = ca.integrator("cvodes_step", "cvodes", dae, 0.0, dt, {"abstol": atol, "reltol": rtol})

    def step(x, u0, um, u1, p):
        return integ(x0=x, p=np.concatenate([u0, p]))["xf"]

    return step
