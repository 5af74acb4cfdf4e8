"""HIL benchmarks: plant simulator cost per step, end-to-end frame latency over
udp_multicast, the share of 1 kHz cycles that meet their deadline with the target under
SCHED_FIFO, and (``--soak S``) a long real-time session's frame loss, memory and recording.

    .venv/bin/python bench/bench_hil.py               # about a minute
    .venv/bin/python bench/bench_hil.py --plant       # the plant at 1 and 10 kHz (2-3 min)
    .venv/bin/python bench/bench_hil.py --soak 1800   # the 30-minute soak (not in CI)
    tools/vcan-vm/run --rw out -- .venv/bin/python bench/bench_hil.py --latency socketcan:vcan0

Runs itself inside a private network namespace (loopback multicast only).  Baselines are
measured in the same run: the plant period against the Python engine's and MIL's own loop
step (`simulate`), the session's latency against a python-can udp_multicast echo round trip.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "hil"))

from hil_support import servo_loop  # noqa: E402

from mbd.hil.bus import (  # noqa: E402
    NETNS_ENV,
    BusSpec,
    in_private_netns,
    netns_command,
    open_bus,
    parse_bus,
)
from mbd.hil.faults import parse_fault  # noqa: E402
from mbd.hil.plant import PlantSimulator  # noqa: E402
from mbd.hil.report import summarize  # noqa: E402
from mbd.hil.scheduling import PLANT_PRIORITY_REALTIME  # noqa: E402
from mbd.hil.session import HilConfig, run_session  # noqa: E402
from mbd.simulation import simulate  # noqa: E402

WORK = Path(os.environ.get("MBD_HIL_BENCH_WORK", ROOT / "out" / "bench_hil"))
UDP = parse_bus("udp_multicast")


def _commands(system, seconds: float, period: float) -> np.ndarray:
    """The controller's commands of a MIL run of ``seconds`` (on the compiled engine,
    bit-equal to the Python loop), held per ``period`` of the plant: one row per period."""
    from mbd.codegen import simulate_compiled

    mil = simulate_compiled(system, seconds)
    steps = int(round(seconds / period))
    k = np.minimum(np.floor(np.arange(steps) * period / mil.meta["dt"] + 1e-9), len(mil.t) - 1)
    return np.array([mil[n][k.astype(int)] for n in system.discrete.output_names]).T


def plant_cost(system, steps: int, rate: float | None = None) -> dict:
    """Cost of one plant period at ``rate`` Hz (default: the controller's, one plant step
    per period), the commands replayed from MIL so that only the plant is timed: the
    real-time period (``run_period``: one C call on the compiled engine) and the lock-step
    one (``measure``, ``actuate``, ``advance``), on the compiled engine and in Python, each
    at its best (of ten passes compiled, whose passes are short enough for a loaded
    machine's time slices, of three in Python), in us; beside them one step of MIL's
    Python loop."""
    period = 1.0 / rate if rate else system.discrete.Ts
    commands = _commands(system, steps * period, period)
    cost: dict[str, float] = {}
    for engine in ("python", "compiled"):
        for order in ("real-time", "lock-step"):
            best = float("inf")
            for _ in range(10 if engine == "compiled" else 3):
                plant = PlantSimulator(system, engine=engine, period=period, dt=period)
                plant.measure()
                t0 = time.perf_counter()
                if order == "real-time":
                    for k in range(steps):
                        plant.run_period(commands[k])
                        plant.forget_rows()
                else:
                    for k in range(steps):
                        plant.measure()
                        plant.actuate(commands[k])
                        plant.advance()
                        plant.forget_rows()
                best = min(best, (time.perf_counter() - t0) / steps)
            cost[f"{engine} {order}"] = best * 1e6
    t0 = time.perf_counter()
    simulate(system, steps * period, dt=period)
    cost["mil python"] = (time.perf_counter() - t0) / steps * 1e6
    c, py = cost["compiled real-time"], cost["python real-time"]
    print(
        f"plant period {system.name} at {1 / period:g} Hz (one step of {period * 1e6:g} us): "
        f"compiled {c:6.1f} us real-time, {cost['compiled lock-step']:6.1f} us lock-step; "
        f"Python {py:6.1f} us, {cost['python lock-step']:6.1f} us (ratio real-time "
        f"{py / c:.1f}); MIL Python loop step {cost['mil python']:6.1f} us "
        f"(load average {os.getloadavg()[0]:.1f})"
    )
    return {"rate_hz": 1 / period, "us": cost}


def plant_deadlines(
    system, seconds: float, rate: float, engine: str = "compiled", priority: int = 0
) -> dict:
    """The plant alone paced at ``rate`` Hz (catch-up pacing) for ``seconds``, commands
    replayed from MIL, as the session's real-time loop runs it: at normal scheduling
    (``priority`` 0) or under the session's SCHED_FIFO setup
    (:class:`~mbd.hil.scheduling.PlantScheduling`, with its keep-up guard).  The share of
    periods whose work ended before their deadline, and the wake latency."""
    from mbd.hil.plant import Pacer
    from mbd.hil.scheduling import PlantScheduling

    period = 1.0 / rate
    steps = int(seconds * rate)
    commands = _commands(system, seconds, period)
    plant = PlantSimulator(system, engine=engine, period=period, dt=period)
    plant.measure()
    with PlantScheduling(priority, period=period) as rt:
        pacer = Pacer(period)
        for k in range(steps):
            pacer.wait()
            plant.run_period(commands[k])
            plant.forget_rows()
            pacer.done()
            rt.guard(pacer.last_sleep_ns)
    got = rt.report()
    met = 1.0 - pacer.misses / steps
    w, e = pacer.wake_latency.summary_us(), pacer.exec_time.summary_us()
    how = f"SCHED_FIFO {got['priority']}" if got["sched_fifo"] else "normal scheduling"
    why = got["refused"] or got["demoted"]
    print(
        f"plant {system.name} at {rate:g} Hz for {seconds:g} s, {engine:>8}, {how:>17}: "
        f"{met * 100:6.2f} % of deadlines met ({pacer.misses} missed of {steps}); wake "
        f"p50/p99/max {w['p50']:.0f}/{w['p99']:.0f}/{w['max']:.0f} us; exec p50/p99/max "
        f"{e['p50']:.0f}/{e['p99']:.0f}/{e['max']:.0f} us" + (f" [{why}]" if why else "")
    )
    return {
        "rate_hz": rate,
        "engine": engine,
        "scheduling": got,
        "met": met,
        "misses": pacer.misses,
        "periods": steps,
        "wake_latency_us": w,
        "exec_time_us": e,
    }


def plant_deadline_table(system, seconds: float) -> None:
    """The figures of issue 17 for the HIL plant, all in this run: the period's cost
    (:func:`plant_cost`) and :func:`plant_deadlines` at 1 kHz (the controllers' rate) and
    10 kHz (the cascade's current loop), the compiled plant at normal scheduling and under
    SCHED_FIFO, the Python plant at normal scheduling as the reference (at 10 kHz for at
    most 1 s: it cannot keep up, and catch-up pacing runs its late periods back to back);
    figures into ``out/bench_hil/plant_deadlines.json``.  On a shared machine the deadline
    shares depend on the others' load; the execution time per period is the robust figure."""
    from mbd.hil.scheduling import PLANT_PRIORITY_REALTIME

    costs, rows = [], []
    for rate in (1000.0, 10000.0):
        costs.append(plant_cost(system, 1000, rate))
    for rate in (1000.0, 10000.0):
        normal = plant_deadlines(system, seconds, rate)
        fifo = plant_deadlines(system, seconds, rate, priority=PLANT_PRIORITY_REALTIME)
        python_s = seconds if rate <= 1000.0 else min(seconds, 1.0)
        rows += [normal, fifo, plant_deadlines(system, python_s, rate, engine="python")]
        e = fifo["exec_time_us"]
        print(
            f"  {rate:g} Hz: missed deadlines SCHED_FIFO / normal scheduling "
            f"{fifo['misses']}/{normal['misses']}; compiled under SCHED_FIFO: "
            f"{fifo['met'] * 100:.2f} % met, exec p50/p99 {e['p50']:.0f}/{e['p99']:.0f} us of "
            f"a {1e6 / rate:g} us period (load average {os.getloadavg()[0]:.1f})"
        )
    WORK.mkdir(parents=True, exist_ok=True)
    out = {"model": system.name, "seconds": seconds, "load_average": os.getloadavg()}
    out |= {"period_cost": costs, "runs": rows}
    (WORK / "plant_deadlines.json").write_text(json.dumps(out, indent=1) + "\n")


_ECHO = """
import sys
from mbd.hil.bus import open_bus, parse_bus
import can
b = open_bus(parse_bus(sys.argv[1]))
while (m := b.recv(5)) is not None:
    if m.arbitration_id == 0x100:
        b.send(can.Message(arbitration_id=0x200, data=m.data, is_fd=True, is_extended_id=False))
b.shutdown()
"""


def echo_baseline(n: int, bus: BusSpec) -> np.ndarray:
    """Round trips of one CAN FD frame to a python-can echo process on ``bus``, in us."""
    import can

    echo = subprocess.Popen([sys.executable, "-c", _ECHO, str(bus)])
    peer = open_bus(bus)
    time.sleep(1.0)
    out = []
    msg = can.Message(arbitration_id=0x100, data=bytes(24), is_fd=True, is_extended_id=False)
    for _ in range(n):
        t = time.time()
        peer.send(msg)
        while (m := peer.recv(1.0)) is not None and m.arbitration_id != 0x200:
            pass
        if m is not None:
            out.append(m.timestamp - t)
    peer.shutdown()
    echo.wait(10)
    return np.array(out) * 1e6


def latency(duration: float, bus: BusSpec = UDP) -> None:
    """A lock-step session's end-to-end latency on ``bus`` beside the echo round trip."""
    system = servo_loop()
    cfg = HilConfig(bus=bus, duration=duration, workdir=WORK / "servo", record_dir=WORK / "lat")
    r = run_session(system, cfg)
    s = summarize(r)["frames"]["end_to_end_latency_us"]
    base = echo_baseline(1000, bus)
    p50, p99 = np.percentile(base, [50, 99])
    print(
        f"end-to-end latency, lock-step over {bus} (sensor set -> command): p50 "
        f"{s['p50']} us, p99 {s['p99']} us ({s['count']} frames); python-can echo round "
        f"trip p50 {p50:.1f} us, p99 {p99:.1f} us; ratio p50 {s['p50'] / p50:.2f}"
    )


def _rss_kb(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def _fds(pid: int) -> int | None:
    try:
        return len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return None


def _children() -> list[int]:
    pids = []
    for task in Path(f"/proc/{os.getpid()}/task").iterdir():
        with open(task / "children") as f:
            pids += [int(p) for p in f.read().split()]
    return pids


def realtime(
    duration: float,
    faults: list[str],
    label: str,
    every: float = 1.0,
    pacing: str = "catch-up",
    plant_priority: int = PLANT_PRIORITY_REALTIME,
) -> dict:
    """One real-time session of the servo loop at 1 kHz, the plant loop under SCHED_FIFO
    (``plant_priority``, 0: normal scheduling); RSS and open file descriptors of the
    plant (this process) and the target, and the load average, sampled every ``every``
    seconds."""
    system = servo_loop()
    cfg = HilConfig(
        bus=UDP,
        duration=duration,
        lockstep=False,
        workdir=WORK / "servo",
        record_dir=WORK / f"rt_{label}",
        faults=[parse_fault(f) for f in faults],
        priority=80,
        plant_priority=plant_priority,
        pacing=pacing,
        keep_trace=label != "soak",
    )
    samples: list[dict] = []
    done = threading.Event()

    def sample() -> None:
        t0 = time.monotonic()
        while not done.wait(every):
            kids = _children()
            row = {"t": round(time.monotonic() - t0, 1), "plant_rss_kb": _rss_kb(os.getpid())}
            row["plant_fds"] = _fds(os.getpid())
            row["target_rss_kb"] = _rss_kb(kids[0]) if kids else None
            row["target_fds"] = _fds(kids[0]) if kids else None
            row["load_average"] = round(os.getloadavg()[0], 2)
            samples.append(row)

    watcher = threading.Thread(target=sample, daemon=True)
    watcher.start()
    result = run_session(system, cfg)
    done.set()
    s = summarize(result)
    st = result.target_stats
    cycles = st["cycles"] + st["skipped_cycles"]
    met = 1.0 - (st["overruns"] + st["skipped_cycles"]) / max(cycles, 1)
    plant_met = 1.0 - result.plant_misses / max(len(result.plant_exec), 1)
    t, p = s["timing"]["target"], s["timing"]["plant"]
    sched = p["scheduling"]
    how = f"SCHED_FIFO {sched['priority']}" if sched["sched_fifo"] else "normal scheduling"
    why = sched["refused"] or sched["demoted"]
    print(
        f"real time 1 kHz, {duration:g} s ({label}): target SCHED_FIFO "
        f"{st['realtime']['sched_fifo']}, cycles meeting the 1 ms deadline {met * 100:.2f} % "
        f"(wake latency p50/p99/max {t['wake_latency_us']['p50']}/"
        f"{t['wake_latency_us']['p99']}/{t['wake_latency_us']['max']} us); plant ({how}"
        + (f": {why}" if why else "")
        + f") {plant_met * 100:.2f} % (wake p50/p99/max {p['wake_latency_us']['p50']}/"
        f"{p['wake_latency_us']['p99']}/{p['wake_latency_us']['max']} us)"
    )
    return {"summary": s, "samples": samples, "result": result}


def _trend(samples: list[dict], key: str) -> dict | None:
    """First and last tenth's mean of a sampled quantity, and its least-squares slope per
    hour over the second half (after start-up), so that "flat" has a number."""
    v = [(r["t"], r[key]) for r in samples if r.get(key) is not None]
    if len(v) < 20:
        return None
    t, y = (np.array(a, dtype=float) for a in zip(*v))
    k, half = len(y) // 10, len(y) // 2
    slope = float(np.polyfit(t[half:], y[half:], 1)[0]) * 3600.0
    return {
        "first": round(float(np.mean(y[:k])), 1),
        "last": round(float(np.mean(y[-k:])), 1),
        "min": float(y.min()),
        "max": float(y.max()),
        "slope_per_hour": round(slope, 1),
    }


def soak(duration: float) -> None:
    """The long real-time session: frame loss beyond the injected drops, deadline misses,
    RSS and file descriptors of both sides every 10 s, the recording's completeness."""
    import can

    # skip, not catch-up: on a shared machine a plant that fell behind would run its
    # missed periods back to back and end far beyond the wall-clock duration
    out = realtime(duration, ["drop:0.001"], "soak", every=10.0, pacing="skip")
    s, samples, result = out["summary"], out["samples"], out["result"]
    f, st = s["frames"], result.target_stats
    meta = json.loads((result.record_dir / "session.json").read_text())
    frames = sum(1 for _ in can.ASCReader(str(result.record_dir / "frames.asc")))
    with (result.record_dir / "signals.csv").open() as csv:
        rows = sum(1 for _ in csv) - 1
    figures = {
        "duration_s": duration,
        "exit_reason": result.exit_reason,
        "wall_s": s["wall_s"],
        "injected_drops": f["injected"]["drop"],
        "sensor_frames_lost_beyond_injected": f["sensor_frames_lost"],
        "command_frames_lost": f["command_frames_lost"],
        "target_overruns": st["overruns"],
        "target_skipped_cycles": st["skipped_cycles"],
        "target_cycles": st["cycles"],
        "target_wake_latency_us": s["timing"]["target"]["wake_latency_us"],
        "plant_deadline_misses": result.plant_misses,
        "plant_skipped_periods": result.plant_skipped,
        "pacing": "skip",
        "load_average_at_end": os.getloadavg(),
        "plant_periods": len(result.plant_exec),
        "plant_wake_latency_us": s["timing"]["plant"]["wake_latency_us"],
        "plant_exec_time_us": s["timing"]["plant"]["exec_time_us"],
        "plant_scheduling": s["timing"]["plant"]["scheduling"],
        "target_realtime": st.get("realtime"),
        "watchdog": s["watchdog"],
        "end_to_end_latency_us": f["end_to_end_latency_us"],
        "recording": {
            "complete": meta["complete"],
            "frames": [frames, meta["frames"]],
            "rows": [rows, meta["rows"]],
        },
        "trend": {k: _trend(samples, k) for k in samples[0]} if samples else {},
        "samples": samples,
    }
    figures["trend"].pop("t", None)
    path = WORK / "soak.json"
    path.write_text(json.dumps(figures, indent=1) + "\n")
    print(json.dumps({k: v for k, v in figures.items() if k != "samples"}, indent=1))
    print(f"soak figures and every 10 s sample: {path}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--soak", type=float, metavar="S", help="run a real-time soak of S seconds")
    ap.add_argument("--duration", type=float, default=10.0, help="real-time run length [s]")
    ap.add_argument(
        "--latency",
        metavar="BUS",
        help="only the end-to-end latency on BUS (udp_multicast or socketcan:vcan0; in the "
        "VM of tools/vcan-vm both run under the same emulation)",
    )
    ap.add_argument(
        "--plant",
        action="store_true",
        help="only the plant simulator: period cost and deadline share at 1 kHz and 10 kHz, "
        "compiled against Python (SCARA cell; no network namespace needed)",
    )
    args = ap.parse_args()
    if args.plant:
        from mbd.catalog import load

        scara = load("scara_pick_place")
        plant_deadline_table(scara, args.duration)
        return 0
    bus = parse_bus(args.latency) if args.latency else UDP
    if bus.kind == "udp_multicast" and not in_private_netns():
        prefix = netns_command()
        if prefix is None:
            print("bench_hil: unshare -n is not permitted here; nothing measured")
            return 1
        cmd = [*prefix, sys.executable, __file__, *sys.argv[1:]]
        return subprocess.run(cmd, env={**os.environ, NETNS_ENV: "1"}).returncode
    if args.soak:
        soak(args.soak)
        return 0
    if args.latency:
        latency(2.0, bus)
        return 0
    from mbd.catalog import load

    plant_cost(servo_loop(), 2000)
    plant_cost(load("scara_pick_place"), 1000)
    latency(2.0)
    realtime(args.duration, [], "nominal")
    return 0


if __name__ == "__main__":
    sys.exit(main())
