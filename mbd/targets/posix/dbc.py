"""The CAN database (DBC) of a controller: generated from its I/O, or a user's, checked.

The generated DBC carries every value exactly, so a lock-step HIL run can match SIL to
the last bit: each controller input and output is an IEEE float64 signal (8 bytes), up to
eight per CAN FD frame.  Sensor frames (``<model>_in<k>``, IDs from 0x100) are sent by the
node ``plant``, command frames (``<model>_out<k>``, IDs from 0x200) by the controller;
names, units, ranges (``[min|max]``), descriptions and the cycle time (``GenMsgCycleTime``)
come from the model; a multi-rate controller's command frames each carry the outputs of one
rate group, with that group's period as their cycle time (``GenMsgCycleTime`` in whole
milliseconds, at least 1, as the attribute is defined; ``MbdCycleTimeUs`` exact in
microseconds, for groups faster than 1 kHz), and the sensor frames the base period's; a
bound the model leaves open is written as the float64 limit (``FLOAT64_LIMIT``), the range
the A2L gives the same signal.  Two standard identifiers
are reserved for XCP on CAN (``XCP_CMD_ID`` from the master, ``XCP_RES_ID`` from the
controller), unless the DBC names frames ``<model>_xcp_cmd`` and ``<model>_xcp_res``.

A user DBC may use scaled integers instead.  :func:`bus_layout` checks any DBC against
the controller before code is generated: every frame has its own identifier, every input
and output must be carried by exactly one signal of the same name, a frame carries only
inputs or only outputs, signals must not overlap or leave their frame, a signal's
declared range must be representable by its raw bits, and a controller signal must be
able to carry a real value: a finite, non-zero scale, a float value type
(``SIG_VALTYPE_``) that matches its length, and more than two values inside its range.

Example
-------
>>> from mbd.catalog import load
>>> loop = load("dc_motor_speed_pi")
>>> layout = bus_layout(loop, generate_dbc(loop))
>>> [(f.name, hex(f.frame_id), [s.name for s in f.signals]) for f in layout.rx]
[('dc_motor_speed_pi_in0', '0x100', ['w_ref', 'plant_w'])]
>>> [f.name for f in layout.tx]
['dc_motor_speed_pi_out0']
"""

from __future__ import annotations

import contextlib
import logging
import math
import re
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import cantools
from cantools.database.can.c_source import camel_to_snake_case

from mbd.system import Discrete, ModelError, Signal, System

__all__ = [
    "BusLayout",
    "DbcError",
    "FrameLayout",
    "SignalLayout",
    "bus_layout",
    "controller_of",
    "generate_dbc",
    "load_dbc",
    "SENSOR_ID_BASE",
    "COMMAND_ID_BASE",
    "FLOAT64_LIMIT",
    "XCP_CMD_ID",
    "XCP_RES_ID",
]

SENSOR_ID_BASE = 0x100
COMMAND_ID_BASE = 0x200
# XCP on CAN (ASAM MCD-1 XCP): near the top of the standard range, far above the sensor,
# command and calibration frames, so XCP frames lose arbitration to all of them
XCP_CMD_ID = 0x7F0
XCP_RES_ID = 0x7F1
FLOAT64_LIMIT = sys.float_info.max  # an open bound, written [-max|max] (DBC has no "none")
_PER_FRAME = 8  # float64 signals per CAN FD frame (64 bytes)
_FD_LENGTHS = (8, 12, 16, 20, 24, 32, 48, 64)
_EXTENDED_FLAG = 0x80000000  # bit 31 of a DBC frame identifier: 29-bit (extended) format
# SIG_VALTYPE_ <frame id> <signal> : <0 integer | 1 IEEE float32 | 2 IEEE float64>;
_VALTYPE = re.compile(r"^\s*SIG_VALTYPE_\s+(\d+)\s+(\w+)\s*:?\s*(\d+)\s*;", re.MULTILINE)
_VALTYPE_BITS = {1: 32, 2: 64}
_VALTYPE_NAME = {0: "integer", 1: "IEEE float32", 2: "IEEE float64"}
# A real-valued signal must take more values than a switch's two inside its range.
_MIN_LEVELS = 3


