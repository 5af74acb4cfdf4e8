"""Fault injection of a HIL session (``--fault SPEC``, repeatable).

Frame faults act on the sensor frames the plant simulator sends, each frame selected
with probability ``P`` (a seeded generator, so a session is reproducible), optionally only
inside a time window ``@T0-T1`` (simulated seconds):

- ``drop:P``       the frame is not sent;
- ``delay:MS``     every frame is sent ``MS`` milliseconds late (real-time sessions);
- ``duplicate:P``  the frame is sent twice;
- ``corrupt:P``    the frame is sent truncated (the next shorter valid CAN FD length),
  which its receiver must reject.

Session faults happen once, at simulated time ``T`` seconds:

- ``stop-plant:T``   the plant stops stepping and sending; the session keeps listening, so
  the target's watchdog driving its outputs safe is seen on the bus and in the report;
- ``kill-target:T``  the target process is killed (SIGKILL); the plant notices that the
  commands stopped and the process is gone, and ends the session;
- ``bus-off:T``      SocketCAN only: the interface is set down (``ip link set CH down``),
  as a controller in bus-off would be; both sides see their sends fail.

Example
-------
>>> parse_fault("drop:0.1@1-2")
Fault(kind='drop', value=0.1, start=1.0, stop=2.0)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mbd.errors import MbdError

__all__ = ["FRAME_FAULTS", "SESSION_FAULTS", "Fault", "FaultError", "FaultInjector", "parse_fault"]

FRAME_FAULTS = ("drop", "delay", "duplicate", "corrupt")
SESSION_FAULTS = ("stop-plant", "kill-target", "bus-off")


class FaultError(MbdError, ValueError):
    """A fault specification that cannot be used (the message shows the forms)."""


@dataclass(frozen=True)
class Fault:
    """One fault: kind, value (probability, milliseconds or time) and its time window."""

    kind: str
    value: float
    start: float = 0.0
    stop: float = math.inf

    def active(self, t: float) -> bool:
        return self.start <= t < self.stop


_FORMS = (
    "drop:P, duplicate:P, corrupt:P (probability 0..1), delay:MS, each optionally @T0-T1; "
    "stop-plant:T, kill-target:T, bus-off:T (seconds)"
)


def parse_fault(text: str) -> Fault:
    """Parse one ``--fault`` value (forms in the module docstring)."""
    kind, sep, rest = text.partition(":")
    if not sep or kind not in (*FRAME_FAULTS, *SESSION_FAULTS):
        raise FaultError(f"fault {text!r}: unknown fault; use {_FORMS}")
    value_text, at, window = rest.partition("@")
    try:
        value = float(value_text.removesuffix("ms") if kind == "delay" else value_text)
    except ValueError:
        raise FaultError(f"fault {text!r}: {value_text!r} is not a number; use {_FORMS}") from None
    start, stop = 0.0, math.inf
    if at:
        if kind in SESSION_FAULTS:
            raise FaultError(f"fault {text!r}: a {kind} fault happens once, at its time")
        a, dash, b = window.partition("-")
        try:
            start, stop = float(a), float(b) if dash else math.inf
        except ValueError:
            raise FaultError(f"fault {text!r}: window {window!r} is not T0-T1") from None
    if kind in ("drop", "duplicate", "corrupt") and not 0.0 <= value <= 1.0:
        raise FaultError(f"fault {text!r}: probability {value} is not in [0, 1]")
    if not (math.isfinite(value) and value >= 0):
        raise FaultError(f"fault {text!r}: {value} must be finite and >= 0")
    return Fault(kind, value, start, stop)


_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


def _shorter(n: int) -> int:
    return max((v for v in _LENGTHS if v < n), default=0)


class FaultInjector:
    """Applies the frame faults to outgoing frames and tells when session faults are due.

    :meth:`outgoing` returns ``(due_ns, message)`` pairs to send (none, one, two; later
    for a delay); ``counts`` says how many frames each fault touched.
    """

    def __init__(self, faults: Sequence[Fault], seed: int = 0) -> None:
        self.faults = list(faults)
        self._rng = np.random.default_rng(seed)
        self.counts = {k: 0 for k in FRAME_FAULTS}
        self._fired: set[int] = set()

    @property
    def frame_faults(self) -> list[Fault]:
        return [f for f in self.faults if f.kind in FRAME_FAULTS]

    def due(self, t: float) -> list[Fault]:
        """Session faults whose time has come (each is returned once)."""
        out = []
        for i, f in enumerate(self.faults):
            if f.kind in SESSION_FAULTS and i not in self._fired and t >= f.value:
                self._fired.add(i)
                out.append(f)
        return out

    def outgoing(self, msg, t: float, now_ns: int) -> list[tuple[int, object]]:
        """What to send for ``msg`` at simulated time ``t`` (wall clock ``now_ns``)."""
        import can

        due, copies = now_ns, 1
        for f in self.frame_faults:
            if not f.active(t):
                continue
            if f.kind == "delay":
                due += int(round(f.value * 1e6))
                self.counts["delay"] += 1
            elif self._rng.random() < f.value:
                self.counts[f.kind] += 1
                if f.kind == "drop":
                    return []
                if f.kind == "duplicate":
                    copies = 2
                else:  # corrupt: the next shorter valid CAN FD length
                    msg = can.Message(
                        arbitration_id=msg.arbitration_id,
                        data=bytes(msg.data[: _shorter(len(msg.data))]),
                        is_fd=msg.is_fd,
                        is_extended_id=msg.is_extended_id,
                    )
        return [(due, msg)] * copies
