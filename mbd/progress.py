"""Progress of long work on a terminal: one line on stderr, rewritten at most twice a second.

Long loops (simulations, SIL sweeps) report through :class:`Progress`; it prints only when
stderr is a terminal, so logs and pipes stay clean, and costs one clock read per update.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """``Progress(total, "simulate dc_motor", unit="s")``; ``update(done)``; ``close()``.

    Shows ``label: done / total unit (pct %), eta`` when ``stream`` is a terminal and the
    work has lasted longer than ``after`` seconds (short work prints nothing).
    """

    def __init__(
        self,
        total: float,
        label: str,
        *,
        unit: str = "",
        stream: TextIO | None = None,
        after: float = 1.0,
    ) -> None:
        self.total, self.label, self.unit = float(total), label, unit
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.monotonic()
        self.next = self.t0 + after
        self.shown = False

    def update(self, done: float) -> None:
        """Report ``done`` of ``total`` (cheap when nothing is printed)."""
        if not self.enabled:
            return
        now = time.monotonic()
        if now < self.next:
            return
        self.next = now + 0.5
        frac = min(max(done / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        eta = (now - self.t0) * (1 - frac) / frac if frac > 0 else float("inf")
        left = f", {eta:.0f} s left" if eta < 1e7 else ""
        unit = f" {self.unit}" if self.unit else ""
        self.stream.write(
            f"\r{self.label}: {done:.6g} / {self.total:.6g}{unit} ({100 * frac:.1f} %){left}"
            " (Ctrl-C stops)\x1b[K"
        )
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        """End the progress line (if one was shown)."""
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False
