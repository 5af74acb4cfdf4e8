"""The plant simulator of a HIL session: the model's continuous partition, stepped with
the same RK4 kernel as MIL, paced to the wall clock or to the controller.

The plant runs on the compiled engine of MIL (:mod:`mbd.codegen.compiled_loop`: the
model's ``f`` and ``g`` generated to C) or, with ``engine="python"``, through CasADi's
virtual machine, the reference; both give the same trace bit for bit.  On the compiled
engine a whole sample period (:meth:`PlantSimulator.run_period`: the commands through the
actuator limits, the measurement, the RK4 steps and their recorded rows) is one C call on
buffers allocated once, whose addresses are prepared once: the Python around it is a few
microseconds, so that the plant keeps a 10 kHz rate group's deadlines.

At each sample instant ``t_k`` the simulator does what :func:`mbd.simulation.simulate`
does around the controller: it evaluates the plant outputs with the commands held from the
previous sample (:meth:`PlantSimulator.measure`, the controller's inputs: external
references and sensors), takes the controller's new commands
(:meth:`PlantSimulator.actuate`) and integrates to the next sample
(:meth:`PlantSimulator.advance`).  Stepped in lock-step, the trace is the MIL/SIL trace.

Options that make the bus see a less ideal plant: sensor emulation (:class:`Sensors`:
quantisation, Gaussian noise, a transport delay in samples) on the controller inputs that
are plant outputs, and actuator limits on the commands.

:class:`Pacer` paces a loop to absolute deadlines of ``time.monotonic_ns`` and keeps its
own wake-latency and execution-time statistics in bounded memory
(:class:`~mbd.hil.timing.TimingHistogram`); a late loop either catches up (runs the
missed periods back to back) or skips them (the simulated time falls behind the clock).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mbd.hil.timing import TimingHistogram
from mbd.simulation import (
    InputSpec,
    SimulationError,
    SimulationResult,
    input_function,
    input_sources,
    input_specs,
    rk4_step_function,
)
from mbd.system import ModelError, System

__all__ = ["FmuPlant", "Pacer", "PlantError", "PlantSimulator", "Sensors", "plant_fmu"]

_INPUT_WINDOW = 4096  # plant steps of external inputs tabulated at once
_ROW_BLOCK = 1024  # recorded rows allocated at once

# The counters of a plant (int64), in the order of enum plant_counter of
# codegen/templates/closed_loop.in.c, which reads and writes them.
_STEP, _YC_AT, _SATURATIONS, _TABLE_K0, _FEEDTHROUGH, _SUB = range(6)
# The ops of mbd_loop_plant_period (its PLANT_ACTUATE, PLANT_MEASURE, PLANT_ADVANCE).
_ACTUATE, _MEASURE, _ADVANCE = 1, 2, 4


class PlantError(ModelError):
    """A plant simulator that cannot be set up as asked (names the model and option)."""


@dataclass(frozen=True)
class Sensors:
    """Sensor emulation on the controller inputs that are plant outputs.

    ``quantum`` and ``noise`` map a signal name (or ``"*"``, every sensor) to the
    quantisation step and the noise standard deviation (in the signal's unit); ``delay``
    is a transport delay in samples.  Noise is drawn from ``numpy.random.default_rng(seed)``.
    """

    quantum: Mapping[str, float] = field(default_factory=dict)
    noise: Mapping[str, float] = field(default_factory=dict)
    delay: int = 0
    seed: int = 0

    @property
    def ideal(self) -> bool:
        return not self.quantum and not self.noise and self.delay == 0


def _per_signal(table: Mapping[str, float], names: list[str], what: str, model: str) -> np.ndarray:
    unknown = set(table) - set(names) - {"*"}
    if unknown:
        raise PlantError(
            f"model '{model}': sensor {what} for {sorted(unknown)}, which are not sensors "
            f"(plant outputs read by the controller: {', '.join(names)})"
        )
    out = np.array([float(table.get(n, table.get("*", 0.0))) for n in names])
    if np.any(out < 0) or not np.all(np.isfinite(out)):
        raise PlantError(f"model '{model}': sensor {what} must be finite and >= 0")
    return out


class PlantSimulator:
    """The continuous partition of ``system`` in a loop with an external controller.

    Parameters
    ----------
    system:
        A closed loop (continuous plant + discrete controller).
    period:
        The controller's sample period (default its ``Ts``).
    dt:
        Integration step; ``period`` must be an integer multiple (default: ``period``
        divided so that it is at most 1 ms, as in MIL).
    inputs:
        External inputs by name (number, ``u(t)``, ``(t, values)``); the others take the
        model's default stimuli or start values.
    params:
        Parameter overrides by name.
    sensors:
        Sensor emulation (default: ideal sensors).
    actuator_limits:
        ``{command name: (lo, hi)}`` clamps applied to the received commands.
    engine:
        ``"compiled"`` (default): the plant's steps in generated C; ``"python"``: one
        CasADi call per step (the reference).

    A plant with state or time events is an :class:`~mbd.hil.event_plant.EventPlant`.
    """

    def __new__(cls, system: System, *args, **kwargs):
        if cls is PlantSimulator and getattr(system.continuous, "events", None) is not None:
            from mbd.hil.event_plant import EventPlant

            return super().__new__(EventPlant)
        return super().__new__(cls)

    def __init__(
        self,
        system: System,
        *,
        period: float | None = None,
        dt: float | None = None,
        inputs: Mapping[str, InputSpec] | None = None,
        params: Mapping[str, float] | None = None,
        sensors: Sensors | None = None,
        actuator_limits: Mapping[str, tuple[float, float]] | None = None,
        engine: str = "compiled",
    ) -> None:
        cont, disc = system.continuous, system.discrete
        if engine not in ("compiled", "python"):
            raise PlantError(f"plant engine '{engine}' is not 'compiled' or 'python'")
        if cont is None or disc is None:
            raise PlantError(
                f"model '{system.name}' is not a closed loop (it needs a continuous plant and a "
                "discrete controller for a HIL session)"
            )
        self.system, self.cont, self.disc = system, cont, disc
        self.period = float(period or disc.Ts)
        self.dt = float(dt or self.period / math.ceil(self.period / 1e-3 - 1e-9))
        self.sub = round(self.period / self.dt)
        if self.sub < 1 or abs(self.sub * self.dt - self.period) > 1e-9 * self.period:
            raise PlantError(
                f"model '{system.name}': period {self.period} s is not an integer multiple of "
                f"the plant step dt = {self.dt} s"
            )
        self._ext_specs = input_specs(system, inputs)
        for sig, spec in zip(system.inputs, self._ext_specs):
            input_function(sig.name, spec)  # checks the specification
        # plant steps done, where yc holds the outputs, ... (the _STEP ... _SUB above)
        self._n = np.zeros(6, dtype=np.int64)
        self._n[_YC_AT] = -1  # no outputs evaluated yet
        self._n[_SUB] = self.sub
        # the external inputs at (t_k, t_k + dt/2, t_k + dt, t_(k+1)) for a window of steps
        # from _TABLE_K0 on, a whole number of sample periods; filled in place (one address)
        window = max(self.sub, _INPUT_WINDOW // self.sub * self.sub)
        self._table = np.zeros((window, 4, len(self._ext_specs)))
        self._table_k0, self._table_k1 = 0, 0  # the steps it holds: k0 <= k < k1
        self.p = np.array(system.parameter_vector(params), dtype=float)
        n_ext, n_yd = len(system.inputs), len(disc.outputs)
        self._idx_c = self._indices(input_sources(system, cont), n_ext, n_yd)
        self._idx_d = self._indices(input_sources(system, disc), n_ext, n_yd)
        self.row_dt = self.dt  # time between recorded rows
        # new commands change the measurement only through a direct feedthrough
        self._feedthrough = _outputs_read_commands(system)
        self._n[_FEEDTHROUGH] = self._feedthrough
        src_d = input_sources(system, disc)
        self.command_names = disc.output_names
        self.input_names = disc.input_names
        self._sensor_idx = [i for i, (kind, _) in enumerate(src_d) if kind == "cont"]
        self.sensor_names = [self.input_names[i] for i in self._sensor_idx]
        self.sensors = sensors or Sensors()
        self._ideal_sensors = self.sensors.ideal
        model = system.name
        self._quantum = _per_signal(self.sensors.quantum, self.sensor_names, "quantum", model)
        self._noise = _per_signal(self.sensors.noise, self.sensor_names, "noise", model)
        if self.sensors.delay < 0:
            raise PlantError(f"model '{model}': sensor delay must be >= 0 samples")
        self._rng = np.random.default_rng(self.sensors.seed)
        lo = np.full(len(self.command_names), -np.inf)
        hi = np.full(len(self.command_names), np.inf)
        for name, (a, b) in (actuator_limits or {}).items():
            if name not in self.command_names:
                raise PlantError(
                    f"model '{model}': actuator limit for '{name}', which is not a command; "
                    f"the commands are: {', '.join(self.command_names)}"
                )
            if not a <= b:
                raise PlantError(f"model '{model}': actuator limits of '{name}' are inverted")
            i = self.command_names.index(name)
            lo[i], hi[i] = a, b
        self._lo, self._hi = lo, hi
        self.x = np.array(cont.x0, dtype=float)
        self.yd = np.array([s.start for s in disc.outputs], dtype=float)
        self.yc = np.zeros(len(cont.outputs))
        self._delayed: deque[np.ndarray] = deque()
        self.signal_names = [
            *cont.state_names,
            *cont.output_names,
            *self.command_names,
            *(s.name for s in system.inputs),
        ]
        self._rows = _RecordedRows(len(self.signal_names))
        self._compiled: _CompiledPeriod | None = None
        self._open_engine(engine)
        self.units = {
            s.name: s.unit for s in (*cont.states, *cont.outputs, *disc.outputs, *system.inputs)
        }

    def _open_engine(self, engine: str) -> None:
        """Build the plant's stepping (``self.dt``, ``self.p`` are set)."""
        if engine == "compiled":
            from mbd.codegen import mil_engine

            engine_c = mil_engine(self.system, self.dt, plant_only=True)
            self._compiled = _CompiledPeriod(engine_c.plant_period, self)
            self.source = "compiled rk4"
        elif self.cont.events is not None:  # FmuPlant's reference kernel has no events
            raise PlantError(
                f"model '{self.system.name}' has events, which the CasADi plant kernel does not "
                "locate; use the compiled plant (no --plant fmu)"
            )
        else:
            self._step_fn = _fused_step(self.cont, self.dt)
            self.source = "casadi rk4"

    @property
    def t(self) -> float:
        """Simulated time of the next sample instant [s]."""
        return self.step_index * self.dt

    @property
    def step_index(self) -> int:
        """Plant steps done (``dt`` each)."""
        return int(self._n[_STEP])

    @step_index.setter
    def step_index(self, k: int) -> None:
        self._n[_STEP] = k

    @property
    def _yc_at(self) -> int:
        """The step at which ``yc`` holds the outputs the measurement reads (-1: none)."""
        return int(self._n[_YC_AT])

    @_yc_at.setter
    def _yc_at(self, k: int) -> None:
        self._n[_YC_AT] = k

    @property
    def actuator_saturations(self) -> int:
        """Commands the actuator limits changed (a NaN command counts too)."""
        return int(self._n[_SATURATIONS])

    @actuator_saturations.setter
    def actuator_saturations(self, count: int) -> None:
        self._n[_SATURATIONS] = count

    @property
    def first_row(self) -> int:
        """The step of the first recorded row still held (those before were forgotten)."""
        return self._rows.first

    @staticmethod
    def _indices(src, n_ext: int, n_yd: int) -> np.ndarray:
        """Positions of a partition's inputs in ``concat(ext, yd, yc)``."""
        base = {"ext": 0, "disc": n_ext, "cont": n_ext + n_yd}
        return np.array([base[k] + i for k, i in src], dtype=np.intp)

    def _cover(self, k: int, m: int, series: bool = True) -> None:
        """Tabulate the external inputs for steps ``k .. k + m - 1`` unless the table holds
        them: a window of steps from ``k`` (bounded memory however long the session) at
        ``t_k``, ``t_k + dt/2``, ``t_k + dt`` and ``t_(k+1)`` with the same floating-point
        times as MIL (``k * dt``); with ``series`` False only the inputs that are not time
        series (the compiled period interpolates those itself)."""
        if self._table_k0 <= k and k + m <= self._table_k1:
            return
        table, dt = self._table, self.dt
        n = len(table)
        tk = np.arange(k, k + n + 1) * dt  # t_k .. t_(k+n): the next step's t_k included
        mid, end = tk[:-1] + dt / 2, tk[:-1] + dt
        for j, (sig, spec) in enumerate(zip(self.system.inputs, self._ext_specs)):
            if isinstance(spec, tuple):
                if not series:
                    continue
                ts, vs = (np.asarray(a, dtype=float) for a in spec)
                at_k, table[:, 1, j], table[:, 2, j] = (
                    np.interp(t, ts, vs) for t in (tk, mid, end)
                )
            else:
                fn = input_function(sig.name, spec)
                at_k, table[:, 1, j], table[:, 2, j] = (
                    np.array([fn(float(t)) for t in tt], dtype=float) for tt in (tk, mid, end)
                )
            table[:, 0, j], table[:, 3, j] = at_k[:-1], at_k[1:]
        self._table_k0, self._table_k1 = k, k + n
        self._n[_TABLE_K0] = k

    def _ext_step(self, k: int) -> np.ndarray:
        """The external inputs of step ``k`` at ``t_k``, ``t_k + dt/2``, ``t_k + dt`` and
        ``t_(k+1)``: rows of the table (valid until it is filled again)."""
        self._cover(k, 1)
        return self._table[k - self._table_k0]

    def _ext_rows(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """External inputs at ``t_k``, ``t_k + dt/2`` and ``t_k + dt``."""
        e0, em, e1, _ = self._ext_step(k)
        return e0, em, e1

    def _inputs(self, idx: np.ndarray, ext: np.ndarray, yc: np.ndarray) -> np.ndarray:
        return np.concatenate([ext, self.yd, yc])[idx]

    def _outputs(self, uc: np.ndarray) -> np.ndarray:
        """The plant outputs at the current state with plant inputs ``uc``."""
        return np.asarray(self.cont.g(self.x, uc, self.p), dtype=float).ravel()

    def measure(self) -> np.ndarray:
        """The controller's inputs at the current sample instant (with sensor emulation)."""
        if self._compiled is not None:
            return self._sense(self._compiled.run(_MEASURE, self.step_index))
        k = self.step_index
        e0 = self._ext_rows(k)[0]
        if self._yc_at != k:  # commands changed since the last step, or the first sample
            self.yc = self._outputs(self._inputs(self._idx_c, e0, self.yc))
            self._yc_at = k
        return self._sense(self._inputs(self._idx_d, e0, self.yc))

    def _sense(self, u: np.ndarray) -> np.ndarray:
        """``u`` through the sensor emulation (quantisation, noise, delay)."""
        if self._ideal_sensors:
            return u
        s = u[self._sensor_idx]
        if np.any(self._noise):
            s = s + self._noise * self._rng.standard_normal(s.size)
        q = self._quantum
        s = np.where(q > 0, np.round(s / np.where(q > 0, q, 1.0)) * q, s)
        self._delayed.append(s)
        while len(self._delayed) > self.sensors.delay + 1:
            self._delayed.popleft()
        u[self._sensor_idx] = self._delayed[0]
        return u

    def actuate(self, commands: np.ndarray) -> None:
        """Hold ``commands`` (the controller's outputs, in its order) until the next one."""
        if self._compiled is not None:
            self._compiled.run(_ACTUATE, self.step_index, commands)
            return
        y = np.asarray(commands, dtype=float)
        clipped = np.clip(y, self._lo, self._hi)
        self.actuator_saturations += int(np.count_nonzero(clipped != y))
        if self._feedthrough and not np.array_equal(clipped, self.yd):
            self._yc_at = -1
        self.yd = clipped

    def advance(self) -> None:
        """Integrate one sample period (``sub`` RK4 steps), recording every step."""
        if self._compiled is not None:
            self._compiled.run(_ADVANCE, self.step_index)
            return
        for _ in range(self.sub):  # one CasADi call per step
            k = self.step_index
            e0, em, e1, en = self._ext_step(k)
            yc = self.yc
            uc, um, u1, un = (self._inputs(self._idx_c, e, yc) for e in (e0, em, e1, en))
            out = self._step_fn(self.x, uc, um, u1, un, self.p)
            yc = np.asarray(out[0], dtype=float).ravel()
            self._rows.append(np.concatenate([self.x, yc, self.yd, e0]))
            self.x = np.asarray(out[1], dtype=float).ravel()
            self.yc = np.asarray(out[2], dtype=float).ravel()
            self.step_index += 1
            self._yc_at = self.step_index
            if not np.all(np.isfinite(self.x)):
                raise self.non_finite()

    def run_period(self, commands: np.ndarray) -> np.ndarray:
        """One sample period of a real-time loop: hold ``commands`` (:meth:`actuate`),
        measure the controller's inputs with them (:meth:`measure`, returned) and integrate
        to the next sample (:meth:`advance`); on the compiled engine in one C call."""
        if self._compiled is not None:
            u = self._compiled.run(_ACTUATE | _MEASURE | _ADVANCE, self.step_index, commands)
            return self._sense(u)
        self.actuate(commands)
        u = self.measure()
        self.advance()
        return u

    def non_finite(self) -> SimulationError:
        """The error of a plant state that became non-finite in the latest step."""
        return SimulationError(
            f"model '{self.system.name}': the plant state became non-finite at t = {self.t:.6g} s"
        )

    def forget_rows(self) -> None:
        """Drop the recorded rows but the last (long sessions keep them on disk only)."""
        self._rows.forget()

    def last_row(self) -> np.ndarray | None:
        """The most recent recorded step (``signal_names`` order)."""
        return self._rows.last()

    def trace(self) -> SimulationResult:
        """Every recorded step still held as a simulation result (plant states, outputs,
        commands, external inputs)."""
        data = self._rows.held()
        t = (self.first_row + np.arange(len(data))) * self.row_dt
        signals = {name: data[:, j].copy() for j, name in enumerate(self.signal_names)}
        return SimulationResult(
            self.system.name,
            t,
            signals,
            dict(self.units),
            {"dt": self.row_dt, "hash": self.system.hash, "source": self.source},
        )


class FmuPlant(PlantSimulator):
    """The plant as its Co-Simulation FMU (FMI 2, through fmpy) instead of the CasADi
    kernel: one ``doStep`` per sample period (the FMU's RK4 with sub-step ``dt``, its
    inputs held over the period), one recorded row per period.

    ``fmu`` is the file of ``mbd fmu MODEL --part plant`` (:func:`plant_fmu` writes it).
    With plant inputs that only come from the controller this integrates exactly as MIL
    does (the generated C of the same RK4); external plant inputs are held per period.
    """

    def __init__(self, system: System, fmu, **kwargs) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        super().__init__(system, **kwargs, engine="python")
        md = read_model_description(str(fmu))
        if md.coSimulation is None:
            raise PlantError(f"FMU '{fmu}' has no Co-Simulation interface")
        vr = {v.name: v.valueReference for v in md.modelVariables}
        cont = self.cont
        missing = [n for n in (*cont.input_names, *cont.output_names) if n not in vr]
        if missing:
            raise PlantError(f"FMU '{fmu}' is not the plant of '{system.name}': lacks {missing}")
        self._vr_in = [vr[n] for n in cont.input_names]
        self._vr_out = [vr[n] for n in cont.output_names]
        self._vr_x = [vr[n] for n in cont.state_names if n in vr]
        self._dir = extract(str(fmu))
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=self._dir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=f"{system.name}_plant",
        )
        self.fmu.instantiate()
        if "rk4_step" in vr:
            self.fmu.setReal([vr["rk4_step"]], [self.dt])
        params = [(vr[p.name], v) for p, v in zip(system.parameters, self.p) if p.name in vr]
        if params:
            self.fmu.setReal([r for r, _ in params], [v for _, v in params])
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.row_dt = self.period
        self.source = f"fmu {Path(str(fmu)).name}"

    def _outputs(self, uc: np.ndarray) -> np.ndarray:
        self.fmu.setReal(self._vr_in, uc.tolist())
        return np.array(self.fmu.getReal(self._vr_out), dtype=float)

    def advance(self) -> None:
        k = self.step_index
        e0 = self._ext_rows(k)[0]
        yc = self._outputs(self._inputs(self._idx_c, e0, self.yc))
        self.x = np.array(self.fmu.getReal(self._vr_x), dtype=float)
        self._rows.append(np.concatenate([self.x, yc, self.yd, e0]))
        self.fmu.doStep(currentCommunicationPoint=k * self.dt, communicationStepSize=self.period)
        self.step_index += self.sub
        self.yc = yc
        self._yc_at = -1

    def close(self) -> None:
        """Terminate and free the FMU instance, remove its extracted files."""
        import shutil

        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self._dir, ignore_errors=True)


