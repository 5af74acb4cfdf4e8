"""The A2L (ASAM MCD-2 MC 1.7) description of a built POSIX target ``<model>_rt``.

``mbd build`` writes ``DIR/<model>.a2l`` beside the executable and its DBC:

- a ``CHARACTERISTIC`` (``VALUE``, ``FLOAT64_IEEE``) per tunable parameter, at its place in
  the controller instance (``instance.params.NAME`` of the glue), with the parameter's
  unit, its ``min``/``max`` as limits (the float64 range where it has none) and an
  identity conversion;
- a ``MEASUREMENT`` per controller input and output (the glue's ``step_inputs`` and
  ``step_outputs``: what the newest step read and computed) and per discrete state
  (``instance.z[i]``), each with the unit and range its DBC signal carries;
- one ``COMPU_METHOD`` per unit (``RAT_FUNC`` identity: the values are physical), one
  ``RECORD_LAYOUT`` (a float64 value), a ``GROUP`` per kind;
- ``IF_DATA XCP`` with the ``A2ML`` that declares it: protocol layer, one DAQ event per
  rate group (:func:`xcp_events`: event ``g`` is the target's rate group ``g``, with its
  period; a single-rate controller has the one event ``step``) and XCP on CAN with the
  identifiers reserved in the DBC (:data:`~mbd.targets.posix.dbc.XCP_CMD_ID`,
  ``XCP_RES_ID``, or the DBC's own ``<model>_xcp_cmd``/``<model>_xcp_res`` frames) and,
  on a CAN FD bus, its ``CAN_FD`` block (``MAX_DLC`` 64, the data-phase baud rate).

Every address is read from the linked executable (:mod:`mbd.calibration.elf`), never
computed from an assumed layout.  The target is linked without PIE (``-no-pie``), so a
symbol's address is the address the variable has at run time: an XCP master sends it as
it stands, with address extension 0 (absolute), and A2L tools that update addresses from
the ELF file (``st_value``) agree.  A position-independent executable is refused: its
addresses would move with every start (ASLR).

Reference: ASAM MCD-2 MC 1.7 (ASAP2), keywords ``CHARACTERISTIC``, ``MEASUREMENT``,
``COMPU_METHOD``, ``RECORD_LAYOUT``, ``IF_DATA``; ASAM MCD-1 XCP 1.x, part 2 (protocol
layer) and the XCP on CAN transport layer.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from mbd import __version__
from mbd.calibration.elf import ElfImage, ElfReadError, is_elf
from mbd.calibration.xcp_aml import XCP_A2ML
from mbd.errors import MbdError
from mbd.system import Parameter, System
from mbd.targets.posix.dbc import (
    FLOAT64_LIMIT,
    XCP_CMD_ID,
    XCP_RES_ID,
    BusLayout,
    DbcError,
    controller_of,
)

__all__ = [
    "A2lEntry",
    "A2lError",
    "XcpEvent",
    "a2l_entries",
    "a2l_text",
    "characteristic_limits",
    "max_cto",
    "write_a2l",
    "xcp_can_ids",
    "xcp_events",
]

RECORD_LAYOUT = "RL_FLOAT64"
_TIME_UNITS = ((1e-9, 0), (1e-8, 1), (1e-7, 2), (1e-6, 3), (1e-5, 4), (1e-4, 5), (1e-3, 6))
_TIME_UNITS += ((1e-2, 7), (1e-1, 8), (1.0, 9))  # XCP EVENT TIME_UNIT codes, 1 ns .. 1 s
_IDENT = re.compile(r"[^A-Za-z0-9_]")
#: Nominal (arbitration) and data-phase baud rates the A2L declares for XCP on CAN; the
#: virtual buses of mbd have no bit timing, so these are the customary values.
BAUDRATE = 500_000
CAN_FD_DATA_BAUDRATE = 2_000_000


class A2lError(MbdError, ValueError):
    """An A2L that cannot be written (names the executable and the variable)."""


@dataclass(frozen=True)
class A2lEntry:
    """One CHARACTERISTIC or MEASUREMENT: name, kind, place in the executable, physics."""

    name: str
    kind: str  # "parameter", "input", "output" or "state"
    address: int
    unit: str
    minimum: float
    maximum: float
    description: str
    storage: str  # C expression of the storage, e.g. instance.params.Kp


@dataclass(frozen=True)
class XcpEvent:
    """One DAQ event channel of the target: rate group ``number`` of the controller."""

    number: int
    name: str
    every: int  # base periods
    period: float  # [s]


def xcp_events(system: System) -> list[XcpEvent]:
    """The target's DAQ events: one per rate group, in the runtime's group order
    (rate-monotonic, so event 0 is the fastest).  A single-rate controller's one event is
    called ``step``; a multi-rate controller's events carry their groups' names."""
    ctrl = controller_of(system)
    return [
        XcpEvent(i, g.name if ctrl.multirate else "step", g.every, g.every * ctrl.Ts)
        for i, g in enumerate(ctrl.groups)
    ]


def xcp_can_ids(system: System, layout: BusLayout) -> tuple[int, int]:
    """The CAN identifiers of XCP: (from the master, from the controller).

    The DBC's frames ``<model>_xcp_cmd``/``<model>_xcp_res`` when it has them, else the
    reserved ones, which no other frame of the DBC may use.
    """
    db, model = layout.database, system.name
    named = {m.name: m for m in db.messages}
    cmd, res = named.get(f"{model}_xcp_cmd"), named.get(f"{model}_xcp_res")
    if (cmd is None) != (res is None):
        raise DbcError(
            f"DBC of model '{model}' has only one of the frames {model}_xcp_cmd and "
            f"{model}_xcp_res; XCP needs both, or neither (reserved 0x{XCP_CMD_ID:x}/"
            f"0x{XCP_RES_ID:x})"
        )
    if cmd is not None:
        return cmd.frame_id, res.frame_id
    for m in db.messages:
        if not m.is_extended_frame and m.frame_id in (XCP_CMD_ID, XCP_RES_ID):
            raise DbcError(
                f"DBC of model '{model}': frame '{m.name}' uses 0x{m.frame_id:x}, reserved "
                f"for XCP on CAN; move it, or name frames {model}_xcp_cmd and "
                f"{model}_xcp_res to give XCP other identifiers"
            )
    return XCP_CMD_ID, XCP_RES_ID


def _limit(v: float | None, default: float) -> float:
    return default if v is None else float(v)


def characteristic_limits(p: Parameter) -> tuple[float, float]:
    """The A2L limits of tunable parameter ``p``: its ``min``/``max`` (the float64 range
    where it has none), widened to hold its default.  The XCP slave refuses a DOWNLOAD
    outside them (the glue writes the same numbers)."""
    lo, hi = _limit(p.min, -FLOAT64_LIMIT), _limit(p.max, FLOAT64_LIMIT)
    return min(lo, p.value), max(hi, p.value)  # the default is always allowed


def max_cto(layout: BusLayout) -> int:
    """XCP MAX_CTO and MAX_DTO of the target's slave: one CAN FD frame (64 bytes) on a
    CAN FD bus, one classic frame (8) otherwise, as the slave reports at CONNECT."""
    return 64 if layout.fd else 8


def a2l_entries(system: System, layout: BusLayout, image: ElfImage) -> list[A2lEntry]:
    """Every CHARACTERISTIC and MEASUREMENT of the target in ``image``, located in it."""
    ctrl = controller_of(system)
    glue = f"{system.name}_rt_glue.c"
    signals = {s.name: s for m in layout.database.messages for s in m.signals}
    params = {p.name: p for p in system.parameters}
    entries: list[A2lEntry] = []

    def locate(variable: str, path: str) -> int:
        loc = image.address(variable, glue, path)
        if (loc.kind, loc.size) != ("float", 8):
            raise A2lError(
                f"executable '{image.path}': {variable}.{path} is a {loc.size}-byte "
                f"{loc.kind}, not the float64 the A2L declares"
            )
        return loc.address

    for name in image.members("instance", glue, "params"):
        if name == "unused_":
            continue  # the placeholder of a controller without tunable parameters
        p = params[name]
        lo, hi = characteristic_limits(p)
        path = f"params.{name}"
        entries.append(
            A2lEntry(name, "parameter", locate("instance", path), p.unit, lo, hi,
                     p.description, f"instance.{path}")
        )  # fmt: skip
    for kind, variable, items in (
        ("input", "step_inputs", ctrl.inputs),
        ("output", "step_outputs", ctrl.outputs),
    ):
        for s in items:
            sig = signals[s.name]  # bus_layout checked that the DBC carries each
            lo = _limit(sig.minimum, -FLOAT64_LIMIT)
            hi = _limit(sig.maximum, FLOAT64_LIMIT)
            entries.append(
                A2lEntry(s.name, kind, locate(variable, s.name), sig.unit or "", lo, hi,
                         s.description, f"{variable}.{s.name}")
            )  # fmt: skip
    taken = {e.name for e in entries}
    for i, s in enumerate(ctrl.states):
        name = s.name if s.name not in taken else f"state.{s.name}"
        lo, hi = _limit(s.min, -FLOAT64_LIMIT), _limit(s.max, FLOAT64_LIMIT)
        entries.append(
            A2lEntry(name, "state", locate("instance", f"z[{i}]"), s.unit, lo, hi,
                     s.description, f"instance.z[{i}]")
        )  # fmt: skip
    return entries


def _text(s: str, limit: int = 255) -> str:
    """A2L string contents: printable, no double quotes or backslashes, bounded."""
    s = "".join(c if c.isprintable() else " " for c in s).replace('"', "'").replace("\\", "/")
    return s[:limit]


def _num(x: float) -> str:
    return repr(float(x))


def _compu_names(units: Iterable[str]) -> dict[str, str]:
    names: dict[str, str] = {}
    for unit in sorted(set(units)):
        base = "CM_" + (_IDENT.sub("_", unit) if unit else "none")
        name, k = base, 1
        while name in names.values():
            k += 1
            name = f"{base}_{k}"
        names[unit] = name
    return names


def _event_cycle(period: float) -> tuple[int, int]:
    """XCP EVENT (TIME_CYCLE, TIME_UNIT): the period as a whole number (at most 255) of
    the coarsest unit that gives one."""
    for unit, code in reversed(_TIME_UNITS):
        cycle = period / unit
        if cycle <= 255 and abs(cycle - round(cycle)) <= 1e-9 * cycle:
            return max(1, round(cycle)), code
    return 0, 9  # not a whole number of any unit: an aperiodic event (cycle 0)


def a2l_text(system: System, layout: BusLayout, image: ElfImage) -> str:
    """The A2L of the target ``image`` built for ``system`` with bus ``layout``."""
    if image.position_independent:
        raise A2lError(
            f"executable '{image.path}' is position independent (PIE): its addresses move "
            "at every start; link it with -no-pie (as `mbd build` does)"
        )
    model = system.name
    entries = a2l_entries(system, layout, image)
    cmd_id, res_id = xcp_can_ids(system, layout)
    cto = max_cto(layout)
    compu = _compu_names(e.unit for e in entries)
    events = []
    for e in xcp_events(system):  # names: C identifiers; the short name is at most 8
        cycle, unit = _event_cycle(e.period)
        names = f'"{e.name[:100]}" "{e.name[:8]}"'
        events.append(
            f"        /begin EVENT {names} {e.number} DAQ 255 {cycle} {unit} 0 /end EVENT"
        )
    can_fd = (
        [
            "        /begin CAN_FD",
            f"          MAX_DLC {cto}",
            f"          CAN_FD_DATA_TRANSFER_BAUDRATE {CAN_FD_DATA_BAUDRATE}",
            "        /end CAN_FD",
        ]
        if layout.fd
        else []
    )
    order = "MSB_LAST" if image.little_endian else "MSB_FIRST"
    out = [
        "ASAP2_VERSION 1 71",
        f'/begin PROJECT {model} "{_text(system.description or model)}"',
        f'  /begin HEADER "controller of model {model}, generated by mbd {__version__}"',
        f'    VERSION "{system.hash[:16]}"',
        "  /end HEADER",
        f'  /begin MODULE {model} "POSIX real-time target {image.path.name}"',
        XCP_A2ML,
        f'    /begin MOD_PAR "{_text(image.path.name)}"',
        f'      VERSION "mbd {__version__}, model hash {system.hash[:16]}"',
        "    /end MOD_PAR",
        '    /begin MOD_COMMON ""',
        f"      BYTE_ORDER {order}",
        "      ALIGNMENT_FLOAT64_IEEE 8",
        "    /end MOD_COMMON",
        "    /begin IF_DATA XCP",
        "      /begin PROTOCOL_LAYER",
        f"        0x0104 1000 2000 0 0 0 0 0 {cto} {cto} BYTE_ORDER_{order} "
        "ADDRESS_GRANULARITY_BYTE",
        "      /end PROTOCOL_LAYER",
        "      /begin DAQ",
        f"        DYNAMIC 0 {len(events)} 0 OPTIMISATION_TYPE_DEFAULT ADDRESS_EXTENSION_FREE",
        "        IDENTIFICATION_FIELD_TYPE_ABSOLUTE GRANULARITY_ODT_ENTRY_SIZE_DAQ_BYTE "
        f"{cto - 1}",  # MAX_ODT_ENTRY_SIZE_DAQ: one DTO without its PID
        "        NO_OVERLOAD_INDICATION",
        "        TIMESTAMP_SUPPORTED 1 SIZE_DWORD UNIT_1US",
        *events,
        "      /end DAQ",
        "      /begin XCP_ON_CAN",
        "        0x0100",
        f"        CAN_ID_MASTER 0x{cmd_id:X}",
        f"        CAN_ID_SLAVE 0x{res_id:X}",
        f"        BAUDRATE {BAUDRATE}",
        *can_fd,
        "      /end XCP_ON_CAN",
        "    /end IF_DATA",
    ]
    for u, name in compu.items():
        out += [
            f'    /begin COMPU_METHOD {name} "identity: the value is physical"',
            f'      RAT_FUNC "%.15" "{_text(u, 64)}"',
            "      COEFFS 0 1 0 0 0 1",
            "    /end COMPU_METHOD",
        ]
    out += [
        f"    /begin RECORD_LAYOUT {RECORD_LAYOUT}",
        "      FNC_VALUES 1 FLOAT64_IEEE COLUMN_DIR DIRECT",
        "    /end RECORD_LAYOUT",
    ]
    for e in entries:
        desc = _text(e.description or f"{e.kind} {e.name}")
        if e.kind == "parameter":
            out += [
                f'    /begin CHARACTERISTIC {e.name} "{desc}"',
                f"      VALUE 0x{e.address:X} {RECORD_LAYOUT} 0 {compu[e.unit]}",
                f"      {_num(e.minimum)} {_num(e.maximum)}",
                "      ECU_ADDRESS_EXTENSION 0",
                f'      /* {e.storage} */',
                "    /end CHARACTERISTIC",
            ]  # fmt: skip
        else:
            out += [
                f'    /begin MEASUREMENT {e.name} "{desc}"',
                f"      FLOAT64_IEEE {compu[e.unit]} 0 0 {_num(e.minimum)} {_num(e.maximum)}",
                f"      ECU_ADDRESS 0x{e.address:X}",
                "      ECU_ADDRESS_EXTENSION 0",
                f"      /* {e.storage} */",
                "    /end MEASUREMENT",
            ]
    for kind, label in (
        ("parameter", "tunable parameters"),
        ("input", "controller inputs"),
        ("output", "controller outputs"),
        ("state", "controller states"),
    ):
        names = [e.name for e in entries if e.kind == kind]
        if not names:
            continue
        ref = "REF_CHARACTERISTIC" if kind == "parameter" else "REF_MEASUREMENT"
        out += [
            f'    /begin GROUP {kind}s "{label}"',
            f"      /begin {ref} {' '.join(names)} /end {ref}",
            "    /end GROUP",
        ]
    out += ["  /end MODULE", "/end PROJECT", ""]
    return "\n".join(out)


def write_a2l(
    system: System, layout: BusLayout, executable: str | Path, path: str | Path
) -> Path | None:
    """Write the A2L of ``executable`` to ``path`` (None, and nothing written, when the
    executable is not an ELF file: its addresses cannot be read)."""
    path = Path(path)
    if not is_elf(executable):
        return None
    try:
        with ElfImage(executable) as image:
            text = a2l_text(system, layout, image)
    except ElfReadError as exc:
        raise A2lError(f"A2L of model '{system.name}': {exc}") from None
    data = text.encode("latin-1", errors="replace")  # A2L's customary encoding
    if not path.exists() or path.read_bytes() != data:
        path.write_bytes(data)
    return path
