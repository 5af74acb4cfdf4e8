"""The report of a HIL session: statistics, the comparison with SIL, plots.

:func:`summarize` turns a :class:`~mbd.hil.session.HilResult` into a plain dict (what
``mbd hil --json`` prints and ``summary.json`` holds):

- ``tracking``: per reference/measurement pair (``<x>_ref``/``<x>_r`` against
  ``<x>_meas``) the largest and the RMS error;
- ``timing``: wake latency, execution time and deadline misses of both sides (p50, p99,
  max in microseconds from 1 us histograms: a quantile is an upper bound within one
  bin; the target's from its statistics JSON);
- ``frames``: sent and received on each side, frame loss (sent minus received, injected
  faults listed apart; command frames include the target's calibration status frame),
  end-to-end latency (a sensor set measured to the command frame received), bus load
  (estimated CAN FD bit time at 500 kbit/s arbitration, 2 Mbit/s data);
- ``sil``: the comparison with the SIL trace of the same scenario (:func:`sil_reference`,
  compared by :func:`mbd.sil.compare.compare_runs`): lock-step must agree to 1e-9
  (absolute + relative); real time within ``max|ds/dt| * (Ts + d99)`` per signal, where
  ``d99`` is the measured p99 end-to-end latency: what a command held up to one period
  plus the latency late can change a signal by;
- ``wall_cap_s``: the wall-clock cap the session ran under (``mbd.hil.session.wall_cap``
  or ``--max-wall``), beside ``wall_s``, what it took;
- ``measurement``: per XCP event measured (``--measure``), the DAQ samples ``measured``,
  ``sampled`` by the target (its statistics) and ``lost`` between them (None: unknown);
- ``events``: the plant's and the target's events (faults, watchdog, stop);
- ``plant_events``: a plant with state or time events (:mod:`mbd.hil.event_plant`): how
  many the session had by kind, and the first :data:`LISTED_PLANT_EVENTS` as the lines
  of :meth:`~mbd.event_simulation.EventRecord.line` (all of them are the trace's
  ``events``);
- ``ended``: how the session ended (:func:`session_end`) and ``exit_code``: the exit
  status of ``mbd hil`` with its meaning (:data:`EXIT_CODES`, the same in both modes).
"""

from __future__ import annotations

import json
import signal
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mbd.sil.compare import SignalVerdict, compare_runs
from mbd.sil.scenario import Scenario, Tolerance
from mbd.simulation import SimulationResult

#: How many plant events the summary lists (the trace holds them all).
LISTED_PLANT_EVENTS = 50

if TYPE_CHECKING:
    from mbd.hil.session import HilResult
    from mbd.system import System

__all__ = [
    "EXIT_CODES",
    "LOCKSTEP_TOLERANCE",
    "bus_load",
    "compare_with_sil",
    "exit_status",
    "session_end",
    "sil_reference",
    "summarize",
    "tracking_pairs",
    "write_report",
]

LOCKSTEP_TOLERANCE = Tolerance(abs=1e-9, rel=1e-9)

#: The exit status of ``mbd hil``, lock-step and real time alike (``summary.json`` holds
#: the one of its session as ``exit_code``; 2 is a command-line usage error).
EXIT_CODES = {
    0: "PASS: the session ran as asked (to its duration, or to the end an injected fault "
    "implies) and matched SIL where it was compared",
    1: "no session: bad input, or the target, plant or bus could not be set up (one line "
    "on stderr, no summary)",
    3: "FAIL: the session ran, but differed from SIL beyond the tolerance, the target's "
    "parameter defaults differed from the model's, or it ended otherwise than asked "
    "(target lost, bus off, plant stopped, the wall-clock cap reached, an error)",
    129: "interrupted by SIGHUP",
    130: "interrupted by SIGINT (Ctrl-C)",
    137: "killed by SIGKILL (the summary is written by the command that started it)",
    143: "interrupted by SIGTERM, also when the command that started it exited",
}
# how a session ends when a fault ends it as asked (lock-step, real time)
_FAULT_ENDS = {
    "stop-plant": ("plant stopped", "duration (plant stopped)"),
    "kill-target": ("target lost",),
    "bus-off": ("bus off",),
}
_NOMINAL_BPS, _DATA_BPS = 500e3, 2e6


def tracking_pairs(system: System) -> list[tuple[str, str]]:
    """(reference, measurement) pairs: external ``<x>_ref`` or ``<x>_r`` against a plant
    output ``<x>_meas``."""
    ext = {s.name for s in system.inputs}
    pairs = []
    for s in system.continuous.outputs:
        if s.name.endswith("_meas"):
            base = s.name[: -len("_meas")]
            for ref in (f"{base}_ref", f"{base}_r"):
                if ref in ext:
                    pairs.append((ref, s.name))
                    break
    return pairs


