"""Real-time scheduling of the plant loop of a HIL session.

A real HIL plant must not be starved by the rest of the machine.  :class:`PlantScheduling`
puts the thread that runs the plant loop under ``SCHED_FIFO`` (sched(7)) for the length of
the loop, where the kernel permits it, and removes what else stalls a real-time Python
loop:

- **other processes**: ``SCHED_FIFO`` at the requested priority, below the target's
  (80 by default) so that on a shared core the controller preempts the plant, as it
  would on its own ECU;
- **page faults**: ``mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)`` (mlockall(2)):
  the pages the loop has touched stay resident; ``MCL_ONFAULT`` locks the rest only when
  first touched, so that the whole of CasADi and NumPy is not made resident at once;
- **the garbage collector**: ``gc.freeze()`` moves every object that exists before the
  loop into the permanent generation, so that a full collection during the loop scans
  only the few objects the loop made (the loop makes no reference cycles, and collection
  stays on, so a cycle could not grow memory);
- **the GIL**: another thread of the process (the target's stderr reader, the MF4
  writer, a sampler) that holds the GIL when the loop wakes makes it wait up to the
  interpreter's switch interval (5 ms by default); the interval is lowered to a tenth of
  the period for the loop (at least 50 us);
- **the target's CPU**: with the target pinned (``--cpu N``), the plant thread is kept on
  the other CPUs.

The measures after the first come with SCHED_FIFO only: where the kernel refuses it,
the loop runs exactly as at priority 0.  Nothing is silent: :meth:`PlantScheduling.report`
says what was requested, what was obtained and, for each measure refused, the kernel's
reason (``summary.json``, ``timing.plant.scheduling``).  Everything is undone when the
loop ends.

A ``SCHED_FIFO`` thread that never sleeps would take its CPU from every normal process.
The plant loop sleeps until each deadline (:class:`mbd.hil.plant.Pacer`); a plant that
cannot keep up does not: :meth:`PlantScheduling.guard` returns it to normal scheduling
when it slept less than :data:`MIN_SLEEP_SHARE` of a :data:`GUARD_WINDOW_S` window (the
reason is in the report), beside the kernel's own bound (``sched_rt_runtime_us``, 95 % of
each second by default).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import gc
import os
import sys
import time
from typing import Any

__all__ = [
    "GUARD_WINDOW_S",
    "MIN_SLEEP_SHARE",
    "PLANT_PRIORITY_REALTIME",
    "PlantScheduling",
    "default_plant_priority",
]

#: The plant loop's SCHED_FIFO priority of a real-time session by default: below the
#: target's default of 80.
PLANT_PRIORITY_REALTIME = 70
#: A SCHED_FIFO plant that sleeps less than this share of a window goes back to normal
#: scheduling (it cannot keep up, and would otherwise hold its CPU).
MIN_SLEEP_SHARE = 0.1
GUARD_WINDOW_S = 1.0
_MIN_SWITCH_INTERVAL_S = 50e-6

# sys/mman.h (Linux, all architectures mbd targets)
_MCL_CURRENT, _MCL_FUTURE, _MCL_ONFAULT = 1, 2, 4


def default_plant_priority(lockstep: bool) -> int:
    """The plant's priority when none is given: SCHED_FIFO in real time, normal
    scheduling in lock-step (the plant waits for the controller, timing changes nothing)."""
    return 0 if lockstep else PLANT_PRIORITY_REALTIME


_FIFO_HINT = (
    "needs CAP_SYS_NICE in the initial user namespace, or an RLIMIT_RTPRIO of at least "
    "the priority: ulimit -r"
)
_MLOCK_HINT = "needs CAP_IPC_LOCK or an RLIMIT_MEMLOCK above the process size: ulimit -l"


def _reason(code: int, hint: str = "", *, when: tuple[int, ...] = (errno.EPERM,)) -> str:
    """``EPERM: Operation not permitted (hint)``, the hint for the errors in ``when``."""
    name = errno.errorcode.get(code, str(code))
    return f"{name}: {os.strerror(code)}" + (f" ({hint})" if hint and code in when else "")


def _libc():
    return ctypes.CDLL(None, use_errno=True)


class PlantScheduling:
    """The real-time setup of the calling thread while the plant loop runs (a context
    manager: ``with PlantScheduling(70, period=1e-3) as rt: ...``).

    Parameters
    ----------
    priority:
        SCHED_FIFO priority 1..99; 0 leaves the thread at normal scheduling and changes
        nothing else.
    period:
        The loop's period [s] (for the GIL switch interval).
    avoid_cpu:
        The target's CPU (``--cpu``): the loop thread runs on the others, if any.
    """

    def __init__(self, priority: int, *, period: float, avoid_cpu: int | None = None) -> None:
        if not 0 <= priority <= 99:
            raise ValueError(f"plant priority {priority} is not in 0..99")
        self.requested = int(priority)
        self.period = float(period)
        self.avoid_cpu = avoid_cpu
        self.policy = "SCHED_OTHER"
        self.priority = 0
        self.refused: str | None = None
        self.memory_locked = False
        self.memory_refused: str | None = None
        self.cpus: list[int] | None = None  # the loop thread's CPUs when changed
        self.cpu_refused: str | None = None
        self.gc_frozen = False
        self.switch_interval: float | None = None
        self.demoted: str | None = None
        self.obtained = 0  # the SCHED_FIFO priority the loop got (0: none)
        self._undo = contextlib.ExitStack()
        self._window_start = 0
        self._window_slept = 0

    @property
    def active(self) -> bool:
        """The thread runs under SCHED_FIFO now."""
        return self.policy == "SCHED_FIFO"

    # -- setup and teardown ---------------------------------------------------------------
    def __enter__(self) -> PlantScheduling:
        if self.requested == 0:
            return self
        try:
            self._enter()
        except BaseException:
            self._undo.close()
            raise
        return self

    def __exit__(self, *exc_info) -> None:
        self._undo.close()

    def _enter(self) -> None:
        try:
            # pid 0: the calling thread (sched_setscheduler(2) acts on one thread on Linux)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.requested))
        except OSError as exc:  # the loop runs as at priority 0: nothing else changed
            why = _reason(exc.errno, _FIFO_HINT)
            self.refused = f"SCHED_FIFO priority {self.requested} refused: {why}"
            return
        self.policy, self.priority = "SCHED_FIFO", self.requested
        self.obtained = self.requested
        self._undo.callback(self._normal)
        self._window_start = time.monotonic_ns()
        self._pin()
        self._lock_memory()
        gc.freeze()  # objects made so far are never scanned again while the loop runs
        self.gc_frozen = True
        self._undo.callback(gc.unfreeze)
        old = sys.getswitchinterval()
        self.switch_interval = min(old, max(self.period / 10, _MIN_SWITCH_INTERVAL_S))
        sys.setswitchinterval(self.switch_interval)
        self._undo.callback(sys.setswitchinterval, old)

    def _pin(self) -> None:
        if self.avoid_cpu is None:
            return
        try:
            old = os.sched_getaffinity(0)
            others = old - {self.avoid_cpu}
            if not others:
                self.cpu_refused = (
                    f"the target's CPU {self.avoid_cpu} is the only one this thread may use; "
                    "the plant shares it"
                )
                return
            os.sched_setaffinity(0, others)
        except OSError as exc:
            self.cpu_refused = f"sched_setaffinity: {_reason(exc.errno)}"
            return
        self.cpus = sorted(others)
        self._undo.callback(os.sched_setaffinity, 0, old)

    def _lock_memory(self) -> None:
        libc = _libc()
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE | _MCL_ONFAULT) != 0:
            code = ctypes.get_errno()
            why = _reason(code, _MLOCK_HINT, when=(errno.ENOMEM, errno.EPERM))
            self.memory_refused = f"mlockall: {why}"
            return
        self.memory_locked = True
        self._undo.callback(libc.munlockall)

    def _normal(self) -> None:
        if self.active:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            self.policy, self.priority = "SCHED_OTHER", 0

    # -- while the loop runs --------------------------------------------------------------
    def guard(self, slept_ns: int, now_ns: int | None = None) -> str | None:
        """Count ``slept_ns`` the loop slept; at the end of each window, return the thread
        to normal scheduling if it slept less than :data:`MIN_SLEEP_SHARE` of it.  The
        reason when it did so (once), else None."""
        if not self.active:
            return None
        self._window_slept += slept_ns
        now = time.monotonic_ns() if now_ns is None else now_ns
        span = now - self._window_start
        if span < GUARD_WINDOW_S * 1e9:
            return None
        share = self._window_slept / span
        self._window_start, self._window_slept = now, 0
        if share >= MIN_SLEEP_SHARE:
            return None
        self._normal()
        self.demoted = (
            f"the plant slept {share * 100:.1f} % of {span * 1e-9:.2f} s (less than "
            f"{MIN_SLEEP_SHARE * 100:g} %): it cannot keep up, and back at normal scheduling "
            "it no longer holds its CPU"
        )
        return self.demoted

    def report(self) -> dict[str, Any]:
        """What was requested and obtained, and why not where refused (``summary.json``)."""
        return {
            "requested_priority": self.requested,
            "policy": "SCHED_FIFO" if self.obtained else "SCHED_OTHER",
            "priority": self.obtained,
            "sched_fifo": self.obtained > 0,
            "refused": self.refused,
            "demoted": self.demoted,
            "mlockall": self.memory_locked,
            "mlockall_refused": self.memory_refused,
            "cpus": self.cpus,
            "cpu_refused": self.cpu_refused,
            "gc_frozen": self.gc_frozen,
            "switch_interval_s": self.switch_interval,
        }
