"""``mbd sil --report DIR`` writes both runs as data: mil.csv, sil.csv and results.mf4.

References: asammdf reads the MF4 back, Python's csv module the CSVs (the repr of each
double, so equality is exact): every signal, unit and sample of each run is in both.
"""

from __future__ import annotations

import csv

import numpy as np

from mbd.cli import main


def _read_csv(path):
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    names, units = rows[0], rows[1]
    data = np.array([[float(v) for v in r] for r in rows[2:]])
    return {n: (u, data[:, j]) for j, (n, u) in enumerate(zip(names, units))}


def test_the_sil_report_has_both_runs_as_mf4_equal_to_the_csv(tmp_path, capsys):
    from asammdf import MDF

    report = tmp_path / "rep"
    code = main(["sil", "dc_motor_speed_pi", "--duration", "0.5", "--no-plots"]
                + ["--report", str(report)])  # fmt: skip
    assert code == 0, capsys.readouterr()
    mdf = MDF(report / "results.mf4")
    groups = {g.channel_group.acq_name: i for i, g in enumerate(mdf.groups)}
    assert set(groups) == {"MIL", "SIL"}
    for run in ("MIL", "SIL"):
        table = _read_csv(report / f"{run.lower()}.csv")
        time_unit, t = table.pop("time")
        assert time_unit == "s" and len(t) > 100
        assert any(unit for unit, _ in table.values())  # the model's units arrived
        channels = {c.name for c in mdf.groups[groups[run]].channels} - {"time"}
        assert channels == set(table), run
        for name, (unit, values) in table.items():
            signal = mdf.get(name, group=groups[run])
            assert str(signal.unit) == unit, (run, name)
            np.testing.assert_array_equal(signal.samples, values, err_msg=f"{run} {name}")
            np.testing.assert_array_equal(signal.timestamps, t)
