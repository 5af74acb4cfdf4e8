"""``--bus virtual``: the generated controller as an in-process peer on python-can's
virtual bus (no namespace needed) follows the target's protocol: lock-step equals SIL,
the watchdog drives the outputs safe when the plant stops, calibration frames tune it."""

from __future__ import annotations

import numpy as np
import pytest

from mbd.hil.bus import parse_bus
from mbd.hil.faults import parse_fault
from mbd.hil.report import sil_reference, summarize
from mbd.hil.session import HilConfig, SessionError, run_session
from mbd.hil.tuning import Tune

VIRTUAL = parse_bus("virtual")


def test_virtual_lockstep_matches_sil(servo, work):
    cfg = HilConfig(bus=VIRTUAL, duration=0.4, workdir=work / "virtual", record_dir=work / "v1")
    result = run_session(servo, cfg)
    assert result.exit_reason == "duration" and result.samples == 400
    s = summarize(result, sil_reference(servo, 0.4, workdir=work / "virtual" / "sil"))
    assert s["sil"]["passed"] and s["sil"]["max_abs_error"] == 0.0
    assert s["frames"]["sensor_frames_lost"] == 0 and s["frames"]["command_frames_lost"] == 0
    assert s["parameters"]["passed"] and s["parameters"]["checked"] == 3


def test_virtual_watchdog_and_tuning_in_real_time(servo, work):
    cfg = HilConfig(
        bus=VIRTUAL,
        # 0.75 s after the stop: the in-process target's thread needs 10 idle cycles to
        # trip, and a loaded machine can starve it for a good part of a second
        duration=1.0,
        lockstep=False,
        workdir=work / "virtual",
        record_dir=work / "v2",
        faults=[parse_fault("stop-plant:0.25")],
        tuning=[Tune("Kd", 1.5, 0.1), Tune("Ki", float("nan"), 0.15)],
    )
    result = run_session(servo, cfg)
    assert result.exit_reason == "duration (plant stopped)"
    s = summarize(result)
    # at least the trip after the stop: a loaded machine can starve the plant earlier too
    # (real time: timing is reported, never asserted)
    assert s["watchdog"]["trips"] >= 1 and s["watchdog"]["tripped_at_exit"]
    assert s["watchdog"]["safe_after_stop_s"] >= 0
    kd, ki = result.tuning
    assert kd["acknowledged"]["status"] == 0 and kd["acknowledged"]["value"] == 1.5
    assert ki["acknowledged"]["status"] == -2  # not finite: refused, Ki keeps its value
    last = [y for t, y in result.command_log][-1]
    np.testing.assert_array_equal(last, [0.0])  # safe value at the stop


def test_lossy_faults_are_refused_in_lockstep(servo, work):
    cfg = HilConfig(bus=VIRTUAL, duration=0.1, faults=[parse_fault("drop:0.1")])
    with pytest.raises(SessionError, match="drop would leave a lock-step sensor set"):
        run_session(servo, cfg)
    cfg.faults = [parse_fault("duplicate:0.1")]
    with pytest.raises(SessionError, match="duplicate would .* step the controller twice"):
        run_session(servo, cfg)


def test_virtual_lockstep_with_delayed_frames_still_matches_sil(servo, work):
    cfg = HilConfig(
        bus=VIRTUAL,
        duration=0.2,
        workdir=work / "virtual",
        record_dir=work / "v3",
        faults=[parse_fault("delay:2ms")],
    )
    result = run_session(servo, cfg)
    assert result.exit_reason == "duration" and result.fault_counts["delay"] == 200
    s = summarize(result, sil_reference(servo, 0.2, workdir=work / "virtual" / "sil"))
    assert s["sil"]["passed"] and s["sil"]["max_abs_error"] == 0.0
    assert s["frames"]["end_to_end_latency_us"]["p50"] >= 2000
