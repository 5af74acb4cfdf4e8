"""A thin XCP master for mbd targets, on pyxcp over python-can, that speaks in A2L names.

:func:`read_a2l` reads what an mbd A2L (:mod:`mbd.calibration.a2l`) describes: every
``CHARACTERISTIC`` and ``MEASUREMENT`` (address, limits, unit) and the XCP on CAN
identifiers and packet size.  :class:`XcpSession` connects pyxcp's master to the target
on a python-can bus the caller opened (``mbd xcp`` opens it with :mod:`mbd.hil.bus`,
inside the private network namespace on udp_multicast) and reads, writes and measures
by name: ``SHORT_UPLOAD``,
``SET_MTA`` + ``DOWNLOAD`` (the target refuses values outside the A2L limits with
``ERR_OUT_OF_RANGE``) and dynamic DAQ lists, one per event (rate group) measured, with
the target's timestamps.

A float64 MEASUREMENT needs one DTO of at least 9 bytes (the PID and the value; ODT 0
also carries the 4-byte timestamp): classic CAN (MAX_DTO 8) cannot carry one, and the
slave refuses its ODT entry (``WRITE_DAQ`` of 8 bytes: ``ERR_OUT_OF_RANGE``, the entry
exceeds ``MAX_ODT_ENTRY_SIZE_DAQ`` = 7 of ``GET_DAQ_RESOLUTION_INFO``).  Splitting the
value over two ODTs is not offered: a master would have to reassemble it, and a DAQ
list's ODTs are only consistent together where the event promises it.  The master says
so before any DAQ traffic.

Reference: ASAM MCD-1 XCP 1.x (protocol layer, XCP on CAN); pyxcp's ``Master`` and
``DaqOnlinePolicy``.
"""

from __future__ import annotations

import contextlib
import logging
import re
import struct
import threading
import time
import types
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from mbd.errors import MbdError
from mbd.interrupts import stop_requests

__all__ = ["A2lDescription", "A2lEvent", "A2lItem", "XcpError", "XcpSession", "read_a2l"]

_MAX_A2L_BYTES = 64 << 20  # an mbd A2L is a few kB per hundred variables
_CONNECT_ATTEMPTS = 3
_MAX_DAQ_VALUES = 50_000_000  # samples x signals kept in memory by one `daq` (400 MB)
_STOP_POLL = 0.05  # [s] how soon a `daq` acts on Ctrl-C
_MIN_FLUSH_INTERVAL = 1.0  # [s] between two writes of what a `daq` measured so far
_BLOCK = re.compile(r"/begin (CHARACTERISTIC|MEASUREMENT) (\S+) \"[^\"]*\"(.*?)/end \1", re.DOTALL)
_COMPU = re.compile(r'/begin COMPU_METHOD (\S+) "[^"]*"\s+RAT_FUNC "[^"]*" "([^"]*)"')
_EVENT = re.compile(r'/begin EVENT "([^"]*)" "[^"]*" (\d+) DAQ \d+ (\d+) (\d+)')
_DAQ_HEADER = 1 + 4  # PID and the DWORD timestamp of a DAQ list's first ODT


class XcpError(MbdError):
    """An XCP session that cannot do what was asked (names the target and the item): a
    target that does not answer or refuses, an A2L that is not one mbd writes."""


@dataclass(frozen=True)
class A2lItem:
    """One CHARACTERISTIC (``writable``) or MEASUREMENT of the A2L: a float64 at ``address``."""

    name: str
    address: int
    minimum: float
    maximum: float
    unit: str
    writable: bool


@dataclass(frozen=True)
class A2lEvent:
    """One DAQ event channel of the A2L (a rate group of the target)."""

    number: int
    name: str
    period: float  # [s]; 0 when not periodic


@dataclass(frozen=True)
class A2lDescription:
    """What a master needs of an mbd A2L."""

    path: Path
    module: str
    items: dict[str, A2lItem]
    can_id_master: int
    can_id_slave: int
    max_cto: int
    period: float  # of event 0, the fastest rate group [s]; 0 when the A2L gives none
    events: tuple[A2lEvent, ...] = ()

    def event(self, name: str | None = None) -> A2lEvent:
        """The event called ``name`` (None: event 0, the fastest rate group); raises
        :class:`XcpError` naming the choices."""
        for e in self.events:
            if name is None or e.name == name:
                return e
        choices = ", ".join(e.name for e in self.events) or "none"
        which = f" '{name}'" if name is not None else ""
        raise XcpError(f"'{self.path.name}' has no DAQ event{which}; it has {choices}")

    def item(self, name: str, *, writable: bool = False) -> A2lItem:
        """The item called ``name``; raises :class:`XcpError` naming the choices."""
        found = self.items.get(name)
        if found is None or (writable and not found.writable):
            kind = "CHARACTERISTIC" if writable else "CHARACTERISTIC or MEASUREMENT"
            choices = sorted(n for n, i in self.items.items() if i.writable or not writable)
            raise XcpError(
                f"'{self.path.name}' has no {kind} '{name}'; it has {', '.join(choices)}"
            )
        return found


