"""The bus of a HIL session: which python-can interface, and the private network namespace.

Three choices, written ``udp_multicast``, ``socketcan:CHANNEL`` or ``virtual``:

- ``socketcan`` (default when ``/sys/class/net/vcan0`` exists): a Linux CAN interface,
  CAN FD; the target opens the same interface.
- ``udp_multicast``: python-can's wire format on an IPv4 multicast group (what the POSIX
  target speaks on machines without CAN).  Sessions on it run only inside a private
  network namespace with loopback multicast (:func:`netns_command` sets one up), never
  on the host's own network.
- ``virtual``: python-can's in-process bus, for a controller stepped in the same
  process (:class:`mbd.hil.virtual_target.InProcessTarget`).

Example
-------
>>> parse_bus("socketcan:vcan1")
BusSpec(kind='socketcan', channel='vcan1', port=43113)
"""

from __future__ import annotations

import contextlib
import functools
import os
import socket
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from mbd.errors import MbdError

__all__ = [
    "DEFAULT_GROUP",
    "DEFAULT_PORT",
    "NETNS_ENV",
    "NETNS_SETUP",
    "BusError",
    "BusSpec",
    "UnknownBus",
    "default_bus",
    "in_private_netns",
    "netns_command",
    "RECEIVE_BUFFER",
    "open_bus",
    "parse_bus",
    "python_can",
    "receive_buffer",
    "receive_drops",
]

DEFAULT_GROUP = "239.74.163.2"
DEFAULT_PORT = 43113
NETNS_ENV = "MBD_IN_NETNS"  # set (to "1") by whoever made the private network namespace
NETNS_SETUP = (
    "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && "
    'exec "$@"'
)
_KINDS = ("udp_multicast", "socketcan", "virtual")
#: The receive buffer [bytes, as the kernel counts them: payload and bookkeeping] asked for
#: each session socket: a reader starved for a while (a loaded machine, the GIL) finds
#: thousands of frames waiting instead of losing what the default 208 kB cannot hold.
RECEIVE_BUFFER = 8 << 20


_SO_RCVBUFFORCE = getattr(socket, "SO_RCVBUFFORCE", 33)  # Linux <asm-generic/socket.h>


class BusError(MbdError):
    """A bus that cannot be used: missing interface, no private namespace, cannot open."""


class UnknownBus(BusError, LookupError):
    """A bus name that is none of the kinds this module opens."""


@dataclass(frozen=True)
class BusSpec:
    """One bus: its kind, channel (group, interface or virtual channel name) and port."""

    kind: str
    channel: str
    port: int = DEFAULT_PORT

    def __str__(self) -> str:
        return self.kind if self.kind != "socketcan" else f"socketcan:{self.channel}"

    def target_args(self) -> list[str]:
        """The target executable's options for this bus."""
        if self.kind == "virtual":
            raise BusError("a virtual bus exists only inside one process; the target cannot join")
        args = ["--bus", self.kind, "--channel", self.channel]
        return args + (["--port", str(self.port)] if self.kind == "udp_multicast" else [])


def parse_bus(text: str | None) -> BusSpec:
    """``udp_multicast[:GROUP]``, ``socketcan[:CHANNEL]`` or ``virtual``; None: the default."""
    if text is None:
        return default_bus()
    kind, _, channel = text.partition(":")
    if kind not in _KINDS:
        raise UnknownBus(
            f"unknown bus '{text}'; use udp_multicast, socketcan:CHANNEL (e.g. socketcan:vcan0) "
            "or virtual"
        )
    default = {"udp_multicast": DEFAULT_GROUP, "socketcan": "vcan0", "virtual": "mbd_hil"}[kind]
    return BusSpec(kind, channel or default)


def default_bus() -> BusSpec:
    """SocketCAN on vcan0 when that interface exists, else udp_multicast."""
    if Path("/sys/class/net/vcan0").exists():
        return BusSpec("socketcan", "vcan0")
    return BusSpec("udp_multicast", DEFAULT_GROUP)


def in_private_netns() -> bool:
    """True inside a namespace made by :func:`netns_command` (or the test harness)."""
    return os.environ.get(NETNS_ENV) == "1"


@functools.cache
def netns_command() -> list[str] | None:
    """The prefix that runs a command in a new private network namespace with loopback
    multicast (``unshare -n`` as root, which keeps SCHED_FIFO; else ``unshare -rn``), or
    None where neither is permitted."""
    candidates = [["unshare", "-n"], ["unshare", "-rn"]]
    if os.geteuid() != 0:
        candidates.reverse()
    for cmd in candidates:
        try:
            ok = subprocess.run(
                [*cmd, "sh", "-c", NETNS_SETUP, "sh", "true"], capture_output=True, timeout=30
            )
        except (FileNotFoundError, subprocess.TimeoutExpired):
            return None
        if ok.returncode == 0:
            return [*cmd, "sh", "-c", NETNS_SETUP, "sh"]
    return None


