"""The tube comparison (CSV Compare's method) against a brute-force geometric check.

The tube around a reference is the set of points within half-width ``X`` in time and
half-height ``Y`` in value of some point of the piecewise linear reference.  The
brute-force check below samples the reference densely inside ``[t - X, t + X]`` and asks
whether any sample is within ``Y`` of the value: a second, independent computation of
the same definition.  The CLI must exit 1 and name the failing signal and times.
"""

from __future__ import annotations

import numpy as np
import pytest

from mbd.cli import main
from mbd.models.modelica.compare import CompareError, compare_files, tube_check

TUBE = 2e-3


def _inside_bruteforce(t_ref, y_ref, t, y, X, Y, samples=4001):
    out = []
    for tk, yk in zip(t, y):
        s = np.linspace(max(tk - X, t_ref[0]), min(tk + X, t_ref[-1]), samples)
        s = np.concatenate([s, t_ref[(t_ref >= tk - X) & (t_ref <= tk + X)]])
        vals = np.interp(s, t_ref, y_ref)
        # both values at a jump (two samples at one time)
        inside = (t_ref >= tk - X) & (t_ref <= tk + X)
        vals = np.concatenate([vals, y_ref[inside]])
        out.append(bool(np.min(np.abs(vals - yk)) <= Y * (1 + 1e-9)))
    return np.array(out)


def _reference():
    t = np.linspace(0.0, 1.0, 501)
    y = np.sin(2 * np.pi * 3 * t) + (t >= 0.5)  # a jump at 0.5, written twice
    t = np.insert(t, 251, 0.5)
    y = np.insert(y, 251, np.sin(2 * np.pi * 3 * 0.5))
    y[250] = np.sin(2 * np.pi * 3 * 0.5)  # the value before the jump
    return t, y


@pytest.mark.parametrize("seed", range(5))
def test_tube_matches_the_geometric_definition(seed):
    rng = np.random.default_rng(seed)
    t_ref, y_ref = _reference()
    X, Y = TUBE * 1.0, TUBE * (y_ref.max() - y_ref.min())
    t = np.sort(rng.uniform(0.0, 1.0, 300))
    y = np.interp(t + rng.normal(0, X, t.size), t_ref, y_ref) + rng.normal(0, Y, t.size)
    verdict = tube_check("s", t_ref, y_ref, t, y, TUBE, show=1000)
    expected = _inside_bruteforce(t_ref, y_ref, t, y, X, Y)
    failed_times = {round(f[0], 12) for f in verdict.first_failures}
    assert {round(tk, 12) for tk in t[~expected]} == failed_times
    assert verdict.failures == int((~expected).sum()) > 0  # the noise puts some outside
    assert verdict.half_width == pytest.approx(X) and verdict.half_height == pytest.approx(Y)


def test_a_time_shift_inside_the_half_width_passes_a_step_and_beyond_it_fails():
    t = np.linspace(0.0, 2.0, 2001)
    ref = (t >= 1.0).astype(float)
    X = TUBE * 2.0  # 4 ms
    assert tube_check("s", t, ref, t, (t >= 1.0 + 0.5 * X).astype(float)).passed
    late = tube_check("s", t, ref, t, (t >= 1.0 + 3 * X).astype(float))
    assert not late.passed and 1.0 < late.first_failures[0][0] < 1.0 + 3 * X


def test_value_tolerance_is_relative_to_the_range_and_a_zero_signal_is_tight():
    t = np.linspace(0.0, 1.0, 101)
    ref = 10.0 * t
    Y = TUBE * 10.0
    assert tube_check("s", t, ref, t, ref + 0.9 * Y).passed
    assert not tube_check("s", t, ref, t, ref - 1.1 * Y - TUBE * 0.1 * 10).passed
    zero = np.zeros_like(t)
    assert tube_check("s", t, zero, t, zero).passed
    assert not tube_check("s", t, zero, t, zero + 1e-12).passed  # Y = 2e-3 * 1e-17
    assert not tube_check("s", t, ref, t, np.full_like(t, np.nan)).passed


def _write(path, t, cols, quote=False):
    q = '"' if quote else ""
    lines = [",".join(f"{q}{n}{q}" for n in ["time", *cols])]
    lines += [",".join(repr(float(v)) for v in row) for row in zip(t, *cols.values())]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_mbd_compare_exits_1_with_the_failing_signal_and_times(tmp_path, capsys):
    t = np.linspace(0.0, 1.0, 201)
    ref = _write(tmp_path / "ref.csv", t, {"a.x": np.sin(t), "b.v": t**2}, quote=True)
    good = _write(tmp_path / "good.csv", t, {"a.x": np.sin(t) + 1e-5, "b.v": t**2})
    bad = _write(tmp_path / "bad.csv", t, {"a.x": np.sin(t), "b.v": t**2 + 0.1 * (t > 0.7)})
    (tmp_path / "signals.txt").write_text("time\na.x\nb.v\n")
    assert main(["compare", str(good), str(ref), "--signals", str(tmp_path / "signals.txt")]) == 0
    assert "pass: 2 of 2 signals" in capsys.readouterr().out
    assert main(["compare", str(bad), str(ref)]) == 1
    out = capsys.readouterr().out
    assert "a.x: pass" in out and "b.v: FAIL" in out and "t=0.705" in out
    assert "FAIL: 1 of 2 signals" in out


def test_bad_files_are_one_line_errors(tmp_path, capsys):
    (tmp_path / "ragged.csv").write_text("time,x\n0,1\n1\n")
    (tmp_path / "ref.csv").write_text("time,x\n0,1\n1,2\n")
    assert main(["compare", str(tmp_path / "ragged.csv"), str(tmp_path / "ref.csv")]) == 1
    err = capsys.readouterr().err
    assert "line 3: 1 values for 2 columns" in err and "Traceback" not in err
    with pytest.raises(CompareError, match="no signal"):
        compare_files(tmp_path / "ref.csv", tmp_path / "ref.csv", ["y"])
    assert main(["compare", str(tmp_path / "missing.csv"), str(tmp_path / "ref.csv")]) == 1
    assert "cannot read" in capsys.readouterr().err
