"""Inertial parameters folded or tunable, per parameter: same numbers as Pinocchio either way."""

from __future__ import annotations

import ctypes
import shutil

import numpy as np
import pytest

from mbd.codegen import toolchain
from mbd.codegen.kernels import generate_kernels
from mbd.models.robots import puma560, stanford
from mbd.models.robots.inertials import INERTIAL_NAMES, standard_inertials
from mbd.system import InconsistentSystem

pin = pytest.importorskip("pinocchio")


@pytest.mark.parametrize("make", [puma560, stanford], ids=["puma560", "stanford"])
def test_standard_parameters_equal_pinocchio_dynamic_parameters(make):
    """Pinocchio's ``toDynamicParameters``: ``m, m c, Ixx Ixy Iyy Ixz Iyz Izz`` about the origin."""
    for link in make().links:
        theirs = pin.Inertia(link.m, np.asarray(link.r), link.I).toDynamicParameters()
        m, mc, (xx, xy, yy, xz, yz, zz) = theirs[0], theirs[1:4], theirs[4:]
        expect = [xx, xy, xz, yy, yz, zz, *mc, m]
        np.testing.assert_allclose(standard_inertials(link), expect, rtol=1e-14, atol=1e-15)


def test_parameters_are_named_per_joint_and_tunable_by_pattern(puma_rigid):
    params = puma_rigid.inertial_parameters(suffix="_hat", tunable=["*_q6_hat", "M_q2_hat"])
    assert [p.name for p in params[:10]] == [f"{k}_q1_hat" for k in INERTIAL_NAMES]
    assert len(params) == 60
    assert {p.name for p in params if p.tunable} == {
        *(f"{k}_q6_hat" for k in INERTIAL_NAMES),
        "M_q2_hat",
    }
    assert params[19].name == "M_q2_hat" and params[19].value == 17.4 and params[19].unit == "kg"
    with pytest.raises(InconsistentSystem, match="no parameter matches 'mass_q2'"):
        puma_rigid.inertial_parameters(tunable=["mass_q2"])


def _compile(ks, tmp_path) -> ctypes.CDLL:
    c_path, _ = ks.write(tmp_path)
    lib = tmp_path / f"lib{ks.basename}.so"
    return ctypes.CDLL(str(toolchain.compile([c_path], lib, kind="shared", flags=("-O1",))))


class _Kernels:
    """The compiled kernels of ``ks``, called with dense double vectors (CasADi's ABI)."""

    def __init__(self, ks, tmp_path) -> None:
        self.lib, self.work = _compile(ks, tmp_path), ks.work

    def __call__(self, name: str, *args: np.ndarray, n_out: int) -> np.ndarray:
        dbl = ctypes.POINTER(ctypes.c_double)
        sizes = self.work[name]
        arrays = [np.ascontiguousarray(a, dtype=float) for a in args]
        arg = (dbl * max(sizes["arg"], 1))(*[a.ctypes.data_as(dbl) for a in arrays])
        out = np.zeros(n_out)
        res = (dbl * max(sizes["res"], 1))(out.ctypes.data_as(dbl))
        w = np.zeros(sizes["w"] + 1)
        iw = (ctypes.c_int * (sizes["iw"] + 1))()
        assert getattr(self.lib, name)(arg, res, iw, w.ctypes.data_as(dbl), 0) == 0
        return out


#: A per-parameter choice: every parameter of links 2 and 3 tunable, and the last mass.
TUNABLE = ["*_q2", "*_q3", "M_q6"]
DYNAMICS = ("inverse_dynamics", "mass_matrix", "forward_dynamics")


