"""Fixtures of the HIL tests: the servo loop and SCARA systems, and private network
namespaces for udp_multicast.

Tests marked ``netns`` run inside a private network namespace: the first of them runs
all collected ones in one pytest process under the prefix of
:func:`mbd.hil.bus.netns_command` (loopback up, multicast on, a route for 224.0.0.0/4), so
nothing leaves the namespace; each test then reports its own outcome from that run.
Built targets are shared with the re-runs through ``MBD_HIL_TEST_WORK``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path
from xml.etree import ElementTree

import pytest
from hil_support import servo_loop

from mbd.hil.bus import NETNS_ENV, in_private_netns, netns_command

WORK = "MBD_HIL_TEST_WORK"


_NETNS_IDS: list[str] = []
_RESULTS: dict[str, tuple[str, str]] = {}


@pytest.hookimpl(trylast=True)  # after -m/-k deselection
def pytest_collection_modifyitems(config, items):
    """Remember the netns tests of this directory: the first one runs them all in one
    namespace.  The hook sees the whole session's items; those of tests/targets run each
    in a namespace of its own (tests/targets/conftest.py), so they stay out of the batch."""
    here = Path(__file__).parent
    _NETNS_IDS[:] = [
        i.nodeid for i in items if i.get_closest_marker("netns") and i.path.is_relative_to(here)
    ]


def _run_batch(tmp: Path) -> None:
    """Run every collected netns test in one private network namespace; keep outcomes."""
    ids = [i for i in _NETNS_IDS if i not in _RESULTS]
    prefix = netns_command()
    if prefix is None:
        _RESULTS.update({i: ("skip", "unshare -n is not permitted here") for i in ids})
        return
    xml = tmp / "netns.xml"
    cmd = [*prefix, sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"]
    cmd += ["-m", "netns or not netns", f"--junitxml={xml}", *ids]
    try:
        proc = subprocess.run(
            cmd, env={**os.environ, NETNS_ENV: "1"}, capture_output=True, text=True, timeout=900
        )
        output = proc.stdout[-4000:] + proc.stderr[-2000:]
        cases = ElementTree.parse(xml).getroot().iter("testcase") if xml.exists() else []
    except subprocess.TimeoutExpired as exc:
        output, cases = f"the namespace run timed out: {exc}", []
    found = {}
    for case in cases:
        bad = case.find("failure")
        bad = bad if bad is not None else case.find("error")
        skipped = case.find("skipped")
        if bad is not None:
            found[case.get("name")] = ("fail", (bad.get("message") or "") + "\n" + (bad.text or ""))
        elif skipped is not None:
            found[case.get("name")] = ("skip", skipped.get("message") or "skipped")
        else:
            found[case.get("name")] = ("pass", "")
    for i in ids:
        _RESULTS[i] = found.get(i.split("::")[-1], ("fail", f"no result; output:\n{output}"))


@pytest.hookimpl(tryfirst=True)
def pytest_pyfunc_call(pyfuncitem):
    """Tests marked netns run their body in a private network namespace (all of them in
    one namespace, started by the first)."""
    if not pyfuncitem.get_closest_marker("netns") or in_private_netns():
        return None
    if pyfuncitem.nodeid not in _RESULTS:
        if pyfuncitem.nodeid not in _NETNS_IDS:
            _NETNS_IDS.append(pyfuncitem.nodeid)
        _run_batch(Path(tempfile.mkdtemp(prefix="mbd_hil_netns_")))
    outcome, text = _RESULTS[pyfuncitem.nodeid]
    if outcome == "skip":
        pytest.skip(f"inside the namespace: {text}")
    if outcome == "fail":
        pytest.fail(f"in the private network namespace:\n{text}", pytrace=False)
    return True


@pytest.fixture(scope="session")
def work(tmp_path_factory) -> Path:
    """A work directory shared by the namespace re-runs (targets are built once)."""
    shared = os.environ.get(WORK)
    path = Path(shared) if shared else tmp_path_factory.mktemp("hil")
    os.environ[WORK] = str(path)
    return path


@pytest.fixture(scope="session")
def servo():
    return servo_loop()
