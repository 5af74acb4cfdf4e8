"""Benchmark of the robot-control library models: build, planning, tuning, MIL speed.

Run:  .venv/bin/python bench/bench_robot_control.py [--quick]

1. Build time of ``scara_pick_place`` and ``puma560_computed_torque`` (goal < 3 s each),
   split for the SCARA cell into the Cartesian plan (inverse geometry at every 1 ms
   sample) and the four cascade designs.
2. MIL simulation of each closed loop over its planned motion (RK4, 1 ms), as a
   real-time factor, against a baseline measured in the same run: the open-loop arm
   plant alone (``RobotArm.plant()``, zero torque) over the same number of steps.

Times are the best of ``--repeat`` runs (wall clock, seconds).
"""

from __future__ import annotations

import argparse
import time

from mbd.models.robots import puma560, scara
from mbd.models.robots.pick_place import (
    SCARA_DRIVES,
    SCARA_SERVO_SPEC,
    puma560_computed_torque,
    scara_pick_place,
    scara_pick_place_plan,
)
from mbd.models.robots.servo_tuning import tune_cascade
from mbd.simulation import simulate


def best(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 repeat, 1 s of simulation")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    repeat = 1 if args.quick else args.repeat

    print("== build (goal < 3 s each)")
    t_plan, _ = best(scara_pick_place_plan, repeat)
    t_tune, _ = best(lambda: [tune_cascade(d, 1.0, SCARA_SERVO_SPEC, Ts=1e-3)
                              for d in SCARA_DRIVES], repeat)  # fmt: skip
    t_scara, cell = best(scara_pick_place, repeat)
    t_puma, pcl = best(puma560_computed_torque, repeat)
    print(f"scara_pick_place        {t_scara:7.3f} s  (plan {t_plan:.3f} s, 4 tunings "
          f"{t_tune:.3f} s)")  # fmt: skip
    print(f"puma560_computed_torque {t_puma:7.3f} s")

    print("== MIL simulation, RK4 at 1 ms (real-time factor = simulated s / wall s)")
    for label, closed, arm in (("scara_pick_place", cell, scara(False, False)),
                               ("puma560_computed_torque", pcl, puma560(True, False))):  # fmt: skip
        stop = 1.0 if args.quick else closed.metadata["duration"]
        t_cl, _ = best(lambda c=closed, s=stop: simulate(c, s), repeat)
        t_ol, _ = best(lambda a=arm, s=stop: simulate(a.plant(), s, dt=1e-3), repeat)
        print(
            f"{label:<24} closed loop {stop / t_cl:6.2f}x real time, open-loop plant "
            f"{stop / t_ol:6.2f}x; closed/open time ratio {t_cl / t_ol:5.2f}"
        )


if __name__ == "__main__":
    main()