def _tracking(result: HilResult) -> dict[str, dict[str, float]]:
    out = {}
    for ref, meas in tracking_pairs(result.system):
        e = result.trace[meas] - result.trace[ref]
        if e.size:
            out[meas] = {
                "reference": ref,
                "max_abs": float(np.max(np.abs(e))),
                "rms": float(np.sqrt(np.mean(e**2))),
            }
    return out


def _fd_frame_seconds(length: int) -> float:
    """Estimated transmission time of one CAN FD frame with bit-rate switch (11-bit ID)."""
    crc = 17 if length <= 16 else 21
    data_bits = 1 + 4 + 8 * length + 4 + crc + crc // 4  # ESI, DLC, data, stuff count, CRC
    nominal_bits = 17 + 13  # SOF..BRS, CRC delimiter, ACK, EOF, intermission
    return nominal_bits / _NOMINAL_BPS + 1.1 * data_bits / _DATA_BPS  # ~10 % stuff bits


def bus_load(result: HilResult) -> dict[str, Any]:
    """Frames and payload bytes per simulated second on the bus and the estimated CAN FD
    bus load (per simulated second: what the schedule loads a real bus with, also for
    a lock-step session that runs faster or slower than real time)."""
    elapsed = max(result.samples * result.period, 1e-9)
    tx = result.target_stats.get("frames", {}).get("tx", result.frames["command_received"])
    counts = {"sensor": result.frames["sensor_sent"], "command": int(tx)}
    frames = seconds = payload = 0.0
    for kind, n in counts.items():
        lengths = result.frame_lengths[kind]
        if lengths:
            frames += n
            seconds += n * float(np.mean([_fd_frame_seconds(x) for x in lengths]))
            payload += n * float(np.mean(lengths))
    return {
        "frames_per_s": round(frames / elapsed, 1),
        "payload_bytes_per_s": round(payload / elapsed, 1),
        "can_fd_load": round(seconds / elapsed, 4),
        "assumed_bit_rates": {"nominal": _NOMINAL_BPS, "data": _DATA_BPS},
    }


def sil_reference(system: System, duration: float, inputs=None, workdir=None) -> SimulationResult:
    """The SIL trace (generated controller C code in the MIL loop) of the same scenario."""
    from mbd.sil.runner import run_sil

    scenario = Scenario(duration=duration, stimuli=dict(inputs or {}))
    return run_sil(system, scenario, workdir=workdir).sil


def _truncate(r: SimulationResult, n: int) -> SimulationResult:
    return SimulationResult(r.model, r.t[:n], {k: v[:n] for k, v in r.signals.items()}, r.units)


def compare_with_sil(result: HilResult, sil: SimulationResult) -> dict[str, Any]:
    """Compare the commands, plant states and outputs of ``result`` with ``sil`` at every
    sample instant the session reached."""
    hil = result.trace
    # the SIL rows at the HIL rows' instants (an FMU plant records once per period)
    rows = np.round(hil.t / sil.meta["dt"]).astype(int)
    n = int(np.searchsorted(rows, len(sil.t)))
    sil = SimulationResult(
        sil.model, sil.t[rows[:n]], {k: v[rows[:n]] for k, v in sil.signals.items()}, sil.units
    )
    sub = max(1, round(result.period / hil.meta["dt"]))
    index = np.arange(0, n, sub)
    cont, disc = result.system.continuous, result.system.discrete
    signals = [(s.name, "output") for s in disc.outputs]
    signals += [(s.name, "state") for s in cont.states if s.name not in disc.output_names]
    signals += [
        (s.name, "output")
        for s in cont.outputs
        if s.name not in cont.state_names and s.name not in disc.output_names
    ]
    ref, got = _truncate(sil, n), _truncate(hil, n)
    scenario = Scenario(duration=result.config.duration, tolerance=LOCKSTEP_TOLERANCE)
    basis = "lock-step: 1e-9 absolute + 1e-9 relative"
    if not result.config.lockstep:
        p99 = result.e2e_latency.quantile_us(0.99)
        d99 = p99 * 1e-6 if p99 is not None else result.period
        delay = result.period + max(d99, 0.0)
        dt = hil.meta["dt"]  # the spacing of the compared rows
        for name, _ in signals:
            rate = float(np.max(np.abs(np.diff(ref[name]))) / dt) if n > 1 else 0.0
            scenario.signal_tolerances[name] = Tolerance(abs=rate * delay, rel=0.0)
        basis = (
            f"real time: max|ds/dt| * (Ts + p99 end-to-end latency) = max|ds/dt| * "
            f"{delay * 1e3:.3f} ms per signal"
        )
    verdicts: list[SignalVerdict] = compare_runs(ref, got, signals, scenario, index)
    return {
        "passed": all(v.passed for v in verdicts),
        "samples": int(index.size),
        "tolerance": basis,
        "max_abs_error": max((v.max_abs for v in verdicts), default=0.0),
        "signals": [v.to_dict() for v in verdicts],
    }


