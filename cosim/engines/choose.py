"""The one place that chooses an engine for a diagram, and says why (``result.info``).

* ``compiled``: every block has a symbolic form (``equations()``); one generated C loop (gcc);
* ``python``: the same loop generated as Python (no compiler needed);
* ``interpreted``: the reference master, block by block (any block: FMUs, plain Python blocks);
* ``auto``: compiled (python without gcc), else hybrid (the blocks without a symbolic form are
  model-exchange FMUs, integrated by the compiled loop, or held, non-feedthrough blocks such as
  co-simulation FMUs: stepped by the compiled loop or by the interpreted master around a compiled
  kernel), else interpreted.

Every engine gives the same numbers, bit for bit, where it can run a diagram.
"""

from __future__ import annotations

import dataclasses
import shutil
from collections.abc import Iterable, Mapping
from typing import Any

from cosim.core.diagram import BlockDiagram, Simulation
from cosim.core.result import Result
from cosim.core.snapshot import SimulationState
from cosim.engines.batch import BatchResult, run_batch
from cosim.engines.codegen.c import CompiledModel
from cosim.engines.codegen.model import (
    GeneratedModel,
    compiled_blocks,
    integrated_by_the_loop,
    why_not_compiled,
    why_not_hybrid,
)
from cosim.engines.codegen.python import PythonModel
from cosim.engines.hybrid import run_with_slaves
from cosim.engines.interpreted import Master
from cosim.engines.step_control import refuse_sampled
from cosim.errors import CosimError

__all__ = ["ENGINES", "EngineError", "generated_engine", "generated_model", "has_c_compiler", "simulate"]

ENGINES = ("auto", "compiled", "python", "hybrid", "interpreted")


class EngineError(CosimError):
    """An engine asked for by name that cannot run the diagram (the reason, and what can)."""


def _cannot(engine: str, diagram: BlockDiagram, reason: str) -> EngineError:
    return EngineError(f"the {engine} engine cannot run diagram '{diagram.name}': {reason}\n"
                       f"  --engine auto (or engine='auto') runs it on the fastest engine that can")


def has_c_compiler() -> bool:
    """Whether gcc is on PATH (the compiled and hybrid engines need it)."""
    return shutil.which("gcc") is not None


def generated_engine(engine: str) -> str:
    """Which generated code runs a diagram both can run when ``engine`` (auto, compiled or
    python) is asked for: python when asked, or for auto without gcc; else compiled."""
    return "python" if engine == "python" or (engine == "auto" and not has_c_compiler()) else "compiled"


def generated_model(diagram: BlockDiagram, engine: str) -> GeneratedModel:
    """The generated code of ``diagram`` for ``engine`` (compiled, python or hybrid), built (or
    loaded from the disk cache) once and kept with the diagram."""
    if engine not in diagram.artefacts:
        diagram.artefacts[engine] = PythonModel(diagram) if engine == "python" else \
            CompiledModel(diagram, hybrid=engine == "hybrid")
    return diagram.artefacts[engine]


def _why_not_hybrid(diagram: BlockDiagram, same_solver: bool, reason: str | None) -> str | None:
    """Why the hybrid engine cannot run ``diagram`` when asked for (None: it can); ``reason``: why
    the compiled one cannot, which stands where the solver is not the diagram's."""
    return (why_not_hybrid(diagram) if same_solver else reason) or (None if has_c_compiler() else "no C compiler (gcc)")


def _step_controlled(diagram: BlockDiagram, simulation: Simulation, engine: str, reason: str | None,
                     progress: bool, snapshot: dict) -> Result:
    """An error-controlled step (``cosim.engines.step_control``) varies the communication step: the
    Python master drives it, around the compiled kernel of the native blocks where the diagram
    allows (auto, hybrid; each macro step one call into it, the co-simulation FMUs stepped there
    too where they allow), else block by block (interpreted). The generated loops alone (compiled,
    python) run no co-simulation unit, so nothing to step-control."""
    refuse_sampled(diagram)
    if engine in ("auto", "compiled", "python") and reason is None and not any(snapshot.values()):
        # every block compiled: no co-simulation unit to couple, the fixed step the interpreted master takes then
        chosen = generated_engine(engine)
        result = generated_model(diagram, chosen).run(dataclasses.replace(simulation, step_control=None))
        result.info["step_control"] = {"off": f"fixed steps of {simulation.step:g} s: no co-simulation unit to couple"}
        return result
    if engine in ("compiled", "python"):  # (as the Python master refuses it: run_controlled)
        raise _cannot(engine, diagram, "a step-controlled run (simulation.step_control) neither starts from nor "
                                       "keeps a snapshot yet")
    kernel, why = None, "engine=interpreted"
    if engine in ("auto", "hybrid"):
        why = _why_not_hybrid(diagram, simulation.solver == diagram.simulation.solver, reason)
        if why is None:
            kernel = generated_model(diagram, "hybrid")
            if any(integrated_by_the_loop(diagram.blocks[n]) for n in kernel.manifest["externals"]):
                kernel = None
                why = "a model-exchange FMU is integrated by the compiled loop, which steps at fixed points"
        if engine == "hybrid" and why is not None:
            raise _cannot(engine, diagram, why)
    result = Master(diagram, simulation, kernel=kernel, compiled_steps=True).run(progress=progress, **snapshot)
    if kernel is not None:  # (the macro steps in compiled code where the FMUs allow: cosim.engines.compiled_steps)
        result.info.update(engine="hybrid", compiled_blocks=sorted(compiled_blocks(diagram)),
                           external_blocks_stepped_by=result.info.get("external_blocks_stepped_by", "Python master"))
    else:
        result.info.update(engine="interpreted", python_because=f"simulation.step_control: {why}")
    return result


