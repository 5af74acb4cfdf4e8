"""Measurement of a HIL session over XCP (``mbd hil --measure SIGNALS[@EVENT]``).

The target's A2L MEASUREMENTs (and CHARACTERISTICs) named by ``--measure`` are sampled by
synchronous DAQ, the way a measurement tool does it: pyxcp's master
(:class:`mbd.calibration.xcp_master.XcpSession`) on a python-can bus of its own, one
dynamic DAQ list per event (rate group: ``@EVENT``, default the fastest), with the
target's timestamps.  The lists start once the target is ready, before the plant sends
its first sensor frames, so a lock-step session samples every step of the controller;
they stop before the target does.  The samples go into the recording as they come
(:meth:`mbd.hil.recording.Recorder.daq_rows`: ``xcp_<event>.csv`` and, with ``mf4``, a
channel group of ``recording.mf4``).

A lock-step measurement is lossless: the plant does not start step k+1 before the DAQ
samples of step k have arrived (:meth:`XcpMeasurer.await_step`), so the master's socket
never holds more than one step of frames however long its reader is starved.  In real time
nothing waits; what the target sampled (its statistics' ``daq_samples`` per DAQ list) minus
what arrived is counted lost (:meth:`XcpMeasurer.lost`), never silently.

With ``--calibration xcp`` the tuner and the measurement share one XCP connection
(:class:`XcpConnection`): a slave has one master.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from mbd.errors import MbdError
from mbd.hil.bus import BusSpec, open_bus

if TYPE_CHECKING:
    from mbd.system import RateGroup

__all__ = ["MeasureError", "Measurement", "XcpConnection", "XcpMeasurer", "parse_measure"]

_MAX_VALUES = 50_000_000  # samples x columns of a session's DAQ: the MF4 holds them (400 MB)


class MeasureError(MbdError, ValueError):
    """A ``--measure`` that cannot be done: a name or event the A2L does not have."""


@dataclass(frozen=True)
class Measurement:
    """One ``--measure``: names on an event (None: event 0, the fastest rate group)."""

    names: tuple[str, ...]
    event: str | None = None


def parse_measure(text: str) -> Measurement:
    """``NAME[,NAME...][@EVENT]`` as a :class:`Measurement`."""
    names, sep, event = text.partition("@")
    found = tuple(n.strip() for n in names.split(",") if n.strip())
    if not found or (sep and not event.strip()):
        raise MeasureError(
            f"measurement {text!r}: expected NAME[,NAME...][@EVENT], e.g. u,theta_meas or "
            "i_ref1@speed"
        )
    return Measurement(found, event.strip() or None)


class XcpConnection:
    """One XCP master session on a bus of its own, opened at first use (idempotent
    :meth:`close`)."""

    def __init__(self, a2l, spec: BusSpec) -> None:
        self.a2l, self.spec = a2l, spec
        self._bus = None
        self._xcp = None

    @property
    def bus(self):
        """The master's python-can bus (None before :meth:`session`)."""
        return self._bus

    def session(self):
        """The connected :class:`~mbd.calibration.xcp_master.XcpSession`."""
        from mbd.calibration.xcp_master import XcpSession

        if self._xcp is None:
            self._bus = open_bus(self.spec)
            self._xcp = XcpSession(
                self.a2l, self._bus, interface=self.spec.kind, label=str(self.spec)
            ).__enter__()
        return self._xcp

    def close(self) -> None:
        """DISCONNECT and release the bus."""
        try:
            if self._xcp is not None:
                self._xcp.__exit__(None, None, None)
        finally:
            self._xcp = None
            if self._bus is not None:
                self._bus.shutdown()
                self._bus = None


