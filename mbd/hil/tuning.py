"""Live tuning over CAN: set a tunable controller parameter while a session runs.

The target of a HIL session is built with the controller's DBC plus a calibration
message set (:func:`calibration_dbc`):

- ``<model>_cal`` (0x300, from the host): ``cal_index`` (the parameter's position among
  the controller's tunable parameters, named in the DBC's value table) and ``cal_value``
  (float64).  The target applies it before its next step (``<model>_set_param``).
- ``<model>_cal_ack`` (0x301, from the target, every cycle with the commands): the last
  calibration it received, ``cal_ack_index``, ``cal_ack_status`` (0 applied, -1 no such
  parameter, -2 value not finite), ``cal_ack_value`` and ``cal_ack_count``.

:class:`Tuner` sends the scheduled changes (``--tune NAME=VALUE@T``) when the simulated
time reaches ``T`` and records when the target acknowledged each; the commands in the
recording show the change taking effect.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from mbd.expressions import ExpressionError, parse_number
from mbd.system import ModelError, System

__all__ = [
    "CAL_ACK_ID",
    "CAL_ID",
    "LiveTuningError",
    "Tune",
    "Tuner",
    "calibration_dbc",
    "parse_tune",
    "tunable_parameters",
]

CAL_ID = 0x300
CAL_ACK_ID = 0x301


class LiveTuningError(ModelError):
    """A tuning request that cannot be carried out (names the parameter)."""


@dataclass(frozen=True)
class Tune:
    """Set parameter ``name`` to ``value`` at simulated time ``at`` [s]."""

    name: str
    value: float
    at: float


def parse_tune(text: str) -> Tune:
    """``NAME=VALUE@T`` (``@T`` optional: at the start); VALUE and T are numbers or
    constant expressions read by :func:`mbd.expressions.parse_number`."""
    name, sep, rest = text.partition("=")
    value, _, at = rest.partition("@")
    if not sep or not name.strip():
        raise LiveTuningError(f"live tuning {text!r}: expected NAME=VALUE@T, e.g. Kp=3.5@1.0")
    numbers = []
    for part, number in (("value", value), ("time", at or "0")):
        try:
            numbers.append(parse_number(number))
        except ExpressionError as exc:
            raise LiveTuningError(f"live tuning {name.strip()} ({part}): {exc}") from None
    tune = Tune(name.strip(), *numbers)
    if tune.at < 0:
        raise LiveTuningError(f"live tuning {text!r}: expected NAME=VALUE@T with T >= 0")
    return tune


def tunable_parameters(system: System) -> list[str]:
    """The controller's tunable parameters in ``<model>_param_names`` order."""
    return [p.name for p in system.parameters if p.tunable]


def calibration_dbc(system: System) -> str:
    """The controller's generated DBC with the calibration message set appended."""
    from mbd.targets.posix.dbc import generate_dbc

    model = system.name
    text = generate_dbc(system)
    head, sep, tail = text.partition("\nCM_ ")
    frames = (
        f"BO_ {CAL_ID} {model}_cal: 16 plant\n"
        f' SG_ cal_index : 0|16@1+ (1,0) [0|65535] "" {model}\n'
        f' SG_ cal_value : 64|64@1- (1,0) [0|0] "" {model}\n\n'
        f"BO_ {CAL_ACK_ID} {model}_cal_ack: 16 {model}\n"
        ' SG_ cal_ack_index : 0|16@1- (1,0) [-1|32767] "" plant\n'
        ' SG_ cal_ack_status : 16|8@1- (1,0) [-128|127] "" plant\n'
        ' SG_ cal_ack_count : 32|32@1+ (1,0) [0|4294967295] "" plant\n'
        ' SG_ cal_ack_value : 64|64@1- (1,0) [0|0] "" plant\n'
    )
    names = tunable_parameters(system)
    extra = [
        f'CM_ BO_ {CAL_ID} "Live tuning: set tunable parameter cal_index to cal_value";',
        f'CM_ BO_ {CAL_ACK_ID} "The last calibration the controller received (every cycle)";',
        f'BA_ "VFrameFormat" BO_ {CAL_ID} 14;',
        f'BA_ "VFrameFormat" BO_ {CAL_ACK_ID} 14;',
        f"SIG_VALTYPE_ {CAL_ID} cal_value : 2;",
        f"SIG_VALTYPE_ {CAL_ACK_ID} cal_ack_value : 2;",
    ]
    if names:
        table = " ".join(f'{i} "{n}"' for i, n in enumerate(names))
        extra.append(f"VAL_ {CAL_ID} cal_index {table} ;")
    return head + "\n" + frames + sep + tail.rstrip("\n") + "\n" + "\n".join(extra) + "\n"


class Tuner:
    """Sends scheduled calibrations during a session and follows their acknowledgements."""

    def __init__(self, system: System, target, steps: Sequence[Tune]) -> None:
        names = tunable_parameters(system)
        for s in steps:
            if s.name not in names:
                raise LiveTuningError(
                    f"model '{system.name}': '{s.name}' is not a tunable parameter of the "
                    f"controller; tunable: {', '.join(names) or '(none)'}"
                )
        db = target.layout.database
        try:
            self._cal = db.get_message_by_frame_id(CAL_ID)
            self._ack = db.get_message_by_frame_id(CAL_ACK_ID)
        except KeyError:
            raise LiveTuningError(
                f"target of '{system.name}' has no calibration frames; build it with "
                "mbd.hil.tuning.calibration_dbc"
            ) from None
        self.names = names
        self.pending = sorted(steps, key=lambda s: s.at)
        self.log: list[dict[str, Any]] = []
        self._count = 0

    def poll(self, session) -> None:
        """Send every calibration whose time has come."""
        import can

        while self.pending and session.plant.t >= self.pending[0].at - 1e-12:
            step = self.pending.pop(0)
            index = self.names.index(step.name)
            data = self._cal.encode({"cal_index": index, "cal_value": step.value})
            msg = can.Message(
                arbitration_id=CAL_ID,
                data=data,
                is_fd=True,
                bitrate_switch=True,
                is_extended_id=False,
            )
            session.send(msg, kind="calibration_sent")
            entry = {
                "name": step.name,
                "index": index,
                "value": step.value,
                "at": step.at,
                "sent_sim_t": session.plant.t,
                "sent_t": round(time.monotonic() - session.t_start, 6),
                "acknowledged": None,
            }
            self.log.append(entry)
            session.tuning_log.append(entry)
            session.event("plant", f"tuning: {step.name} = {step.value:g} sent")

    def on_frame(self, m, session) -> bool:
        """Handle a calibration status frame; False for every other frame."""
        if m.arbitration_id != CAL_ACK_ID:
            return False
        ack = self._ack.decode(bytes(m.data), decode_choices=False)
        count = int(ack["cal_ack_count"])
        if count > self._count:
            self._count = count
            waiting = [e for e in self.log if e["acknowledged"] is None]
            if waiting:
                e = waiting[0]
                e["acknowledged"] = {
                    "status": int(ack["cal_ack_status"]),
                    "index": int(ack["cal_ack_index"]),
                    "value": float(ack["cal_ack_value"]),
                    "sim_t": session.plant.t,
                    "t": round(time.monotonic() - session.t_start, 6),
                }
        return True
