"""The HIL step of ``mbd demo``: two sessions of ``mbd hil`` over the bus this machine has.

A lock-step session (its trace must equal SIL) and a short real-time session (for the
latency statistics).  Each runs as its own ``mbd hil`` process, which chooses vcan0 when
it exists, otherwise python-can's udp_multicast inside a private network namespace that
it sets up itself; Ctrl-C reaches it too and it stops the target and the plant cleanly.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

from mbd.demo.steps import StepRecord
from mbd.errors import MbdError

__all__ = ["run_hil_step"]


class HilStepError(MbdError):
    """A demo HIL session that did not complete."""


def _session(model: str, out: Path, duration: float, mode: str) -> dict[str, Any]:
    work = out / mode
    cmd = [
        sys.executable, "-m", "mbd.cli", "hil", model, f"--{mode}",
        "--duration", repr(duration), "--workdir", str(work),
        "--record", str(work / "recording"), "--json",
    ]  # fmt: skip
    if mode == "realtime":
        cmd.append("--no-sil")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=duration * 60 + 300)
    (work).mkdir(parents=True, exist_ok=True)
    (work / "mbd_hil.stderr.txt").write_text(proc.stderr)
    try:
        summary = json.loads(proc.stdout)
    except ValueError:
        tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise HilStepError(f"mbd hil --{mode} failed (exit {proc.returncode}): {tail}") from None
    if proc.returncode != 0:
        raise HilStepError(
            f"mbd hil --{mode} ended with '{summary.get('exit_reason')}' (exit "
            f"{proc.returncode}); see {work / 'recording'}"
        )
    return summary


def _us(stats: dict[str, Any], keys: tuple[str, ...]) -> str:
    return "/".join("-" if stats.get(k) is None else f"{stats[k]:.0f}" for k in keys)


def run_hil_step(case: Any, rec: StepRecord) -> None:
    """Run both sessions for ``case`` (it has ``system``, ``out``, ``quick``, ``duration``)."""
    out = case.out / "hil"
    name = case.system.name
    lock = _session(name, out, case.duration, "lockstep")
    rt = _session(name, out, min(case.duration, 3.0), "realtime")
    t, f = rt["timing"], rt["frames"]
    sil = lock.get("sil", {})
    rec.summary = {
        "lock-step vs SIL": (
            f"{'PASS' if sil.get('passed') else 'FAIL'}, max |error| "
            f"{sil.get('max_abs_error', float('nan')):.3e} ({sil.get('tolerance', '')})"
        ),
        "bus": rt["bus"],
        "real-time session": f"{rt['simulated_s']:g} s at {1 / rt['period_s']:.0f} Hz, "
        f"exit: {rt['exit_reason']}",
        "target wake latency p50/p99/max [µs]": _us(
            t["target"].get("wake_latency_us", {}), ("p50", "p99", "max")
        ),
        "plant wake latency p50/p99/max [µs]": _us(
            t["plant"]["wake_latency_us"], ("p50", "p99", "max")
        ),
        "end-to-end latency p50/p99 [µs]": _us(f["end_to_end_latency_us"], ("p50", "p99")),
        "frames lost (sensor/command)": f"{f['sensor_frames_lost']}/{f['command_frames_lost']}",
        "target deadline overruns": t["target"].get("overruns"),
    }
    wanted = {("lockstep", "signals"): "lock-step session: HIL against SIL",
              ("realtime", "timing"): "real-time session: latency histograms",
              ("realtime", "signals"): "real-time session: signals"}  # fmt: skip
    for mode, summary in (("lockstep", lock), ("realtime", rt)):
        for plot in summary.get("plots", []):
            p = Path(plot).resolve()
            if (mode, p.stem) in wanted:
                rec.artefacts[wanted[mode, p.stem]] = str(p.relative_to(case.out.resolve()))
        rec.artefacts[f"{mode} summary (JSON)"] = str(
            (Path(summary["record_dir"]) / "summary.json").resolve().relative_to(case.out.resolve())
        )
    if not sil.get("passed"):
        raise HilStepError(f"the lock-step HIL trace differs from SIL: {sil}")
