"""Benchmark: importing MSL examples (rumoca + mbd) and their MIL speed beside rumoca's own.

Run:  .venv/bin/python bench/bench_modelica.py --msl PATH/ModelicaStandardLibrary-4.1.0
      [--models Modelica.Mechanics.Rotational.Examples.First ...] [--repeat 3]

(``--msl`` defaults to ``$MBD_MSL_PATH``.)  Printed per model:

- import time, cold: a fresh process with an empty rumoca parse cache (``XDG_CACHE_HOME``
  in a temporary folder), split into rumoca's load and mbd's translation and flattening;
- import time, warm: a fresh process with rumoca's parse cache on disk filled, and again
  in the same process (the session kept, as a test session or a long-lived tool has it);
- MIL: wall time of ``mbd.simulation.simulate`` over the class's experiment (StopTime, Interval)
  with RK4 and with CVODES (rtol 1e-6), beside rumoca's own simulator
  (``rumoca.Model.simulate``, its default solver) on the same model, same stop time and
  output interval, in the same run; the ratio is rumoca's time over mbd's.

Times are the best of ``--repeat`` runs (the machine is shared; the best is the least
disturbed), except the cold import, measured once per model (it fills the cache).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_MODELS = [
    "Modelica.Mechanics.Rotational.Examples.First",
    "Modelica.Mechanics.Translational.Examples.Oscillator",
    "Modelica.Mechanics.Translational.Examples.Damper",
    "Modelica.Mechanics.Translational.Examples.SignConvention",
]

_CHILD = """
import json, sys, time
t0 = time.perf_counter()
from mbd.models.modelica.dae import DaeDocument
from mbd.models.modelica.library import load_dae_json, parse_class_spec
from mbd.models.modelica import import_class
spec = parse_class_spec(sys.argv[1], [sys.argv[2]])
t1 = time.perf_counter()
text = load_dae_json(spec)
t2 = time.perf_counter()
system = import_class(sys.argv[1], modelica_path=[sys.argv[2]])  # the session is warm now
t3 = time.perf_counter()
print(json.dumps({"rumoca": t2 - t1, "again": t3 - t2, "states": len(system.states)}))
"""


def _child(model: str, msl: str, cache: str | None) -> dict:
    env = dict(os.environ)
    if cache is not None:
        env["XDG_CACHE_HOME"] = cache
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, model, msl], env=env, capture_output=True, text=True,
        check=True, timeout=1800,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--msl", default=os.environ.get("MBD_MSL_PATH"), help="MSL folder")
    parser.add_argument("--models", nargs="+", default=DEFAULT_MODELS)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-cold", action="store_true", help="skip the cold-cache import")
    args = parser.parse_args(argv)
    if not args.msl or not Path(args.msl, "Modelica", "package.mo").is_file():
        parser.error("give --msl (or MBD_MSL_PATH): the folder that holds Modelica/package.mo")
    import rumoca

    from mbd.models.modelica import import_class
    from mbd.models.modelica.importer import experiment_settings
    from mbd.models.modelica.library import load_dae_json, parse_class_spec
    from mbd.simulation import simulate

    print(f"rumoca {rumoca.version()}, MSL {args.msl}")
    header = (f"{'model':<52} {'cold':>7} {'warm':>7} {'again':>7} {'mbd':>6}  "
              f"{'rk4':>7} {'cvodes':>7} {'rumoca':>7}  rumoca/cvodes")  # fmt: skip
    print(header)
    for model in args.models:
        cold = None
        if not args.no_cold:
            with tempfile.TemporaryDirectory() as cache:
                cold = _child(model, args.msl, cache)["rumoca"]
        warm = _child(model, args.msl, None)
        t = time.perf_counter()
        system = import_class(model, modelica_path=[args.msl])  # loads the session here
        t_first = time.perf_counter() - t
        again = _best(lambda m=model: import_class(m, modelica_path=[args.msl]), args.repeat)
        spec = parse_class_spec(model, [args.msl])
        load = _best(lambda sp=spec: load_dae_json(sp), args.repeat)  # rumoca, session kept
        stop, rk4 = experiment_settings(system, None, None, "rk4")
        _, cv = experiment_settings(system, None, None, "cvodes")
        t_rk4 = _best(lambda s=system, o=rk4, st=stop: simulate(s, st, **o), args.repeat)
        t_cv = _best(lambda s=system, o=cv, st=stop: simulate(s, st, **o), args.repeat)
        rm = rumoca.Session(roots=list(spec.roots)).load(str(spec.file), model=spec.name)
        t_rm = _best(lambda m=rm, st=stop, o=cv: m.simulate(t=(0.0, st), dt=o["dt"]), args.repeat)
        cold_s = f"{cold:7.2f}" if cold is not None else "      -"
        mbd_s = max(again - load, 0.0)
        print(
            f"{model:<52} {cold_s} {warm['rumoca']:7.2f} {again:7.2f} {mbd_s:6.2f}  "
            f"{t_rk4:7.3f} {t_cv:7.3f} {t_rm:7.3f}  {t_rm / t_cv:8.2f}"
            f"   (first import in this process {t_first:.1f} s, {len(system.states)} states)"
        )
    print("cold/warm: rumoca's load in a fresh process [s]; again: the whole import with the "
          "session kept [s], mbd: its translation and flattening [s]; rk4/cvodes/rumoca: one "
          "simulation over the experiment [s]")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