class _CompiledPeriod:
    """The compiled engine's ``mbd_loop_plant_period`` on the buffers of ``plant``: its
    state, outputs, commands, limits, parameters, measurement, input table and time series
    (their addresses in one array, in the order of enum plant_io of the template) and its
    counters, all allocated once, so that a call converts three integers.  The plant's
    ``x``, ``yc`` and ``yd`` are these buffers, changed in place only.

    The inputs given as time series are interpolated by the C period at each step (as
    ``np.interp`` does, bit for bit), so that no period refills a window of them: a refill
    of the SCARA cell's twelve references took 2-3 ms every 4096 steps, and at 10 kHz the
    periods after it started late.  The simulator tabulates only the other inputs."""

    def __init__(self, function, plant: PlantSimulator) -> None:
        self.function, self.plant = function, plant
        self.commands = np.zeros(len(plant.yd))
        self.measured = np.zeros(len(plant.input_names))
        specs = plant._ext_specs
        self.series = np.full((max(len(specs), 1), 3), -1, dtype=np.int64)
        times, values, at = [np.zeros(0)], [np.zeros(0)], 0
        for i, spec in enumerate(specs):
            if isinstance(spec, tuple):
                ts, vs = (np.asarray(a, dtype=float).ravel() for a in spec)
                self.series[i] = (at, len(ts), 0)
                times.append(ts)
                values.append(vs)
                at += len(ts)
        self.times, self.values = np.concatenate([*times, [0.0]]), np.concatenate([*values, [0.0]])
        self.tabulates = any(not isinstance(spec, tuple) for spec in specs)
        buffers = (
            plant.x, plant.yc, plant.yd, self.commands, plant._lo, plant._hi, plant.p,
            self.measured, plant._table, self.times, self.values, self.series,
        )  # fmt: skip
        for b in buffers:  # C reads doubles (the series' int64) here: no copy, no view
            assert b.dtype in (np.float64, np.int64) and b.flags.c_contiguous and b.base is None
        self._buffers = buffers  # held: the addresses stay valid as long as this object
        self.io = np.array([b.ctypes.data for b in buffers], dtype=np.uintp)
        self.io_at, self.n_at = self.io.ctypes.data, plant._n.ctypes.data

    def run(self, ops: int, k: int, commands=None) -> np.ndarray | None:
        """``ops`` at step ``k`` (the plant's), ``commands`` for ``_ACTUATE``: the
        measurement (a copy) for ``_MEASURE``, else None.  Raises the plant's non-finite
        error when the state became non-finite (the rows up to that step recorded)."""
        plant = self.plant
        if commands is not None:
            self.commands[:] = commands
        if ops & (_MEASURE | _ADVANCE) and self.tabulates:
            plant._cover(k, plant.sub, series=False)
        m = plant.sub if ops & _ADVANCE else 0
        address = plant._rows.reserve(m)
        rc = self.function(self.io_at, self.n_at, ops, address)
        plant._rows.commit(rc or m)
        if rc:
            raise plant.non_finite()
        return self.measured.copy() if ops & _MEASURE else None


