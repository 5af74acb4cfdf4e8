"""docs/EXTENDING.md runs: every recipe's code, checked against a reference of its own.

The ``python`` blocks of one ``##`` section run in order in one fresh module, as the page
says; a block whose first line is ``# in mbd/...`` is a registry line and is evaluated
against the real registry class; the ``c`` block is compiled against the runtime's
``rt_bus.h`` with the strict flags and, with its registry line, built into a copy of the
package whose target runs on it.  Each test then checks what the section built
against an independent reference: closed-form solutions (the rack drive, the friction
law at a point, the planar arm's mass matrix and gravity, the thermostat's switching
times), an analytic margin (the disc family) or a second implementation (the batch
target's C against the model's CasADi functions).
"""

from __future__ import annotations

import functools
import math
import re
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from mbd.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]
EXTENDING = ROOT / "docs" / "EXTENDING.md"
THEORY = ROOT / "docs" / "THEORY.md"
REGISTRY_LINE = re.compile(r"^# in (mbd/[\w/]+\.py)")
SECTIONS = [
    "A component",
    "A friction law",
    "A robot",
    "A library model with state events",
    "A Modelica class",
    "A Gamma region",
    "A CAN backend",
    "A target",
]


def sections() -> dict[str, list[tuple[str, str]]]:
    """Section title -> its fenced code blocks as ``(language, code)``, in order."""
    out: dict[str, list[tuple[str, str]]] = {}
    for part in re.split(r"^## ", EXTENDING.read_text(), flags=re.M)[1:]:
        title, _, body = part.partition("\n")
        blocks = re.findall(r"^```(\w*)\n(.*?)^```$", body, flags=re.M | re.S)
        out[title.strip()] = blocks
    return out


def registry_lines(title: str) -> list[tuple[str, str]]:
    """The section's registry blocks as ``(file, code)``."""
    found = []
    for lang, code in sections()[title]:
        match = REGISTRY_LINE.match(code)
        if lang == "python" and match:
            found.append((match.group(1), code))
    return found


@functools.cache
def run_section(title: str) -> dict:
    """Run the section's python blocks (not its registry lines) as one module."""
    name = "extending_" + re.sub(r"\W+", "_", title.lower()).strip("_")
    module = types.ModuleType(name)
    sys.modules[name] = module  # dataclasses look their module up
    for lang, code in sections()[title]:
        if lang == "python" and not REGISTRY_LINE.match(code):
            exec(compile(code, f"{EXTENDING.name}: {title}", "exec"), module.__dict__)
    return module.__dict__


def test_every_recipe_is_on_the_page_with_code():
    found = sections()
    assert list(found) == SECTIONS
    for title in SECTIONS:
        assert any(lang in ("python", "c") for lang, _ in found[title]), title


def test_the_files_the_recipes_name_exist():
    """Every path of the repository the page names (not the new files a recipe adds,
    written with ``<name>`` or the example's own names) is where the page says."""
    text = EXTENDING.read_text()
    named = set(re.findall(r"`((?:mbd|tests|docs)/[\w./-]+)`", text))
    named |= set(re.findall(r"\(((?:mbd|tests|docs)/[\w./-]+)\)", text))
    new = ("mbd/targets/batch/",)
    missing = [p for p in sorted(named) if not p.startswith(new) and not (ROOT / p).exists()]
    assert len(named) > 20
    assert not missing, f"docs/EXTENDING.md names files that do not exist: {missing}"


def test_the_sources_cited_are_in_the_reference_list_of_theory():
    references = THEORY.read_text().split("\n## 19. References\n")[1]
    keys = re.findall(r"^- \*\*\[([^\]]+)\]\*\*", references, flags=re.M)
    prose = re.sub(r"^```.*?^```$", "", EXTENDING.read_text(), flags=re.M | re.S)
    prose = re.sub(r"`[^`]*`", "", prose)  # code spans: [0, 1] is an interval there
    cited = [
        " ".join(c.split())
        for group in re.findall(r"\[([^\]]+)\](?!\()", prose)
        for c in group.split(";")
    ]
    assert len(cited) >= 8
    unknown = [c for c in cited if not any(c == k or c.startswith(k + ",") for k in keys)]
    assert not unknown, f"cited in EXTENDING.md but not listed in THEORY.md: {unknown}"


def test_a_component_rack_drive_moves_as_one_mass():
    ns = run_section("A component")
    m, J, r, F = 3.0, 2e-4, 0.01, 10.0
    assert ns["s_end"] == pytest.approx(F / (2 * (m + J / r**2)), abs=1e-9)
    heavier = ns["rack_drive"].with_parameters(pinion_J=4e-4, rack_r=0.02)
    run = simulate(heavier, 2.0, inputs={"F": 7.0})
    # rk4 is exact on the quadratic s(t)
    assert run.signals["slide_s"][-1] == pytest.approx(7.0 * 4 / (2 * (m + 4e-4 / 0.02**2)))


