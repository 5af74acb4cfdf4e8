"""SIL scenarios: small TOML files that say what to run and how close is close enough.

Example (every key optional except ``duration``)::

    duration = 10.0            # simulated seconds
    dt = 0.001                 # plant integration step [s] (default: Ts, at most 1 ms)
    mode = "closed-loop"       # or "open-loop": recorded inputs replayed into both

    [parameters]               # overrides by parameter name
    m_payload = 1.5

    [tolerance]                # default for every signal; a signal passes if
    abs = 1e-12                #   |mil - sil| <= abs + rel * max|mil|   at every sample
    rel = 1e-12
    [tolerance.signals.tau1]   # per-signal override
    abs = 1e-9

    [[stimulus]]               # steps, ramps, sines, CSV recordings; inputs not given
    signal = "q1_ref"          # keep the model's default stimulus (e.g. its planned
    type = "step"              # trajectory) or their start value
    at = 0.5
    value = 1.0

    [recording]                # open-loop mode: controller inputs by column name
    file = "inputs.csv"        # (relative to the scenario file), first column time [s]

A number may also be written as a constant expression in quotes (``frequency =
"1/(2*pi)"``), read by :func:`mbd.expressions.parse_number`, never by Python.  Errors
name the file, the line and the key.  Tolerances are finite and not negative (an
infinite one cannot fail, a NaN one cannot pass); an open-loop recording must cover the
whole duration (it is not held past its end, the run would compare made-up inputs); CSV
files are UTF-8 with rows of equal length, finite numbers and non-decreasing time.
"""

from __future__ import annotations

import csv
import math
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mbd.errors import MbdError
from mbd.expressions import ExpressionError, parse_number

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Ramp", "Scenario", "ScenarioError", "Sine", "Step", "Tolerance", "load_scenario"]


class ScenarioError(MbdError, ValueError):
    """A scenario file that cannot be used; the message names file, line and key."""


@dataclass(frozen=True)
class Tolerance:
    """Pass when ``|mil - sil| <= abs + rel * max|mil|`` at every sample.

    Both bounds are finite and not negative: an infinite bound passes any difference, a
    NaN or negative one fails every signal whatever the difference.
    """

    abs: float = 1e-12
    rel: float = 1e-12

    def __post_init__(self) -> None:
        for key in ("abs", "rel"):
            v = getattr(self, key)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not (math.isfinite(v) and v >= 0)
            ):
                raise ScenarioError(
                    f"tolerance {key} = {v!r}: expected a finite number >= 0 (inf passes "
                    "everything, nan and negative values fail everything)"
                )

    def bound(self, scale: float) -> float:
        return self.abs + self.rel * scale


@dataclass
class Scenario:
    """What a SIL run does: duration, stimuli, parameter overrides, tolerances."""

    duration: float
    dt: float | None = None
    mode: str = "closed-loop"
    parameters: dict[str, float] = field(default_factory=dict)
    tolerance: Tolerance = field(default_factory=Tolerance)
    signal_tolerances: dict[str, Tolerance] = field(default_factory=dict)
    stimuli: dict[str, float | Callable[[float], float] | tuple[np.ndarray, np.ndarray]] = field(
        default_factory=dict
    )
    recording: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    source: str = "<defaults>"

    def tolerance_for(self, signal: str) -> Tolerance:
        return self.signal_tolerances.get(signal, self.tolerance)

    def check_recording(self) -> None:
        """Raise unless the open-loop recording covers ``0 .. duration`` (see module doc)."""
        if self.mode != "open-loop" or not self.recording:
            return
        t = next(iter(self.recording.values()))[0]
        t0, t1 = float(t[0]), float(t[-1])
        # one part in 1e9 of slack: a recording written as %g text ends at duration exactly
        if t0 > 1e-9 * self.duration or t1 < self.duration * (1 - 1e-9):
            raise ScenarioError(
                f"{self.source}: the recording covers t = {t0:g} to {t1:g} s, but the run lasts "
                f"duration = {self.duration:g} s and recorded inputs are not extended; record "
                f"the whole run or set duration = {t1 - t0:g} (starting at t = 0)"
            )


_TOP_KEYS = {"duration", "dt", "mode", "parameters", "tolerance", "stimulus", "recording"}
_STIMULUS_KEYS = {
    "step": {"signal", "type", "at", "value", "initial"},
    "ramp": {"signal", "type", "start", "stop", "slope", "initial"},
    "sine": {"signal", "type", "amplitude", "frequency", "offset", "phase"},
    "constant": {"signal", "type", "value"},
    "csv": {"signal", "type", "file", "column"},
}


@dataclass(frozen=True)
class Step:
    at: float
    value: float
    initial: float = 0.0

    def __call__(self, t: float) -> float:
        return self.value if t >= self.at else self.initial