def simulate(diagram: BlockDiagram, simulation: Simulation, progress: bool = False, engine: str = "auto",
             batch: Mapping[str, Iterable[Any]] | None = None, start: SimulationState | None = None,
             keep_state: bool = False) -> Result | BatchResult:
    """Run ``diagram`` under ``simulation`` on ``engine`` (see the module docstring); from the
    snapshot ``start``, and keeping the one at the end (``keep_state``: ``result.state``)."""
    if engine not in ENGINES:
        raise EngineError(f"unknown engine {engine!r}\n  expected one of {', '.join(ENGINES)}")
    same_solver = simulation.solver == diagram.simulation.solver
    reason = why_not_compiled(diagram) if same_solver else (
        f"solver {simulation.solver} is not the diagram's {diagram.simulation.solver} (generated code has the "
        f"diagram's; set simulation.solver in the diagram, or --set simulation.solver={simulation.solver})")
    if engine in ("compiled", "python") and reason is not None:
        if simulation.step_control is not None:  # (what a co-simulation unit's step control runs on instead)
            reason += ("; the generated loop alone runs no co-simulation unit, so nothing to step-control: under "
                       "simulation.step_control the hybrid engine takes each macro step of co-simulation FMUs and "
                       "compiled blocks in one compiled call (auto, --engine hybrid)")
        raise _cannot(engine, diagram, reason)
    if batch is not None:
        if start is not None or keep_state:
            raise ValueError("a batch run neither starts from nor keeps a snapshot (a sweep's `start:` does)")
        if engine == "hybrid":
            raise EngineError("a batch runs on the compiled, python or interpreted engine, not hybrid")
        return run_batch(diagram, batch, simulation, engine, reason, generated_engine(engine))
    snapshot = {"start": start, "keep_state": keep_state}
    if simulation.step_control is not None:
        return _step_controlled(diagram, simulation, engine, reason, progress, snapshot)
    if engine in ("compiled", "auto", "python") and reason is None:
        chosen = generated_engine(engine)
        if start is not None:
            start.check(diagram, simulation, chosen)
        result = generated_model(diagram, chosen).run(simulation, **snapshot)
        if chosen == "python":
            result.info["python_because"] = "engine=python" if engine == "python" else "no C compiler (gcc)"
        return result
    if engine == "hybrid":
        not_hybrid = _why_not_hybrid(diagram, same_solver, reason)
        if not_hybrid is not None:
            raise _cannot(engine, diagram, not_hybrid)
    else:
        not_hybrid = why_not_hybrid(diagram) if engine == "auto" and same_solver else None
    if engine in ("auto", "hybrid") and same_solver and not_hybrid is None and has_c_compiler():
        model = generated_model(diagram, "hybrid")
        if start is not None:
            start.check(diagram, simulation, "hybrid")
        result = run_with_slaves(model, diagram, simulation, **snapshot)
        stepped_by = "compiled loop"
        if result is None and any(integrated_by_the_loop(diagram.blocks[n]) for n in model.manifest["externals"]):
            why = "the inputs of co-simulation units are extrapolated (simulation.input_extrapolation) and a " \
                  "model-exchange FMU is integrated by the compiled loop" if simulation.input_extrapolation else \
                "an external block cannot be called from the compiled loop (its ports are not all Real / Float64)"
            if engine == "hybrid":
                raise _cannot(engine, diagram, why)
            if start is not None:  # (a state of the loop does not fit the interpreted master)
                start.check(diagram, simulation, "interpreted")
            result = Master(diagram, simulation).run(progress=progress, **snapshot)
            result.info.update(engine="interpreted", python_because=f"{reason}; {why}")
            return result
        if result is None:
            result = Master(diagram, simulation, kernel=model).run(progress=progress, **snapshot)
            stepped_by = "Python master"
        result.info.update(engine="hybrid", python_because=reason, compiled_blocks=sorted(compiled_blocks(diagram)),
                           external_blocks_stepped_by=stepped_by)
        return result
    if start is not None:
        start.check(diagram, simulation, "interpreted")
    result = Master(diagram, simulation).run(progress=progress, **snapshot)
    because = reason or f"engine={engine}"
    if not_hybrid is not None and reason is not None and "algebraic loop" in not_hybrid:
        because = f"{reason}; nothing compiles beside it: {not_hybrid}"
    result.info.update(engine="interpreted", python_because=because)
    return result