class DbcError(ModelError):
    """A DBC that does not fit the controller (names the file, frame and signal)."""


@dataclass(frozen=True)
class SignalLayout:
    """One controller signal in a frame: its C name in the cantools code and its bounds."""

    name: str
    c_name: str
    index: int  # position in the controller's inputs or outputs
    minimum: float | None
    maximum: float | None


@dataclass(frozen=True)
class FrameLayout:
    """One frame: identifier, length, flags and the controller signals it carries."""

    name: str
    c_name: str
    frame_id: int
    length: int
    extended: bool
    fd: bool
    signals: tuple[SignalLayout, ...]
    group: int = -1  # command frames of a multi-rate controller: the rate group (index)


@dataclass(frozen=True)
class BusLayout:
    """The frames a controller receives (sensors) and sends (commands)."""

    dbc_text: str
    rx: tuple[FrameLayout, ...]
    tx: tuple[FrameLayout, ...]
    database: cantools.database.can.Database

    @property
    def fd(self) -> bool:
        return any(f.fd for f in self.rx + self.tx)


def controller_of(system: System) -> Discrete:
    """The discrete partition of ``system``; refuses a model without one."""
    if system.discrete is None:
        raise DbcError(
            f"model '{system.name}' has no discrete partition (controller); a POSIX target "
            "and its DBC are built for the controller of a model"
        )
    ctrl = system.discrete
    if not ctrl.inputs or not ctrl.outputs:
        raise DbcError(
            f"controller of model '{system.name}' needs at least one input and one output "
            f"to talk on a bus (it has {len(ctrl.inputs)} inputs, {len(ctrl.outputs)} outputs)"
        )
    return ctrl


def _num(x: float) -> str:
    x = float(x)
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else repr(x)


def _quote(text: str) -> str:
    return text.replace('"', "'").replace("\n", " ")


def generate_dbc(system: System) -> str:
    """The default DBC of the controller of ``system``: float64 signals in CAN FD frames."""
    ctrl = controller_of(system)
    model = system.name
    for s in (*ctrl.inputs, *ctrl.outputs):
        if not s.name.isidentifier():
            raise DbcError(
                f"controller signal '{s.name}' of model '{model}' is not an identifier; "
                "DBC signal names must be"
            )
    lines = ['VERSION ""', "", "NS_ :", "", "BS_:", "", f"BU_: plant {model}", ""]
    comments, attrs, valtypes = [], [], []
    count = {"in": 0, "out": 0}

    def frames(
        signals: tuple[Signal, ...], base: int, tag: str, sender: str, receiver: str, period: float
    ):
        cycle_ms, cycle_us = max(1, round(period * 1000)), max(1, round(period * 1e6))
        for k in range(0, len(signals), _PER_FRAME):
            chunk = signals[k : k + _PER_FRAME]
            fid = base + count[tag]
            length = next(n for n in _FD_LENGTHS if n >= 8 * len(chunk))
            lines.append(f"BO_ {fid} {model}_{tag}{count[tag]}: {length} {sender}")
            count[tag] += 1
            for j, s in enumerate(chunk):
                lo = -FLOAT64_LIMIT if s.min is None else s.min
                hi = FLOAT64_LIMIT if s.max is None else s.max
                lines.append(
                    f" SG_ {s.name} : {64 * j}|64@1- (1,0) [{_num(lo)}|{_num(hi)}] "
                    f'"{_quote(s.unit)}" {receiver}'
                )
                valtypes.append(f"SIG_VALTYPE_ {fid} {s.name} : 2;")
                if s.description:
                    comments.append(f'CM_ SG_ {fid} {s.name} "{_quote(s.description)}";')
            lines.append("")
            attrs.append(f'BA_ "GenMsgCycleTime" BO_ {fid} {cycle_ms};')
            if ctrl.multirate:
                attrs.append(f'BA_ "MbdCycleTimeUs" BO_ {fid} {cycle_us};')
            attrs.append(f'BA_ "VFrameFormat" BO_ {fid} 14;')

    frames(ctrl.inputs, SENSOR_ID_BASE, "in", "plant", model, ctrl.Ts)
    for group in ctrl.groups:  # single-rate: one group, every output
        outputs = tuple(ctrl.outputs[i] for i in ctrl.output_rows(group))
        frames(outputs, COMMAND_ID_BASE, "out", model, "plant", group.every * ctrl.Ts)
    lines.append(
        f'CM_ "Bus of the controller of model {_quote(model)}, generated by mbd: '
        'float64 signals in CAN FD frames, sensors from plant, commands to plant.";'
    )
    lines += comments
    lines += [
        'BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;',
        'BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","reserved",'
        '"reserved","reserved","reserved","reserved","reserved","reserved","reserved",'
        '"reserved","reserved","reserved","StandardCAN_FD","ExtendedCAN_FD";',
        *(['BA_DEF_ BO_ "MbdCycleTimeUs" INT 0 2147483647;'] if ctrl.multirate else []),
        'BA_DEF_DEF_ "GenMsgCycleTime" 0;',
        *(['BA_DEF_DEF_ "MbdCycleTimeUs" 0;'] if ctrl.multirate else []),
        'BA_DEF_DEF_ "VFrameFormat" "StandardCAN";',
        *attrs,
        *valtypes,
        "",
    ]
    return "\n".join(lines)


