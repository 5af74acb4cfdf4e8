"""modelDescription.xml (FMI 2.0 and 3.0) and buildDescription.xml from one variable table.

Both versions are written from the same :class:`~mbd.codegen.fmu.variables.VariableTable`;
they differ only in spelling (``ScalarVariable``/``Real`` and 1-based positions in FMI 2,
``Float64`` and value references in FMI 3).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

from mbd import __version__
from mbd.codegen.fmu.units import base_unit
from mbd.codegen.fmu.variables import FmuVariable, Unknown, VariableTable

__all__ = ["build_description", "model_description", "source_files"]

_STRUCTURED = re.compile(r"^(der\()?[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*\)?$")


def _num(x: float) -> str:
    return repr(float(x))


def source_files(fmi: int) -> list[str]:
    """The C files to compile, in order; headers and the kernels (which ``model.c``
    includes) sit beside them in ``sources/``."""
    return [f"fmi{fmi}_runtime.c", "instance.c", "variables.c", "cosimulation.c", "model.c"]


def _naming(table: VariableTable) -> str:
    ok = all(
        _STRUCTURED.match(v.name) and v.name.count("(") == v.name.count(")") for v in table.declared
    )
    return "structured" if ok else "flat"


def _root(table: VariableTable, fmi: int) -> ET.Element:
    attrs = {
        "fmiVersion": "2.0" if fmi == 2 else "3.0",
        "modelName": table.model_name,
        ("guid" if fmi == 2 else "instantiationToken"): table.guid,
        "description": table.description
        or f"{table.part} of model '{table.model_name}', exported by mbd",
        "generationTool": f"mbd {__version__}",
        "variableNamingConvention": _naming(table),
    }
    if fmi == 2:
        attrs["numberOfEventIndicators"] = str(table.sizes.get("ni", 0))
    return ET.Element("fmiModelDescription", attrs)


def _interfaces(root: ET.Element, table: VariableTable, fmi: int) -> None:
    mid = table.model_identifier
    variable = table.part != "controller"  # a controller steps at its sample period
    adaptive = table.integrator == "dopri5"  # error-controlled: no fixed internal step
    files = source_files(fmi)
    dd = "true" if table.part == "plant" else "false"  # CasADi sensitivities of f and g
    if fmi == 2:
        common = {
            "modelIdentifier": mid,
            "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": dd,
        }
        elements = []
        if table.me_refusal is None:
            elements.append(
                ET.SubElement(
                    root, "ModelExchange", {**common, "completedIntegratorStepNotNeeded": "true"}
                )
            )
        elements.append(
            ET.SubElement(
                root,
                "CoSimulation",
                {
                    **common,
                    "canHandleVariableCommunicationStepSize": "true" if variable else "false",
                    "canInterpolateInputs": "false",
                    "maxOutputDerivativeOrder": "0",
                    "canRunAsynchronuously": "false",
                },
            )
        )
        for el in elements:
            src = ET.SubElement(el, "SourceFiles")
            for f in files:
                ET.SubElement(src, "File", {"name": f})
        return
    common = {
        "modelIdentifier": mid,
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "providesDirectionalDerivatives": dd,
        "providesAdjointDerivatives": dd,
    }
    if table.me_refusal is None:
        ET.SubElement(root, "ModelExchange", {**common, "needsCompletedIntegratorStep": "false"})
    ET.SubElement(
        root,
        "CoSimulation",
        {
            **common,
            "canHandleVariableCommunicationStepSize": "true" if variable else "false",
            **(
                {}
                if adaptive
                else {"fixedInternalStepSize": _num(table.step if variable else table.period)}
            ),
            "maxOutputDerivativeOrder": "0",
            "hasEventMode": "false",
            "providesIntermediateUpdate": "false",
        },
    )


def _preamble(root: ET.Element, table: VariableTable) -> None:
    units = table.units
    if units:
        ud = ET.SubElement(root, "UnitDefinitions")
        for u in units:
            el = ET.SubElement(ud, "Unit", {"name": u})
            base = base_unit(u)
            if base is not None:
                ET.SubElement(
                    el,
                    "BaseUnit",
                    {k: _num(v) if k == "factor" else str(v) for k, v in base.items()},
                )
    cats = ET.SubElement(root, "LogCategories")
    ET.SubElement(
        cats,
        "Category",
        {
            "name": "logStatusError",
            "description": "Errors, with the reason (always logged)",
        },
    )
    step = table.step if table.part == "plant" else table.period
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stepSize": _num(step)})


def _value_attributes(v: FmuVariable, position: dict[int, int], fmi: int) -> dict[str, str]:
    attrs: dict[str, str] = {}
    if v.unit:
        attrs["unit"] = v.unit
    if v.start is not None:
        attrs["start"] = _num(v.start)
    if v.derivative is not None:
        attrs["derivative"] = str(position[v.derivative] if fmi == 2 else v.derivative)
    if v.min is not None:
        attrs["min"] = _num(v.min)
    if v.max is not None:
        attrs["max"] = _num(v.max)
    return attrs


def _variables(root: ET.Element, table: VariableTable, fmi: int) -> dict[int, int]:
    mv = ET.SubElement(root, "ModelVariables")
    position = {v.value_reference: i + 1 for i, v in enumerate(table.declared)}
    for v in table.declared:
        attrs = {"name": v.name, "valueReference": str(v.value_reference)}
        if v.description:
            attrs["description"] = v.description
        attrs["causality"] = v.causality
        attrs["variability"] = v.variability
        if v.initial is not None and v.causality not in ("parameter", "input"):
            attrs["initial"] = v.initial
        if fmi == 2:
            sv = ET.SubElement(mv, "ScalarVariable", attrs)
            ET.SubElement(sv, "Real", _value_attributes(v, position, fmi))
        else:
            ET.SubElement(mv, "Float64", {**attrs, **_value_attributes(v, position, fmi)})
    return position


def _structure(root: ET.Element, table: VariableTable, fmi: int, position: dict[int, int]) -> None:
    ms = ET.SubElement(root, "ModelStructure")

    def ref(vr: int) -> str:
        return str(position[vr] if fmi == 2 else vr)

    def entry(parent: ET.Element, tag: str, u: Unknown) -> None:
        key = "index" if fmi == 2 else "valueReference"
        attrs = {key: ref(u.value_reference)}
        dependencies = u.dependencies_for(fmi)
        if dependencies is not None:
            attrs["dependencies"] = " ".join(ref(d) for d in dependencies)
        ET.SubElement(parent, tag, attrs)

    sections = (
        ("Outputs", "Output", table.outputs),
        ("Derivatives", "ContinuousStateDerivative", table.derivatives),
        ("InitialUnknowns", "InitialUnknown", table.initial_unknowns),
    )
    for group, tag3, unknowns in sections:
        if not unknowns:
            continue
        if fmi == 2:
            parent = ET.SubElement(ms, group)
            for u in unknowns:
                entry(parent, "Unknown", u)
        else:
            for u in unknowns:
                entry(ms, tag3, u)
    if fmi == 3:  # FMI 2 counts them in numberOfEventIndicators
        for u in table.event_indicators:
            entry(ms, "EventIndicator", u)


def model_description(table: VariableTable, fmi: int) -> str:
    """The modelDescription.xml text of ``table`` for FMI ``fmi`` (2 or 3)."""
    if fmi not in (2, 3):
        raise ValueError(f"FMI version must be 2 or 3, got {fmi!r}")
    root = _root(table, fmi)
    _interfaces(root, table, fmi)
    _preamble(root, table)
    position = _variables(root, table, fmi)
    _structure(root, table, fmi, position)
    ET.indent(root, "  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


def build_description(table: VariableTable) -> str:
    """The FMI 3 ``sources/buildDescription.xml``: one C99 build of the shared library."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": table.model_identifier})
    fs = ET.SubElement(bc, "SourceFileSet", {"language": "C99"})
    for f in source_files(3):
        ET.SubElement(fs, "SourceFile", {"name": f})
    ET.SubElement(bc, "Library", {"name": "m"})
    ET.indent(root, "  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"
