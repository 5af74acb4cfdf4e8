"""Simulation results as an ASAM MDF 4 file (``mbd simulate --out run.mf4``, the MIL and
SIL runs of ``mbd sil --report``).

One channel group per result (``<model>``; the SIL report's ``MIL`` and ``SIL``) on the
result's time grid (the master channel ``time``, seconds): every signal of the run as a
float64 channel with its unit, so asammdf, CANape or any MDF viewer shows the run beside
a HIL recording (:mod:`mbd.hil.recording_formats`).

Reference: ASAM MDF 4.1 (channel groups, master channel, conversion-free float channels).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from mbd.simulation import SimulationResult
from mbd.system import ModelError

__all__ = ["write_mf4", "write_results_mf4"]


def write_mf4(result: SimulationResult, path: str | Path) -> Path:
    """Write ``result`` to ``path`` (an ``.mf4`` file), atomically; returns the path.

    Raises
    ------
    ModelError
        When a signal's samples do not match the time grid.
    """
    return write_results_mf4(
        {result.model: result}, path, comment=f"mbd simulation of model '{result.model}'"
    )


def write_results_mf4(
    results: Mapping[str, SimulationResult], path: str | Path, *, comment: str
) -> Path:
    """Write each result of ``results`` as the channel group named by its key to ``path``
    (an ``.mf4`` file), atomically; returns the path.

    Raises
    ------
    ModelError
        When a signal's samples do not match the time grid.
    """
    from asammdf import MDF, Signal

    path = Path(path)
    groups = []
    for group, result in results.items():
        t = np.asarray(result.t, dtype="<f8")
        signals = []
        for name, values in result.signals.items():
            v = np.asarray(values, dtype="<f8")
            if v.shape != t.shape:
                raise ModelError(
                    f"simulation of '{result.model}': signal '{name}' has {v.size} samples "
                    f"for {t.size} time points; it cannot be written to MF4"
                )
            signals.append(Signal(v, t, name=name, unit=result.units.get(name, "")))
        groups.append((group, signals, json.dumps(result.meta, default=str)[:4000]))
    mdf = MDF(version="4.10")
    mdf.header.comment = comment
    try:
        for group, signals, meta in groups:
            mdf.append(signals, acq_name=group, comment=meta, common_timebase=True)
        tmp = path.with_name(f".{path.stem}.partial.mf4")
        written = Path(mdf.save(tmp, overwrite=True, compression=2))
        os.replace(written, path)
    finally:
        mdf.close()
    return path