def load_dbc(path: str | Path) -> str:
    """The text of a user's DBC file (refused with its path when unreadable)."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise DbcError(f"cannot read DBC '{path}': {exc.strerror}") from None


def _raw_bounds(sig) -> tuple[int, int]:
    """The smallest and largest raw value of an integer signal."""
    if sig.is_signed:
        return -(2 ** (sig.length - 1)), 2 ** (sig.length - 1) - 1
    return 0, 2**sig.length - 1


def _raw_range(sig) -> tuple[float, float]:
    """The physical range the raw bits of an integer signal can represent."""
    lo, hi = _raw_bounds(sig)
    a, b = lo * sig.scale + sig.offset, hi * sig.scale + sig.offset
    return min(a, b), max(a, b)


def _bits(sig) -> set[int]:
    """Bit positions (DBC numbering, 8 * byte + bit) a signal occupies."""
    if sig.byte_order == "little_endian":
        bits = set(range(sig.start, sig.start + sig.length))
    else:  # Motorola: start is the MSB in DBC sawtooth numbering
        bits, pos = set(), sig.start
        for _ in range(sig.length):
            bits.add(pos)
            pos = pos - 1 if pos % 8 else pos + 15
    return bits


def _intersect(a: float | None, b: float | None, pick) -> float | None:
    vals = [v for v in (a, b) if v is not None]
    return pick(vals) if vals else None


@contextlib.contextmanager
def _quiet_overwrites():
    """Silence cantools' "Overwriting message" warnings while loading: two frames with one
    identifier are refused below, with both names, as the one line the user sees."""

    def drop(record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Overwriting message")

    log = logging.getLogger("cantools.database.can.database")
    log.addFilter(drop)
    try:
        yield
    finally:
        log.removeFilter(drop)


def _value_types(dbc_text: str) -> dict[tuple[int, bool, str], int]:
    """The ``SIG_VALTYPE_`` entries of a DBC by (frame id, extended, signal name).

    cantools reads every non-zero value type as "float" and takes the width from the
    signal's length, so a float32 value type on a 64-bit signal would silently decode as
    a float64 here and as a float32 in other tools; the text says which was meant.
    """
    return {
        (int(fid) & ~_EXTENDED_FLAG, bool(int(fid) & _EXTENDED_FLAG), name): int(kind)
        for fid, name, kind in _VALTYPE.findall(dbc_text)
    }


def _levels(sig, lo: float, hi: float) -> int:
    """How many raw values of an integer signal decode into ``[lo, hi]``."""
    raw_lo, raw_hi = _raw_bounds(sig)
    a, b = sorted((v - sig.offset) / sig.scale for v in (lo, hi))  # scale may be negative
    a, b = a - 1e-9 * max(1.0, abs(a)), b + 1e-9 * max(1.0, abs(b))  # decimal round-off
    return max(0, min(raw_hi, math.floor(b)) - max(raw_lo, math.ceil(a)) + 1)


def _check_value_type(sig, swhere: str, valtype: int | None) -> None:
    """Refuse a ``SIG_VALTYPE_`` that does not match the signal's length."""
    if valtype is not None and valtype not in _VALTYPE_NAME:
        raise DbcError(f"{swhere}: SIG_VALTYPE_ {valtype} is none of 0, 1 (float32), 2 (float64)")
    if valtype and _VALTYPE_BITS[valtype] != sig.length:
        raise DbcError(
            f"{swhere}: value type {_VALTYPE_NAME[valtype]} (SIG_VALTYPE_ {valtype}) on a "
            f"{sig.length}-bit signal; an {_VALTYPE_NAME[valtype]} is {_VALTYPE_BITS[valtype]} "
            "bits: make the length match or change the value type"
        )


