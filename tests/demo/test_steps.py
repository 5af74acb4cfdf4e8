"""The demo's pipeline: a step whose check does not hold stops the run as a recorded
failure (never a traceback), the steps after it do not run, and steps.json says the run
is incomplete."""

from __future__ import annotations

import json

from mbd.demo.steps import Pipeline, StepFailed
from mbd.errors import MbdError


def test_a_failed_check_stops_the_run_and_is_recorded(tmp_path):
    ran = []

    def good(rec):
        ran.append("good")
        rec.summary["x"] = 1

    def check(rec):
        ran.append("check")
        raise StepFailed("SIL failed on ['u']")

    def after(rec):
        ran.append("after")

    lines = []
    steps = [("good", "Good", good), ("sil", "SIL", check), ("hil", "HIL", after)]
    pipeline = Pipeline(tmp_path, steps, echo=lines.append)
    assert pipeline.run() is False
    assert ran == ["good", "check"]
    assert [r.status for r in pipeline.records] == ["ok", "failed", "pending"]
    assert pipeline.records[1].error == "StepFailed: SIL failed on ['u']"
    saved = json.loads((tmp_path / "steps.json").read_text())
    assert saved["complete"] is False and saved["steps"][1]["status"] == "failed"
    assert any("stopped at step 'sil'" in line for line in lines)
    assert issubclass(StepFailed, MbdError)