def _watchdog(result: HilResult) -> dict[str, Any]:
    """When the target drove its outputs safe (from its events and the commands seen)."""
    wd = result.target_stats.get("watchdog", {})
    trips = [
        e
        for e in result.events
        if e["source"] == "target" and e["text"].startswith("watchdog: no sensor")
    ]
    stop = next((e for e in result.events if "plant stopped" in e["text"]), None)
    out: dict[str, Any] = {
        "trips": wd.get("trips", 0),
        "tripped_at_exit": wd.get("tripped_at_exit"),
        "trip_events": [{"target_t": e["target_t"], "cycle": e["cycle"]} for e in trips],
    }
    if stop is not None:
        from mbd.hil.session import _safe_values

        safe = _safe_values(result.system)
        after = [t for t, y in result.command_log if t >= stop["t"] and np.array_equal(y, safe)]
        out["plant_stopped_at"] = stop["t"]
        out["safe_commands_seen_at"] = after[0] if after else None
        out["safe_after_stop_s"] = round(after[0] - stop["t"], 6) if after else None
    return out


def session_end(result: HilResult) -> dict[str, Any]:
    """How the session ended: ``how`` (completed, plant stopped, target lost, bus off,
    wall-clock cap, error, interrupted, parent exited), the signal that stopped it, the
    event that says why, and whether that is the end the injected faults asked for."""
    reason = result.exit_reason
    how = {"duration": "completed", "duration (plant stopped)": "completed"}.get(reason, reason)
    if reason == "interrupted" and result.parent_exited:
        how = "parent exited"
    asked = {end for f in result.config.faults for end in _FAULT_ENDS.get(f.kind, ())}
    plant_events = [e["text"] for e in result.events if e["source"] == "plant"]
    return {
        "how": how,
        "exit_reason": reason,
        "signal": result.stop_signal,
        "detail": result.error or (plant_events[-1] if plant_events else None),
        "as_asked": reason == "duration" or reason in asked,
    }


def exit_status(end: dict[str, Any], sil: dict[str, Any] | None, parameters_passed: bool) -> int:
    """The exit status (:data:`EXIT_CODES`) of a session that ended as ``end`` says
    (:func:`session_end`), with its SIL comparison ``sil`` (None: not compared) and the
    check of the target's parameter defaults."""
    if end["signal"]:
        return 128 + int(signal.Signals[end["signal"]])
    passed = (sil is None or sil["passed"]) and parameters_passed
    return 0 if end["as_asked"] and passed else 3


