"""The plant loop under SCHED_FIFO (``--plant-priority``, :mod:`mbd.hil.scheduling`).

The reference for what the loop got is the kernel: a sampler thread reads the loop
thread's scheduling policy and real-time priority from ``/proc/<pid>/task/<tid>/stat``
(proc(5), fields 40 and 41) while the session runs, and whether SCHED_FIFO is permitted
at all is asked of the kernel in a separate process.  No timing is asserted.
"""

from __future__ import annotations

import gc
import json
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from mbd.cli import build_parser
from mbd.hil.bus import parse_bus
from mbd.hil.cli import _argv
from mbd.hil.report import summarize
from mbd.hil.scheduling import PlantScheduling
from mbd.hil.session import HilConfig, SessionConfigError, run_session

UDP = parse_bus("udp_multicast")
_SCHED_FIFO = 1  # include/uapi/linux/sched.h
_PROBE = (
    "import os\n"
    "try:\n"
    "    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))\n"
    "except PermissionError:\n"
    "    raise SystemExit(1)\n"
)


def _fifo_permitted(prefix: list[str] = ()) -> bool:
    """Whether the kernel grants SCHED_FIFO 10 to a process started under ``prefix``."""
    proc = subprocess.run([*prefix, sys.executable, "-c", _PROBE], capture_output=True, timeout=60)
    return proc.returncode == 0


def _policy_and_priority(tid: int) -> tuple[int, int]:
    """(policy, rt_priority) of thread ``tid`` of this process as the kernel reports them."""
    stat = Path(f"/proc/{os.getpid()}/task/{tid}/stat").read_text()
    fields = stat.rsplit(")", 1)[1].split()  # fields from the third (state) on
    return int(fields[41 - 3]), int(fields[40 - 3])


class _SchedulingSampler:
    """The scheduling of one thread, read from /proc every 5 ms while it is running."""

    def __init__(self, tid: int) -> None:
        self.tid, self.seen = tid, set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(0.005):
            self.seen.add(_policy_and_priority(self.tid))

    def __enter__(self) -> _SchedulingSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(5)


def test_plant_priority_parses_and_reaches_the_reexecuted_session():
    parser = build_parser()
    args = parser.parse_args(["hil", "servo", "--realtime", "--plant-priority", "55"])
    assert args.plant_priority == 55
    argv = _argv(args.parser, args)  # what the session inside its namespace is given
    assert argv[argv.index("--plant-priority") + 1] == "55"
    assert parser.parse_args(["hil", "servo"]).plant_priority is None  # the mode's default


@pytest.mark.parametrize(
    ("value", "why"), [("100", "above 99"), ("-1", "must be >= 0"), ("fast", "not an integer")]
)
def test_plant_priority_out_of_range_is_one_line(value, why):
    cmd = [sys.executable, "-m", "mbd.cli", "hil", "servo", "--plant-priority", value]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--plant-priority" in lines[0] and why in lines[0], proc.stderr
    with pytest.raises(SessionConfigError, match="plant priority 120 is not in 0..99"):
        run_session(None, HilConfig(bus=UDP, plant_priority=120))


@pytest.mark.netns
def test_realtime_session_runs_the_plant_under_sched_fifo(servo, work):
    permitted = _fifo_permitted()
    cfg = HilConfig(
        bus=UDP,
        duration=0.5,
        lockstep=False,
        plant_priority=60,
        workdir=work / "servo",
        record_dir=work / "servo" / "rt_fifo",
    )
    with _SchedulingSampler(threading.get_native_id()) as sampler:
        result = run_session(servo, cfg)
    assert result.exit_reason == "duration"
    on_disk = json.loads((result.record_dir / "session.json").read_text())
    assert on_disk["config"]["plant_priority"] == 60
    got = summarize(result)["timing"]["plant"]["scheduling"]
    assert got["requested_priority"] == 60
    if permitted:
        assert got["sched_fifo"] and got["policy"] == "SCHED_FIFO" and got["priority"] == 60
        assert got["refused"] is None and got["gc_frozen"]
        assert (_SCHED_FIFO, 60) in sampler.seen  # the kernel's view of the loop thread
    else:
        assert not got["sched_fifo"] and "EPERM" in got["refused"]
        assert all(policy != _SCHED_FIFO for policy, _ in sampler.seen)
        assert any("normal scheduling" in e["text"] for e in result.events)
    # everything is undone after the loop
    assert os.sched_getscheduler(0) == os.SCHED_OTHER and gc.get_freeze_count() == 0


