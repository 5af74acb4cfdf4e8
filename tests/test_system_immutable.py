"""A built System cannot change: every mutation raises, and no stage changes a model's hash.

The hash is the SHA-256 of the canonical JSON (:attr:`System.hash`); the checks here
recompute it from ``json.dumps`` of the plain ``to_dict()`` so that a cached or stale value
could not hide a change.
"""

import copy
import hashlib
import json
import pickle
from dataclasses import FrozenInstanceError
from types import MappingProxyType

import casadi as ca
import numpy as np
import pytest

from mbd.catalog import CATALOG, load
from mbd.metadata import Metadata, MetadataError, Stimulus
from mbd.simulation import simulate
from mbd.system import Continuous, Discrete, InconsistentSystem, Parameter, Signal, System

META = {
    "stimuli": {"r": {"t": [0, 0.5, 1.0], "value": [0.0, 1, 1.0]}},
    "duration": 1,
    "equations": {"plant": ["x' = -a x + u"], "controller": ["u = k (r - y)"]},
    "equation_counts": {"differential": 1},
    "paths": {"a": "plant.a"},
    "gamma_region": {"sigma": 0.5, "zeta": 0.3, "hyperbola": [0.1, 0.2]},
    "tracking_error_bound": {"y - r": 0.25},
    "notes": {"nested": [[1, 2], {"deep": [True, None, "s"]}]},
}


