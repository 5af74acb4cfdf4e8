"""Benchmark of the vehicle library: path planning and MIL simulation speed.

Run: ``.venv/bin/python bench/bench_vehicles.py``.  Prints, for the same random queries,
the time per Reeds-Shepp query of :mod:`mbd.models.vehicles.paths` against the
``rsplan`` package (baseline, measured in this run; skipped if not installed), the time
per Dubins query, and the real-time factor of MIL runs of ``diff_drive_tracking`` and
``eps`` (simulated seconds per wall-clock second).
"""

from __future__ import annotations

import time

import numpy as np

from mbd.catalog import load
from mbd.models.vehicles.paths import dubins_path, reeds_shepp_path
from mbd.simulation import simulate


def _queries(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [
        ((*rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi)),
         (*rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi)),
         rng.uniform(0.4, 2.0))
        for _ in range(n)
    ]  # fmt: skip


def _per_query(fn, queries) -> float:
    t0 = time.perf_counter()
    for s, g, r in queries:
        fn(s, g, r)
    return (time.perf_counter() - t0) / len(queries)


def main() -> None:
    q = _queries(2000)
    t_rs = _per_query(reeds_shepp_path, q)
    t_db = _per_query(dubins_path, q)
    print(f"reeds_shepp_path  {t_rs * 1e6:8.1f} us/query")
    print(f"dubins_path       {t_db * 1e6:8.1f} us/query")
    try:
        from rsplan import planner

        t_ref = _per_query(lambda s, g, r: planner._solve_path(s, g, r, 100.0), q)
        print(
            f"rsplan (baseline) {t_ref * 1e6:8.1f} us/query  -> mbd is {t_ref / t_rs:.1f}x faster"
        )
    except ImportError:
        print("rsplan not installed: no baseline")
    for name, stop, dt in (("diff_drive_tracking", 20.0, 1e-3), ("eps", 2.0, 1e-3)):
        sys_ = load(name)
        t0 = time.perf_counter()
        simulate(sys_, stop, dt=dt)
        wall = time.perf_counter() - t0
        print(f"MIL {name:<20} {stop:g} s in {wall:.2f} s: real-time factor {stop / wall:.1f}")


if __name__ == "__main__":
    main()
