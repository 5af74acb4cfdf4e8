"""The metadata of a System: read-only plain JSON, with typed accessors for what stages read.

A :class:`~mbd.system.System` carries, beside its functions, plain JSON for later stages.
:class:`Metadata` holds a frozen copy of it (nested objects become read-only mappings,
arrays become tuples), so a built System cannot change under a stage that reads it, and
gives the keys that stages read as typed, validated properties:

- ``stimuli``: ``{input: {"t": [...], "value": [...]}}``, default input time series, read
  as ``{input: Stimulus}`` (:attr:`Metadata.stimuli`);
- ``duration``: a number > 0, the length of the model's default run [s];
- ``gamma_region``: ``{"sigma": 0.5, "zeta": 0.3, ...}``, keyword arguments of
  :func:`mbd.analysis.regions.gamma_region` (the keys of :data:`GAMMA_REGION_KEYS`);
- ``equations``: ``{section: ["line", ...]}``, printable equations;
- ``equation_counts``: ``{kind: integer}``;
- ``paths``: ``{IR name: "dotted.component.path"}`` of flattened names;
- ``tracking_error_bound``: ``{"y_s - y_ref": number}``, bounds a design guarantees;
- ``nonlinear_loops``: ``[["t", "a", ...], ...]``, the unknowns of each torn nonlinear
  algebraic loop, its tearing variables first (:mod:`mbd.models.tearing`).

Every other key is kept as it is (read-only) and reaches the JSON unchanged.  Changing
metadata means building a new System (:meth:`~mbd.system.System.with_metadata`).

Example
-------
>>> meta = Metadata({"duration": 2.0, "stimuli": {"r": {"t": [0, 1], "value": [0, 1]}}})
>>> meta.duration, meta.stimuli["r"].at_end
(2.0, 1.0)
>>> meta["stimuli"]["r"]["t"]
(0, 1)
>>> meta.to_dict() == {"duration": 2.0, "stimuli": {"r": {"t": [0, 1], "value": [0, 1]}}}
True
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from mbd.errors import ModelError

__all__ = ["GAMMA_REGION_KEYS", "Metadata", "MetadataError", "Stimulus", "freeze", "thaw"]

#: The keys of ``gamma_region``: keyword arguments of :func:`mbd.analysis.regions.gamma_region`
#: (``discrete`` is not one: whether the region is discrete follows from the analysis).
GAMMA_REGION_KEYS = ("hurwitz", "sigma", "zeta", "radius", "hyperbola")

_EMPTY: Mapping[str, Any] = MappingProxyType({})


class MetadataError(ModelError):
    """Metadata that is not plain JSON, or a known key whose value has the wrong form."""


def freeze(value: Any, where: str = "metadata") -> Any:
    """A read-only copy of the plain JSON ``value``: mappings read-only, arrays tuples.

    Strings, numbers, booleans and None are kept as they are (so the JSON text, and a
    System's hash, do not change); anything else raises :class:`MetadataError` naming
    where it is (``where``, then keys and indices).
    """
    if isinstance(value, Mapping):
        out = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise MetadataError(f"{where}: key {key!r} is not a string")
            out[key] = freeze(item, f"{where}[{key!r}]")
        return MappingProxyType(out)
    if isinstance(value, (list, tuple)):
        if all(type(item) in (float, int, str) for item in value):  # long series, fast
            return tuple(value)
        return tuple(freeze(item, f"{where}[{i}]") for i, item in enumerate(value))
    if value is None or isinstance(value, (str, int, float)):  # bool is an int
        return value
    raise MetadataError(
        f"{where}: a {type(value).__name__} is not plain JSON; give numbers, strings, "
        "booleans, None, lists and string-keyed dicts (numpy arrays via .tolist())"
    )


def thaw(value: Any) -> Any:
    """The plain JSON (dicts and lists) of a value :func:`freeze` made."""
    if isinstance(value, Mapping):
        return {key: thaw(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [thaw(item) for item in value]
    return value


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _read_only(values: Any) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)
class Stimulus:
    """A default input time series: ``value`` at the times ``t``, linear in between.

    Both are read-only float arrays of one length (at least one point); ``t`` does not
    decrease, and every number is finite.  Beyond its ends the series is held.
    """

    t: np.ndarray
    value: np.ndarray

    def __post_init__(self) -> None:
        t, value = _read_only(self.t), _read_only(self.value)
        if t.ndim != 1 or t.shape != value.shape or t.size == 0:
            raise MetadataError(
                f"needs 't' and 'value' of one length (at least 1), got shapes {t.shape} "
                f"and {value.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(value))):
            raise MetadataError("has a time or value that is not finite")
        if np.any(np.diff(t) < 0):
            raise MetadataError("has decreasing times; 't' must not decrease")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "value", value)

    @property
    def at_end(self) -> float:
        """The value held after the last time."""
        return float(self.value[-1])

    @property
    def end(self) -> float:
        """The last time of the series [s]."""
        return float(self.t[-1])

    def series(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t, value)``: the time-series form of a simulation input."""
        return self.t, self.value

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Stimulus):
            return NotImplemented
        return np.array_equal(self.t, other.t) and np.array_equal(self.value, other.value)

    __hash__ = None  # type: ignore[assignment]


