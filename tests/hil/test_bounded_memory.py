"""What a long HIL session keeps in memory is bounded: timing statistics in fixed-size
histograms (checked against numpy's quantiles), the plant's input table one window long
(checked against numpy's interpolation at MIL's sample times), the target's stderr lines
(all of them in the file, the newest in memory)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from mbd.hil.plant import PlantSimulator
from mbd.hil.session import TargetProcess
from mbd.hil.timing import TimingHistogram


def test_timing_quantiles_bound_numpys_within_one_bin():
    rng = np.random.default_rng(7)
    ns = np.concatenate(
        [rng.lognormal(np.log(50e3), 0.6, 20000), rng.lognormal(np.log(3e9), 1.0, 500)]
    ).astype(np.int64)
    h = TimingHistogram()
    size = len(h.bins)
    for v in ns:
        h.add(int(v))
    assert len(h.bins) == size and h.count == ns.size  # fixed memory
    us = np.sort(ns) * 1e-3
    for q in (0.5, 0.9, 0.99, 0.999):
        got = h.quantile_us(q)
        lo = np.quantile(us, max(q - 1 / us.size, 0), method="inverted_cdf")
        hi = np.quantile(us, min(q + 1 / us.size, 1), method="inverted_cdf")
        assert lo <= got <= max(hi + 1.0, hi * 1.01) + 1e-9, (q, lo, got, hi)
    s = h.summary_us()
    assert s["max"] == round(ns.max() * 1e-3, 3) and s["min"] == round(ns.min() * 1e-3, 3)
    assert h.mean_us() == pytest.approx(ns.mean() * 1e-3, rel=1e-12)


def test_the_plant_input_table_stays_one_window_long(servo):
    ts = np.linspace(0.0, 13.0, 1301)
    vs = np.sin(ts)  # a stimulus that changes over the whole session
    plant = PlantSimulator(servo, inputs={"theta_ref": (ts, vs)})
    for _ in range(12000):
        plant.measure()
        plant.actuate(np.zeros(1))
        plant.advance()
        plant.forget_rows()
    assert len(plant._table) <= 4096  # steps tabulated: bounded, however long the session
    k = plant.step_index - 1
    assert plant.last_row()[-1] == np.interp(k * plant.dt, ts, vs)  # MIL's times, bitwise


def test_the_target_stderr_is_kept_on_disk_and_only_its_tail_in_memory(tmp_path):
    script = "import sys\nfor i in range(20000): print(f'line {i}', file=sys.stderr)\n"
    script += "print('t: ready', file=sys.stderr, flush=True)\nimport time; time.sleep(0.5)\n"
    err = tmp_path / "stderr.txt"
    target = TargetProcess([sys.executable, "-c", script], err)
    target.wait_ready(60)
    target.stop(10)  # SIGTERM, then the reader drains the rest
    assert err.read_text().count("\n") == 20001
    assert len(target.lines) <= 100 and target.lines[-1] == "t: ready"
