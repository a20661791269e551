"""What a sweep runs: a diagram, the parameters it varies (a grid and random draws), the metrics
it records per case. Read from a sweep file, built from CLI strings, or written in Python.

A sweep file (``cosim sweep FILE``)::

    sweep:
      diagram: gierlak2019.yaml          # relative to this file
      set: [simulation.t_end=50]         # optional --set overrides for every case
      grid:                              # the cartesian product of these
        surface.Ke: [800, 1333, 2000]
        controller.seed: "0:10"          # integers 0..9, as --grid controller.seed=0:10
      random:                            # drawn anew for each case (samples per grid point)
        controller.mu0: uniform(0.5, 1.5)
      samples: 4
      seed: 0                            # of the random draws: the cases are reproducible
      engine: auto
    metrics:
      position_rms_cycle_1: {rms: "controller.e[0]", window: [5, 17]}
      force_error_final: {final: [force.F_d, surface.F_n]}   # a difference of two signals

Cases: every point of the grid, ``samples`` times over with fresh random draws (only the grid
when ``samples`` is 0, only the draws when there is no grid). Each case has an id made from its
parameter values, which ``--resume`` uses to skip what is done.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.analysis.metrics import Metric, parse_metrics
from cosim.core.diagram import Simulation
from cosim.core.snapshot import SimulationState, StateError, structure_digest
from cosim.engines.batch import parse_batch_values
from cosim.engines.choose import ENGINES
from cosim.errors import CosimError, DiagramError
from cosim.load.loader import _closest, load
from cosim.load.schema import ENDPOINT
from cosim.load.yaml_source import Locations, read_yaml

__all__ = ["Case", "Distribution", "SweepSpec", "parse_distribution", "sweep_schema"]

_DISTRIBUTION = re.compile(r"^\s*(uniform|uniform_int|normal|loguniform|choice)\s*\((.*)\)\s*$")


@dataclass(frozen=True)
class Distribution:
    """``uniform(a, b)``, ``uniform_int(a, b)`` (a..b, both included), ``normal(mean, sd)``,
    ``loguniform(a, b)`` or ``choice(v1, v2, ...)``."""

    kind: str
    arguments: tuple[Any, ...]

    def draw(self, rng: np.random.Generator) -> Any:
        a = self.arguments
        if self.kind == "uniform":
            return float(rng.uniform(a[0], a[1]))
        if self.kind == "uniform_int":
            return int(rng.integers(a[0], a[1], endpoint=True))
        if self.kind == "normal":
            return float(rng.normal(a[0], a[1]))
        if self.kind == "loguniform":
            return float(np.exp(rng.uniform(np.log(a[0]), np.log(a[1]))))
        return a[int(rng.integers(len(a)))]

    def __str__(self) -> str:
        return f"{self.kind}({', '.join(map(str, self.arguments))})"


def _number_or_word(text: str) -> Any:
    text = text.strip()
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_distribution(text: str, where: str) -> Distribution:
    """A distribution from its text (no eval: a fixed grammar)."""
    match = _DISTRIBUTION.match(str(text))
    if not match:
        raise DiagramError(where, f"'{text}' is not a distribution",
                           "expected uniform(a, b), uniform_int(a, b), normal(mean, sd), loguniform(a, b) "
                           "or choice(v1, v2, ...)")
    kind, inner = match.groups()
    arguments = tuple(_number_or_word(v) for v in inner.split(",")) if inner.strip() else ()
    numeric = all(isinstance(v, (int, float)) for v in arguments)
    if kind == "choice":
        if not arguments:
            raise DiagramError(where, "choice() needs at least one value")
    elif len(arguments) != 2 or not numeric:
        raise DiagramError(where, f"{kind}() takes two numbers, got '{inner.strip()}'")
    elif kind == "uniform_int" and not all(isinstance(v, int) for v in arguments):
        raise DiagramError(where, f"uniform_int() takes two integers, got '{inner.strip()}'")
    elif kind in ("uniform", "uniform_int", "loguniform") and arguments[0] > arguments[1]:
        raise DiagramError(where, f"{kind}({inner.strip()}): the lower bound is above the upper")
    elif kind == "loguniform" and arguments[0] <= 0:
        raise DiagramError(where, f"loguniform({inner.strip()}) needs positive bounds")
    elif kind == "normal" and arguments[1] < 0:
        raise DiagramError(where, f"normal({inner.strip()}): the standard deviation is negative")
    return Distribution(kind, arguments)


@dataclass(frozen=True)
class Case:
    """One run of a sweep: its position in the sweep and its parameter values."""

    index: int
    values: dict[str, Any]

    @property
    def id(self) -> str:
        """Stable over runs and machines: a digest of the values (for ``--resume``)."""
        text = json.dumps(self.values, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def overrides(self) -> list[str]:
        """The values as ``--set`` strings (JSON is YAML: numbers and words come back alike)."""
        return [f"{key}={json.dumps(value)}" for key, value in self.values.items()]


def _key(key: str, where: str) -> str:
    key = str(key).strip()
    if not re.fullmatch(r"[A-Za-z_]\w*\.[A-Za-z_]\w*|[A-Za-z_]\w*", key):
        raise DiagramError(where, f"'{key}' is not block.param (or a diagram parameter name)")
    return key


def _missing_parameter(diagram, key: str) -> tuple[str, str] | None:
    """What ``--set key=...`` would say of a key that is no parameter of ``diagram`` (message,
    did-you-mean), or None."""
    block, _, name = key.rpartition(".")
    if not block:
        if key in diagram.parameters:
            return None
        return f"the diagram has no parameter '{key}'", _closest(key, diagram.parameters)
    if block == "simulation":
        known = [f.name for f in dataclasses.fields(Simulation)]
        return None if name in known else (f"there is no setting simulation.{name}", _closest(name, known))
    if block not in diagram.blocks:
        return f"the diagram has no block '{block}'", _closest(block, diagram.blocks)
    declared = [*diagram.blocks[block].params, "sample_time"]
    if name in declared:
        return None
    return (f"block '{block}' ({diagram.block_types.get(block, type(diagram.blocks[block]).__name__)}) has no "
            f"parameter '{name}'", _closest(name, declared))


@dataclass
class SweepSpec:
    """A sweep: ``diagram`` (a path), ``overrides`` for every case, ``grid`` (key: values),
    ``random`` (key: Distribution), ``samples`` per grid point, ``seed`` of the draws,
    ``metrics`` (name: Metric), ``engine`` (see ``Diagram.simulate``), ``start`` (a state file
    every case goes on from: ``cosim run --save-state``)."""

    diagram: Path
    grid: dict[str, list[Any]] = field(default_factory=dict)
    random: dict[str, Distribution] = field(default_factory=dict)
    samples: int = 0
    seed: int = 0
    metrics: dict[str, Metric] = field(default_factory=dict)
    overrides: list[str] = field(default_factory=list)
    engine: str = "auto"
    start: Path | None = None

    def cases(self) -> list[Case]:
        """Every case, in order (grid points, then their samples)."""
        if self.random and self.samples < 1:
            raise CosimError("random parameters need --samples N (N >= 1)")
        keys = list(self.grid)
        points = [dict(zip(keys, combo)) for combo in itertools.product(*(self.grid[k] for k in keys))]
        rng = np.random.default_rng(self.seed)
        cases = []
        for point in points:
            for _ in range(max(1, self.samples) if self.random else 1):
                draws = {key: dist.draw(rng) for key, dist in self.random.items()}
                cases.append(Case(len(cases), {**point, **draws}))
        ids = [c.id for c in cases]
        if len(set(ids)) != len(ids):  # equal values twice (a grid with repeats, a narrow choice)
            seen: set[str] = set()
            cases = [c for c in cases if not (c.id in seen or seen.add(c.id))]
            cases = [Case(k, c.values) for k, c in enumerate(cases)]
        return cases

    @property
    def parameters(self) -> list[str]:
        return [*self.grid, *(k for k in self.random if k not in self.grid)]

    def check(self) -> int:
        """Load the diagram (with ``overrides``), check that every grid and random key is one of
        its parameters and the metrics' signals are in it; the number of cases. Bad input raises
        here, before anything runs or is written (a bad value is a case's row: ``status`` error)."""
        cases = self.cases()
        with load(self.diagram, self.overrides) as base:
            for key in self.parameters:
                origin = "--grid/grid:" if key in self.grid else "--random/random:"
                problem = _missing_parameter(base, key)
                if problem:
                    raise DiagramError(f"sweep parameter '{key}' ({origin} {self.diagram})", *problem)
            for metric in self.metrics.values():
                metric.check(base)
            if self.start is not None:
                state = SimulationState.load(self.start)
                if state.digest != structure_digest(base):
                    raise StateError(f"start: {self.start} was saved from diagram '{state.diagram}', whose "
                                     f"structure differs from {self.diagram}")
        return len(cases)

    def add_grid(self, text: str) -> None:
        """``block.param=v1,v2,...`` or ``block.param=a:b[:step]`` (the ``--grid`` form)."""
        key, values = parse_batch_values(text.replace("--grid ", ""), "--grid", named=True)
        key = _key(key, f"--grid {text}")
        self.random.pop(key, None)  # the command line replaces what the file says of this key
        self.grid[key] = values

    def add_random(self, text: str) -> None:
        """``block.param=uniform_int(0,1000)`` (the ``--random`` form)."""
        key, sep, dist = text.partition("=")
        if not sep:
            raise DiagramError(f"--random {text}", "expected block.param=distribution(...)")
        key = _key(key, f"--random {text}")
        self.grid.pop(key, None)
        self.random[key] = parse_distribution(dist, f"--random {text}")

    @classmethod
    def from_file(cls, path: str | Path) -> SweepSpec:
        """A sweep file (a top-level ``sweep:`` mapping, ``metrics:`` optional) or a plain
        diagram (then the sweep comes from the command line)."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):  # the loader words it (the diagram's own check)
            return cls(diagram=path)
        data, where = read_yaml(text, str(path))
        if not isinstance(data, dict) or "sweep" not in data:
            return cls(diagram=path)
        return cls._from_data(data, where, path)

    @classmethod
    def _from_data(cls, data: Mapping[str, Any], where: Locations, path: Path) -> SweepSpec:
        unknown = set(data) - {"sweep", "metrics"}
        if unknown:
            key = sorted(unknown)[0]
            raise DiagramError(where.where((key,), key=True), f"unknown section '{key}' in a sweep file",
                               "a sweep file has the sections sweep and metrics")
        section = data["sweep"]
        if not isinstance(section, dict):
            raise DiagramError(where.where(("sweep",)), "sweep: is a mapping (diagram, grid, random, samples, ...)")
        known = {"diagram", "set", "grid", "random", "samples", "seed", "engine", "start"}
        for key in section:
            if key not in known:
                raise DiagramError(where.where(("sweep", key), key=True), f"unknown key '{key}' in sweep:",
                                   f"known: {', '.join(sorted(known))}")
        if "diagram" not in section:
            raise DiagramError(where.where(("sweep",)), "sweep: needs diagram: (the diagram file, relative to here)")
        spec = cls(diagram=(path.parent / str(section["diagram"])))
        overrides = section.get("set") or []
        if not isinstance(overrides, list) or not all(isinstance(o, str) for o in overrides):
            raise DiagramError(where.where(("sweep", "set")), "set: is a list of 'key=value' strings")
        spec.overrides = list(overrides)
        for name, kind in (("grid", dict), ("random", dict)):
            if not isinstance(section.get(name, {}) or {}, kind):
                raise DiagramError(where.where(("sweep", name)), f"{name}: is a mapping of block.param to values")
        for key, values in (section.get("grid") or {}).items():
            at = where.where(("sweep", "grid", key))
            if isinstance(values, list):
                if not values:
                    raise DiagramError(at, f"grid {key}: no values")
                spec.grid[_key(key, at)] = values
            else:
                try:
                    spec.grid[_key(key, at)] = parse_batch_values(f"{key}={values}", f"grid {key}", named=True)[1]
                except CosimError as exc:
                    raise DiagramError(at, f"grid {key}: {exc}") from None
        for key, text in (section.get("random") or {}).items():
            at = where.where(("sweep", "random", key))
            if key in spec.grid:
                raise DiagramError(at, f"'{key}' is both in grid: and in random:; sweep it one way")
            spec.random[_key(key, at)] = parse_distribution(text, at)
        for name in ("samples", "seed"):
            value = section.get(name, getattr(spec, name))
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise DiagramError(where.where(("sweep", name)), f"{name}: is a non-negative integer, got {value!r}")
            setattr(spec, name, value)
        spec.engine = str(section.get("engine", "auto"))
        if "start" in section:
            if not isinstance(section["start"], str):
                raise DiagramError(where.where(("sweep", "start")), "start: is a state file (cosim run --save-state)")
            spec.start = path.parent / section["start"]

        if spec.engine not in ENGINES:
            raise DiagramError(where.where(("sweep", "engine")), f"engine: is one of {', '.join(ENGINES)}")
        spec.metrics = parse_metrics(data.get("metrics") or {}, where)
        return spec


def sweep_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a sweep file, for editors (``cosim schema --sweep``);
    the checks with positions and meanings are ``SweepSpec.from_file``'s."""
    key = {"pattern": r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)?$", "description": "block.param, or a diagram parameter NAME"}
    signal = {"type": "string", "pattern": ENDPOINT, "description": "block.port or block.port[i]"}
    target = {"anyOf": [signal, {"type": "array", "items": signal, "minItems": 1, "maxItems": 2,
                                 "description": "[a, b]: the difference a - b"}]}
    metric = {
        "type": "object", "additionalProperties": False,
        "properties": {"rms": target, "max_abs": target, "min_abs": target, "final": target,
                       "window": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2,
                                  "description": "[t0, t1] in s, t0 <= t < t1"}},
        "oneOf": [{"required": [kind]} for kind in ("rms", "max_abs", "min_abs", "final")],
    }
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://cosim.invalid/sweep.schema.json",
        "title": "cosim sweep file",
        "type": "object", "required": ["sweep"], "additionalProperties": False,
        "properties": {
            "sweep": {
                "type": "object", "required": ["diagram"], "additionalProperties": False,
                "properties": {
                    "diagram": {"type": "string", "description": "the diagram file, relative to this file"},
                    "set": {"type": "array", "items": {"type": "string", "pattern": "^[^=]+=.*$"},
                            "description": "key=value overrides for every case"},
                    "grid": {"type": "object", "propertyNames": key, "description": "values swept as a product",
                             "additionalProperties": {"anyOf": [
                                 {"type": "array", "minItems": 1},
                                 {"type": "string", "description": "start:stop[:step]"}]}},
                    "random": {"type": "object", "propertyNames": key, "description": "drawn per case",
                               "additionalProperties": {"type": "string", "pattern": _DISTRIBUTION.pattern}},
                    "samples": {"type": "integer", "minimum": 0, "description": "draws per grid point"},
                    "seed": {"type": "integer", "minimum": 0, "description": "seed of the draws"},
                    "engine": {"enum": list(ENGINES)},
                    "start": {"type": "string",
                              "description": "a state file (cosim run --save-state) every case goes on from"},
                },
            },
            "metrics": {"type": "object", "additionalProperties": metric,
                        "description": "name: {rms|max_abs|min_abs|final: SIGNAL or [A, B], window: [t0, t1]}"},
        },
    }
