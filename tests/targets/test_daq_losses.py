"""Lost DAQ samples counted from the target's timestamps (mbd.calibration.daq_losses), on
timestamp series whose losses are known by construction: release instants of a 10 ms
grid, each stamped after a delay that is never negative, some slots dropped."""

from __future__ import annotations

import numpy as np
import pytest

from mbd.calibration.daq_losses import count_losses

P = 0.01


def _stamps(n: int, dropped, delay_spread: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * P + 3e-4 + rng.uniform(0, delay_spread * P, n)
    keep = np.setdiff1d(np.arange(n), dropped)
    return t[keep] - t[keep[0]]  # pyxcp counts from the list's first sample


@pytest.mark.parametrize("spread", [0.0, 0.3, 0.85])
def test_the_gaps_of_the_period_grid_are_the_samples_lost(spread):
    dropped = [*range(50, 130), 200, 201, 377]
    losses = count_losses(_stamps(400, dropped, spread), P)
    assert (losses.measured, losses.sampled, losses.lost) == (400 - 83, 400, 83)
    assert losses.describe() == "measured 317 of 400 samples (83 lost)"


def test_a_lossless_series_loses_nothing():
    assert count_losses(_stamps(1000, [], 0.5, seed=3), P).lost == 0


def test_a_few_late_wake_ups_do_not_move_the_grid():
    """Most samples on time, a few 0.5 to 0.85 periods late (hiccups of a loaded machine):
    the grid's phase stays where the on-time samples are."""
    t = np.arange(500) * P + 2e-4
    late = [7, 90, 91, 250, 333, 499]
    t[late] += np.linspace(0.5, 0.85, len(late)) * P
    keep = np.setdiff1d(np.arange(500), [100, 101, 102, 400])
    assert (
        count_losses(t[keep] - t[keep[0]], P).describe() == "measured 496 of 500 samples (4 lost)"
    )


def test_a_lock_step_cadence_gives_no_count():
    """Steps every 2.3 ms (a peer stepping a lock-step target), or exactly every second
    period: the timestamps do not follow the event's period, so no loss is claimed."""
    for step in (0.0023, 2 * P):
        losses = count_losses(np.arange(300) * step, P)
        assert losses.sampled is None and losses.lost is None
        assert "losses unknown (the timestamps step by" in losses.describe()


def test_jitter_near_a_period_gives_no_count_rather_than_a_wrong_one():
    """Delays spread over whole periods: a late sample could stand in the next one's slot."""
    losses = count_losses(_stamps(400, [10, 11], 1.3, seed=1), P)
    assert losses.lost is None and "too much jitter" in losses.describe()
    assert (
        count_losses([0.0], P).describe()
        == "measured 1 samples, losses unknown (fewer than two samples)"
    )
