"""The CAN backends of the POSIX target: the registry the build compiles them from.

A backend is one C file of this package that defines one ``rt_bus_backend_t`` (the
interface is documented in ``rt_bus.h``) and one :class:`BusBackend` entry in
:data:`BUS_BACKENDS`.  The build compiles every listed file into the runtime and lists the
definitions in ``rt_bus_backends[]`` of the per-model glue, where the executable's
``--bus NAME`` finds them; the first entry is the default bus.

Example
-------
>>> [b.name for b in BUS_BACKENDS]
['udp_multicast', 'socketcan']
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BUS_BACKENDS", "BusBackend"]


@dataclass(frozen=True)
class BusBackend:
    """One CAN backend: its ``--bus`` name, its C file and the ``rt_bus_backend_t`` it
    defines (names as in the C file)."""

    name: str
    source: str
    symbol: str


BUS_BACKENDS = (
    BusBackend("udp_multicast", "rt_udp.c", "rt_udp_backend"),
    BusBackend("socketcan", "rt_socketcan.c", "rt_socketcan_backend"),
)