class _RecordedRows:
    """The recorded steps of a plant, ``width`` values each, in blocks of
    :data:`_ROW_BLOCK` rows allocated ahead (the compiled plant writes a period's rows in
    place); :meth:`forget` keeps the last row in the current block, so a session that
    forgets as it records allocates nothing more.  Indexing counts the rows held."""

    def __init__(self, width: int) -> None:
        self.width = width
        self.first = 0  # the step of the first row held
        self.count = 0  # rows held
        self._full: list[np.ndarray] = []  # earlier blocks, trimmed to their rows held
        self._block = np.empty((_ROW_BLOCK, width))
        self._block_at = self._block.ctypes.data
        self._used = 0  # rows of _block held

    def __len__(self) -> int:
        return self.count

    def __getitem__(self, i: int) -> np.ndarray:
        if not -self.count <= i < self.count:
            raise IndexError(f"row {i} of {self.count} held")
        back = self.count - (i % self.count)  # 1: the last row
        if back <= self._used:
            return self._block[self._used - back]
        return self.held()[i]

    def reserve(self, m: int) -> int:
        """The address of room for ``m`` rows after the last (:meth:`commit` adds them)."""
        if self._used + m > len(self._block):
            if self._used:
                self._full.append(self._block[: self._used])
            self._block = np.empty((max(_ROW_BLOCK, m), self.width))
            self._block_at, self._used = self._block.ctypes.data, 0
        return self._block_at + 8 * self.width * self._used

    def commit(self, m: int) -> None:
        """Add the ``m`` rows written at the address :meth:`reserve` gave."""
        self._used += m
        self.count += m

    def append(self, row: np.ndarray) -> None:
        self.reserve(1)
        self._block[self._used] = row
        self.commit(1)

    def last(self) -> np.ndarray | None:
        return self[-1] if self.count else None

    def held(self) -> np.ndarray:
        """All rows held, one array (a copy)."""
        return np.concatenate([*self._full, self._block[: self._used]])

    def forget(self) -> None:
        """Drop the rows but the last."""
        if self.count <= 1:
            return
        if self._used > 1:
            self._block[0] = self._block[self._used - 1]
        elif self._used == 0:  # the last row ended an earlier block
            self._block[0] = self._full[-1][-1]
        self._full, self._used = [], 1
        self.first += self.count - 1
        self.count = 1


