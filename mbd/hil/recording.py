"""The recording of a HIL session, written while it runs.

Files in the recording directory:

- ``frames.asc``: every frame on the bus (sent ``Tx``, received ``Rx``), python-can's ASC
  writer (Vector ASCII log, readable with ``can.ASCReader``);
- ``frames.blf``, ``recording.mf4`` (with ``formats`` ``blf``, ``mf4``): the same frames as
  Vector BLF, and an ASAM MDF 4 file with the frames as bus logging, their decoded
  signals and the plant's signals (:mod:`mbd.hil.recording_formats`);
- ``signals.csv``: the plant simulator's decoded signals, one row per plant step (time,
  plant states and outputs, the commands it applied, the external inputs);
- ``xcp_<event>.csv`` (with ``mbd hil --measure``): the MEASUREMENTs sampled by XCP DAQ
  on one event (rate group) of the target, one row per sample: ``target_time`` (the
  DAQ timestamp, seconds on the target's clock since it started) and the values; with
  ``mf4`` they are also the channel group ``xcp_<event>`` of ``recording.mf4``
  (channels ``xcp_<event>.<name>`` with the A2L's units, on the DAQ timestamps);
- ``session.json``: metadata (versions, model hash, parameters, bus, options), written at
  the start and completed with the outcome at the end;
- ``target_log.csv``, ``target_stats.json``, ``target_stderr.txt``: the target's own
  cycle log, statistics and messages.

The logs are flushed at least every ``flush_interval`` seconds of wall time, so a crash,
a kill or Ctrl-C leaves everything up to that point on disk (MF4: up to its last rewrite,
see :class:`~mbd.hil.recording_formats.Mf4Log`).
"""

from __future__ import annotations

import csv
import json
import platform
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Recorder", "versions"]


def versions() -> dict[str, str]:
    """Versions of the toolchain parts a session depends on."""
    import cantools
    import casadi

    from mbd import __version__
    from mbd.hil.bus import python_can

    can = python_can()

    return {
        "mbd": __version__,
        "python": platform.python_version(),
        "python-can": can.__version__,
        "cantools": cantools.__version__,
        "casadi": casadi.__version__,
        "numpy": np.__version__,
        "platform": platform.platform(),
    }


class Recorder:
    """Writes frames, signals and metadata of one session into ``directory``."""

    def __init__(
        self,
        directory: str | Path,
        signal_names: Sequence[str],
        metadata: dict[str, Any],
        *,
        flush_interval: float = 0.05,
        formats: Sequence[str] = ("asc",),
        database=None,
        units: dict[str, str] | None = None,
        daq: Mapping[str, Mapping[str, str]] | None = None,
    ) -> None:
        from mbd.hil.bus import python_can
        from mbd.hil.recording_formats import BlfLog, Mf4Log

        can = python_can()

        self.dir = Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.metadata = {**metadata, "versions": versions(), "complete": False}
        self.write_metadata()
        self.frames_path = self.dir / "frames.asc"
        self._asc = can.ASCWriter(str(self.frames_path))
        self.signals_path = self.dir / "signals.csv"
        self._csv_file = self.signals_path.open("w", newline="")
        self._csv = csv.writer(self._csv_file)
        self._csv.writerow(["time", *signal_names])
        self.formats = tuple(formats)
        # XCP DAQ: per event, its measured names and their units (the A2L's)
        self.daq = {event: dict(names) for event, names in (daq or {}).items()}
        self._daq_files = {e: (self.dir / f"xcp_{e}.csv").open("w", newline="") for e in self.daq}
        self._daq_csv = {e: csv.writer(f) for e, f in self._daq_files.items()}
        for event, names in self.daq.items():
            self._daq_csv[event].writerow(["target_time", *names])
        self._logs: list = []  # BLF and MF4 beside the ASC log
        if "blf" in self.formats:
            self._logs.append(BlfLog(self.dir / "frames.blf"))
        if "mf4" in self.formats:
            self.mf4 = Mf4Log(
                self.dir / "recording.mf4", database, signal_names, units or {}, daq=self.daq
            )
            self._logs.append(self.mf4)
        self.flush_interval = flush_interval
        self._last_flush = time.monotonic()
        self.frames = 0
        self.rows = 0

    @property
    def target_log(self) -> Path:
        return self.dir / "target_log.csv"

    @property
    def target_stats(self) -> Path:
        return self.dir / "target_stats.json"

    @property
    def target_stderr(self) -> Path:
        return self.dir / "target_stderr.txt"

    def frame(self, msg, *, sent: bool) -> None:
        """Log one frame (``msg.timestamp`` is its wall-clock time)."""
        msg.is_rx = not sent
        self._asc.on_message_received(msg)
        for log in self._logs:
            log.frame(msg)
        self.frames += 1
        self._maybe_flush()

    def row(self, t: float, values: np.ndarray) -> None:
        """Log one plant step."""
        self._csv.writerow([repr(t), *map(repr, values.tolist())])
        if "mf4" in self.formats:
            self.mf4.row(t, values)
        self.rows += 1
        self._maybe_flush()

    def daq_rows(self, event: str, times: Sequence[float], columns: Sequence[Sequence[float]]):
        """Log DAQ samples of ``event``: their target times [s] and one column per name."""
        writer = self._daq_csv[event]
        for k, t in enumerate(times):
            writer.writerow([repr(t), *(repr(c[k]) for c in columns)])
        if "mf4" in self.formats and len(times):
            self.mf4.daq_rows(event, times, columns)
        self._maybe_flush()

    def _maybe_flush(self) -> None:
        now = time.monotonic()
        if now - self._last_flush >= self.flush_interval:
            self.flush()
            self._last_flush = now

    def flush(self) -> None:
        self._asc.file.flush()
        self._csv_file.flush()
        for f in self._daq_files.values():
            f.flush()
        for log in self._logs:
            log.flush()

    def write_metadata(self) -> None:
        path = self.dir / "session.json"
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.metadata, indent=1, default=str) + "\n")
        tmp.replace(path)

    def close(self, outcome: dict[str, Any]) -> None:
        """Flush and close both logs, complete the metadata with ``outcome``."""
        self._asc.stop()
        self._csv_file.close()
        for f in self._daq_files.values():
            f.close()
        for log in self._logs:
            log.close()
        if "mf4" in self.formats and self.mf4.error:
            outcome = {**outcome, "mf4_error": self.mf4.error}
        self.metadata.update(outcome, complete=True, frames=self.frames, rows=self.rows)
        self.write_metadata()