@dataclass(frozen=True)
class Ramp:
    start: float
    slope: float
    initial: float = 0.0
    stop: float = math.inf

    def __call__(self, t: float) -> float:
        return self.initial + self.slope * (min(max(t, self.start), self.stop) - self.start)


@dataclass(frozen=True)
class Sine:
    amplitude: float
    frequency: float
    offset: float = 0.0
    phase: float = 0.0

    def __call__(self, t: float) -> float:
        return self.offset + self.amplitude * math.sin(
            2 * math.pi * self.frequency * t + self.phase
        )


class _Locator:
    """Finds the line of a key in the TOML text (tomllib keeps no positions)."""

    def __init__(self, path: str, text: str) -> None:
        self.path, self.lines = path, text.splitlines()

    def line_of(self, key: str, occurrence: int = 0, after: str | None = None) -> int | None:
        start = 0
        if after is not None:
            hits = [
                i
                for i, ln in enumerate(self.lines)
                if re.match(rf"\s*\[+\s*{re.escape(after)}\s*\]+", ln)
            ]
            if len(hits) > occurrence:
                start = hits[occurrence]
        pat = re.compile(rf"\s*[\"']?{re.escape(key)}[\"']?\s*=")
        for i in range(start, len(self.lines)):
            if i > start and after is not None and self.lines[i].lstrip().startswith("["):
                break  # the key is not in its table: point at the table's header
            if pat.match(self.lines[i]):
                return i + 1
        return start + 1 if after is not None else None

    def error(self, key: str, msg: str, **where: Any) -> ScenarioError:
        line = self.line_of(key, **where)
        at = f"{self.path}:{line}" if line else self.path
        return ScenarioError(f"{at}: key '{key}': {msg}")


def _number(
    loc: _Locator,
    key: str,
    value: Any,
    *,
    positive: bool = False,
    non_negative: bool = False,
    **where,
) -> float:
    if isinstance(value, str):  # an expression in quotes, "2*pi*50": the arithmetic grammar
        try:
            value = parse_number(value)
        except ExpressionError as exc:
            raise loc.error(key, str(exc), **where) from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise loc.error(key, f"expected a number, got {value!r}", **where)
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0) or (non_negative and v < 0):
        kind = "positive " if positive else "non-negative " if non_negative else ""
        raise loc.error(key, f"expected a {kind}finite number, got {value!r}", **where)
    return v


def _table(loc: _Locator, key: str, value: Any, what: str, **where) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise loc.error(key, f"expected {what}, got {value!r}", **where)
    return value


def _read_csv(loc: _Locator, base: Path, file: str, key: str, **where) -> dict[str, np.ndarray]:
    from mbd.user_paths import PathError, read_text

    path = (base / file).resolve()
    if not path.is_file():
        raise loc.error(key, f"file '{path}' does not exist", **where)
    try:
        text = read_text(path)
    except PathError as exc:
        raise loc.error(key, str(exc), **where) from None
    try:
        rows = [r for r in csv.reader(text.splitlines()) if r]
    except csv.Error as exc:
        raise loc.error(key, f"'{path}' is not valid CSV: {exc}", **where) from None
    if len(rows) < 2:
        raise loc.error(key, f"'{path}' needs a header line and data", **where)
    header, data = [h.strip() for h in rows[0]], []
    if "" in header or len(set(header)) != len(header):
        raise loc.error(key, f"'{path}': the header needs distinct, non-empty names", **where)
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise loc.error(
                key,
                f"'{path}' line {i} has {len(row)} fields, the header has {len(header)}",
                **where,
            )
        try:
            values = [float(c) for c in row]
        except ValueError:
            if i == 2:  # a units line, as SimulationResult.to_csv writes
                continue
            raise loc.error(key, f"'{path}' line {i} is not numeric", **where) from None
        if not all(math.isfinite(v) for v in values):
            raise loc.error(key, f"'{path}' line {i} holds a non-finite value", **where)
        data.append(values)
    if not data:
        raise loc.error(key, f"'{path}' has no data rows", **where)
    arr = np.array(data, dtype=float)
    bad = np.flatnonzero(np.diff(arr[:, 0]) < 0)
    if bad.size:
        raise loc.error(
            key, f"'{path}': time (first column) decreases after row {bad[0] + 1}", **where
        )
    return {h: arr[:, j] for j, h in enumerate(header)}


