"""DAQ samples lost on the way, counted from what the DTOs carry: the target's timestamps.

An mbd target stamps the first ODT of every DAQ sample with its clock (a DWORD in 1 us,
ASAM MCD-1 XCP 1.5, Part 2, "DAQ timestamps"; pyxcp undoes the DWORD's wraps), and its
DTOs carry no counter.  A list with prescaler 1 samples once per period ``P`` of its
event, at a release instant of the period grid, and stamps the sample after the step: a
timestamp is its release plus a delay that is never negative.  Given the grid's phase
``phi``, a sample's slot is the whole number of periods from it and its delay the rest;
the slots between the first and the last sample that no sample holds are the samples
lost (the kernel dropped them, or the target did not sample in those ticks: tripped, or
skipped by an overrun).

The phase is not known, so it is tried where the samples' own phases (``t mod P``) say
it is: at the start of their densest tenth of a period (the samples that came on time),
and after their widest gaps (the grid's phase starts the cluster of phases; late
wake-ups can open a wider gap inside it).  A phase fits when every delay is below
:data:`SLOT_TOLERANCE` periods and no two samples share a slot (a sample pushed into the
wrong period collides with its neighbour's).  So the count rests on one assumption,
which the packets cannot check: a sample's delay after its release is below a period.
The target keeps it where it matters: a step that ends after the next release is an
overrun, and its default policy passes over the ticks already due, so a sample that
lands in the next slot leaves its own empty and the count stays the same.  Of the
phases that fit, the grid's is the one with the smallest typical (median) delay: most
samples come on time.  The count is given only when the typical step between samples
is one period and no other phase that fits about as well gives another count.  A
lock-step target steps when its peer sends, not on the period, and jitter can leave the
slots ambiguous: then the losses are unknown, with the reason.  Samples lost before the
first one that came or after the last cannot be seen in the packets at all; the
target's statistics (``daq_samples``) count those.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["PHASES_TRIED", "SLOT_TOLERANCE", "DaqLosses", "count_losses"]

#: Largest delay of a timestamp after its release (in periods) taken as that slot's:
#: nearer a whole period a sample could be the next slot's, stamped early, which the
#: target never does and a wrong phase of the grid would make it seem.
SLOT_TOLERANCE = 0.98
#: Grid phases tried after the widest gaps between the samples' phases (and one at the
#: start of their densest tenth of a period).
PHASES_TRIED = 8
_DENSE_WINDOW = 0.1  # periods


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
    frac = np.sort(phase % 1.0)
    gaps = np.diff(frac, append=frac[0] + 1.0)  # gaps[j]: from frac[j] to the next phase
    around = np.concatenate([frac, frac + 1.0])
    in_window = np.searchsorted(around, frac + _DENSE_WINDOW) - np.arange(n)
    tried = [frac[int(np.argmax(in_window))]]
    tried += [frac[(j + 1) % n] for j in np.argsort(gaps)[::-1][:PHASES_TRIED]]
    fits = []  # (median delay, count) of each phase that fits
    for grid in tried:
        since = phase - grid
        slot = np.floor(since + 1e-9)  # that sample's own delay is 0, not 1 - rounding
        delay = since - slot
        if np.max(delay) < SLOT_TOLERANCE and np.all(np.diff(slot) >= 1):
            fits.append((float(np.median(delay)), int(slot[-1] - slot[0]) + 1))
    # the grid is where the samples that came on time are: the fit with the smallest
    # typical delay, unless another about as near gives another count
    fits.sort()
    rivals = {c for d, c in fits if d <= fits[0][0] + _DENSE_WINDOW}
    if len(rivals) != 1:
        why = "no phase of the grid" if not fits else "more than one phase of the grid"
        return DaqLosses(
            n,
            None,
            f"{why} puts every sample in a slot of its own within {SLOT_TOLERANCE} of the "
            f"event's {1e3 * period:.3g} ms period after its release: too much jitter",
        )
    return DaqLosses(n, fits[0][1])
