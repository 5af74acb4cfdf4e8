"""The HIL plant of a model with state and time events (:mod:`mbd.events`).

The plant is stepped by the compiled event engine of MIL
(:class:`~mbd.codegen.event_loop.EventLoopEngine`): classical RK4 steps of ``dt``, a
state event located inside the step on its RK4 solution by the Illinois root finder of
:mod:`mbd.event_simulation`, the event iterated (``m <- h``, ``x <- r``), time events hit
exactly, every accepted segment checked by its local error estimate.  The engine is built
for a *relay* of the closed loop: the model's plant with a controller partition in place
of the model's own whose outputs are the commands received from the bus, given to it as
external inputs held over the sample period (:func:`relay_system`).  So at each sample
instant the engine does what MIL does around the model's controller: the plant outputs
with the commands held (:meth:`EventPlant.measure`, what the controller measures), the new
commands, the event iteration of the sample (a new command may switch a mode: a stuck
mass that starts to slide) and the steps to the next sample (:meth:`EventPlant.advance`).
Stepped in lock-step with the model's controller, the trace is MIL's on the compiled
engine: the same C kernels in the same order.

The event log of the session is the trace's ``events``
(:class:`~mbd.event_simulation.EventRecord`: time, kind, causes, modes and states before
and after), the recorded signals have the modes beside the states.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mbd.hil.plant import PlantError, PlantSimulator, _RecordedRows
from mbd.simulation import SimulationResult
from mbd.system import Discrete, Signal, System

__all__ = ["EventPlant", "relay_system"]

#: The suffix of the relay's inputs: the command ``u`` received from the bus is ``u__bus``.
RELAY_SUFFIX = "__bus"


def relay_system(system: System, period: float) -> System:
    """The plant of the closed loop ``system`` under a relay controller sampled every
    ``period`` seconds: its outputs, named as the model's commands, are its inputs
    ``<command>__bus`` (external inputs), unguarded (the actuator limits of the session
    clamp them before).  The plant's partition, events and parameters are the model's."""
    disc = system.discrete
    taken = {s.name for s in system.inputs} | set(system.continuous.output_names)
    clash = [f"{n}{RELAY_SUFFIX}" for n in disc.output_names if f"{n}{RELAY_SUFFIX}" in taken]
    if clash:
        raise PlantError(
            f"model '{system.name}' has a signal named '{clash[0]}', the name the HIL event "
            "plant gives a command from the bus; rename it"
        )
    received = ca.SX.sym("commands", len(disc.outputs))
    relay = Discrete.from_sx(
        Ts=period,
        states=[],
        inputs=[Signal(f"{s.name}{RELAY_SUFFIX}", unit=s.unit) for s in disc.outputs],
        outputs=[Signal(s.name, unit=s.unit, start=s.start) for s in disc.outputs],
        z=[],
        u=received,
        p=ca.SX.sym("p", len(system.parameters)),
        z_next=[],
        y=received,
    )
    return System(
        f"{system.name}_hil_plant",
        parameters=system.parameters,
        continuous=system.continuous,
        discrete=relay,
        description=f"the plant of '{system.name}' under the commands of a HIL session",
    )


class EventPlant(PlantSimulator):
    """The plant simulator of a closed loop whose plant has events; the options are those
    of :class:`~mbd.hil.plant.PlantSimulator` (``engine="compiled"`` only: the engine is
    the compiled event engine).  :attr:`events` is the event log so far."""

    def __init__(self, system: System, **options) -> None:
        super().__init__(system, **options)
        ev = self.cont.events
        self.signal_names = [
            *self.cont.state_names,
            *ev.mode_names,
            *self.cont.output_names,
            *self.command_names,
            *(s.name for s in system.inputs),
        ]
        self.units.update({s.name: s.unit for s in ev.modes})
        self._rows = _RecordedRows(len(self.signal_names))  # the modes widen each row

    def _open_engine(self, engine: str) -> None:
        from mbd.codegen import mil_engine

        system = self.system
        if engine != "compiled":
            raise PlantError(
                f"model '{system.name}' has events: its HIL plant runs on the compiled event "
                f"engine only, not '{engine}'"
            )
        relay = self.relay = relay_system(system, self.period)
        self._engine = mil_engine(relay, self.dt)
        # the relay's external inputs: the model's that the plant reads, then the commands
        names = [s.name for s in system.inputs]
        n_plant = len(relay.inputs) - len(self.disc.outputs)
        self._ext_of_relay = np.array(
            [names.index(s.name) for s in relay.inputs[:n_plant]], dtype=np.intp
        )
        self._engine.start(self.cont.x0, np.zeros(0))
        self._p = self._engine.begin(dict(zip(system.parameter_names, self.p)))
        self.source = "compiled rk4 with events"
        self.m = np.array(self.cont.events.m0, dtype=float)  # the modes at the last measurement

    @property
    def events(self) -> list:
        """The event log (:class:`~mbd.event_simulation.EventRecord`) of the steps so far."""
        return self._engine.events

    def _relay_inputs(self, ext: np.ndarray) -> np.ndarray:
        """The relay's external inputs: the plant's from ``ext`` (the model's), then the
        commands held."""
        return np.concatenate([ext[self._ext_of_relay], self.yd])

    def _outputs(self, uc: np.ndarray) -> np.ndarray:
        """The plant outputs at the current sample instant with the commands held, from
        the engine (after the initial event iteration at t = 0); ``uc`` is not needed, the
        engine gathers the plant's inputs itself."""
        k = self.step_index
        e0 = self._ext_rows(k)[0]
        out = self._engine.measure(k, self._relay_inputs(e0), self.yd, self._p)
        nx, nm = len(self.cont.states), len(self.m)
        self.x, self.m = out[:nx].copy(), out[nx : nx + nm].copy()
        return out[nx + nm :].copy()

    def advance(self) -> None:
        """Integrate one sample period: the sample's event iteration with the commands
        held, then ``sub`` steps with their events, every grid point recorded."""
        k0, m = self.step_index, self.sub
        rows = [self._ext_rows(k) for k in range(k0, k0 + m)]  # at t_k, t_k + dt/2, t_k + dt
        ext = np.array([[self._relay_inputs(e) for e in step] for step in rows])
        rec = self._engine.advance(k0, k0 + m, k0 + m, ext, self._p)
        for j in range(m):  # x, m, g, y of the grid point after its sample, then its inputs
            self._rows.append(np.concatenate([rec[j], rows[j][0]]))
        self.step_index += m
        self._yc_at = -1  # the next measurement is the engine's, at the new instant

    def trace(self) -> SimulationResult:
        """The recorded steps (states, modes, plant outputs, commands, external inputs)
        and the event log."""
        result = super().trace()
        result.events = list(self.events)
        return result