def plant_fmu(system: System, path, dt: float = 1e-3):
    """Write the plant FMU of ``system`` (FMI 2, RK4 sub-step ``dt``) to ``path``."""
    from mbd.codegen.fmu import export_fmu

    return export_fmu(system, path, fmi=2, part="plant", step=dt, validate=False)


def _outputs_read_commands(system: System) -> bool:
    """Whether the plant outputs ``g`` may read a plant input that the controller drives
    (a direct feedthrough), so that new commands change the measurement at the same
    instant.  False only when the expression graph of ``g`` evaluated on symbols holds
    none of those inputs (``casadi.symvar``: every symbol the graph contains, a
    condition's too, unlike a Jacobian's sparsity)."""
    import casadi as ca

    cont = system.continuous
    driven = [i for i, (kind, _) in enumerate(input_sources(system, cont)) if kind == "disc"]
    if not driven:
        return False
    try:
        args = [ca.SX.sym(f"in{i}", cont.g.sparsity_in(i)) for i in range(cont.g.n_in())]
        y = cont.g(*args)
    except (RuntimeError, NotImplementedError):  # not expressible on SX symbols: assume so
        return True
    held = {str(v) for v in ca.symvar(y if isinstance(y, ca.SX) else ca.vertcat(*y))}
    u = ca.vertsplit(args[1])
    return any(str(u[i]) in held for i in driven)


