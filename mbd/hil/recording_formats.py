"""A HIL recording in the formats of the standard viewers: BLF and MF4, beside ASC.

- ``frames.blf``: every frame, python-can's :class:`can.BLFWriter` (Vector BLF, read by
  CANalyzer/CANoe and ``can.BLFReader``).  At every flush the writer is stopped (its
  header and last container written) and reopened in append mode, so the file on disk is
  always a complete BLF up to the last flush.
- ``recording.mf4``: ASAM MDF 4.10 through asammdf: the raw frames as MDF bus logging
  (channel group ``CAN_DataFrame``, source type bus, bus type CAN, the ASAM field names
  ``CAN_DataFrame.ID``, ``.IDE``, ``.DLC``, ``.DataLength``, ``.DataBytes``, ``.Dir``,
  ``.EDL``, ``.BRS``, ``.ESI``), one channel group per DBC message with its signals
  decoded (``<message>.<signal>``, the DBC's units), on wall time since the recording
  started; the group ``plant`` with the plant simulator's signals and their units on
  simulated time; and with XCP DAQ (``mbd hil --measure``) a group ``xcp_<event>`` per
  DAQ event, its MEASUREMENTs as ``xcp_<event>.<name>`` with the A2L's units on the DAQ
  timestamps (the target's clock).  MDF files are written whole, so a flush writes a new
  file beside the old and renames it over it (atomic: a kill leaves the previous complete
  file).  A rewrite costs the whole file, so rewrites are spaced by at least
  ``min_interval`` and a quarter of the time recorded so far (total work linear in the
  file's size); a kill loses at most that much.  Conversion and writing run on a thread
  of their own, off the plant loop.

Reference: ASAM MDF 4.1 (bus logging: ASAM MDF 4 Associated Standard "Bus Logging").

Example
-------
>>> log = Mf4Log("rec/recording.mf4", database, ["x", "y"], {"x": "rad"})  # doctest: +SKIP
"""

from __future__ import annotations

import os
import queue
import threading
import time
from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from mbd.errors import MbdError

__all__ = ["FORMATS", "BlfLog", "Mf4Log", "RecordingFormatError", "parse_formats"]

FORMATS = ("asc", "blf", "mf4")
CAN_FRAME_DTYPE = np.dtype(
    [
        ("CAN_DataFrame.BusChannel", "<u1"),
        ("CAN_DataFrame.ID", "<u4"),
        ("CAN_DataFrame.IDE", "<u1"),
        ("CAN_DataFrame.DLC", "<u1"),
        ("CAN_DataFrame.DataLength", "<u1"),
        ("CAN_DataFrame.DataBytes", "<u1", (64,)),
        ("CAN_DataFrame.Dir", "<u1"),  # 0 received, 1 sent
        ("CAN_DataFrame.EDL", "<u1"),  # CAN FD frame
        ("CAN_DataFrame.BRS", "<u1"),
        ("CAN_DataFrame.ESI", "<u1"),
    ]
)


class RecordingFormatError(MbdError, ValueError):
    """A recording format that is not one of :data:`FORMATS`."""


def parse_formats(text: str) -> tuple[str, ...]:
    """``asc,blf,mf4`` (any of them, comma separated) as a tuple, ``asc`` always included:
    the session's own report reads the ASC log."""
    names = [t.strip().lower() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in FORMATS]
    if bad or not names:
        raise RecordingFormatError(
            f"recording formats {text!r}: {', '.join(bad) or 'empty'}; choose from "
            f"{', '.join(FORMATS)} (comma separated, e.g. asc,blf,mf4)"
        )
    return tuple(f for f in FORMATS if f in names or f == "asc")


class BlfLog:
    """Frames into a BLF file, complete on disk after every :meth:`flush`."""

    def __init__(self, path: str | Path) -> None:
        import can

        self.path = Path(path)
        self._can = can
        self._writer = can.BLFWriter(str(self.path))

    def frame(self, msg) -> None:
        self._writer.on_message_received(msg)

    def flush(self) -> None:
        self._writer.stop()  # writes the last container and the header's counts
        self._writer = self._can.BLFWriter(str(self.path), append=True)

    def close(self) -> None:
        self._writer.stop()


