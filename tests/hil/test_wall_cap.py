"""The wall-clock cap of a HIL session (issue 15: every loop is bounded).

A lock-step session waits for the controller at every step, so a slow controller or
plant made it run on for as long as the steps took (the target's own --duration, 40 x
the duration + 60 s, was the only bound, and ended the session as "target lost").  Now
each session has a cap derived from the requested duration (or ``--max-wall``), reached
as "wall-clock cap" with exit status 3, and reported.  Sessions of 1e4 s simulated (ten
million steps, hours of wall clock) under a cap of about a second must end there, and
the steps they ran must be those of the MIL loop (the cap cuts, it does not corrupt).
References: the MIL loop (mbd.simulation.ModelController), the documented derivation of
the default cap, the real target's own statistics (how it was stopped).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from mbd.hil.bus import parse_bus
from mbd.hil.faults import parse_fault
from mbd.hil.report import EXIT_CODES, summarize
from mbd.hil.session import HilConfig, SessionError, run_session
from mbd.simulation import ModelController, simulate

LONG = 1e4  # simulated seconds: 1e7 steps of 1 ms, far beyond any cap below
OVERDUE = 120  # s: a session still running then has no working cap; Ctrl-C ends it


@contextlib.contextmanager
def _interrupted_after(seconds: int):
    """SIGINT to this process after ``seconds`` (the session stops as "interrupted"), so
    a broken cap fails the test instead of hanging the suite for hours."""
    old = signal.signal(signal.SIGALRM, lambda *_: os.kill(os.getpid(), signal.SIGINT))
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _run(servo, work, name: str, **kw):
    cfg = HilConfig(
        bus=parse_bus(kw.pop("bus", "virtual")),
        workdir=work / name,
        record_dir=work / name / "rec",
        **kw,
    )
    with _interrupted_after(OVERDUE):
        result = run_session(servo, cfg)
    return result, summarize(result)


def _cap_event(result) -> str:
    texts = [e["text"] for e in result.events if e["source"] == "plant"]
    hits = [t for t in texts if t.startswith("wall-clock cap")]
    assert len(hits) == 1, texts
    return hits[0]


def _assert_capped(result, summary, cap: float) -> None:
    n = round(LONG / result.period)
    assert result.exit_reason == "wall-clock cap" and not result.completed
    assert result.wall_cap == cap and summary["wall_cap_s"] == cap
    assert result.wall_seconds >= cap  # not ended before the cap was reached
    assert 0 <= result.samples < n
    assert f"after {result.samples} of {n} steps" in _cap_event(result)
    end = summary["ended"]
    assert end["how"] == "wall-clock cap" and not end["as_asked"]
    assert end["detail"] == _cap_event(result)
    assert summary["exit_code"] == {"value": 3, "meaning": EXIT_CODES[3]}
    assert "wall-clock cap" in EXIT_CODES[3]
    recorded = json.loads((result.record_dir / "session.json").read_text())
    assert recorded["exit_reason"] == "wall-clock cap" and recorded["config"]["wall_cap"] == cap


def _assert_mil_prefix(servo, result) -> None:
    """The steps the capped lock-step session ran are those of the MIL loop, bit for bit."""
    k = result.samples
    mil = simulate(servo, k * result.period, controller=ModelController(servo.discrete))
    u = np.asarray(result.trace["u"])
    assert len(u) == k + 1 or len(u) == k, (len(u), k)
    np.testing.assert_array_equal(u[:k], mil["u"][:k])


@pytest.mark.slow
def test_a_lockstep_session_ends_at_its_cap_with_how_far_it_got(servo, work):
    result, summary = _run(servo, work, "cap_lockstep", duration=LONG, max_wall=1.0)
    _assert_capped(result, summary, 1.0)
    assert result.samples > 10  # it did run: the cap, not a start-up failure, ended it
    _assert_mil_prefix(servo, result)
    # the target stopped with it (one step ahead when the cap came during a reply wait)
    assert result.samples <= result.target_stats["steps"] <= result.samples + 1


@pytest.mark.slow
def test_the_cap_ends_a_lockstep_wait_for_a_controller_that_is_late(servo, work):
    """Every sensor set delayed 1.5 s (within the 2 s reply timeout): without the cap the
    session would take 1.5 s per step; it ends inside the first wait, as the cap, not as
    a lost target."""
    fault = parse_fault("delay:1500")
    result, summary = _run(servo, work, "cap_wait", duration=LONG, max_wall=0.5, faults=[fault])
    _assert_capped(result, summary, 0.5)
    assert result.samples == 0
    assert not any("target lost" in e["text"] for e in result.events)


@pytest.mark.slow
def test_a_realtime_session_that_would_outlast_its_cap_ends_there(servo, work):
    result, summary = _run(servo, work, "cap_realtime", duration=LONG, lockstep=False, max_wall=0.5)
    _assert_capped(result, summary, 0.5)


@pytest.mark.slow
@pytest.mark.parametrize("lockstep", [True, False])
def test_the_default_cap_derives_from_the_duration_and_is_reported(servo, work, lockstep):
    duration = 0.05
    result, summary = _run(
        servo, work, f"cap_default_{lockstep}", duration=duration, lockstep=lockstep
    )
    assert result.exit_reason == "duration"
    assert summary["wall_cap_s"] == 40 * duration + 60.0  # README, docs/DESIGN.md


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_a_cap_that_is_no_duration_is_refused_up_front(servo, tmp_path, bad):
    cfg = HilConfig(bus=parse_bus("virtual"), duration=1.0, max_wall=bad)
    cfg.workdir = tmp_path / "never"
    with pytest.raises(SessionError, match=r"wall-clock cap \(max_wall\) must be > 0 s"):
        run_session(servo, cfg)
    assert not cfg.workdir.exists()


def test_a_cap_beyond_the_targets_limit_is_refused_up_front(servo, tmp_path):
    # the target's --duration is the cap + 60 s to get ready + 30 s to be stopped <= 1e9 s
    longest = 1e9 - 90
    cfg = HilConfig(bus=parse_bus("virtual"), duration=1.0, max_wall=longest * 1.000001)
    cfg.workdir = tmp_path / "never"
    with pytest.raises(SessionError, match=f"use at most {longest:.10g} s$"):
        run_session(servo, cfg)
    assert not cfg.workdir.exists()


@pytest.mark.netns
@pytest.mark.slow
def test_the_real_target_is_stopped_by_the_session_at_its_cap(servo, work, tmp_path):
    """Through the command line on udp_multicast: the session, not the target's backstop
    (40 x 1e4 + 60 s away), ends the run, and the target reports it was stopped by
    SIGTERM after the steps the plant made."""
    model = tmp_path / "servo.json"
    model.write_text(servo.to_json())
    rec = tmp_path / "rec"
    cmd = [sys.executable, "-m", "mbd.cli", "hil", str(model), "--bus", "udp_multicast"]
    cmd += ["--duration", str(LONG), "--max-wall", "1", "--workdir", str(work / "servo")]
    cmd += ["--record", str(rec), "--no-plots", "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 3, proc.stderr
    s = json.loads(proc.stdout)
    assert s["ended"]["how"] == "wall-clock cap" and s["wall_cap_s"] == 1.0
    assert s["wall_s"] >= 1.0 and 0 < s["samples"] < round(LONG / s["period_s"])
    assert s["target_returncode"] == 0
    target = json.loads((rec / "target_stats.json").read_text())
    assert target["exit"]["signal"] == "SIGTERM"
    assert s["samples"] <= target["steps"] <= s["samples"] + 1
    assert json.loads((rec / "summary.json").read_text())["exit_code"]["value"] == 3
