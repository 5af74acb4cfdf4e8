"""``mbd hil MODEL``: a HIL session of a closed-loop model over a CAN bus.

The controller runs as its POSIX target executable, the plant as the Python simulator;
``--bus`` picks python-can's interface (default: SocketCAN vcan0 when it exists, else
udp_multicast).  On udp_multicast outside a private network namespace the command
re-executes itself inside a new one (``unshare``, loopback multicast only), so nothing is
ever sent on the host's network; the session dies with the command
(:mod:`mbd.hil.lifecycle`).  Exit status (the same in both modes, also in
``summary.json``): :data:`mbd.hil.report.EXIT_CODES`.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
from pathlib import Path

from mbd.system import ModelError

__all__ = ["PERIOD_MAX", "PERIOD_MIN", "parse_period", "register"]

_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}


#: The periods the generated real-time runtime accepts (``rt_runtime.c``): no cycle (wake,
#: receive, step, send) is shorter than 1 us, no control loop samples slower than hourly.
PERIOD_MIN = 1e-6
PERIOD_MAX = 3600.0


def parse_period(text: str) -> float:
    """``1ms``, ``500us``, ``0.002`` or ``0.002s`` in seconds, within
    [:data:`PERIOD_MIN`, :data:`PERIOD_MAX`]."""
    for unit in ("ms", "us", "s"):
        if text.endswith(unit):
            number, scale = text[: -len(unit)], _UNITS[unit]
            break
    else:
        number, scale = text, 1.0
    try:
        value = float(number) * scale
    except ValueError:
        raise ModelError(f"--period {text!r}: expected e.g. 1ms, 500us or 0.001") from None
    if not PERIOD_MIN <= value <= PERIOD_MAX:  # also refuses nan and inf
        raise ModelError(
            f"--period {text!r}: must be between {PERIOD_MIN:g} s and {PERIOD_MAX:g} s, the "
            "periods the real-time target accepts"
        )
    return value


def _pairs(items: list[str] | None, what: str) -> dict[str, str]:
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ModelError(f"{what} {item!r}: expected NAME=VALUE")
        out[name.strip()] = value.strip()
    return out


def _float(text: str, what: str, *, minimum: float | None = None) -> float:
    """A finite number (``nan`` and ``inf`` refused), at least ``minimum`` if given."""
    try:
        value = float(text)
    except ValueError:
        raise ModelError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ModelError(f"{what}: {text!r} is not a finite number")
    if minimum is not None and value < minimum:
        raise ModelError(f"{what}: {text!r} must be >= {minimum:g}")
    return value


def _limits(items: list[str] | None) -> dict[str, tuple[float, float]]:
    out = {}
    for name, value in _pairs(items, "--actuator-limit").items():
        lo, sep, hi = value.partition(":")
        if not sep:
            raise ModelError(f"--actuator-limit {name}={value}: expected NAME=LO:HI")
        what = f"--actuator-limit {name}"
        out[name] = (_float(lo, what), _float(hi, what))
        if not out[name][0] < out[name][1]:
            raise ModelError(f"{what}={value}: needs LO < HI")
    return out


def _priority(text: str) -> int:
    """argparse type: a SCHED_FIFO priority, 0 (normal scheduling) to 99 (Linux's range)."""
    from mbd.arguments import non_negative_int

    value = non_negative_int(text)
    if value > 99:
        raise argparse.ArgumentTypeError(f"{text!r} is above 99, the highest SCHED_FIFO priority")
    return value


def _check_tuning(system, args: argparse.Namespace, tuning) -> None:
    """Each ``--tune`` in time order, with the changes before it, meets the checks of
    ``--set``: a step that raises ``pi_u_max`` first lets a later one raise ``pi_u_min``.
    A change after the end of the session would never be made: refused."""
    from mbd.arguments import parameter_overrides

    current = system  # the parameters as the session has them at each change
    for tune in sorted(tuning, key=lambda t: t.at):
        if tune.at > args.duration:
            raise ModelError(
                f"--tune {tune.name}={tune.value:g}@{tune.at:g}: at {tune.at:g} s, after the "
                f"session ends (--duration {args.duration:g}); give T <= the duration"
            )
        if tune.name not in system.parameter_names:
            continue  # the tuner names unknown and non-tunable parameters
        change = {tune.name: tune.value}
        parameter_overrides(current, args, change, source=f"--tune {tune.name}")
        current = current.with_parameters(**change)


def _check_size(system, args: argparse.Namespace, period: float | None, compare: bool) -> None:
    """Refuse a session whose trace (and SIL reference) would not fit in memory, before
    anything is built; the plant records like a simulation at its integration step."""
    from mbd.budget import check_memory
    from mbd.simulation import result_size, step_size

    if period is not None and args.duration / period >= 2.0**53:
        raise ModelError(
            f"--duration {args.duration:g} at --period {period:g} s is more frames than any "
            "session can count; give a shorter --duration"
        )
    dt, _ = step_size(system)
    size = result_size(system, args.duration, dt)
    copies = 1 + (2 if compare else 0)  # the HIL trace; MIL and SIL for the comparison
    check_memory(
        copies * size.memory_bytes,
        f"HIL of '{system.name}' over {args.duration:g} s ({size.describe()} kept in memory"
        + (", and the SIL run it is compared with)" if compare else ")"),
        "give a shorter --duration; a long run is better checked as several sessions",
    )


def _argv(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[str]:
    """The command line that gives ``args`` again (for the re-execution)."""
    out = ["hil", args.model]
    for a in parser._actions:
        if not a.option_strings or a.dest == "help":
            continue
        v = getattr(args, a.dest, None)
        if isinstance(a, argparse._StoreConstAction):
            if v is not None and v == a.const and v != a.default:
                out.append(a.option_strings[-1])
        elif isinstance(a, argparse._AppendAction):
            for x in v or []:
                out += [a.option_strings[-1], str(x)]
        elif v is not None and v != a.default:
            out += [a.option_strings[-1], str(v)]
    return out


def _in_netns(args: argparse.Namespace) -> int:
    from mbd.hil.bus import NETNS_ENV, BusError, netns_command

    prefix = netns_command()
    if prefix is None:
        raise BusError(
            "udp_multicast sessions need a private network namespace, and unshare -n / -rn is "
            "not permitted here; run as root, allow unprivileged user namespaces, or use "
            "--bus socketcan:CHANNEL"
        )
    import os

    from mbd.hil.lifecycle import run_session_process

    env = {**os.environ, NETNS_ENV: "1"}
    cmd = [*prefix, sys.executable, "-m", "mbd.cli", *_argv(args.parser, args)]
    return run_session_process(cmd, env)  # unshare and sh exec: the child is the session


def _print_text(summary: dict) -> None:
    t, f = summary["timing"], summary["frames"]
    print(
        f"{summary['model']}: {summary['mode']} HIL on {summary['bus']}, "
        f"{summary['samples']} samples of {summary['period_s'] * 1e3:g} ms "
        f"({summary['simulated_s']:g} s simulated, {summary['wall_s']:g} s wall of at most "
        f"{summary['wall_cap_s']:g} s): "
        f"{summary['exit_reason']}"
    )
    sched = t["plant"].get("scheduling") or {}
    if sched.get("requested_priority"):
        got = f"SCHED_FIFO {sched['priority']}" if sched["sched_fifo"] else "normal scheduling"
        why = sched["refused"] or sched["demoted"]
        print(f"  plant loop: {got}" + (f" ({why})" if why else ""))
    for side in ("plant", "target"):
        w = t[side].get("wake_latency_us") or {}
        if w.get("count"):
            print(
                f"  {side} wake latency p50/p99/max {w['p50']}/{w['p99']}/{w['max']} us"
                + (
                    f", deadline misses {t[side]['deadline_misses']}"
                    if side == "plant"
                    else f", overruns {t[side]['overruns']}"
                )
            )
    e = f["end_to_end_latency_us"]
    if e["count"]:
        print(f"  end-to-end latency p50/p99/max {e['p50']}/{e['p99']}/{e['max']} us")
    print(
        f"  frames: {f['plant']['sensor_sent']} sensor sent, {f['plant']['command_received']} "
        f"commands received; lost sensor {f['sensor_frames_lost']}, command "
        f"{f['command_frames_lost']}; bus load {f['bus']['can_fd_load'] * 100:.1f} % (est.)"
    )
    for name, tr in summary["tracking"].items():
        print(f"  tracking {name}: max {tr['max_abs']:.3e}, rms {tr['rms']:.3e}")
    wd = summary["watchdog"]
    if wd.get("plant_stopped_at") is not None:
        print(
            f"  plant stopped at {wd['plant_stopped_at']:.3f} s; target outputs safe "
            f"{wd['safe_after_stop_s']} s later (watchdog trips {wd['trips']})"
        )
    for ev in summary["events"]:
        if ev["source"] == "plant" and any(w in ev["text"] for w in ("fault", "lost", "cap")):
            print(f"  event t={ev['t']} s: {ev['text']}")
    plant_events = summary.get("plant_events")
    if plant_events is not None:
        kinds = ", ".join(f"{k} {n}" for k, n in plant_events["by_kind"].items())
        print(f"  plant events: {plant_events['count']}" + (f" ({kinds})" if kinds else ""))
    for tu in summary["tuning"]:
        print(f"  tuning: {tu}")
    for event, m in summary.get("measurement", {}).items():
        of = (
            f"{m['measured']} DAQ samples (losses unknown: the target wrote no statistics)"
            if m["lost"] is None
            else f"{m['measured']} of {m['sampled']} DAQ samples ({m['lost'] or 'none'} lost)"
        )
        print(f"  measured over XCP: {of} on event {event} (xcp_{event}.csv, mf4)")
    prm = summary["parameters"]
    bad = [c for c in prm["checks"] if not c["passed"]]
    print(
        f"  parameters: {'FAIL' if bad else 'PASS'}, {prm['checked'] - len(bad)}/"
        f"{prm['checked']} target defaults equal the model's"
    )
    for c in bad:
        print(f"  FAIL {c['message']}")
    if "sil" in summary:
        s = summary["sil"]
        print(
            f"  vs SIL: {'PASS' if s['passed'] else 'FAIL'} over {s['samples']} samples, max abs "
            f"error {s['max_abs_error']:.3e} ({s['tolerance']})"
        )
    end, code = summary["ended"], summary["exit_code"]
    print(f"  ended: {end['how']}" + (f" ({end['detail']})" if end["detail"] else ""))
    print(f"  exit status {code['value']}: {code['meaning']}")
    print(f"  recording: {summary['record_dir']}")


def _check_paths(args: argparse.Namespace) -> None:
    """The session's directories and the plant FMU, before any work (and any namespace)."""
    from mbd.user_paths import input_file, output_dir

    if args.workdir:
        output_dir(args.workdir, "--workdir")
    if args.record:
        output_dir(args.record, "--record")
    if args.fmu:
        input_file(args.fmu, "--fmu")


def _cmd_hil(args: argparse.Namespace) -> int:
    from mbd.catalog import load_command_model
    from mbd.errors import from_option
    from mbd.hil.bus import in_private_netns, parse_bus
    from mbd.hil.faults import parse_fault
    from mbd.hil.lifecycle import watch_parent
    from mbd.hil.plant import Sensors
    from mbd.hil.recording_formats import parse_formats
    from mbd.hil.report import sil_reference, write_report
    from mbd.hil.session import HilConfig, run_session
    from mbd.hil.tuning import parse_tune
    from mbd.hil.xcp_measure import parse_measure
    from mbd.user_paths import output_dir

    # Ctrl-C (SIGINT) stops the session, even when a shell started us with SIGINT ignored
    # (a background job); the re-executed session inherits that disposition too
    signal.signal(signal.SIGINT, signal.default_int_handler)
    with from_option("--bus"):
        bus = parse_bus(args.bus)
    with from_option("--fault"):
        faults = [parse_fault(f) for f in args.fault or []]
    with from_option("--tune"):
        tuning = [parse_tune(t) for t in args.tune or []]
    with from_option("--format"):
        formats = parse_formats(args.format)
    with from_option("--measure"):
        measure = [parse_measure(m) for m in args.measure or []]
    if measure and "mf4" not in formats:
        formats = parse_formats(",".join((*formats, "mf4")))  # the DAQ's channels go there
    _check_paths(args)
    if bus.kind == "udp_multicast" and not in_private_netns():
        return _in_netns(args)
    watch_parent()  # a re-executed session dies with the command that started it
    system, params = load_command_model(args)  # a Modelica class: before flattening
    system = system.with_parameters(**params)
    _check_tuning(system, args, tuning)
    sensors = Sensors(
        quantum={
            k: _float(v, f"--sensor-quantum {k}", minimum=0.0)
            for k, v in _pairs(args.sensor_quantum, "--sensor-quantum").items()
        },
        noise={
            k: _float(v, f"--sensor-noise {k}", minimum=0.0)
            for k, v in _pairs(args.sensor_noise, "--sensor-noise").items()
        },
        delay=args.sensor_delay,
        seed=args.seed,
    )
    period = parse_period(args.period) if args.period else None
    compare = not args.no_sil and not faults and not tuning and sensors.ideal
    _check_size(system, args, period, compare)
    workdir = output_dir(args.workdir or f"out/hil_{system.name}", "--workdir")
    workdir.mkdir(parents=True, exist_ok=True)
    cfg = HilConfig(
        bus=bus,
        duration=args.duration,
        lockstep=args.mode != "realtime",
        period=period,
        workdir=workdir,
        record_dir=Path(args.record) if args.record else None,
        faults=faults,
        sensors=sensors,
        actuator_limits=_limits(args.actuator_limit),
        priority=args.priority,
        plant_priority=args.plant_priority,
        cpu=args.cpu,
        pacing=args.pacing,
        tuning=tuning,
        calibration=args.calibration,
        measure=measure,
        seed=args.seed,
        plant=args.plant,
        fmu=Path(args.fmu) if args.fmu else None,
        formats=formats,
        max_wall=args.max_wall,
    )
    result = run_session(system, cfg)
    compare = compare and result.completed
    sil = sil_reference(system, args.duration, workdir=workdir / "sil") if compare else None
    summary = write_report(result, result.record_dir, sil, plots=not args.no_plots)
    if args.json:
        print(json.dumps(summary, indent=1, default=float))
    else:
        _print_text(summary)
    return summary["exit_code"]["value"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``mbd hil`` to the command line."""
    from mbd.arguments import add_force_option, add_modelica_path, non_negative_int, positive_float

    p = subparsers.add_parser(
        "hil",
        help="HIL session: the controller's target executable against the plant simulator over CAN",
        description="Build the controller's POSIX target, run it against the Python plant "
        "simulator over a CAN bus (python-can), record every frame and report timing, frame "
        "loss, latency, tracking and the comparison with SIL.",
    )
    p.add_argument(
        "model", help="library model name, Modelica class or System JSON file (a closed loop)"
    )
    add_modelica_path(p)
    p.add_argument(
        "--bus",
        help="udp_multicast[:GROUP], socketcan:CHANNEL or virtual (default: socketcan:vcan0 "
        "when it exists, else udp_multicast in a private network namespace)",
    )
    p.add_argument(
        "--duration", type=positive_float, default=10.0, help="simulated seconds (default 10)"
    )
    p.add_argument(
        "--max-wall",
        type=positive_float,
        metavar="S",
        help="wall-clock seconds the session may run once the target is ready (default: "
        "40 x duration + 60 s); reaching it ends the session with exit status 3",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep",
        dest="mode",
        action="store_const",
        const="lockstep",
        help="the plant advances once per controller frame (default; deterministic, = SIL)",
    )
    mode.add_argument(
        "--realtime",
        dest="mode",
        action="store_const",
        const="realtime",
        help="both sides paced to the wall clock",
    )
    p.add_argument("--period", help="sample period, e.g. 1ms (default: the controller's Ts)")
    p.add_argument("--record", help="recording directory (default out/hil_MODEL/recording)")
    p.add_argument(
        "--format",
        default="asc",
        help="bus log formats, comma separated: asc (always), blf, mf4 (frames, decoded "
        "signals and the plant's signals as ASAM MDF 4); default asc",
    )
    p.add_argument("--workdir", help="build and SIL directory (default out/hil_MODEL)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument(
        "--fault",
        action="append",
        metavar="SPEC",
        help="drop:P, duplicate:P, corrupt:P, delay:MS (each optionally @T0-T1), "
        "stop-plant:T, kill-target:T, bus-off:T; repeatable",
    )
    p.add_argument(
        "--tune",
        action="append",
        metavar="NAME=VALUE@T",
        help="set tunable controller parameter NAME to VALUE at T s over CAN; repeatable",
    )
    p.add_argument(
        "--calibration",
        choices=["frames", "xcp"],
        default="frames",
        help="how --tune reaches the target: mbd's calibration frames (default) or XCP "
        "(pyxcp: DOWNLOAD at the A2L's address, read back with SHORT_UPLOAD)",
    )
    p.add_argument(
        "--measure",
        action="append",
        metavar="SIGNALS[@EVENT]",
        help="measure the comma-separated A2L MEASUREMENTs by XCP DAQ (pyxcp) on the "
        "target's EVENT (a rate group; default the fastest) into the recording: "
        "xcp_EVENT.csv and a channel group of recording.mf4 (implies --format mf4); "
        "repeatable",
    )
    p.add_argument(
        "--plant",
        choices=["casadi", "fmu"],
        default="casadi",
        help="plant simulator: the CasADi RK4 model (default) or the plant FMU through fmpy",
    )
    p.add_argument("--fmu", help="the plant FMU to use (default: exported from the model)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="parameter value")
    add_force_option(p)
    p.add_argument("--sensor-noise", action="append", metavar="NAME=SIGMA", help="NAME or *")
    p.add_argument("--sensor-quantum", action="append", metavar="NAME=STEP", help="NAME or *")
    p.add_argument("--sensor-delay", type=non_negative_int, default=0, metavar="N", help="samples")
    p.add_argument("--actuator-limit", action="append", metavar="NAME=LO:HI")
    p.add_argument("--pacing", choices=["catch-up", "skip"], default="catch-up")
    p.add_argument(
        "--priority",
        type=_priority,
        help="target SCHED_FIFO priority 1..99 (0: normal scheduling)",
    )
    p.add_argument(
        "--plant-priority",
        type=_priority,
        metavar="N",
        help="SCHED_FIFO priority 1..99 of the plant loop, with its memory locked and the "
        "target's --cpu avoided (default: 70 real time, 0 lock-step; 0: normal scheduling); "
        "what it got is in summary.json",
    )
    p.add_argument(
        "--cpu", type=non_negative_int, help="pin the target to this CPU (the plant avoids it)"
    )
    p.add_argument(
        "--seed", type=non_negative_int, default=0, help="seed of faults and sensor noise"
    )
    p.add_argument("--no-sil", action="store_true", help="skip the comparison with SIL")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=_cmd_hil, parser=p)