def summarize(result: HilResult, sil: SimulationResult | None = None) -> dict[str, Any]:
    """The session summary as plain data (see the module docstring)."""
    st = result.target_stats
    frames = st.get("frames", {})
    good = (
        frames.get("rx", 0)
        - frames.get("own_id", 0)
        - frames.get("unknown_id", 0)
        - frames.get("bad_frame", 0)
        - frames.get("calibration", 0)
        # XCP commands the target received (a master's, not the plant's sensor frames)
        - st.get("xcp", {}).get("commands", 0)
        - st.get("xcp", {}).get("ignored", 0)
    )
    target_tx = frames.get("tx")
    out: dict[str, Any] = {
        "model": result.system.name,
        "model_hash": result.system.hash,
        "mode": "lockstep" if result.config.lockstep else "realtime",
        "bus": str(result.config.bus),
        "period_s": result.period,
        "duration_s": result.config.duration,
        "samples": result.samples,
        "simulated_s": round(result.samples * result.period, 9),
        "wall_s": round(result.wall_seconds, 3),
        "wall_cap_s": result.wall_cap,
        "exit_reason": result.exit_reason,
        "completed": result.completed,
        "target_returncode": result.target_returncode,
        "tracking": _tracking(result),
        "timing": {
            "plant": {
                "wake_latency_us": result.plant_wake.summary_us(),
                "exec_time_us": result.plant_exec.summary_us(),
                "deadline_misses": result.plant_misses,
                "skipped": result.plant_skipped,
                "policy": result.config.pacing,
                "scheduling": result.plant_scheduling,
            },
            "target": {
                k: {q: st[k].get(q) for q in ("count", "p50", "p99", "max", "mean")}
                for k in ("wake_latency_us", "exec_time_us")
                if k in st
            }
            | {
                "overruns": st.get("overruns"),
                "skipped_cycles": st.get("skipped_cycles"),
                "sched_fifo": st.get("realtime", {}).get("sched_fifo"),
            },
        },
        "frames": {
            "plant": result.frames,
            "target": frames,
            "sensor_frames_lost": (
                result.frames["sensor_sent"] - good - frames.get("bad_frame", 0) if frames else None
            ),
            "command_frames_lost": (
                target_tx
                - result.frames["command_received"]
                - result.frames["calibration_status_received"]
                - result.frames.get("xcp_received", 0)
                if target_tx is not None
                else None
            ),
            "injected": result.fault_counts,
            "end_to_end_latency_us": result.e2e_latency.summary_us(),
            "bus": bus_load(result),
        },
        "watchdog": _watchdog(result),
        "actuator_saturations": result.actuator_saturations,
        "tuning": result.tuning,
        **({"measured": result.measured} if result.measured else {}),
        **({"measurement": _measurement(result)} if result.measured else {}),
        "parameters": {
            "passed": all(p.passed for p in result.parameters),
            "checked": len(result.parameters),
            "checks": [p.to_dict() for p in result.parameters],
        },
        "events": result.events,
        "record_dir": str(result.record_dir),
    }
    if result.system.continuous is not None and result.system.continuous.has_events:
        log = result.trace.events
        kinds = sorted({e.kind for e in log})
        out["plant_events"] = {
            "count": len(log),
            "by_kind": {k: sum(e.kind == k for e in log) for k in kinds},
            "first": [e.line() for e in log[:LISTED_PLANT_EVENTS]],
        }
    if sil is not None:
        out["sil"] = compare_with_sil(result, sil)
    out["ended"] = session_end(result)
    code = exit_status(out["ended"], out.get("sil"), out["parameters"]["passed"])
    out["exit_code"] = {"value": code, "meaning": EXIT_CODES[code]}
    return out


def _measurement(result: HilResult) -> dict[str, dict[str, int | None]]:
    """Per XCP event: the DAQ samples measured, those the target took, and the lost (None:
    unknown, the target wrote no statistics)."""
    out = {}
    for event, got in result.measured.items():
        lost = result.measured_lost.get(event)
        sampled = None if lost is None else got + lost
        out[event] = {"measured": got, "sampled": sampled, "lost": lost}
    return out


def _plots(result: HilResult, sil: SimulationResult | None, directory: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = result.trace
    names = [s.name for s in result.system.discrete.outputs[:2]]
    names += [m for _, m in tracking_pairs(result.system)[:2]]
    fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 1.8 * len(names) + 1))
    n = len(tr.t)
    for ax, name in zip(np.atleast_1d(axes), names):
        if sil is not None:
            ax.plot(sil.t[:n], sil[name][:n], lw=2.2, color="#999", label="SIL")
        ax.plot(tr.t, tr[name], lw=1.0, color="#c0392b", label="HIL")
        ax.set_ylabel(name, fontsize=8)
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[0].legend(loc="best", fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle(
        f"{result.system.name}: HIL ({'lock-step' if result.config.lockstep else 'real time'})"
    )
    fig.tight_layout()
    paths = [directory / "signals.png"]
    fig.savefig(paths[0], dpi=100)
    plt.close(fig)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    target = result.target_stats.get("wake_latency_us", {}).get("histogram") or []
    panels = [
        ("plant wake latency", result.plant_wake.nonzero()),
        ("end-to-end latency", result.e2e_latency.nonzero()),
        ("target wake latency", [(b, b + 1, c) for b, c in target]),  # 1 us bins
    ]
    for ax, (title, bins) in zip(axes, panels):
        if bins:
            lo, hi, c = np.array(bins, dtype=float).T
            ax.bar(lo, c, width=hi - lo, align="edge", color="#2c3e50")
            ax.set_yscale("log")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("µs")
    fig.tight_layout()
    paths.append(directory / "timing.png")
    fig.savefig(paths[1], dpi=100)
    plt.close(fig)
    return paths


def write_report(
    result: HilResult, directory: str | Path, sil: SimulationResult | None = None, *, plots=True
) -> dict[str, Any]:
    """Write ``summary.json`` (and ``signals.png``, ``timing.png``) into ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    summary = summarize(result, sil)
    if plots:
        summary["plots"] = [str(p) for p in _plots(result, sil, directory)]
    (directory / "summary.json").write_text(json.dumps(summary, indent=1, default=float) + "\n")
    return summary
