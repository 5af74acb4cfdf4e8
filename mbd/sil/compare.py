"""Back-to-back comparison of two runs, signal by signal, sample by sample, and of what
the controller's guard (:mod:`mbd.guard`) did in each."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from mbd.guard import COUNTER_DESCRIPTIONS, GuardCounts
from mbd.sil.scenario import Scenario
from mbd.simulation import SimulationResult

__all__ = ["GuardVerdict", "SignalVerdict", "compare_guards", "compare_runs"]


@dataclass(frozen=True)
class SignalVerdict:
    """How one signal of the SIL run compares with the MIL run.

    ``max_rel`` is the largest difference divided by the signal's largest magnitude in
    the MIL run (so a signal that crosses zero has a meaningful relative error).
    """

    name: str
    kind: str  # "output" or "state"
    passed: bool
    max_abs: float
    max_rel: float
    worst_time: float
    mil_at_worst: float
    sil_at_worst: float
    bound: float
    tol_abs: float
    tol_rel: float
    samples: int

    def to_dict(self) -> dict:
        return asdict(self)


def compare_runs(
    mil: SimulationResult,
    sil: SimulationResult,
    signals: Sequence[tuple[str, str]],
    scenario: Scenario,
    sample_index: np.ndarray,
) -> list[SignalVerdict]:
    """Compare ``signals`` (name, kind) of both runs at the samples ``sample_index``."""
    verdicts = []
    for name, kind in signals:
        a, b = mil[name][sample_index], sil[name][sample_index]
        t = mil.t[sample_index]
        diff = np.abs(a - b)
        finite = np.isfinite(a) & np.isfinite(b)
        diff = np.where(finite, diff, np.inf)
        k = int(np.argmax(diff))
        scale = float(np.max(np.abs(a[np.isfinite(a)]), initial=0.0))
        tol = scenario.tolerance_for(name)
        bound = tol.bound(scale)
        max_abs = float(diff[k])
        verdicts.append(
            SignalVerdict(
                name=name,
                kind=kind,
                passed=bool(np.all(diff <= bound)),
                max_abs=max_abs,
                max_rel=max_abs / scale if scale > 0 else (0.0 if max_abs == 0 else np.inf),
                worst_time=float(t[k]),
                mil_at_worst=float(a[k]),
                sil_at_worst=float(b[k]),
                bound=bound,
                tol_abs=tol.abs,
                tol_rel=tol.rel,
                samples=int(len(sample_index)),
            )
        )
    return verdicts


@dataclass(frozen=True)
class GuardVerdict:
    """One counter of the controller's guard in both runs.

    The model and the generated code apply the same rules to the same inputs, so each
    rule must have fired equally often in both; a count that differs means the two took
    different branches (a range, fallback or safe value that differs, or a value that is
    finite in one and not in the other), whatever the signals show.
    """

    name: str  # a field of mbd.guard.GuardCounts
    mil: int
    sil: int

    @property
    def passed(self) -> bool:
        return self.mil == self.sil

    @property
    def description(self) -> str:
        return COUNTER_DESCRIPTIONS[self.name]

    @property
    def message(self) -> str:
        """One line for people: the counter, what it counts, both counts."""
        return (
            f"guard counter '{self.name}' ({self.description}): {self.sil} in the generated "
            f"code, {self.mil} in the model"
        )

    def to_dict(self) -> dict:
        return {
            **asdict(self),
            "passed": self.passed,
            "description": self.description,
            "message": self.message,
        }


def compare_guards(mil: GuardCounts, sil: GuardCounts) -> list[GuardVerdict]:
    """The guard's counts of the MIL run against those of the SIL run, counter by counter."""
    return [GuardVerdict(k, int(n), int(getattr(sil, k))) for k, n in asdict(mil).items()]
