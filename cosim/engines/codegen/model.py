"""A diagram's structure as generated code, cached on disk: what the C and the Python engines
share (which diagrams they run, the cache and its key, the run-time values, the Result).

Parameter values, start states and how often each held block is hit are run-time arguments, so
variants of one diagram (other gains, other seeds, another step) share one artefact. The cache
(``$COSIM_CACHE`` or ``~/.cache/cosim``) is keyed by the diagram's structure: block types and
the source of their classes, structural parameters (``Parameter.is_structural``), array shapes,
sample times, feedthrough, connections, solver, and the generators' own source files. A second
run with the same structure loads it without sympy or a compiler.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
import time as clock
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from blocks.base import Block, ModelError
from blocks.symbolic import guard_message, parameter_value
from cosim.core.diagram import BlockDiagram, Simulation
from cosim.core.layout import signal_layout
from cosim.core.result import Result
from cosim.core.snapshot import SimulationState, StateError, structure_digest
from cosim.engines.codegen.event_state import EventState
from cosim.engines.constants import DIVERGED, FAILURES, NO_FAILURE
from cosim.engines.step import StepPlan, failed_message, interrupted_message, plan_step, where_not_finite
from cosim.errors import CosimError

__all__ = ["DIVERGED", "FAILURES", "GENERATOR", "NO_FAILURE", "EventState", "GeneratedModel", "Outcome",
           "compiled_blocks", "has_symbolic_form", "integrated_by_the_loop", "structure_key",
           "why_not_compiled", "why_not_hybrid"]

GENERATOR = "cosim.engines.codegen/5"



def has_symbolic_form(block: Block) -> bool:
    """Whether the block implements ``equations()`` (checked on the class: building the
    equations is not needed, and a cache hit needs none)."""
    return type(block).equations is not Block.equations


def compiled_blocks(diagram: BlockDiagram) -> list[str]:
    """The blocks generated code evaluates (those with a symbolic form), in diagram order."""
    return [name for name in diagram.order if has_symbolic_form(diagram.blocks[name])]


def why_not_compiled(diagram: BlockDiagram) -> str | None:
    """None when the generated engines can run the whole diagram, else the reason (run.json)."""
    for name in diagram.order:
        block = diagram.blocks[name]
        if not has_symbolic_form(block):
            return f"block '{name}' ({type(block).__name__}) has no symbolic equations"
    return None


def why_not_hybrid(diagram: BlockDiagram) -> str | None:
    """None when the diagram can run hybrid: the blocks with a symbolic form compiled (one
    kernel), the others either integrated by the compiled loop (``integrated_by_the_loop``) or
    stepped by the master; these must be held between communication points (co-simulation FMUs,
    sampled blocks), have no continuous state and no direct feedthrough."""
    external = [n for n in diagram.order if not has_symbolic_form(diagram.blocks[n])]
    for loop in diagram.schedule.loops:
        inside = [n for n in loop.blocks if n in external]
        if inside:
            return f"block '{inside[0]}' ({type(diagram.blocks[inside[0]]).__name__}) is in an algebraic loop"
    if not external or len(external) == len(diagram.blocks):
        return "nothing to compile" if external else "every block compiles: use the compiled engine"
    for name in external:
        block = diagram.blocks[name]
        if integrated_by_the_loop(block):
            continue
        if block.sample_time.kind not in ("fixed_in_minor_step", "discrete") or any(block.feedthrough().values()):
            return f"block '{name}' ({type(block).__name__}) runs {block.sample_time} or has direct feedthrough"
    return None


def integrated_by_the_loop(block: Block) -> bool:
    """A continuous block without a symbolic form that the compiled loop integrates with the
    others, its events located with theirs, through a handle of entry points (``fmi2_model()``: a
    model-exchange FMU); a hybrid run with one needs the loop (no Python master around a kernel)."""
    return block.sample_time.kind == "continuous" and hasattr(block, "fmi2_model")


@cache
def _class_source_digest(cls: type) -> str:
    """Digest of the source files of a block class and its bases: code changes invalidate."""
    digest = hashlib.sha256()
    for klass in cls.__mro__:
        try:
            digest.update(Path(inspect.getsourcefile(klass)).read_bytes())
        except (TypeError, OSError):
            digest.update(klass.__qualname__.encode())
    return digest.hexdigest()


@cache
def _generator_digest() -> str:
    """Every source file of the engines package (the step, lowering, printers, models, the C
    runtime), of the shared core and of ``blocks/symbolic.py``, and sympy's version (its cse and printers), read
    as files: a cache hit needs no sympy import, and moving or adding a file changes the key."""
    engines = Path(__file__).resolve().parents[1]
    files = sorted([*engines.rglob("*.py"), *engines.rglob("*.c"), *engines.rglob("*.h"),
                    *(engines.parent / "core").rglob("*.py"), engines.parents[1] / "blocks" / "symbolic.py"])
    from importlib.metadata import version  # lazy: importlib.metadata costs 40 ms at every start

    digest = hashlib.sha256(f"{GENERATOR} sympy {version('sympy')}".encode())
    for source in files:
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    return digest.hexdigest()


def structure_key(diagram: BlockDiagram) -> str:
    """What the generated code depends on; parameter values and start states are not in it."""
    parts: list[object] = [_generator_digest(), diagram.simulation.solver]
    for name in diagram.order:
        block = diagram.blocks[name]
        structural = []
        for p in block.parameters:
            value = block.params[p.name]
            if p.is_structural:
                structural.append((p.name, repr(value.tolist() if hasattr(value, "tolist") else value)))
            elif hasattr(value, "shape"):
                structural.append((p.name, tuple(value.shape)))
        parts.append((name, type(block).__module__, type(block).__qualname__, _class_source_digest(type(block)),
                      block.width, structural, str(block.sample_time), sorted(block.feedthrough().items()),
                      [(p.name, p.size, repr(p.default)) for p in block.input_ports()],
                      [(p.name, p.size) for p in block.output_ports()],
                      # an external block's states and event indicators shape the loop too (an FMU)
                      len(block.state_names()), block.has_state_events(), getattr(block, "n_event_indicators", 0)))
    parts.append(sorted((str(c.source), str(c.target)) for c in diagram.connections))
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:32]


def cache_dir() -> Path:
    folder = Path(os.environ.get("COSIM_CACHE", Path.home() / ".cache" / "cosim"))
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@dataclass
class Values:
    """What a run of one diagram of a model's structure passes in: parameters ``p``, the
    continuous start state ``x``, the discrete one ``d``, every how many communication points
    each held block with a hit condition is evaluated (``every``, in the manifest's ``held`` order),
    and room for the rates held blocks compute with their outputs (``r``)."""

    p: np.ndarray
    x: np.ndarray
    d: np.ndarray
    every: np.ndarray
    r: np.ndarray
    m: np.ndarray  # the modes of the blocks with located events, their starts
    extra: dict | None = None  # a snapshot's engine values, where a run goes on from one


@dataclass
class Outcome:
    """How generated code stopped: rows written, ``failure`` (NO_FAILURE, DIVERGED or the
    failed guard), the time, and ``status`` where it knows better (interrupted, a slave's error)."""

    rows: int
    failure: int
    t: float
    status: str | None = None
    message: str = ""
    events: tuple[int, list] | None = None  # (event count, log) where the engine kept them itself
    loops: list | None = None  # the loops' statistics where the engine kept them itself
    extra: dict | None = None  # engine values for a snapshot (the Python locator's state)


class GeneratedModel:
    """A diagram's structure as generated code; subclasses say which language.

    ``run(simulation)`` runs the diagram it was built from; ``run(simulation, variant)`` runs
    another diagram of the same structure (its parameter values and start states)."""

    engine = ""
    suffix = ""  # of the cached artefact

    def __init__(self, diagram: BlockDiagram, hybrid: bool = False) -> None:
        reason = why_not_hybrid(diagram) if hybrid else why_not_compiled(diagram)
        if reason:
            raise CosimError(f"cannot compile diagram '{diagram.name}': {reason}")
        self.diagram = diagram
        started = clock.perf_counter()
        self.key = structure_key(diagram)
        artefact = cache_dir() / f"cosim_{self.key}{self.suffix}"
        manifest_file = cache_dir() / f"cosim_{self.key}.json"
        self.manifest = json.loads(manifest_file.read_text()) if artefact.exists() and manifest_file.exists() else None
        self.cached = self.manifest is not None and self.manifest.get("generator") == GENERATOR
        if not self.cached:
            source, self.manifest = self._generate(diagram)
            self.manifest["generator"] = GENERATOR
            temporary = artefact.with_suffix(f".{os.getpid()}.tmp")
            self._build(source, artefact, temporary)
            temporary.replace(artefact)
            manifest_temporary = manifest_file.with_suffix(f".manifest.{os.getpid()}.tmp")
            manifest_temporary.write_text(json.dumps(self.manifest))
            manifest_temporary.replace(manifest_file)
        self._load(artefact)
        self.compile_time = clock.perf_counter() - started

    # -- the language's part ---------------------------------------------------------------------
    def _generate(self, diagram: BlockDiagram) -> tuple[str, dict]:
        raise NotImplementedError

    def _build(self, source: str, artefact: Path, temporary: Path) -> None:
        """Write what ``_load`` loads to ``temporary`` (moved to ``artefact`` afterwards)."""
        raise NotImplementedError

    def _load(self, artefact: Path) -> None:
        raise NotImplementedError

    def _execute(self, values: Values, steps: int, h: float, record_every: int, record: np.ndarray,
                 rows: np.ndarray, kept: np.ndarray, slaves, events: EventState, first: int = 0,
                 S: np.ndarray | None = None) -> Outcome:
        """Run communication points first..steps from ``values`` (advanced in place) and the
        signals ``S`` (held outputs live there; zeros from t = 0), writing ``rows``; where it
        stopped early, ``kept`` holds the signals, the states and the guards there (``kept_size``)."""
        raise NotImplementedError

    # -- shared ---------------------------------------------------------------------------------
    def kept_size(self) -> int:
        manifest = self.manifest
        return manifest["n_y"] + manifest["n_x"] + manifest["n_d"] + len(manifest["guards"]) + 1

    def values(self, diagram: BlockDiagram, plan: StepPlan | None = None) -> Values:
        """The run-time values of ``diagram`` (of this model's structure) under ``plan``
        (default: its own simulation settings)."""
        plan = plan or plan_step(diagram, diagram.simulation)
        p = np.array([parameter_value(diagram.blocks[block], name) for block, name in self.manifest["parameters"]],
                     dtype=float)
        starts = [diagram.blocks[name].initial_state() for name in plan.continuous]
        held = [diagram.blocks[t.name].initial_state() for t in plan.blocks if not t.continuous]
        every = {t.name: t.every for t in plan.blocks}
        modes = [diagram.blocks[b["name"]].mode_starts() for b in self.manifest.get("event_blocks", [])
                 if not b.get("external")]  # (an FMU keeps its modes inside)
        return Values(p, np.ascontiguousarray(np.concatenate(starts) if starts else np.zeros(0), dtype=float),
                      np.ascontiguousarray(np.concatenate(held) if held else np.zeros(0), dtype=float),
                      np.array([every[name] for name in self.manifest["held"]] or [1], dtype=np.int64),
                      np.zeros(max(1, self.manifest["n_r"])),
                      np.ascontiguousarray(np.concatenate(modes) if modes else np.zeros(1), dtype=float))

    def _guard_failure(self, index: int, t: float, kept: np.ndarray, p: np.ndarray) -> tuple[str, str]:
        """(block, text) of a failed guard, worded as SymbolicBlock words it: the guard's value
        and the values of its symbols."""
        block, what, expr, symbols = self.manifest["guards"][index]
        offsets = {"S": 0, "x": self.manifest["n_y"], "d": self.manifest["n_y"] + self.manifest["n_x"]}

        def value(c_name: str) -> float:
            if c_name == "t":
                return t
            kind, _, position = c_name.partition("[")
            if kind in offsets:
                return float(kept[offsets[kind] + int(position[:-1])])
            if kind == "p":
                return float(p[int(position[:-1])])
            return float(c_name.strip("()"))  # an unconnected input's default

        guard = kept[offsets["d"] + self.manifest["n_d"] + index]
        return block, guard_message(what, expr, guard, [(name, value(c)) for name, c in symbols])

    def _diverged(self, diagram: BlockDiagram, plan: StepPlan, t: float, kept: np.ndarray) -> str:
        """Worded as the interpreted engine words it, from the values kept where it stopped."""
        n_y, n_x, n_d = self.manifest["n_y"], self.manifest["n_x"], self.manifest["n_d"]
        continuous = [(n, s) for n in plan.continuous for s in diagram.blocks[n].state_names()]
        held = [(t_.name, s) for t_ in plan.blocks if not t_.continuous for s in diagram.blocks[t_.name].state_names()]
        return where_not_finite(signal_layout(diagram).signals, kept[:n_y],
                                [(continuous, kept[n_y:n_y + n_x]), (held, kept[n_y + n_x:n_y + n_x + n_d])], t)

    def run(self, simulation: Simulation, variant: BlockDiagram | None = None, slaves=None,
            start: SimulationState | None = None, keep_state: bool = False, externals: tuple = ()) -> Result:
        """Run ``variant`` (default: the diagram it was built from); ``slaves`` (compiled,
        hybrid) are the started external blocks' ``Fmi2Slave`` handles, in diagram order, and
        ``externals`` those blocks. ``start``: go on from that snapshot; ``keep_state``: the
        result's ``state`` is the snapshot at the last point (``cosim.core.snapshot``)."""
        d = variant if variant is not None else self.diagram
        if simulation.solver != self.diagram.simulation.solver:
            raise CosimError("the compiled model was generated for another solver")
        if variant is not None and structure_key(variant) != self.key:
            raise CosimError(f"diagram '{variant.name}' does not have the structure this model was compiled for")
        plan = plan_step(d, simulation)
        values = self.values(d, plan)
        first = 0 if start is None else start.k
        points = [p for p in plan.recorded_points() if p >= first]
        columns, infos = signal_layout(d).recorded(d)
        record = np.array(columns, dtype=np.int64)
        rows = np.zeros((len(points), len(columns)))
        kept = np.zeros(self.kept_size())
        events = EventState(self.manifest, values.m, simulation.event_tolerance, simulation.loop_max_iterations,
                            simulation.loop_tolerance)
        S = np.zeros(max(1, self.manifest["n_y"]))  # held outputs live here between calls
        engine = self.engine if slaves is None else "hybrid"
        if start is not None:
            self._restore(start, values, events, S, externals)
        started = clock.perf_counter()
        outcome = self._execute(values, plan.steps, plan.h, plan.record_every, record, rows, kept, slaves, events,
                                first, S)
        wall = clock.perf_counter() - started
        times = np.array(points, dtype=float) * plan.h
        status, message = outcome.status, outcome.message
        if outcome.failure >= 0:
            status = "failed"
            block, text = self._guard_failure(outcome.failure, outcome.t, kept, values.p)
            message = failed_message(block, outcome.t, text)
        elif outcome.failure == DIVERGED:
            status, message = "diverged", self._diverged(d, plan, outcome.t, kept)
        elif outcome.failure in (FAILURES["zeno"], FAILURES["unsettled"], FAILURES["loop"], FAILURES["loop_singular"]):
            status, message = "failed", failed_message(*events.failure(outcome.failure))
        elif status == "interrupted":
            message = interrupted_message(outcome.t)
        info = {"engine": self.engine, "compile_s": self.compile_time, "cached": self.cached}
        if outcome.events is not None or outcome.loops is not None:
            if outcome.events is not None:
                info["events"], info["event_log"] = outcome.events
            if outcome.loops is not None:
                info["loops"] = outcome.loops
        else:
            info.update(events.info())
        state = None
        if keep_state and (status or "completed") == "completed":
            state = SimulationState(engine, structure_digest(d), d.name, plan.steps, plan.h,
                                    {"x": values.x.copy(), "d": values.d.copy(), "m": values.m.copy(), "S": S.copy(),
                                     "r": values.r.copy(), **events.state()}, {}, outcome.extra or {})
            for block in externals:
                try:
                    if (saved := block.snapshot()) is not None:
                        state.blocks[block.name] = saved
                except ModelError as exc:  # an FMU that cannot serialise its state: the rows stay
                    state, status, message = None, "failed", failed_message(block.name, plan.steps * plan.h, str(exc))
                    break
        return Result(times[:outcome.rows], rows[:outcome.rows], infos, status=status or "completed",
                      message=message, wall_time=wall, info=info, state=state)

    @staticmethod
    def _restore(state: SimulationState, values: Values, events: EventState, S: np.ndarray, externals) -> None:
        """The arrays and the external blocks as ``run`` kept them (the blocks started)."""
        arrays = state.arrays
        if "x" not in arrays:
            raise StateError("the state was taken by the Python master, not by the compiled loop that runs it")
        values.x[:], values.d[:], values.m[:], values.r[:] = arrays["x"], arrays["d"], arrays["m"], arrays["r"]
        S[:] = arrays["S"]
        events.restore(arrays)
        for block in externals:
            if block.name in state.blocks:
                block.restore(state.blocks[block.name])
        values.extra = state.extra
