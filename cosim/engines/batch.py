"""Batch runs: N variants of one diagram (other parameter values), run side by side.

``batch={"controller.seed": range(256)}`` gives 256 variants; several keys are zipped (equal
lengths), each key a ``block.param``. Variants differ in values only, never in structure, so
on the compiled engine they share one library and run as N C loops on the cores (ctypes lets
go of the GIL); on the python engine (no compiler) they share one generated function and run
one after the other; a diagram neither can run falls back to N interpreted runs. Either way
each variant's Result is the one a separate run of that variant gives. Grid and random sweeps
over structure as well, on a cluster, are ``cosim sweep``'s job.
"""

from __future__ import annotations

import csv
import dataclasses
import os
import time
from collections.abc import Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from blocks.parameters import ParameterError
from cosim.core.diagram import BlockDiagram, Simulation
from cosim.core.result import Result
from cosim.engines.codegen.c import CompiledModel
from cosim.engines.codegen.model import GeneratedModel, structure_key
from cosim.engines.codegen.python import PythonModel
from cosim.engines.interpreted import Master
from cosim.errors import CosimError

__all__ = ["BatchResult", "parse_batch_values", "run_batch", "variant"]


@dataclasses.dataclass
class BatchResult:
    """The variants' parameter values and Results, in batch order."""

    variants: list[dict[str, Any]]
    results: list[Result]
    engine: str
    wall_time: float

    def __len__(self) -> int:
        return len(self.results)

    def __getitem__(self, k: int) -> Result:
        return self.results[k]

    def __iter__(self):
        return iter(self.results)

    def stack(self, signal: str) -> np.ndarray:
        """(variants, samples, width) of one recorded signal, (variants, samples) of a scalar one
        (every variant must have completed)."""
        return np.stack([r[signal] for r in self.results])

    def write_csv(self, path: str | Path) -> Path:
        """One row per variant: its values, status, message, wall time and the final value of
        every recorded signal element."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        keys = list(self.variants[0]) if self.variants else []
        finals = self.results[0].columns if self.results else []
        with path.open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["variant", *keys, "status", "message", "wall_s", *(f"final:{c}" for c in finals)])
            for k, (values, result) in enumerate(zip(self.variants, self.results)):
                last = [f"{v:.17g}" for v in result.data[-1]] if len(result.time) else [""] * len(finals)
                writer.writerow([k, *(values[key] for key in keys), result.status, result.message,
                                 f"{result.wall_time:.6g}", *last])
        return path


def parse_batch_values(text: str, flag: str = "--batch", named: bool = False) -> tuple[str, list[Any]]:
    """``block.param=a:b`` (integers a..b-1), ``=a:b:s``, or ``=v1,v2,...`` (numbers or words);
    ``named``: the key may also be a diagram parameter NAME (a sweep's grid)."""
    key, sep, values = text.partition("=")
    if not sep or not key.strip() or ("." not in key and not named) or not values:
        form = "block.param (or NAME)" if named else "block.param"
        raise CosimError(f"{flag} '{text}': expected {form}=start:stop or {form}=v1,v2,...")
    if ":" in values:
        try:
            bounds = [int(v) for v in values.split(":")]
            return key.strip(), list(range(*bounds))
        except (ValueError, TypeError):
            raise CosimError(f"{flag} '{text}': a range is start:stop[:step] of integers") from None
    out: list[Any] = []
    for v in values.split(","):
        v = v.strip()
        try:
            out.append(int(v))
        except ValueError:
            try:
                out.append(float(v))
            except ValueError:
                out.append(v)
    return key.strip(), out


def variant(diagram: BlockDiagram, values: Mapping[str, Any]) -> BlockDiagram:
    """A copy of ``diagram`` whose blocks named in ``values`` (``block.param``) are rebuilt with
    those parameter values; every other block is shared."""
    blocks = dict(diagram.blocks)
    changes: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        name, _, param = key.partition(".")
        if name not in diagram.blocks:
            raise CosimError(f"batch key '{key}': the diagram has no block '{name}'")
        changes.setdefault(name, {})[param] = value
    for name, params in changes.items():
        block = diagram.blocks[name]
        current = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in block.params.items()}
        try:
            rebuilt = type(block)(name, sample_time=block.sample_time, **{**current, **params})
        except ParameterError as exc:
            raise CosimError(f"batch: block '{name}': {exc}") from None
        except TypeError as exc:
            raise CosimError(f"batch: block '{name}' ({type(block).__name__}) cannot be rebuilt: {exc}") from None
        rebuilt.width = block.width
        if [p.size for p in rebuilt.output_ports()] != [p.size for p in block.output_ports()] or \
                [p.size for p in rebuilt.input_ports()] != [p.size for p in block.input_ports()]:
            raise CosimError(f"batch: block '{name}': {params} changes its port sizes; a batch varies values only")
        blocks[name] = rebuilt
    return dataclasses.replace(diagram, blocks=blocks, artefacts={})


def _variants(batch: Mapping[str, Iterable[Any]]) -> list[dict[str, Any]]:
    columns = {key: list(values) for key, values in batch.items()}
    lengths = {len(v) for v in columns.values()}
    if len(lengths) > 1:
        sizes = ", ".join(f"{k}: {len(v)}" for k, v in columns.items())
        raise CosimError(f"batch keys need equal numbers of values (they are zipped), got {sizes}")
    n = lengths.pop() if lengths else 0
    return [{key: columns[key][k] for key in columns} for k in range(n)]


def run_batch(diagram: BlockDiagram, batch: Mapping[str, Iterable[Any]], simulation: Simulation, engine: str,
              why_not_generated: str | None, generated: str, workers: int | None = None) -> BatchResult:
    """Run every variant of ``batch`` (see the module docstring) on ``engine``: on the
    ``generated`` engine (compiled or python) where ``why_not_generated`` is None, else
    interpreted; ``workers`` threads for the compiled engine (default: one per core)."""
    started = time.perf_counter()
    values = _variants(batch)
    diagrams = [variant(diagram, v) for v in values]
    if engine in ("auto", "compiled", "python") and why_not_generated is None:
        kind = PythonModel if generated == "python" else CompiledModel
        models: dict[str, GeneratedModel] = {}
        for d in diagrams:  # one model per structure; a value batch has one
            key = structure_key(d)
            if key not in models:
                models[key] = kind(d)

        def one(d: BlockDiagram) -> Result:
            return models[structure_key(d)].run(simulation, d)

        if generated == "python":  # holds the GIL: threads would not help
            results = [one(d) for d in diagrams]
        else:
            with ThreadPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
                results = list(pool.map(one, diagrams))
        return BatchResult(values, results, generated, time.perf_counter() - started)
    if engine == "compiled":
        raise ValueError(f"the compiled engine cannot run diagram '{diagram.name}': {why_not_generated}")
    results = []
    for d in diagrams:
        result = Master(d, simulation).run()
        result.info.update(engine="interpreted", python_because=why_not_generated or f"engine={engine}")
        results.append(result)
    return BatchResult(values, results, "interpreted", time.perf_counter() - started)