class XcpMeasurer:
    """DAQ of the named measurements during a session, into its recording.

    Parameters
    ----------
    model:
        The model's name (for messages).
    connection:
        The XCP connection to the target (its A2L gives names, units and events).
    measurements:
        What to measure; several on one event become one DAQ list.
    duration, period:
        The session's simulated seconds and sample period: they bound the samples.
    groups:
        The controller's rate groups (XCP event k is group k: its lists sample in the
        ticks the group runs); empty: every event samples at every tick.
    """

    def __init__(
        self,
        model: str,
        connection: XcpConnection,
        measurements: Sequence[Measurement],
        duration: float,
        period: float,
        *,
        groups: Sequence[RateGroup] = (),
    ) -> None:
        from mbd.calibration.xcp_master import XcpError

        a2l = connection.a2l
        self.connection = connection
        self.ids = (a2l.can_id_master, a2l.can_id_slave)
        per_event: dict[int, tuple[object, list[str]]] = {}
        try:
            for m in measurements:
                event = a2l.event(m.event)
                names = per_event.setdefault(event.number, (event, []))[1]
                names += [a2l.item(n).name for n in m.names if n not in names]
        except XcpError as exc:
            raise MeasureError(f"model '{model}': {exc}") from None
        self.lists = [per_event[k] for k in sorted(per_event)]
        self.units = {n: a2l.items[n].unit for _, names in self.lists for n in names}
        values = sum(
            (duration / max(e.period, period) + 1) * (len(names) + 1) for e, names in self.lists
        )
        if values > _MAX_VALUES:
            raise MeasureError(
                f"model '{model}': measuring {', '.join(self.units)} for {duration:g} s gives "
                f"{values:.3g} values, more than {_MAX_VALUES}; measure fewer or shorter"
            )
        self.period = period
        self.samples = {e.name: 0 for e, _ in self.lists}
        self._due = [groups[e.number].due if groups else None for e, _ in self.lists]
        self._awaited = [0] * len(self.lists)  # lock-step: the samples sent so far
        self._waiting = True  # until a sample does not come: then only counted
        self._xcp = None

    @property
    def daq(self) -> dict[str, tuple[str, ...]]:
        """Per event name, the names measured on it (the recording's DAQ groups)."""
        return {e.name: tuple(names) for e, names in self.lists}

    def start(self) -> None:
        """Configure and start the DAQ lists (the target must be running)."""
        self._xcp = self.connection.session()
        self._xcp.start_daq(self.lists)

    def await_step(self, tick: int, timeout: float) -> str | None:
        """Lock-step: wait (at most ``timeout`` seconds) until the DAQ samples of step
        ``tick`` have arrived.  None when they did; else what is missing, once: from then
        on the session no longer waits (a DAQ that stopped would hold every step for the
        timeout) and :meth:`lost` counts what does not come."""
        if self._xcp is None or not self._waiting:
            return None
        for index, due in enumerate(self._due):
            self._awaited[index] += due is None or due(tick)
        if self._xcp.wait_samples(self._awaited, timeout):
            return None
        self._waiting = False
        late = [
            f"{event.name} ({got} of {want})"
            for (event, _), got, want in zip(self.lists, self._xcp.received(), self._awaited)
            if got < want
        ]
        return (
            f"XCP DAQ of step {tick} did not arrive within {timeout:g} s on event "
            f"{', '.join(late)}; the session no longer waits for it and counts what is lost"
        )

    def lost(self, target_stats: Mapping[str, Any]) -> dict[str, int | None]:
        """Per event, the samples the target took (its statistics' ``daq_samples``, one
        per DAQ list) that did not arrive; None where the target did not say (it wrote
        no statistics: killed)."""
        sampled = target_stats.get("xcp", {}).get("daq_samples")
        if not isinstance(sampled, list) or len(sampled) != len(self.lists):
            return {e.name: None for e, _ in self.lists}
        return {e.name: int(n) - self.samples[e.name] for (e, _), n in zip(self.lists, sampled)}

    def record(self, recorder) -> None:
        """Hand the samples that came since the last call to ``recorder``."""
        if self._xcp is None:
            return
        for index, (event, names) in enumerate(self.lists):
            got = self._xcp.take(index)
            if got["time"]:
                recorder.daq_rows(event.name, got["time"], [got[n] for n in names])
                self.samples[event.name] += len(got["time"])

    def stop(self, recorder) -> str | None:
        """Stop the DAQ lists and record what was still on its way (idempotent).  None,
        or why the stop failed (a master starved past its timeout): what came is
        recorded all the same, and :meth:`lost` counts what the target took after."""
        from mbd.calibration.xcp_master import XcpError

        if self._xcp is None:
            return None
        try:
            self._xcp.stop_daq(self.period)
        except XcpError as exc:
            return f"XCP DAQ stop failed: {exc}; the samples that came are recorded"
        finally:
            self.record(recorder)
            self._xcp = None
        return None

    def on_frame(self, m) -> bool:
        """XCP traffic on the session's own bus (a logger sees it too)."""
        return m.arbitration_id in self.ids