@pytest.mark.parametrize("v", [0.25, 1.7, -0.6])
def test_a_friction_law_gives_its_formula_at_a_point(v):
    ns = run_section("A friction law")
    slider = ns["slider"]
    names = [s.name for s in slider.states]
    x = np.zeros(len(names))
    x[names.index("body_v")] = v
    xdot = np.asarray(slider.continuous.f(x, [], slider.p0)).ravel()
    F = math.copysign(2.0 + 0.8 * abs(v) ** 1.5, v)  # Olsson et al. 1998, Sec. 2
    assert xdot[names.index("body_v")] == pytest.approx(-F / 4.0, rel=1e-12)
    assert slider.parameter("friction_delta_v").value == 1.5


def test_a_friction_law_has_its_rotational_twin():
    ns = run_section("A friction law")
    twin = ns["RotationalPowerViscousFriction"]()
    assert twin.fu == "N.m" and twin.parameters["F_v"].unit == "N.m.s/rad"


def test_a_robot_has_the_textbook_mass_matrix_and_gravity():
    ns = run_section("A robot")
    arm = ns["planar2r"]()
    l1, l2, m1, m2, g = 0.5, 0.4, 2.0, 1.5, 9.81
    for q1, q2 in np.random.default_rng(7).uniform(-np.pi, np.pi, (5, 2)):
        c2 = math.cos(q2)
        M = [
            [(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2, m2 * (l2**2 + l1 * l2 * c2)],
            [m2 * (l2**2 + l1 * l2 * c2), m2 * l2**2],
        ]
        c1, c12 = math.cos(q1), math.cos(q1 + q2)
        G = [(m1 + m2) * g * l1 * c1 + m2 * g * l2 * c12, m2 * g * l2 * c12]
        assert np.allclose(arm.mass_matrix([q1, q2]), M, rtol=0, atol=1e-12)
        assert np.allclose(arm.gravity([q1, q2]), G, rtol=0, atol=1e-12)
    plant = ns["planar2r_plant"]()
    assert plant.name == "planar2r" and len(plant.states) == 4


def _catalog_entries(title: str, ns: dict) -> dict:
    from mbd.catalog import CATALOG, Entry

    ((path, code),) = registry_lines(title)
    assert path == "mbd/catalog.py"
    scratch: dict = {}
    exec(code, {"CATALOG": scratch, "Entry": Entry})
    for name, entry in scratch.items():
        assert name not in CATALOG, f"{name} is already a library model"
        module, func = entry.factory.split(":")
        assert (ROOT / (module.replace(".", "/") + ".py")).is_file(), entry.factory
        assert func in ns, f"the catalog line names {func}, which the section does not define"
    return scratch


def test_a_robot_catalog_line_names_its_plant():
    ns = run_section("A robot")
    assert list(_catalog_entries("A robot", ns)) == ["planar2r"]


def test_a_model_with_state_events_switches_at_the_closed_form_times():
    ns = run_section("A library model with state events")
    run = simulate(ns["thermostat"](), 300.0, dt=0.5)
    tau, heat, cool = 60.0, math.log((25 - 19) / (25 - 21)), math.log((21 - 15) / (19 - 15))
    expected = [tau * math.log((25 - 18) / (25 - 21))]
    while expected[-1] < 300.0:
        expected.append(expected[-1] + tau * (cool if len(expected) % 2 else heat))
    times = [e.t for e in run.events if e.kind == "state"]
    assert times == pytest.approx(expected[: len(times)], abs=1e-6) and len(times) >= 5
    assert [e.modes_after["heater"] for e in run.events[:4]] == [0.0, 1.0, 0.0, 1.0]
    T = np.asarray(run.signals["T"])
    assert T.max() <= 21.0 + 1e-6 and T[run.t > expected[0]].min() >= 19.0 - 1e-6
    assert list(_catalog_entries("A library model with state events", ns)) == ["thermostat"]


def test_a_modelica_class_is_the_damped_oscillator_of_the_closed_form():
    ns = run_section("A Modelica class")
    oscillator = ns["oscillator"]
    assert [p.name for p in oscillator.parameters] == ["m", "c", "d", "s0"]
    m, c, d = 3.0, 40.0, 1.5  # another point than the page's, by modifier
    run = simulate(oscillator.with_parameters(m=m, c=c, d=d), 1.5, dt=1e-3, x0={"s": 0.2})
    zeta, w_n = d / (2 * math.sqrt(c * m)), math.sqrt(c / m)
    w_d = w_n * math.sqrt(1 - zeta**2)
    t = np.asarray(run.t)
    closed = 0.2 * np.exp(-zeta * w_n * t) * (np.cos(w_d * t) + zeta * w_n / w_d * np.sin(w_d * t))
    assert np.abs(np.asarray(run.signals["s"]) - closed).max() < 1e-9
    v = np.asarray(run.signals["v"])
    energy = (m * v**2 + c * np.asarray(run.signals["s"]) ** 2) / 2
    assert np.allclose(run.signals["energy"], energy, rtol=0, atol=1e-12)


def test_a_gamma_region_proves_and_witnesses_a_family_with_a_known_margin():
    ns = run_section("A Gamma region")
    verdict = ns["verdict"]
    assert verdict.stable is True and verdict.margin <= 3.0 <= verdict.margin_upper
    from mbd.analysis import ParameterBox, analyse

    region = ns["CentredDisc"](1.5, 1.0)
    # q in [0.6, 1.6] holds q = 1.6: roots -1.5 +- 1.26j, outside the disc
    crossing = analyse(ns["family"], region, ParameterBox.parse(["q=0.6:1.6"]))
    assert crossing.stable is False and crossing.witness["q"] > 1.0
    roots = np.roots([1.0, 3.0, 2.25 + crossing.witness["q"]])
    assert np.abs(roots + 1.5).max() >= 1.0
    # the root-free verdicts (Hurwitz maps) and the boundary agree with numpy's roots
    roots = np.random.default_rng(3).uniform(-3.0, 0.0, (400, 2)) * [1, 1j]
    roots = np.concatenate([roots[:, :1] + roots[:, 1:], roots[:, :1] - roots[:, 1:]], axis=1)
    distance = np.abs(roots + 1.5).max(axis=1)
    clear = np.abs(distance - 1.0) > 1e-6
    rows = np.array([np.polynomial.polynomial.polyfromroots(r).real for r in roots])
    assert (region.stable(rows[clear]) == (distance[clear] < 1.0)).all()
    assert 0 < (distance < 1.0).sum() < len(distance)
    for piece in region.boundary_pieces(10.0):
        assert np.abs(region.margin(piece)).max() < 1e-12
    assert np.abs(region.margin(np.array(region.real_points()))).max() == 0.0
    with pytest.raises(ns["RegionError"], match="left half plane"):
        ns["CentredDisc"](1.0, 1.5)


def test_a_can_backend_compiles_against_the_interface_and_matches_its_registry_line(tmp_path):
    from mbd.codegen import toolchain
    from mbd.targets.posix.backends import BUS_BACKENDS, BusBackend
    from mbd.targets.posix.build import RUNTIME_DIR

    ((source,),) = [(code,) for lang, code in sections()["A CAN backend"] if lang == "c"]
    ((path, line),) = registry_lines("A CAN backend")
    assert path == "mbd/targets/posix/backends.py"
    # the page's line is one element of the BUS_BACKENDS tuple (its comma left out, so
    # that ruff's Markdown formatting keeps it a call)
    entry = eval(line.split("\n", 1)[1], {"BusBackend": BusBackend})
    assert entry.name not in [b.name for b in BUS_BACKENDS]
    assert re.search(rf"^const rt_bus_backend_t {entry.symbol} = {{", source, flags=re.M)
    assert f'.name = "{entry.name}"' in source
    header = (RUNTIME_DIR / "rt_bus.h").read_text()
    table = header[header.index("typedef struct {\n    const char *name;") :]
    table = table[: table.index("} rt_bus_backend_t;")]
    members = re.findall(r"\(\*(\w+)\)|const char \*(\w+);", table)
    members = [a or b for a, b in members]
    assert re.findall(r"^\s+\.(\w+) = ", source, flags=re.M) == members
    c_file = tmp_path / entry.source
    c_file.write_text(source)
    toolchain.compile([c_file], tmp_path / "backend.o", kind="object", include_dirs=[RUNTIME_DIR])


def test_a_target_equals_the_models_sampled_partition():
    ns = run_section("A target")
    assert len(ns["batch_outputs"]) == len(ns["rows"]) == 4
    assert ns["batch_outputs"] == ns["model_outputs"]
    assert len(set(ns["batch_outputs"])) == 4  # the integral state moved every sample


@pytest.mark.slow
def test_a_can_backend_from_the_page_carries_the_targets_frames(tmp_path):
    """The page's C file and registry line, added to a copy of the package (nothing else
    changed), give a target that runs on that bus: every frame it sends comes back."""
    import json
    import subprocess

    from rt_support import build_from_copy, copy_with_backend

    ((source,),) = [(code,) for lang, code in sections()["A CAN backend"] if lang == "c"]
    ((_, line),) = registry_lines("A CAN backend")
    entry = line.split("\n", 1)[1].strip()
    package = copy_with_backend(tmp_path, "rt_pipe.c", source, entry)
    _, exe = build_from_copy(
        package,
        "load('dc_motor_speed_pi')",
        tmp_path / "out",
        imports="from mbd.catalog import load\n",
    )
    assert exe.is_relative_to(tmp_path / "out")
    stats_path = tmp_path / "stats.json"
    run = subprocess.run(
        [exe, "--bus", "pipe", "--duration", "0.2", "--priority", "0", "--stats", stats_path],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr
    stats = json.loads(stats_path.read_text())
    assert stats["bus"]["backend"] == "pipe"
    frames = stats["frames"]
    assert frames["tx"] > 2 and frames["tx_errors"] == 0
    # each command frame came back to the target as its own frame, but the last cycle's
    # and the safe outputs' sent at the stop (one frame each), still in the pipe
    assert frames["rx"] == frames["own_id"] == frames["tx"] - 2