def _load(dbc_text: str, where: str) -> cantools.database.can.Database:
    try:
        with _quiet_overwrites():
            db = cantools.database.load_string(dbc_text, "dbc", strict=False)
    except Exception as exc:  # cantools raises several unrelated types for bad text
        raise DbcError(f"{where}: does not parse: {exc}") from None
    for sig in (s for m in db.messages for s in m.signals):
        # the float64 range is how a DBC writes "no bound": the target has none to check
        if sig.minimum is not None and abs(sig.minimum) == FLOAT64_LIMIT:
            sig.minimum = None
        if sig.maximum is not None and abs(sig.maximum) == FLOAT64_LIMIT:
            sig.maximum = None
    return db


def _check_frame(msg, mwhere: str, owners: dict[tuple[int, bool], str]) -> None:
    """Refuse a frame that shares its identifier with another (``owners``: the frames seen
    so far by identifier) or has a length no CAN (FD) frame has."""
    other = owners.setdefault((msg.frame_id, bool(msg.is_extended_frame)), msg.name)
    if other != msg.name:
        raise DbcError(
            f"{mwhere}: shares its identifier with frame '{other}'; a receiver can tell "
            "them apart only by identifier, so each frame needs its own"
        )
    max_len = 64 if msg.is_fd else 8
    if msg.length > max_len or (msg.is_fd and msg.length > 8 and msg.length not in _FD_LENGTHS):
        raise DbcError(f"{mwhere}: length {msg.length} bytes is not a valid frame length")


def _check_placement(sig, swhere: str, length: int, used: dict[int, str]) -> None:
    """Refuse a multiplexed signal, one that leaves its ``length``-byte frame or overlaps
    a signal before it (``used``: bit -> signal, updated)."""
    if sig.is_multiplexer or sig.multiplexer_ids:
        raise DbcError(f"{swhere}: multiplexed signals are not supported by the target")
    bits = _bits(sig)
    if min(bits) < 0 or max(bits) >= 8 * length:
        raise DbcError(f"{swhere}: bits {min(bits)}..{max(bits)} leave the {length}-byte frame")
    for b in sorted(bits):
        if b in used:
            raise DbcError(f"{swhere}: overlaps signal '{used[b]}' at bit {b}")
        used[b] = sig.name


