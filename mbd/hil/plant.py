"""The plant simulator of a HIL session: the model's continuous partition, stepped with
the same RK4 kernel as MIL, paced to the wall clock or to the controller.

The plant runs on the compiled engine of MIL (:mod:`mbd.codegen.compiled_loop`: the
model's ``f`` and ``g`` generated to C, a sample period's steps in one C call) or, with
``engine="python"``, through CasADi's virtual machine, the reference; both give the same
trace bit for bit.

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

from mbd.events import require_no_events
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
_ROW_BLOCK = 1024  # recorded rows allocated at once by the compiled plant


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
    """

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
        require_no_events(system, "the HIL plant simulator")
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
        self._table = np.zeros((3, 0, len(self._ext_specs)))
        self._table_k0 = 0  # the step index of the table's first row
        self.p = system.parameter_vector(params)
        n_ext, n_yd = len(system.inputs), len(disc.outputs)
        self._idx_c = self._indices(input_sources(system, cont), n_ext, n_yd)
        self._idx_d = self._indices(input_sources(system, disc), n_ext, n_yd)
        self.row_dt = self.dt  # time between recorded rows
        self._compiled = None
        self._buffers: _PlantBuffers | None = None
        if engine == "compiled":
            from mbd.codegen import mil_engine

            self._compiled = mil_engine(system, self.dt, plant_only=True)
            self.source = "compiled rk4"
        else:
            self._step_fn = _fused_step(cont, self.dt)
            self.source = "casadi rk4"
        self._yc_at = -1  # the step index at which self.yc holds the measurement outputs
        # new commands change the measurement only through a direct feedthrough
        self._feedthrough = _outputs_read_commands(system)
        src_d = input_sources(system, disc)
        self.command_names = disc.output_names
        self.input_names = disc.input_names
        self._sensor_idx = [i for i, (kind, _) in enumerate(src_d) if kind == "cont"]
        self.sensor_names = [self.input_names[i] for i in self._sensor_idx]
        self.sensors = sensors or Sensors()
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
        self.actuator_saturations = 0
        self.x = cont.x0.copy()
        self.yd = np.array([s.start for s in disc.outputs], dtype=float)
        self.yc = np.zeros(len(cont.outputs))
        self.step_index = 0  # plant steps done (dt each)
        self._delayed: deque[np.ndarray] = deque()
        self._rows: list[np.ndarray] = []
        self.first_row = 0  # index of _rows[0] (rows before it were forgotten)
        self.signal_names = [
            *cont.state_names,
            *cont.output_names,
            *self.command_names,
            *(s.name for s in system.inputs),
        ]
        self.units = {
            s.name: s.unit for s in (*cont.states, *cont.outputs, *disc.outputs, *system.inputs)
        }

    @property
    def t(self) -> float:
        """Simulated time of the next sample instant [s]."""
        return self.step_index * self.dt

    @staticmethod
    def _indices(src, n_ext: int, n_yd: int) -> np.ndarray:
        """Positions of a partition's inputs in ``concat(ext, yd, yc)``."""
        base = {"ext": 0, "disc": n_ext, "cont": n_ext + n_yd}
        return np.array([base[k] + i for k, i in src], dtype=np.intp)

    def _ext_rows(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """External inputs at ``t_k``, ``t_k + dt/2`` and ``t_k + dt``, tabulated in
        windows of 4096 steps (bounded memory however long the session) with the same
        floating-point times as MIL (``k * dt``)."""
        i = k - self._table_k0
        if not 0 <= i < self._table.shape[1]:
            n, self._table_k0, i = _INPUT_WINDOW, k, 0
            tk = np.arange(k, k + n) * self.dt
            times = (tk, tk + self.dt / 2, tk + self.dt)
            cols = []
            for sig, spec in zip(self.system.inputs, self._ext_specs):
                if isinstance(spec, tuple):
                    ts, vs = (np.asarray(a, dtype=float) for a in spec)
                    cols.append([np.interp(tt, ts, vs) for tt in times])
                else:
                    fn = input_function(sig.name, spec)
                    cols.append([np.array([fn(float(t)) for t in tt]) for tt in times])
            table = np.array(cols, dtype=float).reshape(len(cols), 3, n)
            self._table = table.transpose(1, 2, 0)  # (t_k, t_k + dt/2, t_k + dt), step, input
        return self._table[0, i], self._table[1, i], self._table[2, i]

    def _inputs(self, idx: np.ndarray, ext: np.ndarray, yc: np.ndarray) -> np.ndarray:
        return np.concatenate([ext, self.yd, yc])[idx]

    def _outputs(self, uc: np.ndarray) -> np.ndarray:
        """The plant outputs at the current state with plant inputs ``uc``."""
        return np.asarray(self.cont.g(self.x, uc, self.p), dtype=float).ravel()

    def measure(self) -> np.ndarray:
        """The controller's inputs at the current sample instant (with sensor emulation)."""
        k = self.step_index
        e0 = self._ext_rows(k)[0]
        if self._yc_at != k:  # commands changed since the last step, or the first sample
            self.yc = self._outputs(self._inputs(self._idx_c, e0, self.yc))
            self._yc_at = k
        u = self._inputs(self._idx_d, e0, self.yc)
        if self.sensors.ideal:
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
        y = np.asarray(commands, dtype=float)
        clipped = np.clip(y, self._lo, self._hi)
        self.actuator_saturations += int(np.count_nonzero(clipped != y))
        if self._feedthrough and not np.array_equal(clipped, self.yd):
            self._yc_at = -1
        self.yd = clipped

    def advance(self) -> None:
        """Integrate one sample period (``sub`` RK4 steps), recording every step."""
        if self._compiled is not None:
            self._advance_compiled()
            return
        for _ in range(self.sub):  # one CasADi call per step
            k = self.step_index
            e0, em, e1 = self._ext_rows(k)
            en = self._ext_rows(k + 1)[0]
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
                raise SimulationError(
                    f"model '{self.system.name}': the plant state became non-finite at "
                    f"t = {self.t:.6g} s"
                )

    def _advance_compiled(self) -> None:
        """:meth:`advance` in one call of the compiled engine's ``plant_advance``, on
        buffers allocated once (their addresses too: a call costs microseconds)."""
        buf = self._buffers
        if buf is None:
            buf = self._buffers = _PlantBuffers(self.sub, len(self.system.inputs), self)
        k0, m = self.step_index, self.sub
        for j in range(m):
            buf.ext[j, :3] = self._ext_rows(k0 + j)
            buf.ext[j, 3] = self._ext_rows(k0 + j + 1)[0]
        buf.x[:], buf.yc[:], buf.yd[:] = self.x, self.yc, self.yd
        rows, address = buf.rows(m)
        rc = self._compiled.plant_advance(
            m, buf.ext_at, buf.yd_at, buf.p_at, buf.x_at, buf.yc_at, address
        )
        done = rc if rc > 0 else m
        self._rows.extend(rows[:done])
        self.x, self.yc = buf.x.copy(), buf.yc.copy()
        self.step_index += done
        self._yc_at = self.step_index
        if rc > 0:
            raise SimulationError(
                f"model '{self.system.name}': the plant state became non-finite at "
                f"t = {self.t:.6g} s"
            )

    def forget_rows(self) -> None:
        """Drop the recorded rows but the last (long sessions keep them on disk only)."""
        if len(self._rows) > 1:
            self.first_row += len(self._rows) - 1
            del self._rows[:-1]

    def last_row(self) -> np.ndarray | None:
        """The most recent recorded step (``signal_names`` order)."""
        return self._rows[-1] if self._rows else None

    def trace(self) -> SimulationResult:
        """Every recorded step still held as a simulation result (plant states, outputs,
        commands, external inputs)."""
        n = len(self._rows)
        data = np.array(self._rows).reshape(n, len(self.signal_names))
        t = (self.first_row + np.arange(n)) * self.row_dt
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


class _PlantBuffers:
    """The arrays the compiled plant step reads and writes, with their addresses: inputs
    (``m`` steps x 4 times), states, outputs, commands, parameters, and the recorded rows
    in blocks of :data:`_ROW_BLOCK` rows (each row a view into its block)."""

    def __init__(self, m: int, n_ext: int, plant: PlantSimulator) -> None:
        self.ext = np.zeros((m, 4, n_ext))
        self.x, self.yc, self.yd = (np.zeros(len(v)) for v in (plant.x, plant.yc, plant.yd))
        self.p = np.ascontiguousarray(plant.p, dtype=float)
        self.ext_at, self.x_at, self.yc_at, self.yd_at, self.p_at = (
            a.ctypes.data for a in (self.ext, self.x, self.yc, self.yd, self.p)
        )
        self._width = len(plant.signal_names)
        self._block = np.zeros((0, self._width))
        self._used = 0

    def rows(self, m: int) -> tuple[np.ndarray, int]:
        """``m`` fresh rows and their address."""
        if self._used + m > len(self._block):
            self._block = np.empty((max(_ROW_BLOCK, m), self._width))
            self._block_at, self._used = self._block.ctypes.data, 0
        rows = self._block[self._used : self._used + m]
        address = self._block_at + 8 * self._width * self._used
        self._used += m
        return rows, address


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