def _mapping(value: Any, key: str, what: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise MetadataError(f"metadata['{key}'] must be {what}, got {type(value).__name__}")
    return value


def _stimuli(value: Any) -> Mapping[str, Stimulus]:
    out = {}
    for name, item in _mapping(value, "stimuli", "{input: {'t': [...], 'value': [...]}}").items():
        where = f"metadata['stimuli'][{name!r}]"
        if not isinstance(item, Mapping) or set(item) != {"t", "value"}:
            raise MetadataError(f"{where} must be {{'t': [...], 'value': [...]}}")
        for part in ("t", "value"):
            if not (isinstance(item[part], tuple) and all(_number(v) for v in item[part])):
                raise MetadataError(f"{where}['{part}'] must be a list of numbers")
        try:
            out[name] = Stimulus(item["t"], item["value"])
        except MetadataError as err:
            raise MetadataError(f"{where} {err}") from None
    return MappingProxyType(out)


def _duration(value: Any) -> float:
    if not (_number(value) and math.isfinite(value) and value > 0):
        raise MetadataError(f"metadata['duration'] must be a finite number > 0, got {value!r}")
    return float(value)


def _gamma_region(value: Any) -> Mapping[str, Any]:
    region = _mapping(value, "gamma_region", "{key: value} of " + ", ".join(GAMMA_REGION_KEYS))
    for key, item in region.items():
        where = f"metadata['gamma_region'][{key!r}]"
        if key not in GAMMA_REGION_KEYS:
            raise MetadataError(f"{where}: unknown key; it takes {', '.join(GAMMA_REGION_KEYS)}")
        if key == "hurwitz":
            ok = isinstance(item, bool)
        elif key == "hyperbola":
            ok = isinstance(item, tuple) and len(item) == 2 and all(map(_number, item))
        else:
            ok = _number(item) and math.isfinite(item)
        if not ok:
            want = {"hurwitz": "true or false", "hyperbola": "[sigma, zeta]"}.get(key, "a number")
            raise MetadataError(f"{where} must be {want}, got {item!r}")
    return region


def _table(key: str, check: Any, what: str) -> Any:
    def read(value: Any) -> Mapping[str, Any]:
        table = _mapping(value, key, f"{{name: {what}}}")
        for name, item in table.items():
            if not check(item):
                raise MetadataError(f"metadata['{key}'][{name!r}] must be {what}, got {item!r}")
        return table

    return read


def _nonlinear_loops(value: Any) -> tuple[tuple[str, ...], ...]:
    if not (
        isinstance(value, tuple)
        and all(isinstance(loop, tuple) and loop for loop in value)
        and all(isinstance(name, str) for loop in value for name in loop)
    ):
        raise MetadataError(
            f"metadata['nonlinear_loops'] must be a list of lists of names, got {value!r}"
        )
    return value


_TYPED = {
    "stimuli": _stimuli,
    "duration": _duration,
    "gamma_region": _gamma_region,
    "equations": _table(
        "equations",
        lambda v: isinstance(v, tuple) and all(isinstance(s, str) for s in v),
        "a list of strings",
    ),
    "equation_counts": _table(
        "equation_counts", lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"
    ),
    "paths": _table("paths", lambda v: isinstance(v, str), "a string"),
    "tracking_error_bound": _table(
        "tracking_error_bound", lambda v: _number(v) and math.isfinite(v), "a finite number"
    ),
    "nonlinear_loops": _nonlinear_loops,
}


class Metadata(Mapping[str, Any]):
    """Read-only plain JSON of a System, with typed properties for the keys stages read.

    ``Metadata(data)`` freezes a copy of ``data`` (see :func:`freeze`) and validates the
    known keys (the table in :mod:`mbd.metadata`); a wrong form raises
    :class:`MetadataError`.  Indexing gives the frozen JSON, the properties the typed
    values.  Two metadata are equal when their JSON is, and metadata equals a plain dict
    with the same JSON.
    """

    __slots__ = ("_data", "_typed")

    def __init__(self, data: Mapping[str, Any] | None = None) -> None:
        frozen = freeze(data if data is not None else {})
        typed = {key: read(frozen[key]) for key, read in _TYPED.items() if key in frozen}
        object.__setattr__(self, "_data", frozen)
        object.__setattr__(self, "_typed", typed)

    # ----------------------------------------------------------------- mapping
    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Mapping):
            return NotImplemented
        return self.to_dict() == thaw(other)

    __hash__ = None  # type: ignore[assignment]

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Metadata is read-only (setting '{name}'); build a new one")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"Metadata is read-only (deleting '{name}'); build a new one")

    def __reduce__(self) -> tuple[Any, ...]:
        return (Metadata, (self.to_dict(),))

    def __repr__(self) -> str:
        return f"Metadata({', '.join(self._data)})"

    def to_dict(self) -> dict[str, Any]:
        """The plain JSON (dicts and lists), as it was given."""
        return thaw(self._data)

    # ----------------------------------------------------------------- typed keys
    @property
    def stimuli(self) -> Mapping[str, Stimulus]:
        """Default input time series by input name, used whenever a run gives no input."""
        return self._typed.get("stimuli", _EMPTY)

    @property
    def duration(self) -> float | None:
        """Length of the model's default run [s] (for example its planned motion)."""
        return self._typed.get("duration")

    @property
    def gamma_region(self) -> Mapping[str, Any] | None:
        """Keyword arguments of :func:`mbd.analysis.regions.gamma_region` for this model."""
        return self._typed.get("gamma_region")

    @property
    def equations(self) -> Mapping[str, tuple[str, ...]]:
        """Printable equations by section (``mbd info MODEL --equations``)."""
        return self._typed.get("equations", _EMPTY)

    @property
    def equation_counts(self) -> Mapping[str, int]:
        """How many equations of each kind the model was built from."""
        return self._typed.get("equation_counts", _EMPTY)

    @property
    def paths(self) -> Mapping[str, str]:
        """The dotted component path of each flattened IR name that differs from it."""
        return self._typed.get("paths", _EMPTY)

    @property
    def tracking_error_bound(self) -> Mapping[str, float]:
        """Bounds the model's designer guarantees on tracking errors, by error expression."""
        return self._typed.get("tracking_error_bound", _EMPTY)

    @property
    def nonlinear_loops(self) -> tuple[tuple[str, ...], ...]:
        """The unknowns of each torn nonlinear loop, its tearing variables first."""
        return self._typed.get("nonlinear_loops", ())
