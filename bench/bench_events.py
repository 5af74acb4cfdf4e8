"""Benchmark of MIL with events: events per second, and an event's cost in solver steps.

Run:  .venv/bin/python bench/bench_events.py [--repeats N]

1. ``coulomb_slip`` (Coulomb friction without stiction) from rest to its chattering
   error: 50 back-to-back state events, each located, iterated and followed by a solver
   restart; reported as events per second of CPU time.
2. ``stick_slip`` over 5 s (15 mode changes) and ``bouncing_ball`` over 3.5 s (9
   impacts): CPU time per simulated second, and the time of one event against the time
   of one output interval (``dt`` = 1 ms) without events, measured in the same run on the
   same model (``stick_slip`` stuck from the start over one stick phase): the run time
   beyond that baseline, per event, in output intervals (an upper bound of an event's
   cost: it includes the extra solver steps of the sliding phases).

Times are thread CPU time (``time.thread_time``), the best of ``--repeats`` runs, so
preemption on a shared machine does not count; nothing here is asserted.
"""

from __future__ import annotations

import argparse
import time

from mbd.catalog import load
from mbd.event_simulation import ChatteringError, simulate_events
from mbd.models.hybrid import stick_slip
from mbd.simulation import simulate


def best(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.thread_time()
        out = fn()
        times.append(time.thread_time() - t0)
    return min(times), out


def chatter() -> int:
    try:
        simulate(stick_slip(stiction=False), 1.0)
    except ChatteringError as exc:
        return int(str(exc).split(": ")[1].split(" events")[0])
    raise RuntimeError("coulomb_slip did not chatter")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    model = load("stick_slip")

    # the baseline: stuck from the start (x = 0, v = v_belt) for 0.29 s, no event on the way
    def stuck():
        return simulate_events(model, 0.29, x0=[0.0, 0.1], m0={"friction_mode": 0})

    t_base, res = best(stuck, args.repeats)
    base_events = [e for e in res.events if e.kind == "state"]
    per_interval = t_base / len(res.t)
    print(f"baseline stick_slip, no state event: {per_interval * 1e6:.1f} us per 1 ms interval"
          f" ({len(base_events)} events)")  # fmt: skip
    t_chat, n = best(chatter, args.repeats)
    print(f"coulomb_slip to its chattering error: {n} events, {t_chat:.3f} s CPU "
          f"(incl. the slip before), {n / t_chat:.0f} events/s")  # fmt: skip
    for name, stop in (("stick_slip", 5.0), ("bouncing_ball", 3.5)):
        t_run, res = best(lambda name=name, stop=stop: simulate(load(name), stop), args.repeats)
        events = [e for e in res.events if e.kind == "state"]
        extra = (t_run - per_interval * len(res.t)) / max(len(events), 1)
        print(
            f"{name}: {stop:g} s with {len(events)} state events, {t_run / stop:.3f} s CPU per "
            f"simulated s; beyond the stuck baseline, {extra / per_interval:.1f} output "
            "intervals per event (location, iteration, restart and the sliding steps)"
        )


if __name__ == "__main__":
    main()
