"""Benchmark: gridded Gamma-stability verdicts per second.

For degree 3, 6 and 8 this measures, in the same run,

- the vectorised Routh test on coefficient arrays (``hurwitz_stable``),
- a whole sweep (coefficient evaluation + verdicts, ``sweep(..., margins=False)``),
- a mapped Gamma region (damping sector, coefficient map + Routh),
- the hyperbola region's Sturm test of the mapped boundary polynomial,
- the baselines: a per-point ``numpy.roots`` loop and batched companion eigenvalues,

and prints rates and ratios against the ``numpy.roots`` loop (the hyperbola also against
the eigenvalue margins it used before).  Then certified box verdicts per second (zero
exclusion with Bernstein bounds, :mod:`mbd.analysis.certificate`: the floating-point
search and the exact pass that makes it a proof) for 3-, 4- and 6-parameter multilinear
families beside the search alone (what the exact pass costs) and the grid's box verdicts
per second (the default grid of ``analyse`` for that dimension; a search, not a proof),
and the time of a certified margin bracket, all in the same run.  Then a Dask sweep of
``--dask-points`` points (default 1e8) on a 2-worker LocalCluster, sampling the resident
memory of the client and the workers to show it stays constant.

Run: ``.venv/bin/python bench/bench_gamma.py [--dask-points 1e8] [--no-dask]
[--only-certified]``
"""

from __future__ import annotations

import argparse
import threading
import time

import numpy as np

from mbd.analysis.box import ParameterBox
from mbd.analysis.certificate import BernsteinFamily, exclude_zero
from mbd.analysis.gamma import default_grid
from mbd.analysis.margin import margin_bracket
from mbd.analysis.polynomial import from_expression
from mbd.analysis.regions import Hurwitz, Hyperbola, Sector, roots_batch
from mbd.analysis.routh import hurwitz_stable
from mbd.analysis.sweep import sweep


def family(n: int):
    """A degree-n family in (q1, q2) that is stable on part of the box."""
    expr = f"(s + 1)^{n} + q1*s^{n - 1} + q2*s"
    return from_expression(expr, ["q1", "q2"]), ParameterBox.parse(["q1=-3:3", "q2=-40:40"])


