"""``mbd simulate --out run.mf4``: the MIL result read back by asammdf, every sample."""

from __future__ import annotations

import asammdf
import numpy as np

from mbd.catalog import load
from mbd.cli import main
from mbd.simulation import simulate


def test_simulate_writes_every_signal_unit_and_sample_to_mf4(tmp_path, capsys):
    out = tmp_path / "run.mf4"
    assert main(["simulate", "dc_motor_speed_pi", "--stop", "0.05", "--out", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    want = simulate(load("dc_motor_speed_pi"), 0.05)
    mdf = asammdf.MDF(str(out))
    try:
        assert len(mdf.groups) == 1 and mdf.groups[0].channel_group.acq_name == want.model
        names = [c.name for c in mdf.groups[0].channels if c.name != "time"]
        assert names == list(want.signals)
        for name, values in want.signals.items():
            s = mdf.get(name)
            assert s.unit == want.units.get(name, ""), name
            np.testing.assert_array_equal(s.samples, values)
            np.testing.assert_array_equal(s.timestamps, want.t)
    finally:
        mdf.close()
    assert not list(tmp_path.glob(".*partial*"))  # written atomically, nothing left over