class Mf4Log:
    """Frames, decoded signals and plant rows into an MF4 file, rewritten while recording.

    Parameters
    ----------
    path:
        The MF4 file.
    database:
        The cantools database of the bus: frames of its messages are decoded into channels.
    signal_names, units:
        The plant's recorded signals (in row order) and their units.
    min_interval:
        Shortest wall time between two rewrites of the file [s].
    daq:
        XCP DAQ recorded beside: per event, the measured names and their units.
    """

    def __init__(
        self,
        path: str | Path,
        database,
        signal_names: Sequence[str],
        units: Mapping[str, str],
        *,
        min_interval: float = 1.0,
        daq: Mapping[str, Mapping[str, str]] | None = None,
    ) -> None:
        from asammdf import MDF, Signal
        from asammdf.blocks import v4_constants as v4c
        from asammdf.blocks.source_utils import Source

        self.path = Path(path)
        self.min_interval = min_interval
        self.t0 = time.time()
        self._mdf = MDF(version="4.10")
        self._mdf.header.start_time = datetime.fromtimestamp(self.t0, timezone.utc)
        self._mdf.header.comment = "mbd HIL recording: bus frames on wall time, plant on sim time"
        bus = Source("CAN", "CAN", "mbd HIL bus", v4c.SOURCE_BUS, v4c.BUS_TYPE_CAN)
        empty = np.array([], dtype="<f8")
        self._mdf.append(
            Signal(
                name="CAN_DataFrame",
                samples=np.array([], dtype=CAN_FRAME_DTYPE),
                timestamps=empty,
                source=bus,
            ),
            acq_name="CAN_DataFrame",
            comment="raw CAN frames (MDF bus logging)",
        )
        self._messages: dict[tuple[int, bool], tuple[int, Any, list[str]]] = {}
        for msg in database.messages:
            names = [s.name for s in msg.signals]
            if not names:
                continue
            self._mdf.append(
                [
                    Signal(
                        name=f"{msg.name}.{s.name}",
                        samples=empty,
                        timestamps=empty,
                        unit=s.unit or "",
                        comment=s.comment or "",
                    )
                    for s in msg.signals
                ],
                acq_name=msg.name,
                comment=f"signals of frame 0x{msg.frame_id:x} decoded with the DBC",
                common_timebase=True,
            )
            index = len(self._mdf.groups) - 1
            self._messages[(msg.frame_id, bool(msg.is_extended_frame))] = (index, msg, names)
        self._mdf.append(
            [
                Signal(name=n, samples=empty, timestamps=empty, unit=units.get(n, ""))
                for n in signal_names
            ],
            acq_name="plant",
            comment="plant simulator signals; time is simulated time [s]",
            common_timebase=True,
        )
        self._plant_group = len(self._mdf.groups) - 1
        self._daq_groups: dict[str, int] = {}
        for event, names in (daq or {}).items():
            self._mdf.append(
                [
                    Signal(name=f"xcp_{event}.{n}", samples=empty, timestamps=empty, unit=unit)
                    for n, unit in names.items()
                ],
                acq_name=f"xcp_{event}",
                comment=f"XCP DAQ on event '{event}'; time is the target's DAQ timestamp [s]",
                common_timebase=True,
            )  # fmt: skip
            self._daq_groups[event] = len(self._mdf.groups) - 1
        self._daq: list[tuple[int, np.ndarray, np.ndarray]] = []
        self._n_signals = len(signal_names)
        self._frames: list[tuple] = []
        self._rows: list[tuple[float, np.ndarray]] = []
        self._queue: queue.Queue = queue.Queue()
        self._last_save = time.monotonic()
        self._started = self._last_save
        self.error: str | None = None
        self._save()  # an empty but valid file from the start
        self._thread = threading.Thread(target=self._work, name="mf4-writer", daemon=True)
        self._thread.start()

    def frame(self, msg) -> None:
        self._frames.append(
            (
                msg.timestamp,
                msg.arbitration_id,
                msg.is_extended_id,
                bytes(msg.data),
                msg.is_rx,
                msg.is_fd,
                msg.bitrate_switch,
                msg.error_state_indicator,
                msg.dlc,
            )
        )

    def row(self, t: float, values: np.ndarray) -> None:
        self._rows.append((t, np.array(values, dtype=float)))

    def daq_rows(self, event: str, times, columns) -> None:
        """DAQ samples of ``event``: target times [s], one column per measured name."""
        self._daq.append(
            (self._daq_groups[event], np.array(times, dtype="<f8"), np.array(columns, "<f8"))
        )

    def flush(self) -> None:
        """Hand what was recorded since the last flush to the writer thread."""
        if self._frames or self._rows or self._daq:
            self._queue.put((self._frames, self._rows, self._daq, False))
            self._frames, self._rows, self._daq = [], [], []

    def close(self) -> None:
        """Write everything and the final file; wait for the writer thread."""
        self._queue.put((self._frames, self._rows, self._daq, True))
        self._frames, self._rows, self._daq = [], [], []
        self._thread.join()
        self._mdf.close()

    # -- writer thread ---------------------------------------------------------------
    def _work(self) -> None:
        while True:
            frames, rows, daq, last = self._queue.get()
            try:
                self._extend(frames, rows)
                for group, t, columns in daq:
                    self._mdf.extend(group, [(t, None), *((c, None) for c in columns)])
                now = time.monotonic()
                due = max(self.min_interval, 0.25 * (now - self._started))
                if last or now - self._last_save >= due:
                    self._save()
                    self._last_save = time.monotonic()
            except Exception as exc:  # asammdf raises many types; the session must go on
                self.error = self.error or f"MF4 recording {self.path}: {exc}"
            if last:
                return

    def _extend(self, frames: list[tuple], rows: list[tuple[float, np.ndarray]]) -> None:
        import can

        if frames:
            ts = np.array([f[0] - self.t0 for f in frames], dtype="<f8")
            rec = np.zeros(len(frames), dtype=CAN_FRAME_DTYPE)
            decoded: dict[int, tuple[list[float], list[list[float]]]] = {}
            for i, (t, fid, ext, data, rx, fd, brs, esi, dlc) in enumerate(frames):
                r = rec[i]
                r["CAN_DataFrame.BusChannel"] = 1
                r["CAN_DataFrame.ID"] = fid
                r["CAN_DataFrame.IDE"] = ext
                r["CAN_DataFrame.DLC"] = can.util.len2dlc(len(data)) if fd else dlc
                r["CAN_DataFrame.DataLength"] = len(data)
                r["CAN_DataFrame.DataBytes"][: len(data)] = np.frombuffer(data, dtype="<u1")
                r["CAN_DataFrame.Dir"] = 0 if rx else 1
                r["CAN_DataFrame.EDL"] = fd
                r["CAN_DataFrame.BRS"] = brs
                r["CAN_DataFrame.ESI"] = esi
                entry = self._messages.get((fid, bool(ext)))
                if entry is None:
                    continue
                group, msg, names = entry
                try:
                    values = msg.decode(data, decode_choices=False, scaling=True)
                except Exception:  # a corrupted frame (fault injection) stays raw only
                    continue
                times, samples = decoded.setdefault(group, ([], []))
                times.append(t - self.t0)
                samples.append([float(values[n]) for n in names])
            self._mdf.extend(0, [(ts, None), (rec, None)])
            for group, (times, samples) in decoded.items():
                cols = np.array(samples, dtype="<f8").T
                self._mdf.extend(
                    group, [(np.array(times, dtype="<f8"), None), *((c, None) for c in cols)]
                )
        if rows:
            t = np.array([r[0] for r in rows], dtype="<f8")
            data = np.array([r[1] for r in rows], dtype="<f8").reshape(len(rows), -1)
            self._mdf.extend(
                self._plant_group, [(t, None), *((data[:, j], None) for j in range(data.shape[1]))]
            )

    def _save(self) -> None:
        tmp = self.path.with_name(f".{self.path.stem}.partial.mf4")
        written = Path(self._mdf.save(tmp, overwrite=True, compression=0))
        os.replace(written, self.path)