def _check_encoding(sig, swhere: str) -> None:
    """Refuse a signal whose scale, offset, float length or range cannot be decoded."""
    if not (math.isfinite(sig.scale) and math.isfinite(sig.offset)):
        raise DbcError(f"{swhere}: scale {sig.scale} and offset {sig.offset} are not finite")
    if sig.scale == 0:
        raise DbcError(
            f"{swhere}: scale factor 0: every raw value decodes to the offset "
            f"{sig.offset:g}; give the signal its real, non-zero scale"
        )
    if sig.is_float and sig.length not in (32, 64):
        raise DbcError(f"{swhere}: float signals must be 32 or 64 bits, not {sig.length}")
    if sig.minimum is not None and sig.maximum is not None and sig.minimum > sig.maximum:
        raise DbcError(f"{swhere}: range [{sig.minimum}, {sig.maximum}] is inverted")
    if sig.is_float:
        return
    lo, hi = _raw_range(sig)
    for label, v in (("minimum", sig.minimum), ("maximum", sig.maximum)):
        if v is not None and not (lo - 1e-9 * abs(lo) <= v <= hi + 1e-9 * abs(hi)):
            raise DbcError(
                f"{swhere}: {label} {v:g} is out of the range [{lo:g}, {hi:g}] its "
                f"{sig.length} raw bits (scale {sig.scale:g}, offset {sig.offset:g}) "
                "can represent"
            )


def _direction(msg, mwhere: str, inputs: dict, outputs: dict) -> str | None:
    """``"input"`` for a sensor frame, ``"output"`` for a command frame, None for other
    traffic; refuses a frame that carries both."""
    names = [s.name for s in msg.signals]
    ins = [n for n in names if n in inputs]
    outs = [n for n in names if n in outputs]
    if ins and outs:
        raise DbcError(
            f"{mwhere}: carries controller inputs ({', '.join(ins)}) and outputs "
            f"({', '.join(outs)}); a frame must go one way"
        )
    return "input" if ins else "output" if outs else None


def _signal_layout(sig, swhere: str, what: str, index: int, model_sig: Signal, valtype):
    """The layout of the DBC signal ``sig`` carrying the controller signal ``model_sig``
    (``what``): its bounds are the tightest of the DBC's range, the model's and the raw
    bits'; refuses one with too few values in them to carry a real value."""
    _check_value_type(sig, swhere, valtype)
    lo_raw, hi_raw = (None, None) if sig.is_float else _raw_range(sig)
    lo = _intersect(sig.minimum, model_sig.min, max)
    hi = _intersect(sig.maximum, model_sig.max, min)
    lo = _intersect(lo, lo_raw, max)
    hi = _intersect(hi, hi_raw, min)
    if not sig.is_float and (n := _levels(sig, lo, hi)) < _MIN_LEVELS:
        raise DbcError(
            f"{swhere}: its {sig.length} bit{'' if sig.length == 1 else 's'} (scale "
            f"{sig.scale:g}) carry {n} value{'' if n == 1 else 's'} in the range "
            f"[{lo:g}, {hi:g}], too few for the "
            f"real-valued {what}; give it more bits or a finer scale"
        )
    return SignalLayout(sig.name, camel_to_snake_case(sig.name), index, lo, hi)


def _frame_layout(
    msg,
    mwhere: str,
    direction: str,
    table: dict[str, tuple[int, Signal]],
    valtypes: dict[tuple[int, bool, str], int],
    carried: dict[str, str],
) -> FrameLayout:
    """The layout of a frame carrying controller ``direction`` signals (``table``: the
    controller's by name); ``carried`` (signal -> frame, updated) refuses a signal that an
    earlier frame carries already."""
    ext = bool(msg.is_extended_frame)
    layouts = []
    for sig in msg.signals:
        if sig.name not in table:
            continue
        if sig.name in carried:
            raise DbcError(
                f"{mwhere}, signal '{sig.name}': also carried by frame '{carried[sig.name]}'"
            )
        carried[sig.name] = msg.name
        index, model_sig = table[sig.name]
        valtype = valtypes.get((msg.frame_id, ext, sig.name))
        what = f"controller {direction} '{sig.name}'"
        swhere = f"{mwhere}, signal '{sig.name}'"
        layouts.append(_signal_layout(sig, swhere, what, index, model_sig, valtype))
    return FrameLayout(
        msg.name,
        camel_to_snake_case(msg.name),
        msg.frame_id,
        msg.length,
        ext,
        bool(msg.is_fd),
        tuple(layouts),
    )


