"""Running a pipeline as named steps: progress, timings, artefacts, and stopping cleanly.

Each step prints ``[k/N] title ...`` and then ``ok``/``FAILED``/``interrupted`` with its
wall time.  A failing step stops the run with its message; an interrupt (Ctrl-C) stops it
too.  Either way every step's record, including the one that stopped, is kept and the
report is still written, marked incomplete.
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from mbd.errors import MbdError

__all__ = ["Pipeline", "StepFailed", "StepRecord"]


class StepFailed(MbdError):
    """A step that ran and whose check did not hold (a SIL mismatch, an FMU fmpy rejects,
    a loop not proved stable, a tracking error above its bound)."""


@dataclass
class StepRecord:
    """What one step did: status, time, files it produced and numbers worth reporting."""

    key: str
    title: str
    status: str = "pending"  # pending | ok | failed | interrupted | skipped
    seconds: float = 0.0
    artefacts: dict[str, str] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    error: str | None = None


class Pipeline:
    """Runs steps in order into ``out``; ``records`` keeps each step's :class:`StepRecord`."""

    def __init__(
        self,
        out: Path,
        steps: list[tuple[str, str, Callable[[StepRecord], None]]],
        *,
        echo: Callable[[str], None] = print,
    ) -> None:
        self.out, self.steps, self.echo = out, steps, echo
        self.records = [StepRecord(key, title) for key, title, _ in steps]
        self.started = time.time()
        self.total_seconds = 0.0

    @property
    def complete(self) -> bool:
        return all(r.status in ("ok", "skipped") for r in self.records)

    def run(self) -> bool:
        """Run every step; False when one failed or the run was interrupted."""
        self.out.mkdir(parents=True, exist_ok=True)
        t_all = time.perf_counter()
        n = len(self.steps)
        try:
            for k, ((key, title, fn), rec) in enumerate(zip(self.steps, self.records), 1):
                self.echo(f"[{k}/{n}] {title} ...")
                t0 = time.perf_counter()
                try:
                    fn(rec)
                    rec.status = "ok" if rec.status == "pending" else rec.status
                except KeyboardInterrupt:
                    rec.status, rec.error = "interrupted", "interrupted by the user (Ctrl-C)"
                    raise
                except Exception as exc:  # noqa: BLE001 - any failure stops the run, reported
                    rec.status = "failed"
                    rec.error = f"{type(exc).__name__}: {exc}"
                    (self.out / f"{key}.traceback.txt").write_text(traceback.format_exc())
                finally:
                    rec.seconds = time.perf_counter() - t0
                    self._save()
                detail = f" ({rec.error})" if rec.error else ""
                self.echo(f"      {rec.status} in {rec.seconds:.1f} s{detail}")
                if rec.status == "failed":
                    self.echo(f"stopped at step '{key}'; what was produced so far is in {self.out}")
                    return False
            return True
        except KeyboardInterrupt:
            self.echo(f"interrupted; what was produced so far is in {self.out}")
            return False
        finally:
            self.total_seconds = time.perf_counter() - t_all
            self._save()

    def _save(self) -> None:
        data = {
            "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(self.started)),
            "complete": self.complete,
            "total_seconds": self.total_seconds,
            "steps": [asdict(r) for r in self.records],
        }
        (self.out / "steps.json").write_text(json.dumps(data, indent=1, default=str) + "\n")
