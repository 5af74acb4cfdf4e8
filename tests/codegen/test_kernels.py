"""Kernels without NULL-checked input reads: same numbers, CasADi's convention by default."""

from __future__ import annotations

import ctypes
import shutil

import casadi as ca
import numpy as np
import pytest

from mbd.codegen import toolchain
from mbd.codegen.kernels import generate_kernels


def _function() -> ca.Function:
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 4)
    y = ca.vertcat(p[0] * ca.sin(x[0]) + p[1] * x[1] * x[2], p[2] * ca.cos(x[2]) - p[3] * x[0])
    return ca.Function("f", [x, p], [y], ["x", "p"], ["y"])


def _compiled(tmp_path, nonnull: bool):
    ks = generate_kernels("kt", {"kt_f": _function()}, nonnull_inputs=nonnull)
    c_path, _ = ks.write(tmp_path / str(nonnull))
    lib = toolchain.compile([c_path], c_path.with_suffix(".so"), kind="shared", flags=("-O1",))
    return ks, ctypes.CDLL(str(lib))


def _call(lib, x, p) -> np.ndarray:
    dbl = ctypes.POINTER(ctypes.c_double)
    arrays = [None if v is None else np.ascontiguousarray(v, dtype=float) for v in (x, p)]
    arg = (dbl * 2)(*[dbl() if a is None else a.ctypes.data_as(dbl) for a in arrays])
    y = np.zeros(2)
    res = (dbl * 1)(y.ctypes.data_as(dbl))
    w = np.zeros(64)
    assert lib.kt_f(arg, res, (ctypes.c_int * 8)(), w.ctypes.data_as(dbl), 0) == 0
    return y


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_plain_reads_give_casadis_numbers_and_the_default_keeps_null_inputs(tmp_path):
    f = _function()
    checked, checked_lib = _compiled(tmp_path, nonnull=False)
    plain, plain_lib = _compiled(tmp_path, nonnull=True)
    assert "? arg[" in checked.c and "? arg[" not in plain.c
    assert "every arg[i] must be given" in plain.c
    rng = np.random.default_rng(4)
    for _ in range(5):
        x, p = rng.normal(size=3), rng.normal(size=4)
        want = np.asarray(f(x, p)).ravel()
        np.testing.assert_allclose(_call(plain_lib, x, p), want, rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(_call(checked_lib, x, p), want, rtol=1e-15, atol=1e-15)
    x = rng.normal(size=3)
    zeros = np.asarray(f(x, np.zeros(4))).ravel()
    np.testing.assert_allclose(_call(checked_lib, x, None), zeros, rtol=0, atol=0)