@pytest.fixture(scope="module")
def puma_kernels(tmp_path_factory):
    """Generated C of the rigid Puma's dynamics, folded and with ``TUNABLE`` read at run time."""
    if shutil.which("cc") is None:
        pytest.skip("needs a C compiler")
    arm = puma560(armature=False, friction=False)
    folded, tunable = arm.dynamics_functions(), arm.dynamics_functions(tunable=TUNABLE)
    fns = {f"pk_{k}": folded[k] for k in DYNAMICS}
    fns.update({f"pk_{k}_p": tunable[k] for k in DYNAMICS})
    ks = generate_kernels("pk", fns)
    chosen = [p for p in arm.inertial_parameters(tunable=TUNABLE) if p.tunable]
    return arm, _Kernels(ks, tmp_path_factory.mktemp("kernels")), chosen


def _pinocchio_values(model, q, qd, qdd):
    data = model.createData()
    tau = pin.rnea(model, data, q, qd, qdd)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    return tau, M, pin.aba(model, data, q, qd, tau)


def _generated_values(kernels, suffix, q, qd, qdd, tau, extra):
    n = q.size
    return (
        kernels(f"pk_inverse_dynamics{suffix}", q, qd, qdd, *extra, n_out=n),
        kernels(f"pk_mass_matrix{suffix}", q, *extra, n_out=n * n).reshape(n, n, order="F"),
        kernels(f"pk_forward_dynamics{suffix}", q, qd, tau, *extra, n_out=n),
    )


def test_folded_and_tunable_builds_equal_pinocchio(puma_kernels, make_pinocchio):
    arm, kernels, chosen = puma_kernels
    assert len(chosen) == 21
    p = np.array([c.value for c in chosen])
    model = make_pinocchio(arm)
    rng = np.random.default_rng(5)
    for _ in range(6):
        q = rng.uniform(*arm.qlim.T)
        qd, qdd = rng.uniform(-2, 2, arm.n), rng.uniform(-5, 5, arm.n)
        want = _pinocchio_values(model, q, qd, qdd)
        for suffix, extra in (("", ()), ("_p", (p,))):
            got = _generated_values(kernels, suffix, q, qd, qdd, want[0], extra)
            for g, w in zip(got, want):
                np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-10)


def _with_mass(link, mass: float):
    """``link`` with another mass and the same first moment and inertia about its origin."""
    from dataclasses import replace

    h = link.m * np.asarray(link.r)
    r = h / mass
    I_o = link.I + link.m * (link.r @ link.r * np.eye(3) - np.outer(link.r, link.r))
    return replace(link, m=mass, r=r, I=I_o - mass * (r @ r * np.eye(3) - np.outer(r, r)))


def test_tunable_build_follows_changed_parameters(puma_kernels, make_pinocchio):
    """Link 3 half again as heavy (all ten parameters scale), and only ``M_q6`` changed:
    the tunable build, given the new values, matches Pinocchio's model of that arm."""
    from dataclasses import replace

    from mbd.models.robots.arm import RobotArm

    arm, kernels, chosen = puma_kernels
    links = list(arm.links)
    links[2] = replace(links[2], m=1.5 * links[2].m, I=1.5 * links[2].I)
    links[5] = _with_mass(links[5], links[5].m + 0.5)
    changed = RobotArm(links, "puma_changed", armature=False, friction=False)
    before = {p.name: p.value for p in arm.inertial_parameters()}
    after = {p.name: p.value for p in changed.inertial_parameters()}
    assert {k for k in after if not np.isclose(after[k], before[k], rtol=1e-12, atol=0)} == {
        k for k in after if k.endswith("_q3") and before[k] != 0
    } | {"M_q6"}
    p = np.array([after[c.name] for c in chosen])
    model = make_pinocchio(changed)
    rng = np.random.default_rng(6)
    q = rng.uniform(*arm.qlim.T)
    qd, qdd = rng.uniform(-2, 2, arm.n), rng.uniform(-5, 5, arm.n)
    want = _pinocchio_values(model, q, qd, qdd)
    got = _generated_values(kernels, "_p", q, qd, qdd, want[0], (p,))
    for g, w in zip(got, want):
        np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-10)
    folded = _generated_values(kernels, "", q, qd, qdd, want[0], ())
    assert np.max(np.abs(folded[0] - want[0])) > 1e-3  # the folded build keeps the old data
