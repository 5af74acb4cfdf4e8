"""The library's own controllers through code generation: strict build, equal steps.

Library models are built by other parts of mbd; a name not (yet) in the catalog is
skipped.
"""

from __future__ import annotations

import numpy as np
import pytest

from mbd.catalog import CATALOG, load
from mbd.codegen import CompiledController, build_shared, generate
from mbd.guard import StepGuard
from mbd.system import System

LIBRARY = ["diff_drive_tracking", "scara_pick_place", "puma560_computed_torque"]


def _check(system: System, tmp_path, samples: int = 20) -> None:
    gen = generate(system, tmp_path / system.name)
    ctrl = CompiledController(gen, build_shared(gen))  # strict C99 flags, -Werror
    disc = system.discrete
    guard = StepGuard.of(disc)
    rng = np.random.default_rng(11)
    for _ in range(samples):
        z = disc.x0 + rng.uniform(-0.5, 0.5, size=len(disc.states))
        u = np.array([s.start for s in disc.inputs]) + rng.uniform(-1, 1, len(disc.inputs))
        u = np.clip(u, guard.lo, guard.hi)  # inside the input ranges: the guard stays out
        ctrl.reset(z, system.p0)
        _, y = ctrl.step(u)
        y_ref = np.asarray(disc.G(z, u, system.p0), dtype=float).ravel()
        np.testing.assert_allclose(y, y_ref, rtol=1e-12, atol=1e-12 * (1 + np.abs(y_ref).max()))
        if disc.states:
            z_ref = np.asarray(disc.F(z, u, system.p0), dtype=float).ravel()
            np.testing.assert_allclose(ctrl.z, z_ref, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("name", LIBRARY)
def test_library_controller_generates_and_matches(name, tmp_path):
    if name not in CATALOG:
        pytest.skip(f"library model '{name}' is not in the catalog yet")
    system = load(name)
    if system.discrete is None:
        pytest.skip(f"library model '{name}' has no discrete controller")
    _check(system, tmp_path)
