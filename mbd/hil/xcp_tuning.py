"""Live tuning of a HIL session over XCP (``mbd hil --calibration xcp``).

The same schedule as :class:`mbd.hil.tuning.Tuner` (``--tune NAME=VALUE@T``), sent the
way a calibration tool does it: pyxcp's master (:class:`mbd.calibration.xcp_master.
XcpSession`) on a python-can bus of its own, ``SET_MTA`` + ``DOWNLOAD`` at the A2L's
address, then ``SHORT_UPLOAD`` reads the value back as the acknowledgement.  In lock-step
the download completes before the plant sends the next sensor frames, so the new value
acts exactly at the next step.  A refused write (``ERR_OUT_OF_RANGE`` outside the A2L
limits) is logged with its status; nothing changes in the controller.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from mbd.hil.tuning import LiveTuningError, tunable_parameters
from mbd.hil.xcp_measure import XcpConnection
from mbd.system import System

__all__ = ["XcpTuner"]

_REFUSED = -1  # the acknowledgement status of a write the target refused


class XcpTuner:
    """Sends scheduled calibrations as XCP downloads and reads each one back."""

    def __init__(self, system: System, steps: Sequence[Any], connection: XcpConnection) -> None:
        names = tunable_parameters(system)
        for s in steps:
            if s.name not in names:
                raise LiveTuningError(
                    f"model '{system.name}': '{s.name}' is not a tunable parameter of the "
                    f"controller; tunable: {', '.join(names) or '(none)'}"
                )
        self.connection = connection
        self.a2l = connection.a2l
        self.names = names
        self.pending = sorted(steps, key=lambda s: s.at)
        self.log: list[dict[str, Any]] = []

    def poll(self, session) -> None:
        """Download every calibration whose time has come (blocking until answered)."""
        from mbd.calibration.xcp_master import XcpError

        while self.pending and session.plant.t >= self.pending[0].at - 1e-12:
            step = self.pending.pop(0)
            xcp = self.connection.session()
            entry = {
                "name": step.name,
                "index": self.names.index(step.name),
                "value": step.value,
                "at": step.at,
                "sent_sim_t": session.plant.t,
                "sent_t": round(time.monotonic() - session.t_start, 6),
                "acknowledged": None,
                "via": "xcp",
            }
            try:
                xcp.download(step.name, step.value)
                status, error = 0, None
            except XcpError as exc:
                status, error = _REFUSED, str(exc)
            session.frames["calibration_sent"] += 1
            entry["acknowledged"] = {
                "status": status,
                "index": entry["index"],
                "value": xcp.upload(step.name),  # what the controller holds now
                "sim_t": session.plant.t,
                "t": round(time.monotonic() - session.t_start, 6),
                **({"error": error} if error else {}),
            }
            self.log.append(entry)
            session.tuning_log.append(entry)
            what = "set" if status == 0 else f"refused ({error})"
            session.event("plant", f"tuning over XCP: {step.name} = {step.value:g} {what}")

    def on_frame(self, m, session) -> bool:
        """XCP responses seen on the session's own bus are the tuner's; False otherwise."""
        return m.arbitration_id in (self.a2l.can_id_master, self.a2l.can_id_slave)
