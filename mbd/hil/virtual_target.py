"""The controller as an in-process bus peer on python-can's ``virtual`` bus.

For ``--bus virtual`` (tests, machines without network namespaces or CAN): the generated
controller C code (:mod:`mbd.codegen`, loaded with ctypes as in SIL) runs in a thread of
the session process and speaks the target's protocol of :mod:`mbd.targets.posix`: the
same DBC and calibration frames, lock-step (one step per complete set of sensor frames)
or periodic with a watchdog, saturation to the DBC ranges as the target's decoder and
encoder do it (a finite sensor value is saturated, a non-finite one goes on to the
controller's guard, :mod:`mbd.guard`; a NaN command leaves as the bound), safe outputs
at the start, on a trip and at the stop, and a statistics JSON with the target's keys
(counters, saturation, the guard's counts, watchdog, events).  It is not the real-time
executable: no SCHED_FIFO, and its timing says nothing about the target's.
"""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from mbd.hil.bus import BusSpec, open_bus
from mbd.hil.tuning import CAL_ACK_ID, CAL_ID
from mbd.system import System

__all__ = ["InProcessTarget"]


def _saturate(v: float, lo: float, hi: float) -> tuple[float, bool]:
    """``rt_saturate`` of the target's runtime: NaN becomes the lower bound (else the
    upper, else 0), values beyond a bound the bound; whether it changed ``v``."""
    if math.isnan(v):
        return (lo if math.isfinite(lo) else hi if math.isfinite(hi) else 0.0), True
    if v < lo:
        return lo, True
    if v > hi:
        return hi, True
    return v, False


def _bounds(frames, n: int) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
    for f in frames:
        for s in f.signals:
            lo[s.index] = -np.inf if s.minimum is None else s.minimum
            hi[s.index] = np.inf if s.maximum is None else s.maximum
    return lo, hi


