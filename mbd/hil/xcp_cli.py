"""``mbd xcp MODEL --bus BUS {info|upload NAME|download NAME=VALUE|daq SIGNALS ...}``.

A thin XCP master (:mod:`mbd.calibration.xcp_master`, pyxcp over python-can) for a
running mbd target.  ``MODEL`` is the target's A2L file, or its build directory
(``mbd build -o DIR``); names are the A2L's CHARACTERISTICs and MEASUREMENTs.

- ``info``: the target's GET_ID and every CHARACTERISTIC with its value and limits;
- ``upload NAME``: one value;
- ``download NAME=VALUE``: set a CHARACTERISTIC (refused outside its A2L limits);
- ``daq SIGNALS --duration S --out F.mf4 [--event EVENT]``: synchronous DAQ of the
  comma-separated signals on one event of the target (a rate group; default event 0, the
  fastest), written as MF4 (asammdf) with the target's timestamps and the A2L's units;
  the file is rewritten while measuring (at least a second apart), so a Ctrl-C or a kill
  keeps what was measured up to the last write.  The samples lost on the way are counted
  from the DAQ timestamps against the event's period
  (:func:`mbd.calibration.daq_losses.count_losses`): "measured N of M samples (K lost)",
  or "losses unknown" with the reason where the timestamps cannot tell (a lock-step
  target); the line is printed and written into the MF4 (its header and channel group
  comments).

On udp_multicast the command must run inside the target's private network namespace
(as `mbd hil` sets one up); it refuses to send on the host's network.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register"]


def _write_mf4(
    path: Path, data: dict[str, list[float]], units: dict[str, str], period: float
) -> None:
    """Write what was measured so far as ``path``, through a temporary file renamed into
    place: a reader, or a kill while writing, sees the previous whole file or this one.
    Its comments say how many samples were lost so far (``period``: the event's)."""
    import os

    import numpy as np
    from asammdf import MDF, Signal

    from mbd.calibration.daq_losses import count_losses

    t = np.asarray(data["time"], dtype=float)
    losses = count_losses(t, period).describe()
    mdf = MDF(version="4.10")
    mdf.header.comment = f"mbd xcp daq: {losses}"
    signals = [
        Signal(np.asarray(v, dtype=float), t, name=n, unit=units[n])
        for n, v in data.items()
        if n != "time"
    ]
    if len(t):
        mdf.append(signals, comment=f"mbd xcp daq: the target's DAQ timestamps; {losses}")
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.mf4")
    try:
        os.replace(mdf.save(tmp, overwrite=True), path)
    finally:
        tmp.unlink(missing_ok=True)


def _request(args: argparse.Namespace, a2l) -> dict:
    """The action's checked arguments, before any traffic: names the A2L has, a finite
    number, a bounded duration, a writable MF4 path."""
    from mbd.calibration.xcp_master import XcpError
    from mbd.expressions import ExpressionError, parse_number
    from mbd.user_paths import output_file

    if not (0 < args.timeout <= 60):
        raise XcpError(f"--timeout {args.timeout:g}: give 0 < S <= 60 seconds")
    if args.action == "upload":
        return {"name": a2l.item(args.name).name}
    if args.action == "download":
        name, sep, text = args.assignment.partition("=")
        if not sep or not name.strip():
            raise XcpError(f"download {args.assignment!r}: expected NAME=VALUE")
        name = a2l.item(name.strip(), writable=True).name
        try:
            return {"name": name, "value": parse_number(text)}
        except ExpressionError as exc:
            raise XcpError(f"download {name}: {exc}") from None
    if args.action == "daq":
        names = [a2l.item(n.strip()).name for n in args.signals.split(",") if n.strip()]
        if not names:
            raise XcpError("daq: give the signals as NAME[,NAME...]")
        if not (0 < args.duration <= 86400):
            raise XcpError(f"daq --duration {args.duration:g}: give 0 < S <= 86400 seconds")
        event = a2l.event(args.event)
        if event.period <= 0:
            raise XcpError(f"'{a2l.path.name}' gives no period for its event '{event.name}'")
        out = output_file(args.out, "--out", suffixes=(".mf4",))
        return {"names": names, "event": event, "out": out}
    return {}


def _cmd_xcp(args: argparse.Namespace) -> int:
    from mbd.calibration.daq_losses import count_losses
    from mbd.calibration.xcp_master import XcpSession, read_a2l
    from mbd.hil.bus import open_bus, parse_bus

    a2l = read_a2l(args.model)
    spec = parse_bus(args.bus)
    req = _request(args, a2l)
    label = str(spec)
    bus = open_bus(spec)  # refuses udp_multicast outside a private network namespace
    try:
        with XcpSession(a2l, bus, interface=spec.kind, label=label, timeout=args.timeout) as x:
            if args.action == "info":
                print(f"{a2l.module}: GET_ID '{x.identifier()}' on {label}, A2L {a2l.path}")
                for item in a2l.items.values():
                    if item.writable:
                        unit = f" {item.unit}" if item.unit else ""
                        print(
                            f"  {item.name} = {x.upload(item.name)!r}{unit} "
                            f"[{item.minimum!r}, {item.maximum!r}]"
                        )
                measured = ", ".join(n for n, i in a2l.items.items() if not i.writable)
                print(f"  measurements: {measured}")
            elif args.action == "upload":
                unit = a2l.items[req["name"]].unit
                print(f"{req['name']} = {x.upload(req['name'])!r} {unit}".rstrip())
            elif args.action == "download":
                x.download(req["name"], req["value"])
                print(f"{req['name']} = {x.upload(req['name'])!r} (was set)")
            else:
                units = {n: a2l.items[n].unit for n in req["names"]}
                period = req["event"].period
                data = x.daq(
                    req["names"],
                    args.duration,
                    period,
                    event=req["event"],
                    flush=lambda so_far: _write_mf4(req["out"], so_far, units, period),
                )
                losses = count_losses(data["time"], period)
                print(
                    f"daq: {losses.describe()} of {', '.join(req['names'])} on event "
                    f"'{req['event'].name}', written to {req['out']}"
                )
    finally:
        bus.shutdown()
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``mbd xcp`` to the command line."""
    p = subparsers.add_parser(
        "xcp",
        help="calibrate and measure a running target over XCP on CAN (pyxcp)",
        description="A thin XCP master on pyxcp: read and write the A2L's CHARACTERISTICs "
        "and record MEASUREMENTs by DAQ, by name.",
    )
    p.add_argument("model", metavar="MODEL", help="the target's A2L file or build directory")
    p.add_argument(
        "--bus", help="udp_multicast[:GROUP] or socketcan[:CHANNEL] (default: vcan0 if present)"
    )
    p.add_argument("--timeout", type=float, default=2.0, help="seconds to wait for an answer")
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    actions.add_parser("info", help="identification and every CHARACTERISTIC's value")
    up = actions.add_parser("upload", help="read one CHARACTERISTIC or MEASUREMENT")
    up.add_argument("name", metavar="NAME")
    down = actions.add_parser("download", help="write one CHARACTERISTIC")
    down.add_argument("assignment", metavar="NAME=VALUE")
    daq = actions.add_parser("daq", help="record MEASUREMENTs by synchronous DAQ into MF4")
    daq.add_argument("signals", metavar="SIGNALS", help="comma-separated names")
    daq.add_argument("--duration", type=float, required=True, help="seconds")
    daq.add_argument("--out", type=Path, required=True, help="the MF4 file to write")
    daq.add_argument(
        "--event", help="the A2L's DAQ event (a rate group; default: event 0, the fastest)"
    )
    p.set_defaults(func=_cmd_xcp)