def read_a2l(path: str | Path) -> A2lDescription:
    """Read the A2L at ``path``, or the one A2L of a build directory (``mbd build -o DIR``).

    Only what mbd writes is understood: float64 ``VALUE`` characteristics and
    ``FLOAT64_IEEE`` measurements with identity conversions, and ``XCP_ON_CAN``.
    """
    path = Path(path)
    if path.is_dir():
        found = sorted(path.glob("*.a2l"))
        if len(found) != 1:
            raise XcpError(
                f"directory '{path}' holds {len(found)} A2L files; give the A2L file itself"
                if found
                else f"directory '{path}' holds no A2L; build the target there (mbd build -o)"
            )
        path = found[0]
    size = path.stat().st_size
    if size > _MAX_A2L_BYTES:
        raise XcpError(f"A2L '{path}' is {size} bytes, more than an mbd target's A2L can be")
    text = path.read_bytes().decode("latin-1")
    module = re.search(r"/begin MODULE (\S+)", text)
    master = re.search(r"CAN_ID_MASTER (0x[0-9A-Fa-f]+)", text)
    slave = re.search(r"CAN_ID_SLAVE (0x[0-9A-Fa-f]+)", text)
    layer = re.search(r"/begin PROTOCOL_LAYER\s+(\S+(?:\s+\S+){9})", text)
    if not (module and master and slave and layer):
        raise XcpError(
            f"'{path}' is not an A2L of an mbd target (no MODULE, PROTOCOL_LAYER or "
            "XCP_ON_CAN identifiers); rebuild the target with `mbd build`"
        )
    events = tuple(
        A2lEvent(int(number), name, int(cycle) * 10.0 ** (int(unit) - 9))
        for name, number, cycle, unit in _EVENT.findall(text)
    )
    units = dict(_COMPU.findall(text))
    items: dict[str, A2lItem] = {}
    for kind, name, body in _BLOCK.findall(text):
        words = body.split()
        try:
            if kind == "CHARACTERISTIC":  # VALUE address layout offset conversion lo hi
                address, conversion = int(words[1], 16), words[4]
                lo, hi = float(words[5]), float(words[6])
            else:  # FLOAT64_IEEE conversion resolution accuracy lo hi ECU_ADDRESS address
                conversion, lo, hi = words[1], float(words[4]), float(words[5])
                address = int(words[words.index("ECU_ADDRESS") + 1], 16)
        except (IndexError, ValueError):
            raise XcpError(f"'{path}': {kind} '{name}' is not one mbd writes") from None
        items[name] = A2lItem(
            name, address, lo, hi, units.get(conversion, ""), kind == "CHARACTERISTIC"
        )
    return A2lDescription(
        path,
        module.group(1),
        items,
        int(master.group(1), 16),
        int(slave.group(1), 16),
        int(layer.group(1).split()[8], 0),
        events[0].period if events else 0.0,
        events,
    )


def _error_code(exc: BaseException) -> str:
    get = getattr(exc, "get_error_code", None)
    return str(get()) if get else type(exc).__name__


