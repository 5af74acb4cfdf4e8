"""A thin XCP master for mbd targets, on pyxcp over python-can, that speaks in A2L names.

:func:`read_a2l` reads what an mbd A2L (:mod:`mbd.calibration.a2l`) describes: every
``CHARACTERISTIC`` and ``MEASUREMENT`` (address, limits, unit) and the XCP on CAN
identifiers and packet size.  :class:`XcpSession` connects pyxcp's master to the target
on a python-can bus the caller opened (``mbd xcp`` opens it with :mod:`mbd.hil.bus`,
inside the private network namespace on udp_multicast) and reads, writes and measures
by name: ``SHORT_UPLOAD``,
``SET_MTA`` + ``DOWNLOAD`` (the target refuses values outside the A2L limits with
``ERR_OUT_OF_RANGE``) and one dynamic DAQ list on the target's step event, with the
target's timestamps.

Reference: ASAM MCD-1 XCP 1.x (protocol layer, XCP on CAN); pyxcp's ``Master`` and
``DaqOnlinePolicy``.
"""

from __future__ import annotations

import contextlib
import logging
import re
import struct
import time
import types
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from mbd.errors import MbdError

__all__ = ["A2lDescription", "A2lItem", "XcpError", "XcpSession", "read_a2l"]

_MAX_A2L_BYTES = 64 << 20  # an mbd A2L is a few kB per hundred variables
_CONNECT_ATTEMPTS = 3
_MAX_DAQ_VALUES = 50_000_000  # samples x signals kept in memory by one `daq` (400 MB)
_MIN_FLUSH_INTERVAL = 1.0  # [s] between two writes of what a `daq` measured so far
_BLOCK = re.compile(r"/begin (CHARACTERISTIC|MEASUREMENT) (\S+) \"[^\"]*\"(.*?)/end \1", re.DOTALL)
_COMPU = re.compile(r'/begin COMPU_METHOD (\S+) "[^"]*"\s+RAT_FUNC "[^"]*" "([^"]*)"')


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
class A2lDescription:
    """What a master needs of an mbd A2L."""

    path: Path
    module: str
    items: dict[str, A2lItem]
    can_id_master: int
    can_id_slave: int
    max_cto: int
    period: float  # of the DAQ event "step" [s]; 0 when the A2L gives none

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
    event = re.search(r'/begin EVENT "step" "step" 0 DAQ \d+ (\d+) (\d+)', text)
    period = int(event.group(1)) * 10.0 ** (int(event.group(2)) - 9) if event else 0.0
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
        period,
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

    def daq(
        self,
        names: list[str],
        duration: float,
        period: float,
        *,
        flush: Callable[[dict[str, list[float]]], None] | None = None,
    ) -> dict[str, list[float]]:
        """Measure ``names`` on the step event for ``duration`` seconds: ``{"time": target
        timestamps [s], name: values}``.  ``period`` (the step's) bounds the memory.

        ``flush`` is given what was measured so far while measuring (at least a second
        apart, and at most 5 % of the wall time), and once more at the end, also when
        the measurement is interrupted (Ctrl-C): a recording never loses more than the
        last interval."""
        from pyxcp.daq_stim import DaqList

        items = [self.a2l.item(n) for n in names]
        expected = (duration / period + 1) * (len(items) + 1)
        if expected > _MAX_DAQ_VALUES:
            raise XcpError(
                f"daq of {len(items)} signals for {duration:g} s at {1 / period:g} Hz keeps "
                f"{expected:.3g} values, more than {_MAX_DAQ_VALUES}; measure fewer or shorter"
            )
        daq = DaqList(
            name="step",
            event_num=0,
            stim=False,
            enable_timestamps=True,
            measurements=[(i.name, i.address, 0, "F64") for i in items],
        )
        self._policy.daq_lists = [daq]
        self._policy.is_predefined = [False]
        self._policy.rows = []
        self._call("DAQ setup", self._policy.setup)
        self._call("START_STOP_SYNCH", self._policy.start)
        deadline = time.monotonic() + duration
        interval = _MIN_FLUSH_INTERVAL
        try:
            while (left := deadline - time.monotonic()) > 0:
                time.sleep(min(left, interval))
                if flush is not None and time.monotonic() < deadline:
                    t0 = time.monotonic()
                    flush(self._columns(items))
                    interval = max(_MIN_FLUSH_INTERVAL, 20 * (time.monotonic() - t0))
        finally:
            try:
                self._call("START_STOP_SYNCH", self._policy.stop)
                time.sleep(min(0.5, 50 * period))  # the DTOs still on their way
            finally:
                if flush is not None:
                    flush(self._columns(items))
        return self._columns(items)

    def _columns(self, items: list[A2lItem]) -> dict[str, list[float]]:
        rows = list(self._policy.rows)  # the listener thread appends while this copies
        out: dict[str, list[float]] = {"time": [1e-9 * t for t, _ in rows]}
        for k, item in enumerate(items):
            out[item.name] = [values[k] for _, values in rows]
        return out


def _daq_collector_class():
    from pyxcp.daq_stim import DaqOnlinePolicy

    class Collector(DaqOnlinePolicy):
        """Keeps every sample of the one DAQ list: (target timestamp [ns], values)."""

        def __init__(self):
            # a logger of its own: pyxcp then does not parse a command line for its
            # application config, whose one DAQ setting (PID_OFF on CAN) mbd leaves off
            super().__init__([], logger=logging.getLogger("pyxcp.daq_stim"))
            self.pid_off = False
            self.rows: list[tuple[int, list[float]]] = []

        def initialize(self):
            self.rows = []

        def on_daq_list(self, daq_list, timestamp0, timestamp1, payload):
            self.rows.append((timestamp1, list(payload)))

        def finalize(self):
            pass

    return Collector