def canonical_hash(system: System) -> str:
    text = json.dumps(system.to_dict(), indent=None, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def hybrid(meta=META) -> System:
    """Plant x' = -a x + u under a sampled P controller u = k (r - y)."""
    x, u, a = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("a")
    k, r, y = ca.SX.sym("k"), ca.SX.sym("r"), ca.SX.sym("y")
    p = ca.vertcat(a, k)
    plant = Continuous.from_sx(
        states=[Signal("x", "m", start=1.0)], inputs=[Signal("u", "m/s", min=-2, max=2)],
        outputs=[Signal("y", "m")], x=x, u=u, p=p, xdot=-a * x + u, y=x,
    )  # fmt: skip
    ctrl = Discrete.from_sx(
        Ts=0.01, states=[], inputs=[Signal("r"), Signal("y")],
        outputs=[Signal("u", "m/s", safe=0.0)], z=[], u=[r, y], p=p, z_next=[], y=k * (r - y),
    )  # fmt: skip
    return System(
        "lag_p",
        parameters=[Parameter("a", 2.0, "1/s", min=1.0, max=3.0), Parameter("k", 4.0)],
        continuous=plant,
        discrete=ctrl,
        description="sampled P control of a lag",
        metadata=meta,
    )


def mutations(s: System):
    """Every way a caller could try to change ``s``: (label, callable) pairs."""
    md = s.metadata
    yield "assign name", lambda: setattr(s, "name", "other")
    yield "assign description", lambda: setattr(s, "description", "x")
    yield "assign parameters", lambda: setattr(s, "parameters", ())
    yield "assign continuous", lambda: setattr(s, "continuous", None)
    yield "assign discrete", lambda: setattr(s, "discrete", None)
    yield "assign output_names", lambda: setattr(s, "output_names", ("y",))
    yield "assign metadata", lambda: setattr(s, "metadata", {})
    yield "new attribute", lambda: setattr(s, "cache", 1)
    yield "delete name", lambda: delattr(s, "name")
    yield "object.__dict__", lambda: s.__dict__.update(name="x")
    yield "parameters item", lambda: s.parameters.__setitem__(0, Parameter("a", 1.0))
    yield "parameters append", lambda: s.parameters.append(Parameter("b", 1.0))
    yield "parameter value", lambda: setattr(s.parameters[0], "value", 3.0)
    yield "parameter range", lambda: setattr(s.parameter("a"), "max", 9.0)
    yield "output_names append", lambda: s.output_names.append("x")
    yield "outputs append", lambda: s.outputs.append(Signal("z"))
    yield "inputs append", lambda: s.inputs.append(Signal("z"))
    yield "states append", lambda: s.states.append(Signal("z"))
    yield "parameter_names append", lambda: s.parameter_names.append("z")
    yield "partitions append", lambda: s.partitions.append(None)
    for part in s.partitions:
        kind = type(part).__name__
        yield f"{kind} states item", lambda p=part: p.states.__setitem__(0, Signal("z"))
        yield f"{kind} inputs append", lambda p=part: p.inputs.append(Signal("z"))
        yield f"{kind} outputs extend", lambda p=part: p.outputs.extend([Signal("z")])
        yield f"{kind} assign states", lambda p=part: setattr(p, "states", ())
        yield f"{kind} signal start", lambda p=part: setattr(p.outputs[0], "start", 5.0)
        yield f"{kind} signal range", lambda p=part: setattr(p.inputs[0], "min", -9.0)
        yield f"{kind} state_names append", lambda p=part: p.state_names.append("z")
    yield "Continuous f", lambda: setattr(s.continuous, "f", s.continuous.g)
    yield "Discrete Ts", lambda: setattr(s.discrete, "Ts", 1.0)
    yield "metadata item", lambda: md.__setitem__("duration", 2.0)
    yield "metadata delete", lambda: md.__delitem__("duration")
    yield "metadata update", lambda: md.update(duration=2.0)
    yield "metadata setdefault", lambda: md.setdefault("new", 1)
    yield "metadata pop", lambda: md.pop("duration")
    yield "metadata attribute", lambda: setattr(md, "_data", {})
    yield "nested dict item", lambda: md["equations"].__setitem__("plant", [])
    yield "nested dict clear", lambda: md["stimuli"]["r"].clear()
    yield "nested list item", lambda: md["equations"]["plant"].__setitem__(0, "x' = 0")
    yield "nested list append", lambda: md["equations"]["plant"].append("more")
    yield "deep list append", lambda: md["notes"]["nested"][1]["deep"].append(1)
    yield "deep list item", lambda: md["notes"]["nested"][0].__setitem__(0, 5)
    yield "typed stimuli item", lambda: md.stimuli.__setitem__("r", None)
    yield "stimulus times", lambda: md.stimuli["r"].t.__setitem__(0, 0.1)
    yield "stimulus values", lambda: md.stimuli["r"].value.fill(0.0)
    yield "stimulus assign", lambda: setattr(md.stimuli["r"], "t", np.zeros(3))
    yield "typed equations", lambda: md.equations["plant"].append("more")
    yield "typed region", lambda: md.gamma_region.__setitem__("sigma", 0.0)
    yield "typed paths", lambda: md.paths.__setitem__("k", "ctrl.k")
    yield "typed counts", lambda: md.equation_counts.__setitem__("differential", 2)
    yield "typed bound", lambda: md.tracking_error_bound.__setitem__("y - r", 1.0)


MUTATIONS = [label for label, _ in mutations(hybrid())]


@pytest.mark.parametrize("label", MUTATIONS)
def test_every_mutation_of_a_built_system_raises(label):
    s = hybrid()
    before, text = canonical_hash(s), s.to_json()
    attempt = dict(mutations(s))[label]
    with pytest.raises((AttributeError, TypeError, ValueError)):
        attempt()
    assert canonical_hash(s) == before == s.hash and s.to_json() == text


def test_assignment_errors_say_how_to_build_a_new_system():
    s = hybrid()
    with pytest.raises(FrozenInstanceError, match=r"model 'lag_p' is immutable.*replace"):
        s.name = "other"


def test_what_the_caller_keeps_does_not_reach_the_system():
    meta = copy.deepcopy(META)
    params = [Parameter("a", 2.0, "1/s", min=1.0, max=3.0), Parameter("k", 4.0)]
    s = hybrid(meta)
    before = canonical_hash(s)
    meta["duration"] = 5.0
    meta["equations"]["plant"].append("changed")
    meta["stimuli"]["r"]["t"][0] = -1.0
    params.append(Parameter("b", 1.0))
    states = [Signal("x")]
    part = Continuous(states, [], [], s.continuous.f, s.continuous.g)
    states.append(Signal("z"))
    assert part.states == (Signal("x"),) and isinstance(part.inputs, tuple)
    assert canonical_hash(s) == before and s.metadata.duration == 1.0


def test_public_sequences_are_tuples():
    s = hybrid()
    for seq in (
        s.parameters, s.output_names, s.inputs, s.outputs, s.states, s.partitions,
        s.parameter_names, s.continuous.states, s.continuous.state_names,
        s.discrete.inputs, s.discrete.input_names, s.discrete.output_names,
    ):  # fmt: skip
        assert isinstance(seq, tuple)
    assert isinstance(s.metadata["equations"], MappingProxyType)
    assert s.metadata["equations"]["plant"] == ("x' = -a x + u",)


def test_replace_builds_a_new_system_and_leaves_the_old_one():
    s = hybrid()
    before = canonical_hash(s)
    t = s.replace(name="lag_p2", description="renamed")
    assert (s.name, s.description, canonical_hash(s)) == ("lag_p", "sampled P control of a lag",
                                                          before)  # fmt: skip
    assert (t.name, t.description) == ("lag_p2", "renamed") and t.hash != before
    assert t.continuous is s.continuous and t.metadata is s.metadata
    assert s.replace().hash == before  # no change, same content
    u = s.with_metadata(duration=3.0, map="clutter")
    assert u.metadata.duration == 3.0 and u.metadata["map"] == "clutter"
    assert s.metadata.duration == 1.0 and "map" not in s.metadata and canonical_hash(s) == before
    assert u.metadata["equations"] == s.metadata["equations"]
    with pytest.raises(TypeError, match="unknown field 'states'"):
        s.replace(states=())
    with pytest.raises(InconsistentSystem, match="output 'y' is not produced"):
        s.replace(continuous=None)  # checked like any new System


def test_copies_and_pickles_are_equal_systems():
    s = hybrid()
    for other in (copy.copy(s), copy.deepcopy(s), pickle.loads(pickle.dumps(s))):
        assert other is not s and other.hash == s.hash
        assert other.metadata.stimuli == s.metadata.stimuli


def test_json_round_trip_keeps_metadata_exactly():
    """Integers stay integers, lists stay lists: the JSON text (and hash) is unchanged."""
    s = hybrid()
    assert json.loads(s.to_json())["metadata"] == META
    meta_json = json.dumps(s.to_dict()["metadata"], sort_keys=True)
    assert meta_json == json.dumps(META, sort_keys=True)  # "duration": 1, not 1.0
    back = System.from_json(s.to_json())
    assert back.hash == s.hash == canonical_hash(back)
    assert back.metadata == META and s.metadata == back.metadata
    assert type(s.to_dict()["metadata"]["equations"]["plant"]) is list


def test_typed_metadata():
    md = hybrid().metadata
    st = md.stimuli["r"]
    assert isinstance(st, Stimulus) and st.t.dtype == float
    assert np.array_equal(st.t, [0.0, 0.5, 1.0]) and (st.end, st.at_end) == (1.0, 1.0)
    assert md.duration == 1.0 and isinstance(md.duration, float)
    assert dict(md.gamma_region) == {"sigma": 0.5, "zeta": 0.3, "hyperbola": (0.1, 0.2)}
    assert md.equations["controller"] == ("u = k (r - y)",)
    assert dict(md.equation_counts) == {"differential": 1} and md.paths["a"] == "plant.a"
    assert md.tracking_error_bound["y - r"] == 0.25
    empty = Metadata()
    assert (empty.duration, empty.gamma_region) == (None, None)
    assert not (empty.stimuli or empty.equations or empty.paths or empty.equation_counts)


def test_default_stimulus_drives_the_simulation():
    """The typed series is what MIL uses for an input that a run does not give."""
    s = hybrid()
    res = simulate(s, 1.0, dt=0.01)
    assert np.allclose(res["r"], np.interp(res.t, [0, 0.5, 1.0], [0, 1, 1]))


BAD_METADATA = [
    ({"stimuli": {"r": {"t": [0, 1], "value": [0]}}}, r"stimuli'\]\['r'\] needs 't' and 'value'"),
    ({"stimuli": {"r": {"t": [1, 0], "value": [0, 1]}}}, r"\['r'\] has decreasing times"),
    ({"stimuli": {"r": {"t": [0, float("nan")], "value": [0, 1]}}}, "not finite"),
    ({"stimuli": {"r": {"t": [0, 1], "value": ["0", "1"]}}}, r"\['value'\] must be a list of"),
    ({"stimuli": {"r": {"t": [0], "value": [0], "dt": 1}}}, r"must be \{'t'"),
    ({"stimuli": {"x": {"t": [0], "value": [0]}}}, "series for 'x', which is not an input"),
    ({"stimuli": [1, 2]}, r"metadata\['stimuli'\] must be"),
    ({"duration": -1.0}, r"metadata\['duration'\] must be a finite number > 0"),
    ({"duration": True}, r"metadata\['duration'\]"),
    ({"gamma_region": {"discrete": True}}, "unknown key; it takes hurwitz"),
    ({"gamma_region": {"sigma": "0.5"}}, r"\['sigma'\] must be a number"),
    ({"gamma_region": {"hyperbola": [1]}}, r"\['hyperbola'\] must be \[sigma, zeta\]"),
    ({"equations": {"plant": "x' = u"}}, r"\['plant'\] must be a list of strings"),
    ({"equation_counts": {"n": 1.5}}, r"\['n'\] must be an integer"),
    ({"paths": {"a": 1}}, r"metadata\['paths'\]\['a'\] must be a string"),
    ({"tracking_error_bound": {"e": float("inf")}}, "must be a finite number"),
    ({"notes": np.zeros(2)}, r"metadata\['notes'\]: a ndarray is not plain JSON"),
    ({"notes": {1: "one"}}, r"metadata\['notes'\]: key 1 is not a string"),
    ({"notes": [np.int64(1)]}, r"\['notes'\]\[0\]: a int64 is not plain JSON"),
]


@pytest.mark.parametrize("meta, message", BAD_METADATA)
def test_bad_metadata_is_refused_with_the_model_and_key(meta, message):
    with pytest.raises(InconsistentSystem, match="model 'lag_p': .*" + message):
        hybrid(meta)


@pytest.mark.parametrize("meta, message", BAD_METADATA[:1])
def test_metadata_from_a_hostile_ir_file_is_refused(meta, message):
    d = hybrid({}).to_dict()
    d["metadata"] = meta
    with pytest.raises(InconsistentSystem, match=message):
        System.from_json(json.dumps(d))
    with pytest.raises(MetadataError, match=message):
        Metadata(meta)


# ------------------------------------------------------------------ the former mutating builders
def _capture(monkeypatch, module, name):
    """Wrap ``module.name`` (a System builder); the list gets (system, hash, JSON) per call."""
    seen = []
    build = getattr(module, name)

    def recording(*args, **kwargs):
        system = build(*args, **kwargs)
        seen.append((system, canonical_hash(system), system.to_json()))
        return system

    monkeypatch.setattr(module, name, recording)
    return seen


def _assert_untouched(seen, result):
    assert len(seen) == 1
    given, before, text = seen[0]
    assert result is not given
    assert canonical_hash(given) == before == given.hash and given.to_json() == text


def test_diff_drive_planned_leaves_the_tracking_loop_it_got_unchanged(monkeypatch):
    """It renamed the loop of ``diff_drive_tracking`` and added metadata in place."""
    import mbd.models.vehicles as vehicles
    from mbd.planning.closed_loops import diff_drive_planned

    seen = _capture(monkeypatch, vehicles, "diff_drive_tracking")
    planned = diff_drive_planned()
    _assert_untouched(seen, planned)
    given = seen[0][0]
    assert (given.name, planned.name) == ("diff_drive_tracking", "diff_drive_planned")
    assert planned.metadata["map"] == "clutter" and "map" not in given.metadata
    assert planned.metadata.duration == planned.metadata.stimuli["x_r"].end
    assert planned.metadata["planned_path"] and "planned_path" not in given.metadata
    assert planned.continuous is given.continuous and planned.discrete is given.discrete


@pytest.mark.slow
def test_puma560_computed_torque_leaves_the_loop_it_got_unchanged(monkeypatch):
    """It set ``metadata["duration"]`` on the loop of ``computed_torque_loop`` in place."""
    import mbd.models.robots.pick_place as pick_place

    seen = _capture(monkeypatch, pick_place, "computed_torque_loop")
    puma = pick_place.puma560_computed_torque()
    _assert_untouched(seen, puma)
    given = seen[0][0]
    assert given.metadata.duration is None
    assert puma.metadata.duration == pytest.approx(puma.metadata.stimuli["q1_ref"].end)
    assert puma.hash == load("puma560_computed_torque").hash


# ------------------------------------------------------------------ stages on the catalog
def _stages(system: System, tmp):
    """Run each stage the model takes, as its command would; yield the stage's name."""
    from mbd.analysis.box import ParameterBox
    from mbd.analysis.gamma import analyse
    from mbd.analysis.polynomial import PolynomialError, from_system
    from mbd.analysis.regions import gamma_region
    from mbd.codegen import generate
    from mbd.codegen.fmu.export import export_fmu
    from mbd.sil.runner import run_sil
    from mbd.sil.scenario import Scenario

    simulate(system, 0.01)
    yield "simulate"
    if system.discrete is not None:
        gen = generate(system, tmp / "code")
        yield "codegen"
        if system.continuous is not None:
            res = run_sil(system, Scenario(duration=3 * system.discrete.Ts), gen=gen, workdir=tmp)
            assert res.passed, res
            yield "sil"
    hybrid_loop = system.continuous is not None and system.discrete is not None
    for part in ("plant", "controller") if hybrid_loop else (None,):
        export_fmu(system, tmp / f"{part}.fmu", part=part)
        yield f"fmu {part or ''}".strip()
    if system.metadata.gamma_region is not None:
        box = ParameterBox.from_system(system)
        region = gamma_region(**system.metadata.gamma_region)
        try:
            analyse(from_system(system, list(box.names)), region, box, grid=11)
        except PolynomialError as err:  # a hybrid loop: the stage refuses it
            assert "hybrid" in str(err)
        yield "gamma"


# One model per kind, so that every stage runs at least once (all 19 catalog models took
# 4 minutes on 2 cores; mutation is refused by the types, which the tests above check).
HYBRID_STAGES = ["simulate", "codegen", "sil", "fmu plant", "fmu controller"]
STAGE_MODELS = {
    "dc_motor_speed_pi": HYBRID_STAGES,  # flattened from components
    "diff_drive_planned": HYBRID_STAGES,  # a former mutating builder
    "gamma_seed": ["simulate", "fmu", "gamma"],  # continuous, with a Gamma region
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(STAGE_MODELS))
def test_no_stage_changes_a_catalog_model(name, tmp_path):
    assert name in CATALOG
    system = load(name)
    text, before = system.to_json(), canonical_hash(system)
    assert system.hash == before
    ran = []
    for stage in _stages(system, tmp_path):
        ran.append(stage)
        assert canonical_hash(system) == before, f"{stage} changed model '{name}'"
    assert system.to_json() == text and System.from_json(text).hash == before
    assert ran == STAGE_MODELS[name]