class InProcessTarget:
    """The generated controller in a thread, with the interface of ``TargetProcess``."""

    def __init__(
        self,
        system: System,
        target,
        bus: BusSpec,
        workdir: Path,
        *,
        lockstep: bool,
        period: float,
        watchdog: int,
        stats_path: Path,
    ) -> None:
        from mbd.codegen import generate
        from mbd.sil.native import build_controller

        gen = generate(system, Path(workdir) / "code", part="controller")
        self.ctrl = build_controller(gen, Path(workdir) / "build")
        self.ctrl.init()  # as the target starts: the defaults of <model>_init()
        self.defaults = self.ctrl.params
        self.system, self.layout = system, target.layout
        self.db = target.layout.database
        disc = system.discrete
        self.u = np.array([s.start for s in disc.inputs], dtype=float)
        self.y = self.ctrl.safe_outputs()
        self.u_lo, self.u_hi = _bounds(self.layout.rx, len(disc.inputs))
        self.y_lo, self.y_hi = _bounds(self.layout.tx, len(disc.outputs))
        self.rx = {f.frame_id: (k, f) for k, f in enumerate(self.layout.rx)}
        self.lockstep, self.period, self.watchdog = lockstep, period, watchdog
        self.stats_path = Path(stats_path)
        self.bus = open_bus(bus)
        self.lines: list[str] = []
        self.events: list[dict[str, Any]] = []
        self.counters = dict.fromkeys(
            (
                "rx",
                "tx",
                "tx_errors",
                "rx_errors",
                "malformed",
                "bad_frame",
                "unknown_id",
                "own_id",
                "calibration",
            ),
            0,
        )
        self.saturated = {"inputs": 0, "outputs": 0}
        self.cycles = self.steps = self.trips = self.recoveries = 0
        self.tripped = True
        self.cal = {"index": -1, "status": 0, "value": 0.0, "count": 0}
        self._stop = threading.Event()
        self._killed = False
        self.returncode: int | None = None
        self.t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="mbd-hil-virtual-target")
        self._thread.start()
        mode = ", lock-step" if lockstep else ""
        self.lines.append(f"{system.name} (in process): ready (virtual on {bus.channel}{mode})")

    # ------------------------------------------------------------ TargetProcess interface
    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def wait_ready(self, timeout: float) -> None:
        """Ready once constructed."""

    def kill(self) -> None:
        """Stop at once: no safe outputs, no statistics (like SIGKILL)."""
        self._killed = True
        self._stop.set()
        self._thread.join(5.0)
        self.returncode = -9

    def stop(self, timeout: float = 10.0) -> int:
        self._stop.set()
        self._thread.join(timeout)
        if self.returncode is None:
            self.returncode = 0
        self.bus.shutdown()
        return self.returncode

    # ------------------------------------------------------------------------- peer
    def _event(self, text: str) -> None:
        self.events.append(
            {"t": round(time.monotonic() - self.t0, 6), "cycle": self.cycles, "text": text}
        )

    def _send(self, y: np.ndarray) -> None:
        import can

        y = np.array(y, dtype=float)
        for i in range(y.size):
            y[i], changed = _saturate(float(y[i]), self.y_lo[i], self.y_hi[i])
            self.saturated["outputs"] += changed
        frames = []
        for f in self.layout.tx:
            msg = self.db.get_message_by_frame_id(f.frame_id)
            data = msg.encode({s.name: float(y[s.index]) for s in f.signals}, strict=False)
            frames.append(
                can.Message(
                    arbitration_id=f.frame_id, data=data, is_fd=f.fd, is_extended_id=f.extended
                )
            )
        ack = self.db.get_message_by_frame_id(CAL_ACK_ID)
        data = ack.encode(
            {
                "cal_ack_index": self.cal["index"],
                "cal_ack_status": self.cal["status"],
                "cal_ack_count": self.cal["count"],
                "cal_ack_value": self.cal["value"],
            }
        )
        frames.append(
            can.Message(arbitration_id=CAL_ACK_ID, data=data, is_fd=True, is_extended_id=False)
        )
        for m in frames:
            try:
                self.bus.send(m)
                self.counters["tx"] += 1
            except can.CanError:
                self.counters["tx_errors"] += 1

    def _receive(self, timeout: float) -> int | None:
        """One frame: its sensor frame index, -1 for other frames, None for nothing."""
        m = self.bus.recv(timeout)
        if m is None:
            return None
        self.counters["rx"] += 1
        if m.arbitration_id == CAL_ID and not m.is_extended_id:
            return self._calibrate(m)
        entry = self.rx.get(m.arbitration_id)
        if entry is None or m.is_extended_id != entry[1].extended:
            self.counters["unknown_id"] += 1
            return -1
        k, f = entry
        if len(m.data) < f.length:
            self.counters["bad_frame"] += 1
            return -1
        values = self.db.get_message_by_frame_id(f.frame_id).decode(bytes(m.data))
        for s in f.signals:
            v = float(values[s.name])
            if math.isfinite(v):  # else the controller's guard replaces it, as on the target
                v, changed = _saturate(v, self.u_lo[s.index], self.u_hi[s.index])
                self.saturated["inputs"] += changed
            self.u[s.index] = v
        return k

    def _calibrate(self, m) -> int:
        from mbd.codegen import CodegenError

        values = self.db.get_message_by_frame_id(CAL_ID).decode(bytes(m.data), decode_choices=False)
        index, value = int(values["cal_index"]), float(values["cal_value"])
        try:
            self.ctrl.set_param(index, value)
            status = 0
        except CodegenError:
            status = -2 if not math.isfinite(value) else -1
        self.cal = {
            "index": index,
            "status": status,
            "value": value,
            "count": self.cal["count"] + 1,
        }
        self.counters["calibration"] += 1
        self._event("calibration frame: a tunable parameter was set")
        return -1

    def _step(self) -> None:
        self.y = self.ctrl.step(self.u)[1]
        self.steps += 1
        self._send(self.y)
        self.cycles += 1

    def _run(self) -> None:
        seen: set[int] = set()
        last = time.monotonic()
        idle = 0
        deadline = time.monotonic()
        while not self._stop.is_set():
            if self.lockstep:
                k = self._receive(0.05)
                if k is not None and k >= 0:
                    seen.add(k)
                    last = time.monotonic()
                    if self.tripped and self.steps:
                        self.tripped = False
                        self.recoveries += 1
                        self._event("watchdog: sensor frames are back; control resumes")
                    self.tripped = False
                if len(seen) == len(self.rx):
                    seen.clear()
                    self._step()
                elif (
                    not self.tripped
                    and self.steps
                    and (time.monotonic() - last >= self.watchdog * self.period)
                ):
                    self._trip()
                continue
            deadline += self.period
            time.sleep(max(0.0, deadline - time.monotonic()))
            got = 0
            while (k := self._receive(0.0)) is not None:
                got += k >= 0
            if got:
                idle = 0
                if self.tripped:
                    self.tripped = False
                    if self.steps:
                        self.recoveries += 1
                        self._event("watchdog: sensor frames are back; control resumes")
                    else:
                        self._event("sensor frames present; control starts")
            elif not self.tripped:
                idle += 1
                if idle >= self.watchdog:
                    self._trip()
            if self.tripped:
                self._send(self.y)
                self.cycles += 1
            else:
                self._step()
        if not self._killed:
            self.y = self.ctrl.safe_outputs()
            self._send(self.y)
            self._event("stop: outputs at their safe values")
            self._write_stats()

    def _trip(self) -> None:
        self.tripped = True
        self.trips += 1
        self.y = self.ctrl.safe_outputs()
        self._send(self.y)
        self._event(
            f"watchdog: no sensor frames for {self.watchdog} cycles; outputs at their safe values"
        )

    def _write_stats(self) -> None:
        stats = {
            "model": self.system.name,
            "mode": "lockstep" if self.lockstep else "realtime",
            "bus": {"backend": "virtual", "in_process": True},
            "period_s": self.period,
            "cycles": self.cycles,
            "steps": self.steps,
            "overruns": 0,
            "skipped_cycles": 0,
            "exit": {"reason": "signal", "signal": "SIGTERM"},
            "frames": self.counters,
            "saturated": dict(self.saturated),
            "guard": vars(self.ctrl.guard),
            "watchdog": {
                "cycles": self.watchdog,
                "trips": self.trips,
                "recoveries": self.recoveries,
                "tripped_at_exit": self.tripped,
            },
            "events": self.events,
        }
        self.stats_path.write_text(json.dumps(stats, indent=1) + "\n")
