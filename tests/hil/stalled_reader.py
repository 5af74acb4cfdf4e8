"""Test support: make a python-can bus lose frames as a starved reader thread does."""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

__all__ = ["stall_reader"]


def stall_reader(bus, stall: float) -> None:
    """Give ``bus``'s socket half the kernel's default receive buffer (less than mbd asks
    for) and hold its next read ``stall`` seconds: the kernel drops what does not fit."""
    with socket.socket(fileno=os.dup(bus.fileno())) as sock:
        default = int(Path("/proc/sys/net/core/rmem_default").read_text())
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, default // 2)
    recv, stalls = bus.recv, [stall]

    def stalled_recv(timeout=None):
        if stalls:
            time.sleep(stalls.pop())
        return recv(timeout)

    bus.recv = stalled_recv