def test_a_refused_sched_fifo_is_reported_with_the_kernels_reason(servo, tmp_path):
    """Without CAP_SYS_NICE in the initial user namespace (inside ``unshare -r``) the
    kernel refuses SCHED_FIFO; the session runs at normal scheduling and says why."""
    if not _fifo_permitted():
        prefix = []  # refused here already (no privilege, RLIMIT_RTPRIO 0)
    elif shutil.which("unshare") and not _fifo_permitted(["unshare", "-r"]):
        prefix = ["unshare", "-r"]
    else:
        pytest.skip("no way here to run a process that the kernel refuses SCHED_FIFO")
    model = tmp_path / "servo.json"
    model.write_text(servo.to_json())
    rec = tmp_path / "rec"
    cmd = [*prefix, sys.executable, "-m", "mbd.cli", "hil", str(model), "--bus", "virtual"]
    cmd += ["--realtime", "--duration", "0.2", "--plant-priority", "40", "--json", "--no-sil"]
    cmd += ["--no-plots", "--workdir", str(tmp_path / "w"), "--record", str(rec)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    got = json.loads((rec / "summary.json").read_text())["timing"]["plant"]["scheduling"]
    assert got["requested_priority"] == 40 and not got["sched_fifo"]
    assert got["policy"] == "SCHED_OTHER" and got["priority"] == 0
    assert got["refused"].startswith("SCHED_FIFO priority 40 refused: EPERM")


@pytest.mark.netns
def test_lockstep_results_are_bit_identical_with_and_without_the_plant_priority(servo, work):
    runs = []
    for priority in (0, 60):
        cfg = HilConfig(
            bus=UDP,
            duration=0.3,
            plant_priority=priority,
            workdir=work / "servo",
            record_dir=work / "servo" / f"ls_prio{priority}",
        )
        runs.append(run_session(servo, cfg))
    plain, fifo = runs
    assert plain.exit_reason == fifo.exit_reason == "duration"
    assert plain.samples == fifo.samples == 300
    assert fifo.plant_scheduling["requested_priority"] == 60
    assert not plain.plant_scheduling["sched_fifo"]
    for name in plain.trace.signals:
        np.testing.assert_array_equal(fifo.trace[name], plain.trace[name], err_msg=name)
    assert [c.tolist() for _, c in fifo.command_log] == [c.tolist() for _, c in plain.command_log]


def test_the_guard_returns_a_plant_that_cannot_keep_up_to_normal_scheduling():
    if not _fifo_permitted():
        pytest.skip("the kernel does not grant SCHED_FIFO here")
    out = {}

    def loop() -> None:  # a thread of its own: the test's thread keeps its scheduling
        with PlantScheduling(10, period=1e-3) as rt:
            start = rt._window_start
            out["kept"] = rt.guard(500_000_000, start + 1_000_000_000)  # slept half
            out["fifo"] = os.sched_getscheduler(0)
            out["gave_up"] = rt.guard(50_000_000, start + 2_000_000_000)  # slept 5 %
            out["after"] = os.sched_getscheduler(0)
        out["report"] = rt.report()

    t = threading.Thread(target=loop)
    t.start()
    t.join(30)
    assert out["kept"] is None and out["fifo"] == os.SCHED_FIFO
    assert "slept 5.0 % of 1.00 s" in out["gave_up"] and out["after"] == os.SCHED_OTHER
    assert out["report"]["sched_fifo"] and out["report"]["demoted"] == out["gave_up"]


def test_the_plant_thread_leaves_the_targets_cpu_and_gets_it_back_after():
    cpus = os.sched_getaffinity(0)
    if not _fifo_permitted() or len(cpus) < 2:
        pytest.skip("needs SCHED_FIFO and two CPUs")
    target_cpu = min(cpus)
    out = {}

    def loop() -> None:
        with PlantScheduling(10, period=1e-3, avoid_cpu=target_cpu) as rt:
            out["inside"] = os.sched_getaffinity(0)
        out["after"], out["report"] = os.sched_getaffinity(0), rt.report()

    t = threading.Thread(target=loop)
    t.start()
    t.join(30)
    assert out["inside"] == cpus - {target_cpu} and out["after"] == cpus
    assert out["report"]["cpus"] == sorted(cpus - {target_cpu})