def _check_coverage(where: str, ctrl: Discrete, carried: dict[str, str]) -> None:
    """Refuse a DBC that leaves a controller input or output without a signal."""
    kind = {**{s.name: "input" for s in ctrl.inputs}, **{s.name: "output" for s in ctrl.outputs}}
    missing = [n for n in kind if n not in carried]
    if missing:
        raise DbcError(
            f"{where}: does not carry controller "
            + ", ".join(f"{kind[n]} '{n}'" for n in missing)
            + "; add a signal of that name, or give no DBC to have one generated"
        )


def _check_finite_bounds(where: str, frames: list[FrameLayout]) -> None:
    """Refuse a laid-out signal whose bound is infinite or NaN (from the DBC or model)."""
    for frame in frames:
        for s in frame.signals:
            for v in (s.minimum, s.maximum):
                if v is not None and not math.isfinite(v):
                    raise DbcError(f"{where}, signal '{s.name}': range bound {v} is not finite")


def _with_groups(where: str, ctrl: Discrete, tx: list[FrameLayout]) -> tuple[FrameLayout, ...]:
    """The command frames with the rate group each belongs to (multi-rate controllers: a
    frame is sent when its group ran, so it must carry the outputs of one group only)."""
    if not ctrl.multirate:
        return tuple(tx)
    owner = {i: g for g, group in enumerate(ctrl.groups) for i in ctrl.output_rows(group)}
    out = []
    for f in tx:
        groups = sorted({owner[s.index] for s in f.signals})
        if len(groups) != 1:
            names = ", ".join(f"'{ctrl.groups[g].name}'" for g in groups)
            raise DbcError(
                f"{where}, frame '{f.name}' (0x{f.frame_id:x}) carries outputs of rate groups "
                f"{names}; a frame is sent at its group's period, so put each group's outputs "
                "in frames of their own"
            )
        out.append(replace(f, group=groups[0]))
    return tuple(out)


def bus_layout(system: System, dbc_text: str, *, source: str = "generated DBC") -> BusLayout:
    """Check ``dbc_text`` against the controller of ``system`` and lay out its frames.

    Raises
    ------
    DbcError
        When the DBC does not parse, gives two frames one identifier, does not cover the
        controller's inputs and outputs, mixes them in one frame, has overlapping,
        out-of-frame, multiplexed or out-of-range signals, or carries a controller signal
        in a signal that cannot hold a real value (scale 0, a value type that does not
        match the length, at most two values in its range); the message names
        ``source``, the frame and the signal.
    """
    ctrl = controller_of(system)
    where = f"DBC {source} for model '{system.name}'"
    db = _load(dbc_text, where)
    tables = {
        "input": {s.name: (i, s) for i, s in enumerate(ctrl.inputs)},
        "output": {s.name: (i, s) for i, s in enumerate(ctrl.outputs)},
    }
    valtypes = _value_types(dbc_text)
    carried: dict[str, str] = {}  # controller signal -> the frame that carries it
    owners: dict[tuple[int, bool], str] = {}  # (identifier, extended) -> frame
    frames: dict[str, list[FrameLayout]] = {"input": [], "output": []}
    for msg in db.messages:
        mwhere = f"{where}, frame '{msg.name}' (0x{msg.frame_id:x})"
        _check_frame(msg, mwhere, owners)
        used: dict[int, str] = {}
        for sig in msg.signals:
            swhere = f"{mwhere}, signal '{sig.name}'"
            _check_placement(sig, swhere, msg.length, used)
            _check_encoding(sig, swhere)
        direction = _direction(msg, mwhere, tables["input"], tables["output"])
        if direction is None:
            continue  # other traffic: received frames with this ID are ignored and counted
        table = tables[direction]
        frames[direction].append(_frame_layout(msg, mwhere, direction, table, valtypes, carried))
    _check_coverage(where, ctrl, carried)
    rx, tx = tuple(frames["input"]), _with_groups(where, ctrl, frames["output"])
    _check_finite_bounds(where, [*rx, *tx])
    return BusLayout(dbc_text, rx, tx, db)