def python_can():
    """The ``can`` module (python-can), imported without its MF4 log support.

    python-can's ``can.io`` imports asammdf for its MF4 reader and writer as soon as ``can``
    is imported, and asammdf brings pandas and SymPy: about 90 MB and several seconds in
    every process that opens a bus (measured: ``import can`` 125 MB, 28 MB without).  mbd
    writes its MF4 recordings through asammdf itself, on demand, so python-can is imported
    with asammdf hidden (python-can then leaves its MF4 classes unavailable).  A process
    that has imported either one already gets it as it is.
    """
    if "can" not in sys.modules and "asammdf" not in sys.modules:
        sys.modules["asammdf"] = None  # the import system's way to make an import fail
        try:
            import can
        finally:
            del sys.modules["asammdf"]
    import can

    return can


def open_bus(spec: BusSpec):
    """A python-can bus for ``spec`` (CAN FD); frames it sends may come back (filter by ID).

    Raises
    ------
    BusError
        udp_multicast outside a private network namespace, a SocketCAN interface that does
        not exist (or a kernel without CAN), or python-can refusing the bus.
    """
    can = python_can()

    if spec.kind == "udp_multicast" and not in_private_netns():
        raise BusError(
            "udp_multicast HIL sessions run only inside a private network namespace (they "
            "would send on the host's network otherwise); run `mbd hil` (it sets one up) or "
            f"start under `unshare -rn` with loopback multicast and {NETNS_ENV}=1"
        )
    if spec.kind == "socketcan" and not Path(f"/sys/class/net/{spec.channel}").exists():
        raise BusError(
            f"CAN interface '{spec.channel}' does not exist on this machine; create it (`ip "
            f"link add dev {spec.channel} type vcan && ip link set up {spec.channel}`), or use "
            "the udp_multicast bus where the kernel has no CAN"
        )
    try:
        if spec.kind == "udp_multicast":
            bus = can.Bus(interface="udp_multicast", channel=spec.channel, port=spec.port)
        elif spec.kind == "socketcan":
            bus = can.Bus(interface="socketcan", channel=spec.channel, fd=True)
        else:
            return can.Bus(interface="virtual", channel=spec.channel)
    except (OSError, can.CanError, ValueError) as exc:
        raise BusError(f"cannot open bus {spec}: {exc}") from None
    _enlarge_receive_buffer(bus)
    return bus


def _socket_of(bus) -> socket.socket | None:
    """A duplicate of the bus's socket (close it after use); None for an in-process bus."""
    try:
        fd = bus.fileno()
    except NotImplementedError:  # python-can's virtual bus has no socket
        return None
    return socket.socket(fileno=os.dup(fd)) if fd >= 0 else None


def _enlarge_receive_buffer(bus) -> None:
    """Ask for :data:`RECEIVE_BUFFER`: ``SO_RCVBUFFORCE`` (CAP_NET_ADMIN, not bounded by
    ``net.core.rmem_max``), else ``SO_RCVBUF`` (the kernel grants up to twice rmem_max);
    :func:`receive_buffer` says what was granted."""
    sock = _socket_of(bus)
    if sock is None:
        return
    with sock:
        try:  # the kernel doubles the value it is given, for its bookkeeping
            sock.setsockopt(socket.SOL_SOCKET, _SO_RCVBUFFORCE, RECEIVE_BUFFER // 2)
        except OSError:  # EPERM without CAP_NET_ADMIN
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER // 2)


def receive_buffer(bus) -> int | None:
    """The receive buffer the kernel granted the bus's socket [bytes, as the kernel counts
    them]; None for an in-process bus."""
    sock = _socket_of(bus)
    if sock is None:
        return None
    with sock:
        return sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)


def receive_drops(bus) -> int | None:
    """The datagrams the kernel dropped on the bus's udp_multicast socket since it opened
    (its receive buffer was full: the reader was starved), from the ``drops`` column of
    ``/proc/self/net/udp`` (the socket found by its inode); None for other buses or when
    the kernel does not say."""
    sock = _socket_of(bus)
    if sock is None:
        return None
    with sock:
        if sock.type != socket.SOCK_DGRAM:
            return None
        inode = str(os.fstat(sock.fileno()).st_ino)
    for table in ("/proc/self/net/udp", "/proc/self/net/udp6"):
        with contextlib.suppress(OSError):
            for line in Path(table).read_text().splitlines()[1:]:
                fields = line.split()
                if len(fields) >= 13 and fields[9] == inode:
                    return int(fields[-1])
    return None
