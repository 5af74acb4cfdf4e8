"""Fixtures of the POSIX target tests: a PI controller, its built executable, a private
network namespace for udp_multicast, and a python-can peer.

Tests marked ``netns`` run inside a private network namespace: the test process
re-executes itself (that one test) under ``unshare -rn`` (``unshare -n`` as root) with
loopback up, multicast on and a route for 224.0.0.0/4, so nothing leaves the namespace.
Where unshare is not permitted they are skipped with the reason.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from pathlib import Path

import pytest
from rt_support import Peer, pi_controller

from mbd.system import System

INSIDE = "MBD_IN_NETNS"
BUILD_DIR = "MBD_RT_TEST_BUILD"
_SETUP = (
    "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && "
    'exec "$@"'
)


@functools.cache
def unshare_command() -> list[str] | None:
    """The unshare invocation that works here, or None."""
    for cmd in (["unshare", "-rn"], ["unshare", "-n"]):
        try:
            ok = subprocess.run([*cmd, "sh", "-c", _SETUP, "sh", "true"], capture_output=True)
        except FileNotFoundError:
            return None
        if ok.returncode == 0:
            return cmd
    return None


def run_in_netns(nodeid: str, env: dict[str, str]) -> None:
    """Run one test (by pytest node id) in a private network namespace; fail with its output."""
    cmd = unshare_command()
    if cmd is None:
        pytest.skip("unshare -n (private network namespace) is not permitted here")
    proc = subprocess.run(
        [
            *cmd,
            "sh",
            "-c",
            _SETUP,
            "sh",
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-x",
            "-p",
            "no:cacheprovider",
            "-m",
            "netns or not netns",
            nodeid,
        ],
        env={**os.environ, **env, INSIDE: "1"},
        capture_output=True,
        text=True,
        timeout=600,
    )
    lines = proc.stdout.strip().splitlines()
    summary = lines[-1] if lines else ""  # pytest's last line: "1 skipped in 0.1s"
    # a failure whose output merely mentions "skipped" is a failure, not a skip
    if proc.returncode == 0 and " skipped" in summary and " passed" not in summary:
        pytest.skip(f"inside the namespace: {summary}")
    if proc.returncode != 0:
        pytest.fail(f"in the private network namespace:\n{proc.stdout}\n{proc.stderr}")


@pytest.hookimpl(tryfirst=True)
def pytest_pyfunc_call(pyfuncitem):
    """Tests marked netns run their body in a private network namespace."""
    if pyfuncitem.get_closest_marker("netns") and os.environ.get(INSIDE) != "1":
        run_in_netns(pyfuncitem.nodeid, {BUILD_DIR: os.environ.get(BUILD_DIR, "")})
        return True
    return None


@pytest.fixture(scope="session")
def pi_system() -> System:
    return pi_controller()


@pytest.fixture(scope="session")
def pi_target(pi_system, tmp_path_factory):
    """The PI controller built as ``pi_rt`` (shared with the namespace re-runs)."""
    from mbd.targets.posix.build import build

    shared = os.environ.get(BUILD_DIR)
    outdir = Path(shared) if shared else tmp_path_factory.mktemp("pi_target")
    result = build(pi_system, outdir)
    os.environ[BUILD_DIR] = str(outdir)
    return result


@pytest.fixture
def udp_peer(pi_target):
    """A python-can udp_multicast peer (inside the namespace) with the target's DBC."""
    import can
    import cantools

    if os.environ.get(INSIDE) != "1":  # never join a group on the host's network
        yield None
        return
    bus = can.Bus(interface="udp_multicast", channel="239.74.163.2", port=43113)
    try:
        yield Peer(bus, cantools.database.load_file(str(pi_target.dbc)))
    finally:
        bus.shutdown()