def _stimulus(loc: _Locator, base: Path, item: Any, k: int):
    where = {"after": "stimulus", "occurrence": k}
    if not isinstance(item, dict):
        raise loc.error("stimulus", f"stimulus #{k + 1} is {item!r}; use [[stimulus]] tables")
    kind = item.get("type")
    if not isinstance(kind, str) or kind not in _STIMULUS_KEYS:
        raise loc.error(
            "type",
            f"stimulus #{k + 1} type {kind!r} is not one of {sorted(_STIMULUS_KEYS)}",
            **where,
        )
    extra = set(item) - _STIMULUS_KEYS[kind]
    if extra:
        key = sorted(extra)[0]
        raise loc.error(
            key,
            f"not a key of a '{kind}' stimulus (allowed: {sorted(_STIMULUS_KEYS[kind])})",
            **where,
        )
    if not isinstance(item.get("signal"), str):
        raise loc.error("signal", f'stimulus #{k + 1} needs signal = "NAME"', **where)

    def num(key, default=None, positive=False):
        if key not in item:
            if default is None:
                raise loc.error(key, f"a '{kind}' stimulus needs '{key}'", **where)
            return default
        return _number(loc, key, item[key], positive=positive, **where)

    if kind == "step":
        return item["signal"], Step(num("at"), num("value"), num("initial", 0.0))
    if kind == "ramp":
        return item["signal"], Ramp(
            num("start"), num("slope"), num("initial", 0.0), num("stop", math.inf)
        )
    if kind == "sine":
        return item["signal"], Sine(
            num("amplitude"),
            num("frequency", positive=True),
            num("offset", 0.0),
            num("phase", 0.0),
        )
    if kind == "constant":
        return item["signal"], num("value")
    cols = _read_csv(loc, base, str(item.get("file", "")), "file", **where)
    name = item.get("column", item["signal"])
    if not isinstance(name, str) or name not in cols:
        raise loc.error("column", f"CSV has no column '{name}' (it has {list(cols)})", **where)
    t = next(iter(cols.values()))
    return item["signal"], (t, cols[name])


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file."""
    from mbd.user_paths import PathError, read_text

    path = Path(path)
    try:
        text = read_text(path, "scenario")
    except PathError as exc:
        raise ScenarioError(f"cannot read {exc}") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    loc = _Locator(str(path), text)
    for key in doc:
        if key not in _TOP_KEYS:
            raise loc.error(key, f"unknown key (allowed: {sorted(_TOP_KEYS)})")
    if "duration" not in doc:
        raise ScenarioError(f"{path}: key 'duration' is required (simulated seconds)")
    sc = Scenario(duration=_number(loc, "duration", doc["duration"], positive=True))
    sc.source = str(path)
    if "dt" in doc:
        sc.dt = _number(loc, "dt", doc["dt"], positive=True)
    mode = doc.get("mode", "closed-loop")
    if mode not in ("closed-loop", "open-loop"):
        raise loc.error("mode", f"{mode!r} is not 'closed-loop' or 'open-loop'")
    sc.mode = mode
    params = _table(loc, "parameters", doc.get("parameters", {}), "a table [parameters]")
    sc.parameters = {k: _number(loc, k, v, after="parameters") for k, v in params.items()}
    tol = _table(loc, "tolerance", doc.get("tolerance", {}), "a table [tolerance]")

    def tolerance(d: Mapping[str, Any], default: Tolerance, after: str) -> Tolerance:
        for k in d:
            if k not in ("abs", "rel", "signals"):
                raise loc.error(k, "a tolerance has only 'abs' and 'rel'", after=after)
        return Tolerance(
            _number(loc, "abs", d.get("abs", default.abs), non_negative=True, after=after),
            _number(loc, "rel", d.get("rel", default.rel), non_negative=True, after=after),
        )

    sc.tolerance = tolerance(tol, Tolerance(), "tolerance")
    signals = _table(
        loc, "signals", tol.get("signals", {}), "tables [tolerance.signals.NAME]", after="tolerance"
    )
    for name, d in signals.items():
        if not isinstance(d, dict):
            raise loc.error(name, "expected a table of abs/rel", after="tolerance.signals")
        sc.signal_tolerances[name] = tolerance(d, sc.tolerance, f"tolerance.signals.{name}")
    stimuli = doc.get("stimulus", [])
    if not isinstance(stimuli, list):
        raise loc.error("stimulus", "use [[stimulus]] tables")
    for k, item in enumerate(stimuli):
        name, spec = _stimulus(loc, path.parent, item, k)
        if name in sc.stimuli:
            raise loc.error(
                "signal", f"signal '{name}' has two stimuli", after="stimulus", occurrence=k
            )
        sc.stimuli[name] = spec
    if "recording" in doc:
        rec = _table(loc, "recording", doc["recording"], 'a table [recording] with file = "..."')
        extra = sorted(set(rec) - {"file"})
        if extra:
            raise loc.error(extra[0], "a [recording] has only 'file'", after="recording")
        cols = _read_csv(loc, path.parent, str(rec.get("file", "")), "file", after="recording")
        t = next(iter(cols.values()))
        sc.recording = {n: (t, v) for n, v in list(cols.items())[1:]}
    if sc.mode == "open-loop" and not sc.recording:
        raise loc.error("mode", "open-loop mode needs a [recording] file with the inputs")
    try:
        sc.check_recording()
    except ScenarioError as exc:
        raise loc.error("file", str(exc).split(": ", 1)[1], after="recording") from None
    return sc
