"""Hybrid runs: the blocks with a symbolic form compiled into one kernel, the other (held,
non-feedthrough) blocks stepped by the interpreted master around it (``Kernel``) or, where they
are FMI 2.0 co-simulation FMUs with Real ports, by the compiled loop itself
(``run_with_slaves``), in both cases exactly where the interpreted engine steps them."""

from __future__ import annotations

import ctypes

import numpy as np

from cosim.core.diagram import BlockDiagram, Simulation
from cosim.core.result import Result
from cosim.core.snapshot import SimulationState
from cosim.engines.codegen.c import CompiledModel
from cosim.engines.codegen.model import FAILURES, EventState, compiled_blocks

__all__ = ["Kernel", "run_with_slaves"]


class Kernel:
    """The compiled blocks of a hybrid run, working in place on the interpreted master's signal
    vector S, continuous state X and discrete state D (laid out alike)."""

    def __init__(self, model: CompiledModel, diagram: BlockDiagram, S: np.ndarray, X: np.ndarray,
                 D: np.ndarray) -> None:
        self.model, self.names = model, set(compiled_blocks(diagram))
        values = model.values(diagram)
        self.p, self.every, self.r = values.p, values.every, values.r  # r: the held blocks' rates (state)
        self.kept = np.zeros(model.kept_size())
        sim = diagram.simulation
        self.events = EventState(model.manifest, values.m, sim.event_tolerance, sim.loop_max_iterations,
                                 sim.loop_tolerance)
        self._arrays = (X, D, self.p, values.r, S, self.every, self.kept)  # kept alive: pointed into below
        self._x, self._d, self._p, self._r, self._S, self._ev, self._kept = (
            ctypes.c_void_p(a.ctypes.data) for a in self._arrays)
        self._t_failure = ctypes.c_double(0.0)
        self._located()

    def _located(self) -> None:
        """Pointers to the event state (again after the log grew or a snapshot was restored)."""
        self._m = ctypes.c_void_p(self.events.m.ctypes.data)
        self._events = ctypes.cast(self.events.pointer, ctypes.c_void_p)

    def info(self) -> dict:
        """The events the kernel located (as ``Result.info`` has them)."""
        return self.events.info()

    def constants(self) -> tuple[str, float, str] | None:
        """The compiled constant blocks' outputs, once before the run."""
        failure = self.model._lib.cosim_constants(self._d, self._p, self._r, self._S, self._kept)
        return None if failure < 0 else self._failure(failure, 0.0)

    def outputs(self, k: int, t: float) -> tuple[str, float, str] | None:
        """The compiled blocks' outputs at t_k; (block, t, message) where a guard failed."""
        failure = self.model._lib.cosim_outputs(k, t, self._x, self._d, self._p, self._r, self._S, self._ev,
                                                self._kept, self._m, self._events, *self.events.loop_settings)
        return None if failure == -1 else self._failure(failure, t)

    def step(self, k: int, t: float, h: float, t_next: float) -> tuple[str, float, str] | None:
        """The compiled blocks' updates at t_k, then X from t over h to t_next (the others held in S;
        t_next, not t + h: the fixed-step loop's (k + 1) h, to the bit)."""
        struct = self.events.struct
        if struct.rows * 2 > struct.capacity:
            self.events.grow()
            self._located()
        failure = self.model._lib.cosim_step(k, t, self._x, self._d, self._p, self._r, self._S, self._ev, h,
                                             t_next, self._kept, ctypes.byref(self._t_failure), self._m, self._events,
                                             *self.events.loop_settings)
        return None if failure == -1 else self._failure(failure, self._t_failure.value)

    def _failure(self, index: int, t: float) -> tuple[str, float, str]:
        if index in (FAILURES["zeno"], FAILURES["unsettled"], FAILURES["loop"], FAILURES["loop_singular"]):
            return self.events.failure(index)
        block, text = self.model._guard_failure(index, t, self.kept, self.p)
        return block, t, text


def run_with_slaves(model: CompiledModel, diagram: BlockDiagram, simulation: Simulation,
                    start: SimulationState | None = None, keep_state: bool = False) -> Result | None:
    """A hybrid run in one C loop: the external blocks (FMI 2.0 / 3.0 FMUs with Real / Float64
    ports: co-simulation ones without feedthrough, stepped through their ``fmi2_slave()`` handles;
    model-exchange ones, integrated with the compiled blocks and their events located, through
    their ``fmi2_model()`` handles) started here. None when some external block cannot be run
    so (the caller runs a Python master instead), or when the co-simulation units' inputs are
    extrapolated (``simulation.input_extrapolation``: the Python master steps them, beside the
    compiled blocks)."""
    if simulation.input_extrapolation:
        return None
    externals = [diagram.blocks[name] for name in model.manifest.get("externals", [])]
    continuous = set(model.manifest.get("continuous_externals", []))
    if not externals or not all(hasattr(block, "fmi2_model" if block.name in continuous else "fmi2_slave")
                                for block in externals):
        return None
    started = []
    try:
        try:
            for block in externals:
                block.start(simulation.step)
                started.append(block)
            handles = [block.fmi2_model() if block.name in continuous else block.fmi2_slave() for block in externals]
        except Exception:  # the interpreted master starts them again and words the error
            return None
        if any(handle is None for handle in handles):
            return None
        return model.run(simulation, slaves=handles, start=start, keep_state=keep_state, externals=tuple(externals))
    finally:
        for block in reversed(started):
            try:
                block.stop()
            except Exception:  # noqa: S110 - a failing clean-up must not hide the run's outcome
                pass
