"""The whole SIL closed loop in C: generated plant kernels, generated controller, one call.

The Python SIL loop (:func:`mbd.simulation.simulate` with the compiled controller) is the
faithful reference; this engine runs the same algorithm (RK4 plant from the model's
``f`` and ``g`` through :func:`mbd.codegen.kernels.generate_kernels`, the controller's
``<model>_step`` every ``Ts``, inputs sampled at the half steps, the same wiring) in one
C call, for fast runs and batch sweeps.  Double-precision kernels only.  The controller
starts as deployed: from ``<model>_init()``, with only the parameters a run overrides set
through ``<model>_set_param``; :meth:`CompiledLoop.defaults` reads back what ``init()``
left.
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path

import numpy as np

from mbd.codegen import GeneratedCode, generate_kernels, load_library, toolchain
from mbd.events import require_no_events
from mbd.guard import GuardCounts
from mbd.simulation import (
    InputSpec,
    SimulationError,
    SimulationResult,
    input_function,
    input_sources,
    input_specs,
    rk4_step_function,
    step_size,
)
from mbd.system import ModelError, System

__all__ = ["CompiledLoop", "sample_inputs"]

_KIND = {"ext": 0, "disc": 1, "cont": 2}


def sample_inputs(system: System, inputs: Mapping[str, InputSpec], t: np.ndarray) -> np.ndarray:
    """External inputs at times ``t``: ``(len(t), n_inputs)``, vectorised where possible."""
    out = np.empty((len(t), len(system.inputs)))
    for j, (s, spec) in enumerate(zip(system.inputs, input_specs(system, inputs))):
        if isinstance(spec, tuple) and len(spec) == 2:
            input_function(s.name, spec)  # validates the series
            out[:, j] = np.interp(t, np.asarray(spec[0], float), np.asarray(spec[1], float))
        elif callable(spec):
            out[:, j] = [float(spec(tk)) for tk in t]
        else:
            out[:, j] = input_function(s.name, spec)(0.0)
    return out


class CompiledLoop:
    """The closed loop of ``system`` with the generated controller ``gen``, compiled."""

    def __init__(self, system: System, gen: GeneratedCode, build_dir: str | Path, dt: float):
        cont, disc = system.continuous, system.discrete
        if cont is None or disc is None:
            raise ModelError(
                f"model '{system.name}': the compiled loop needs a plant and a controller"
            )
        require_no_events(system, "the compiled SIL loop (--engine c)")
        self.system, self.gen = system, gen
        self.dt, self.sub = step_size(system, dt)
        self._default_ext: np.ndarray | None = None
        name = system.name
        build = Path(build_dir)
        build.mkdir(parents=True, exist_ok=True)
        kernels = generate_kernels(
            f"{name}_plant",
            {f"{name}_plant_g": cont.g, f"{name}_plant_rk4": rk4_step_function(cont, dt)},
        )
        kernels.write(build)
        src_c, src_d = input_sources(system, cont), input_sources(system, disc)
        tables = {
            "src_c_kind": [_KIND[k] for k, _ in src_c],
            "src_c_idx": [i for _, i in src_c],
            "src_d_kind": [_KIND[k] for k, _ in src_d],
            "src_d_idx": [i for _, i in src_d],
        }
        loop_c = toolchain.render(
            "sil/templates/sil_loop.in.c",
            {
                "name": name,
                "nx": len(cont.states),
                "nuc": len(cont.inputs),
                "nyc": len(cont.outputs),
                "nud": len(disc.inputs),
                "nyd": len(disc.outputs),
                "nz": len(disc.states),
                "ne": len(system.inputs),
                "np": len(system.parameters),
                "tables": tables,
                "inputs": disc.input_names,
                "outputs": disc.output_names,
                "yd_start": [float(s.start) for s in disc.outputs],
            },
            build / f"{name}_sil_loop.c",
        )
        self.library = toolchain.compile(
            [*gen.sources, build / f"{name}_plant_kernels.c", loop_c],
            build / f"lib{name}_sil_loop.so",
            kind="shared",
            include_dirs=[gen.outdir, build],
            what=f"building the compiled SIL loop of '{name}'",
        )
        self._lib = load_library(self.library)
        dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        self._fn = self._lib.mbd_sil_loop
        self._fn.argtypes = [
            ctypes.c_int,
            ctypes.c_int,
            dp,
            dp,
            dp,
            ctypes.c_int,
            ip,
            dp,
            dp,
            dp,
            dp,
            dp,
        ]
        self._fn.restype = ctypes.c_int
        self._defaults = self._lib.mbd_sil_loop_defaults
        self._defaults.argtypes = [ctypes.c_int, ctypes.POINTER(ctypes.c_double)]
        self._defaults.restype = ctypes.c_int
        self._guard = self._lib.mbd_sil_loop_guard
        self._guard.argtypes = [ctypes.POINTER(ctypes.c_ulong)]
        self._guard.restype = None

    @property
    def guard(self) -> GuardCounts:
        """What the controller's guard replaced in the last :meth:`run` (mbd.guard)."""
        counts = (ctypes.c_ulong * len(fields(GuardCounts)))()
        self._guard(counts)
        return GuardCounts(*(int(c) for c in counts))

    def defaults(self) -> dict[str, float]:
        """The tunable parameters as the loop's ``<model>_init()`` leaves them, by the
        code's own names (``<model>_param_names``)."""
        name = self.system.name
        capacity = len(self.gen.context["params"])
        values = (ctypes.c_double * max(1, capacity))()
        n = self._defaults(capacity, values)
        if n < 0:
            raise ModelError(
                f"the generated code of '{name}' holds more tunable parameters than its "
                f"context lists ({capacity}), or refused to read one back"
            )
        table = (ctypes.c_char_p * (n + 1)).in_dll(self._lib, f"{name}_param_names")
        if table[n] is not None:
            raise ModelError(f"{name}_param_names: the table is not {n} names long")
        return {table[i].decode(): float(values[i]) for i in range(n)}

    def run(
        self,
        stop: float,
        inputs: Mapping[str, InputSpec] | None = None,
        params: Mapping[str, float] | None = None,
    ) -> SimulationResult:
        """Run the loop from 0 to ``stop``; the result has the names of ``simulate``'s.

        ``params`` overrides parameters by name: the plant runs with them, the controller
        gets the tunable ones through ``set_param`` and keeps its defaults otherwise.
        """
        system, gen = self.system, self.gen
        cont, disc = system.continuous, system.discrete
        n = int(round(stop / self.dt))
        t_half = np.arange(2 * n + 1) * (self.dt / 2)
        if inputs:
            ext = np.ascontiguousarray(sample_inputs(system, dict(inputs), t_half))
        else:  # the model's own stimuli: sampled once per duration, reused by every run
            if self._default_ext is None or len(self._default_ext) != len(t_half):
                self._default_ext = np.ascontiguousarray(sample_inputs(system, {}, t_half))
            ext = self._default_ext
        p = system.parameter_vector(params)
        for c in gen.context["constants"]:
            if p[c["p_index"]] != c["value"]:
                raise ModelError(
                    f"parameter '{c['name']}' is folded into the generated code as "
                    f"{c['value']!r}; it cannot be run with {p[c['p_index']]!r}"
                )
        overridden = [q for q in gen.context["params"] if q["name"] in (params or {})]
        tun_i = np.array([q["index"] for q in overridden], dtype=np.intc)
        tun_v = np.array([p[q["p_index"]] for q in overridden], dtype=float)
        rec = {
            "x": np.empty((n + 1, len(cont.states))),
            "yc": np.empty((n + 1, len(cont.outputs))),
            "z": np.empty((n + 1, len(disc.states))),
            "yd": np.empty((n + 1, len(disc.outputs))),
        }
        dp = ctypes.POINTER(ctypes.c_double)

        def ptr(a):
            return a.ctypes.data_as(dp)

        rc = self._fn(
            n,
            self.sub,
            ptr(ext),
            ptr(cont.x0.copy()),
            ptr(p),
            len(tun_i),
            tun_i.ctypes.data_as(ctypes.POINTER(ctypes.c_int)),
            ptr(tun_v),
            ptr(rec["x"]),
            ptr(rec["yc"]),
            ptr(rec["z"]),
            ptr(rec["yd"]),
        )
        if rc < 0:
            raise ModelError(f"generated code of '{system.name}' refused a parameter value")
        if rc > 0:
            raise SimulationError(
                f"model '{system.name}': the state became non-finite at t = {rc * self.dt:.6g} s"
            )
        signals: dict[str, np.ndarray] = {}
        units: dict[str, str] = {}
        for key, sigs in (
            ("x", cont.states),
            ("yc", cont.outputs),
            ("z", disc.states),
            ("yd", disc.outputs),
        ):
            for j, s in enumerate(sigs):
                signals[s.name] = rec[key][:, j]
                units[s.name] = s.unit
        for j, s in enumerate(system.inputs):
            signals[s.name] = ext[::2, j]
            units[s.name] = s.unit
        t = np.arange(n + 1) * self.dt
        return SimulationResult(system.name, t, signals, units, {"dt": self.dt, "engine": "c"})
