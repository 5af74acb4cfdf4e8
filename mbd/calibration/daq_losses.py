"""DAQ samples lost on the way, counted from what the DTOs carry: the target's timestamps.

An mbd target stamps the first ODT of every DAQ sample with its clock (a DWORD in 1 us,
ASAM MCD-1 XCP 1.5, Part 2, "DAQ timestamps"; pyxcp undoes the DWORD's wraps), and its
DTOs carry no counter.  A list with prescaler 1 samples once per period ``P`` of its
event, at a release instant of the period grid, and stamps the sample after the step: a
timestamp is its release plus a delay that is never negative.  So the timestamps' phases
in the period (``t mod P``) lie in one cluster that starts at the grid's phase, as wide
as the spread of the delays, and each sample's slot is the whole number of periods from
that phase.  The slots between the first and the last sample that no sample holds are
the samples lost (the kernel dropped them, or the target did not sample in those ticks:
tripped or skipped by an overrun).

The count is given only where the timestamps prove the slots: the typical step between
samples is one period, the cluster of phases is at most :data:`SLOT_TOLERANCE` periods
wide (the largest gap between phases, around the circle, is the rest), and no two
samples share a slot.  A lock-step target steps when its peer sends, not on the period,
and delays near a period make the slots ambiguous: then the losses are unknown, with the
reason.  Samples lost before the first one that came or after the last cannot be seen in
the packets at all; the target's statistics (``daq_samples``) count those.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["SLOT_TOLERANCE", "DaqLosses", "count_losses"]

#: Widest spread of the timestamps' delays after their release (in periods) that still
#: proves each sample's slot: the gap between one period's samples and the next period's
#: must be clear.
SLOT_TOLERANCE = 0.75


@dataclass(frozen=True)
class DaqLosses:
    """What the timestamps of one DAQ list say: ``measured`` samples came; ``sampled``
    slots from the first to the last (None: unknown, ``reason`` says why)."""

    measured: int
    sampled: int | None
    reason: str = ""

    @property
    def lost(self) -> int | None:
        return None if self.sampled is None else self.sampled - self.measured

    def describe(self) -> str:
        """``measured N of M samples (K lost)``, or ``measured N samples, losses unknown
        (why)``."""
        if self.sampled is None:
            return f"measured {self.measured} samples, losses unknown ({self.reason})"
        return f"measured {self.measured} of {self.sampled} samples ({self.lost} lost)"

    def to_dict(self) -> dict:
        return {
            "measured": self.measured,
            "sampled": self.sampled,
            "lost": self.lost,
            **({"unknown": self.reason} if self.sampled is None else {}),
        }


def count_losses(times: Sequence[float], period: float) -> DaqLosses:
    """Count the samples missing from the period grid of ``times`` (the target's DAQ
    timestamps [s] of one list, in arrival order) for an event of ``period`` seconds."""
    t = np.asarray(times, dtype=float)
    n = len(t)
    if n < 2:
        return DaqLosses(n, None, "fewer than two samples")
    if not (period > 0 and np.all(np.isfinite(t))):
        return DaqLosses(n, None, "no period, or timestamps that are not finite")
    phase = (t - t[0]) / period
    if np.median(np.diff(np.round(phase))) != 1:
        return DaqLosses(
            n,
            None,
            f"the timestamps step by {1e3 * np.median(np.diff(t)):.3g} ms, not the event's "
            f"period of {1e3 * period:.3g} ms: a lock-step target, or a prescaler",
        )
    # the grid's phase: where the cluster of the phases starts, after the largest gap
    frac = np.sort(phase % 1.0)
    gaps = np.diff(frac, append=frac[0] + 1.0)
    widest = int(np.argmax(gaps))
    grid = frac[(widest + 1) % n]
    spread = 1.0 - float(gaps[widest])
    slot = np.floor(phase - grid + 1e-6)
    if spread > SLOT_TOLERANCE or np.any(np.diff(slot) < 1):
        return DaqLosses(
            n,
            None,
            f"the delays of the timestamps after their release spread over {spread:.2f} of "
            f"the event's {1e3 * period:.3g} ms period: too much jitter to prove each slot",
        )
    return DaqLosses(n, int(slot[-1] - slot[0]) + 1)