class XcpSession:
    """pyxcp's master connected to the target the A2L describes, on the python-can ``bus``
    (``interface``: its python-can name; ``label``: the bus in messages).

    Use as a context manager: CONNECT on entry, DISCONNECT on exit; the bus stays the
    caller's.
    """

    def __init__(
        self,
        a2l: A2lDescription,
        bus,
        *,
        interface: str,
        label: str,
        timeout: float = 2.0,
    ):
        self.a2l, self._bus, self.interface, self.label = a2l, bus, interface, label
        self.timeout = timeout
        self._master = None

    def __enter__(self) -> XcpSession:
        from pyxcp.config import General, Transport
        from pyxcp.master import Master
        from traitlets.config import Config

        logging.getLogger("pyxcp").setLevel(logging.CRITICAL)  # errors come back as ours
        c = Config()
        c.General.disable_error_handling = True  # an error packet raises, no retries
        c.Transport.layer = "CAN"
        c.Transport.timeout = self.timeout
        c.Transport.Can.interface = self.interface  # pyxcp checks it; the bus is given
        c.Transport.Can.can_id_master = self.a2l.can_id_master
        c.Transport.Can.can_id_slave = self.a2l.can_id_slave
        c.Transport.Can.fd = self.a2l.max_cto > 8
        config = types.SimpleNamespace(general=General(config=c), transport=Transport(config=c))
        self._policy = _daq_collector_class()()
        self._master = Master(
            "can", config, policy=self._policy, transport_layer_interface=self._bus
        )
        self._master.__enter__()
        try:
            for attempt in range(_CONNECT_ATTEMPTS):  # as masters do: a lost CONNECT is resent
                try:
                    self._call("CONNECT", self._master.connect)
                    break
                except XcpError:
                    if attempt + 1 == _CONNECT_ATTEMPTS:
                        raise
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        try:
            if self._master is not None:
                with contextlib.suppress(Exception):  # the target may be gone
                    self._master.disconnect()
                self._master.__exit__(None, None, None)
        finally:
            self._master = None

    def _call(self, what: str, fn, *args):
        from pyxcp.types import XcpResponseError, XcpTimeoutError

        try:
            return fn(*args)
        except XcpTimeoutError:
            raise XcpError(
                f"{what}: no answer from target '{self.a2l.module}' on {self.label} within "
                f"{self.timeout:g} s; is it running on this bus?"
            ) from None
        except XcpResponseError as exc:
            raise XcpError(
                f"{what}: target '{self.a2l.module}' refused it ({_error_code(exc)})"
            ) from None

    def identifier(self) -> str:
        """GET_ID 1: the A2L's name without extension, as the target reports it."""
        return str(self._call("GET_ID", self._master.identifier, 1))

    def upload(self, name: str) -> float:
        """The value of CHARACTERISTIC or MEASUREMENT ``name`` (SHORT_UPLOAD)."""
        item = self.a2l.item(name)
        data = self._call(f"SHORT_UPLOAD {name}", self._master.shortUpload, 8, item.address, 0)
        return struct.unpack("<d", bytes(data))[0]

    def download(self, name: str, value: float) -> None:
        """Write CHARACTERISTIC ``name`` (SET_MTA + DOWNLOAD); the target applies it
        between two steps, or refuses it outside the A2L limits (nothing changes)."""
        item = self.a2l.item(name, writable=True)
        try:
            self._call(f"SET_MTA {name}", self._master.setMta, item.address)
            self._call(
                f"DOWNLOAD {name}={value!r}", self._master.download, struct.pack("<d", value)
            )
        except XcpError as exc:
            if "ERR_OUT_OF_RANGE" in str(exc):
                raise XcpError(
                    f"{exc}: {name}={value!r} is outside its A2L limits "
                    f"[{item.minimum!r}, {item.maximum!r}]; the value was not changed"
                ) from None
            raise

    def start_daq(self, lists: list[tuple[A2lEvent, list[str]]]) -> list[list[A2lItem]]:
        """Configure one dynamic DAQ list per ``(event, names)`` and start them all
        (``START_STOP_SYNCH``); the samples come in on pyxcp's listener thread
        (:meth:`columns`).  Returns the items of each list."""
        from pyxcp.daq_stim import DaqList

        measured = [[self.a2l.item(n) for n in dict.fromkeys(names)] for _, names in lists]
        if self.a2l.max_cto < _DAQ_HEADER + 8:
            raise XcpError(
                f"DAQ of {', '.join(i.name for items in measured for i in items)}: a float64 "
                f"MEASUREMENT does not fit one DTO of {self.a2l.max_cto} bytes (classic CAN: "
                "the PID, the timestamp and 8 bytes need 13), and target "
                f"'{self.a2l.module}' refuses the ODT entry (ERR_OUT_OF_RANGE); measure on "
                "a CAN FD bus"
            )
        self._lists = measured
        self._policy.daq_lists = [
            DaqList(
                name=event.name,
                event_num=event.number,
                stim=False,
                enable_timestamps=True,
                measurements=[(i.name, i.address, 0, "F64") for i in items],
            )
            for (event, _), items in zip(lists, measured)
        ]
        self._policy.is_predefined = [False] * len(lists)
        self._policy.reset(len(lists))
        self._call("DAQ setup", self._policy.setup)
        # pyxcp packs the entries into ODTs by address and size: a sample's values come in
        # that order (the list's headers), not in the order asked
        self._positions = [
            {name: k for k, (name, _) in enumerate(d.headers)} for d in self._policy.daq_lists
        ]
        self._call("START_STOP_SYNCH", self._policy.start)
        return measured

    def stop_daq(self, period: float) -> None:
        """Stop every DAQ list; wait (at most 0.5 s) for the DTOs still on their way."""
        self._call("START_STOP_SYNCH", self._policy.stop)
        time.sleep(min(0.5, 50 * period))

    def columns(self, index: int = 0, start: int = 0) -> dict[str, list[float]]:
        """Samples ``start`` .. of DAQ list ``index`` so far: ``{"time": the target's
        DAQ timestamps [s] from the list's first sample on, name: values}``."""
        rows = self._policy.rows[index][start:]  # the listener appends while this copies
        return self._as_columns(rows, self._lists[index], self._positions[index])

    @staticmethod
    def _as_columns(rows, items: list[A2lItem], positions: dict[str, int]):
        out: dict[str, list[float]] = {"time": [1e-9 * t for t, _ in rows]}
        for item in items:
            k = positions[item.name]
            out[item.name] = [values[k] for _, values in rows]
        return out

    def take(self, index: int = 0) -> dict[str, list[float]]:
        """The samples of DAQ list ``index`` that came since the last :meth:`take`, as
        :meth:`columns`; they are no longer kept (a long measurement stays bounded)."""
        rows = self._policy.rows[index]
        n = len(rows)  # the listener appends after these n; each list step is atomic
        taken = rows[:n]
        del rows[:n]
        return self._as_columns(taken, self._lists[index], self._positions[index])

    def received(self) -> list[int]:
        """Per DAQ list, the samples received since :meth:`start_daq` (taken or not)."""
        return list(self._policy.received)

    def wait_samples(self, counts: Sequence[int], timeout: float) -> bool:
        """Wait until DAQ list ``i`` has received ``counts[i]`` samples, for every ``i``
        (at most ``timeout`` seconds); whether they all came."""
        received = self._policy.received
        with self._policy.arrived:
            return self._policy.arrived.wait_for(
                lambda: all(r >= c for r, c in zip(received, counts)), timeout
            )

    def daq(
        self,
        names: list[str],
        duration: float,
        period: float,
        *,
        event: A2lEvent | None = None,
        flush: Callable[[dict[str, list[float]]], None] | None = None,
    ) -> dict[str, list[float]]:
        """Measure ``names`` on ``event`` (default: event 0, the fastest rate group) for
        ``duration`` seconds: ``{"time": target timestamps [s], name: values}``.
        ``period`` (the event's) bounds the memory.

        ``flush`` is given what was measured so far while measuring (at least a second
        apart, and at most 5 % of the wall time), and once more at the end, also when
        the measurement is interrupted (Ctrl-C): a recording never loses more than the
        last interval."""
        event = event or self.a2l.event()
        expected = (duration / period + 1) * (len(names) + 1)
        if expected > _MAX_DAQ_VALUES:
            raise XcpError(
                f"daq of {len(names)} signals for {duration:g} s at {1 / period:g} Hz keeps "
                f"{expected:.3g} values, more than {_MAX_DAQ_VALUES}; measure fewer or shorter"
            )
        with stop_requests() as stop:  # Ctrl-C acted on here, not inside asammdf or pyxcp
            self.start_daq([(event, names)])
            deadline = time.monotonic() + duration
            next_flush = time.monotonic() + _MIN_FLUSH_INTERVAL
            try:
                while (left := deadline - time.monotonic()) > 0:
                    time.sleep(min(left, _STOP_POLL))
                    stop.check()
                    if flush is not None and next_flush <= (t0 := time.monotonic()) < deadline:
                        flush(self.columns())
                        spent = time.monotonic() - t0
                        next_flush = t0 + spent + max(_MIN_FLUSH_INTERVAL, 20 * spent)
            finally:
                try:
                    self.stop_daq(period)
                finally:
                    if flush is not None:
                        flush(self.columns())
        return self.columns()


def _daq_collector_class():
    from pyxcp.daq_stim import DaqOnlinePolicy

    class Collector(DaqOnlinePolicy):
        """Keeps every sample of each DAQ list: (target timestamp [ns], values)."""

        def __init__(self):
            # a logger of its own: pyxcp then does not parse a command line for its
            # application config, whose one DAQ setting (PID_OFF on CAN) mbd leaves off
            super().__init__([], logger=logging.getLogger("pyxcp.daq_stim"))
            self.pid_off = False
            self.reset(0)

        def reset(self, n_lists: int) -> None:
            self.rows: list[list[tuple[int, list[float]]]] = [[] for _ in range(n_lists)]
            self.received = [0] * n_lists  # samples per list since the start, never taken
            self.arrived = threading.Condition()

        def initialize(self):
            pass

        def on_daq_list(self, daq_list, timestamp0, timestamp1, payload):
            # timestamp1: the target's DAQ timestamp [ns], counted by pyxcp from the list's
            # first sample, its DWORD's wraps (every 71.6 minutes) undone
            with self.arrived:
                self.rows[daq_list].append((timestamp1, list(payload)))
                self.received[daq_list] += 1
                self.arrived.notify_all()

        def finalize(self):
            pass

    return Collector