def _fused_step(cont, dt: float):
    """``(x, u(t), u(t + dt/2), u(t + dt), u_next, p) -> (g(x, u(t)), x(t + dt),
    g(x(t + dt), u_next))``: the plant outputs now, the RK4 step of MIL
    (:func:`~mbd.simulation.rk4_step_function`) and the outputs at the next step, in one
    CasADi call."""
    import casadi as ca

    rk4 = rk4_step_function(cont, dt)
    x = ca.SX.sym("x", len(cont.states))
    u0, um, u1, un = (ca.SX.sym(n, len(cont.inputs)) for n in ("u0", "um", "u1", "un"))
    p = ca.SX.sym("p", cont.f.size1_in(2))
    xn = rk4(x, u0, um, u1, p)
    return ca.Function(
        "hil_plant_step",
        [x, u0, um, u1, un, p],
        [cont.g(x, u0, p), xn, cont.g(xn, un, p)],
        ["x", "u0", "um", "u1", "un", "p"],
        ["y", "xf", "yf"],
    )


class Pacer:
    """Absolute deadlines ``t0 + k * period`` on ``time.monotonic_ns``.

    ``policy``: ``"catch-up"`` runs late periods back to back until the loop is on time
    again; ``"skip"`` drops every deadline already past (counted in ``skipped``).
    """

    def __init__(self, period: float, policy: str = "catch-up") -> None:
        if policy not in ("catch-up", "skip"):
            raise PlantError(f"pacing policy '{policy}' is not 'catch-up' or 'skip'")
        if not period > 0:
            raise PlantError(f"pacing period must be > 0, got {period}")
        self.period_ns = int(round(period * 1e9))
        self.policy = policy
        self.t0 = time.monotonic_ns()
        self.k = 0
        self.wake_latency = TimingHistogram()  # fixed size however long the session
        self.exec_time = TimingHistogram()
        self.misses = 0
        self.skipped = 0
        self._woke = self.t0
        self.last_sleep_ns = 0  # how long the latest wait() slept

    @property
    def deadline_ns(self) -> int:
        return self.t0 + self.k * self.period_ns

    def elapsed(self) -> float:
        """Seconds since the pacer started."""
        return 1e-9 * (time.monotonic_ns() - self.t0)

    def wait(self) -> None:
        """Sleep until the current deadline; record the wake latency."""
        deadline = self.deadline_ns
        before = time.monotonic_ns()
        if deadline > before:
            time.sleep((deadline - before) * 1e-9)
        self._woke = time.monotonic_ns()
        self.last_sleep_ns = self._woke - before if deadline > before else 0
        self.wake_latency.add(self._woke - deadline)

    def done(self) -> None:
        """End of one period's work: record its execution time, move to the next deadline."""
        end = time.monotonic_ns()
        self.exec_time.add(end - self._woke)
        self.k += 1
        if end > self.deadline_ns:
            self.misses += 1
            if self.policy == "skip":
                late = (end - self.deadline_ns) // self.period_ns + 1
                self.k += int(late)
                self.skipped += int(late)
