"""A demo case: one closed-loop library model through every stage of the pipeline.

:class:`DemoCase` holds the steps every case shares (model, target, FMUs, SIL, HIL,
Gamma); a case supplies its model name, its MIL tracking plot and the loop it analyses
for robust Gamma-stability.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path

from mbd.demo.steps import StepFailed, StepRecord
from mbd.system import System

__all__ = ["DemoCase"]


class DemoCase(ABC):
    """The shared steps; subclasses set the class attributes and the three hooks."""

    title: str = ""
    model_name: str = ""
    #: Step titles that differ per case (key -> title).
    titles: dict[str, str] = {}
    #: Names of the uncertain parameters of :meth:`gamma_system`.
    gamma_parameters: tuple[str, ...] = ()

    def __init__(self, out: Path, quick: bool) -> None:
        self.out, self.quick = out, quick
        self.system: System | None = None
        self.duration = 0.0

    # ------------------------------------------------------------------ hooks
    @abstractmethod
    def choose_duration(self, system: System) -> tuple[float, dict]:
        """Simulated seconds of every run, and case-specific lines of the model summary."""

    @abstractmethod
    def mil(self, rec: StepRecord) -> None:
        """The MIL run and its tracking plot."""

    @abstractmethod
    def gamma_system(self) -> System:
        """The continuous-time closed loop analysed for robust Gamma-stability."""

    # ------------------------------------------------------------------ steps
    def steps(self):
        """The ``(key, title, function)`` list the :class:`~mbd.demo.steps.Pipeline` runs."""
        titles = {
            "model": "Model",
            "mil": "MIL simulation (model in the loop)",
            "target": "Controller C code and POSIX real-time target",
            "fmu": "Plant FMUs (FMI 2.0 and 3.0), validated",
            "sil": "SIL: generated C against the model",
            "hil": "HIL sessions over CAN",
            "gamma": "Robust Gamma-stability",
            **self.titles,
        }
        return [(key, title, getattr(self, key)) for key, title in titles.items()]

    def _rel(self, path: Path | str) -> str:
        return str(Path(path).resolve().relative_to(self.out.resolve()))

    def model(self, rec: StepRecord) -> None:
        from mbd.catalog import load

        self.system = s = load(self.model_name)
        path = self.out / "model" / f"{s.name}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(s.to_json())
        self.duration, extra = self.choose_duration(s)
        rec.summary = {
            "model": f"{s.name}: {s.description}",
            "hash": s.hash,
            "plant states": len(s.continuous.states),
            "controller states": len(s.discrete.states),
            "Ts [s]": s.discrete.Ts,
            "parameters": len(s.parameters),
            **extra,
            "simulated [s]": self.duration,
        }
        rec.artefacts["model (IR JSON)"] = self._rel(path)

    def target(self, rec: StepRecord) -> None:
        from mbd.targets.posix.build import build

        result = build(self.system, self.out / "target")
        self.build = result
        name = self.system.name
        rec.summary = {
            "built": f"{result.executable.name} (C99, -Wall -Wextra -Werror -pedantic)",
            "CAN frames (sensor/command)": f"{len(result.layout.rx)}/{len(result.layout.tx)}",
            "CAN FD": result.layout.fd,
            "controller static memory [B]": result.model_bytes,
            "runtime static memory [B]": result.info.get("runtime_static_bytes"),
        }
        rec.artefacts.update(
            {
                "executable": self._rel(result.executable),
                "DBC": self._rel(result.dbc),
                "controller C header": f"target/controller/{name}.h",
                "controller C source": f"target/controller/{name}.c",
                "Makefile": "target/Makefile",
            }
        )

    def fmu(self, rec: StepRecord) -> None:
        from fmpy import read_model_description
        from fmpy.validation import validate_fmu

        from mbd.codegen.fmu import export_fmu

        for fmi in (2, 3):
            target = self.out / "fmu" / f"{self.system.name}_plant_fmi{fmi}.fmu"
            path = export_fmu(self.system, target, fmi=fmi, part="plant")
            problems = validate_fmu(str(path))
            if problems:
                raise StepFailed(f"fmpy finds problems in {path.name}: {problems}")
            md = read_model_description(str(path))
            kinds = [k for k, v in (("ME", md.modelExchange), ("CS", md.coSimulation)) if v]
            rec.artefacts[f"plant FMU, FMI {fmi}"] = self._rel(path)
            rec.summary[f"FMI {fmi}"] = f"{path.name}: valid (fmpy), {' + '.join(kinds)}"

    def sil(self, rec: StepRecord) -> None:
        from mbd.sil.report import write_report
        from mbd.sil.runner import run_sil
        from mbd.sil.scenario import Scenario

        res = run_sil(
            self.system, Scenario(duration=self.duration), workdir=self.out / "sil", engine="c"
        )
        index = write_report(res, self.out / "sil")
        self.sil_result = res
        worst = max(res.verdicts, key=lambda v: v.max_rel)
        rec.summary = {
            "verdict": "PASS" if res.passed else "FAIL",
            "signals": len(res.verdicts),
            "max relative error": f"{worst.max_rel:.3e} ({worst.name})",
            "tolerance": "abs 1e-12 + rel 1e-12",
            "SIL speed [x real time]": f"{self.duration / max(res.sil_seconds, 1e-9):.0f}",
        }
        rec.artefacts["SIL report"] = self._rel(index)
        first = self.system.discrete.outputs[0].name
        if (self.out / "sil" / f"sil_{first}.png").is_file():
            rec.artefacts["SIL difference plot"] = f"sil/sil_{first}.png"
        if not res.passed:
            bad = [*res.parameter_failures(), *res.failures()]
            raise StepFailed(f"SIL failed on {[v.name for v in bad]}")

    def hil(self, rec: StepRecord) -> None:
        from mbd.demo.hil_step import run_hil_step

        run_hil_step(self, rec)

    def gamma(self, rec: StepRecord) -> None:
        from mbd.analysis.box import ParameterBox
        from mbd.analysis.gamma import analyse
        from mbd.analysis.gamma_plots import plot_report
        from mbd.analysis.polynomial import from_system
        from mbd.analysis.regions import gamma_region
        from mbd.analysis.zero_exclusion import value_sets

        system = self.gamma_system()
        box = ParameterBox.from_ranges(
            {n: (system.parameter(n).min, system.parameter(n).max) for n in self.gamma_parameters}
        )
        poly = from_system(system, list(box.names))
        region = gamma_region(**system.metadata.gamma_region)
        result = analyse(poly, region, box, grid=41 if self.quick else 101)
        (self.out / "gamma").mkdir(parents=True, exist_ok=True)
        png = plot_report(
            result,
            value_sets(poly, region, box),
            self.out / "gamma" / "gamma_region.png",
            boundary=result.boundary,
        )
        self.gamma_result = result
        rec.summary = {
            "verdict": {True: "Gamma-stable on the whole box", False: "NOT Gamma-stable"}.get(
                result.stable, "Gamma-stability unknown (no proof, no witness)"
            ),
            "loop": system.description,
            "degree": poly.degree,
            "region": result.region,
            "box": ", ".join(
                f"{n} in [{lo:.4g}, {hi:.4g}]" for n, lo, hi in zip(box.names, box.lo, box.hi)
            ),
            "box scaling margin k*": f"{result.margin:.4g} <= k* <= {result.margin_upper:.4g}"
            + (" (or more)" if result.capped else ""),
            "certificate": result.certificate,
            "worst point": ", ".join(f"{k} = {v:.4g}" for k, v in (result.worst or {}).items()),
            "method": result.method,
        }
        rec.artefacts["Gamma region plot"] = self._rel(png)
        if result.stable is not True:
            raise StepFailed(f"{system.name} is not proved Gamma-stable for {result.region}")