def rate(fn, points: int, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return points / best


def bench_degree(n: int) -> None:
    poly, box = family(n)
    m = 1 << 16
    q = np.random.default_rng(n).uniform(box.lo, box.hi, (m, 2))
    a = poly.coefficients(q)
    stable = hurwitz_stable(a)
    small = a[:2000]
    roots_loop = rate(lambda: [np.all(np.roots(r[::-1]).real < 0) for r in small], len(small), 1)
    eig = rate(lambda: (roots_batch(a).real < 0).all(axis=1), m, 2)
    routh = rate(lambda: hurwitz_stable(a), m, 5)
    sector = rate(lambda: Sector(0.3).stable(a), m, 5)
    hyper = Hyperbola(0.2, 0.3)
    hyper_sturm = rate(lambda: hyper.stable(a), m, 3)
    hyper_eig = rate(lambda: hyper.polynomial_margin(a)[0] > 0, m, 2)
    grid = 1000
    sw = rate(
        lambda: sweep(poly, Hurwitz(), box, grid, margins=False, chunk=1 << 16), grid * grid, 2
    )
    print(f"degree {n}: {stable.mean():.0%} of random points Hurwitz")
    for name, r in [
        ("numpy.roots loop", roots_loop),
        ("batched eigenvalues", eig),
        ("Routh on coefficients", routh),
        ("damping sector (mapped)", sector),
        ("hyperbola, eigenvalues", hyper_eig),
        ("hyperbola, Sturm (mapped)", hyper_sturm),
        ("whole sweep, Hurwitz", sw),
    ]:
        print(f"  {name:<26} {r:12.3e} verdicts/s   x{r / roots_loop:9.1f} vs numpy.roots")
    print(f"  hyperbola: Sturm test x{hyper_sturm / hyper_eig:.1f} vs eigenvalue margins")


#: Multilinear families with a stable box (margin between 1 and 4).
MULTILINEAR = {
    3: (
        "s^4 + (3 + q1*q2)*s^3 + (5 + q2*q3 + q1)*s^2 + (3 + q1*q3)*s + 1 + q1*q2*q3",
        0.8,
    ),
    4: (
        "s^5 + (4 + q1*q2)*s^4 + (8 + q2*q3 + q4)*s^3 + (8 + q1*q3*q4)*s^2 + (4 + q2*q4)*s"
        " + 1 + q1*q3",
        0.6,
    ),
    6: (
        "s^6 + (5 + q1*q2)*s^5 + (11 + q3*q4 + q5)*s^4 + (13 + q1*q5*q6)*s^3"
        " + (9 + q2*q6 + q4)*s^2 + (4 + q3*q5)*s + 1 + q1*q6",
        0.4,
    ),
}


def bench_multilinear(m: int, expr: str, width: float) -> None:
    """One family: certified box verdicts/s (the floating-point search and the exact pass
    that makes it a proof), the search alone (no proof: what the exact pass costs) and
    the grid's box verdicts/s, on the box and on the box scaled to 95 % of its margin
    (where a proof needs the most cells)."""
    names = [f"q{i}" for i in range(1, m + 1)]
    poly = from_expression(expr, names)
    box = ParameterBox.parse([f"{x}={-width / 2}:{width / 2}" for x in names])
    fam = BernsteinFamily(poly)
    t0 = time.perf_counter()
    br = margin_bracket(poly, Hurwitz(), box)
    bracket_s = time.perf_counter() - t0
    n = default_grid(m)
    print(
        f"  {m} parameters, margin bracket [{br.k_lo:.5g}, {br.k_hi:.5g}] "
        f"(relative width {br.k_hi / br.k_lo - 1:.1e}) in {bracket_s:.2f} s "
        f"({br.cells} search cells, {br.exact_cells} exact)"
    )
    for label, b in (("box", box), ("box x 0.95 k_lo", box.scaled(0.95 * br.k_lo))):
        cells = []

        def certify(b=b, cells=cells):
            res = exclude_zero(fam, Hurwitz(), b.lo, b.hi)
            assert res.status == "proved", res.status
            cells.append((res.cells, res.exact_cells))

        def search(b=b):
            res = exclude_zero(fam, Hurwitz(), b.lo, b.hi, verify=False)
            assert res.status == "covered", res.status

        cert = rate(certify, 1, 3)
        float_only = rate(search, 1, 3)
        grid = rate(lambda b=b: sweep(poly, Hurwitz(), b, n, margins=False), 1, 3)
        print(
            f"    {label:<16} certified {cert:8.2f} verdicts/s ({cells[-1][0]:5d} cells, "
            f"{cells[-1][1]:5d} exact)   search alone {float_only:8.2f}/s "
            f"(exact pass x{float_only / cert:.2f})   grid {n}^{m} = {n**m:6d} points "
            f"{grid:7.2f} verdicts/s   certified/grid x{cert / grid:.2f}"
        )


def bench_dask(points: float) -> None:
    import psutil
    from distributed import Client, LocalCluster

    poly, box = family(6)
    n = int(round(np.sqrt(points)))
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        me = psutil.Process()
        samples: list[tuple[float, float]] = []
        done = threading.Event()

        def watch():
            while not done.is_set():
                workers = client.run(lambda: __import__("psutil").Process().memory_info().rss)
                samples.append((me.memory_info().rss, max(workers.values())))
                done.wait(1.0)

        sampler = threading.Thread(target=watch, daemon=True)
        sampler.start()
        t0 = time.perf_counter()
        res = sweep(
            poly,
            Hurwitz(),
            box,
            n,
            margins=False,
            chunk=1 << 20,
            scheduler=cluster.scheduler_address,
        )
        dt = time.perf_counter() - t0
        done.set()
        sampler.join()
    client_mb = np.array([s[0] for s in samples]) / 2**20
    worker_mb = np.array([s[1] for s in samples]) / 2**20
    print(
        f"dask sweep: {res.n_points:.3e} points in {dt:.1f} s ({res.n_points / dt:.3e}/s, "
        f"2 workers), {res.n_unstable} unstable"
    )
    third = max(1, len(samples) // 3)
    print(
        f"  client RSS MB  first third {client_mb[:third].max():.0f}, last third "
        f"{client_mb[-third:].max():.0f}, peak {client_mb.max():.0f}"
    )
    print(
        f"  worker RSS MB  first third {worker_mb[:third].max():.0f}, last third "
        f"{worker_mb[-third:].max():.0f}, peak {worker_mb.max():.0f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dask-points", type=float, default=1e8)
    parser.add_argument("--no-dask", action="store_true")
    parser.add_argument("--only-certified", action="store_true")
    args = parser.parse_args()
    if not args.only_certified:
        for n in (3, 6, 8):
            bench_degree(n)
    print("multilinear families, Hurwitz, box verdicts (certified: a proof; grid: a search):")
    for m, (expr, width) in MULTILINEAR.items():
        bench_multilinear(m, expr, width)
    if not args.no_dask and not args.only_certified:
        bench_dask(args.dask_points)


if __name__ == "__main__":
    main()
