"""``cosim.Diagram``: a block diagram (``cosim.core.diagram.BlockDiagram``, the data every
engine reads) with what a user does with it: simulate it, look at its generated code, hand its
continuous part to python-control. The choice of engine lives in ``cosim.engines.choose``."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from cosim.analysis.drawing import svg_text
from cosim.analysis.linearize import to_control
from cosim.core.diagram import BlockDiagram, Connection, Endpoint, Simulation
from cosim.core.result import Result
from cosim.core.settings import checked_simulation
from cosim.core.snapshot import SimulationState
from cosim.engines import choose
from cosim.engines.batch import BatchResult
from cosim.engines.codegen.model import GeneratedModel

__all__ = ["Connection", "Diagram", "Endpoint", "Simulation"]


class Diagram(BlockDiagram):
    """A checked diagram, ready to simulate (what ``cosim.load`` returns)."""

    def simulate(
        self,
        t_end: float | None = None,
        step: float | None = None,
        solver: str | None = None,
        progress: bool = False,
        engine: str = "auto",
        batch: Mapping[str, Iterable[Any]] | None = None,
        keep_state: bool = False,
        start: SimulationState | str | Path | None = None,
    ) -> Result | BatchResult:
        """Run from t = 0 to ``t_end`` (s) with communication step ``step`` (s); defaults from
        the diagram's ``simulation:`` section.

        ``engine``: ``auto`` (the fastest that can run the diagram), ``compiled`` (one
        generated C loop; every block needs a symbolic form), ``python`` (the same loop as
        generated Python), ``interpreted`` (the reference master; any block); see
        ``cosim.engines.choose``. Every engine gives the same numbers, bit for bit, where it
        can run. ``result.info["engine"]`` says which ran, ``result.info["python_because"]``
        why not the compiled one. ``batch={"controller.seed": range(256)}`` runs that many
        variants (several keys are zipped) side by side and returns a ``BatchResult``.

        ``keep_state=True``: ``result.state`` is a snapshot of the whole run at its last point
        (``state.save("s.npz")``); ``start=state`` (or its file) goes on from there to ``t_end``,
        bit for bit as if the run had not stopped, on the engine that took it, in this process or
        another (``cosim.core.snapshot``; parameter values may differ, the structure may not)."""
        if start is not None and not isinstance(start, SimulationState):
            start = SimulationState.load(start)
        # every other setting (tolerances, loop solver) as the diagram says; checked as the loader checks
        sim = checked_simulation(dataclasses.replace(
            self.simulation,
            t_end=self.simulation.t_end if t_end is None else t_end,
            step=self.simulation.step if step is None else step,
            solver=self.simulation.solver if solver is None else solver,
        ))
        return choose.simulate(self, sim, progress=progress, engine=engine, batch=batch, start=start,
                               keep_state=keep_state)

    def generated_model(self, engine: str) -> GeneratedModel:
        """The generated code of this diagram for ``engine`` (compiled, python or hybrid)."""
        return choose.generated_model(self, engine)

    def to_control(self, inputs: list[str] | None = None, at=None):
        """The continuous part as a python-control NonlinearIOSystem (see cosim.analysis.linearize)."""
        return to_control(self, inputs=inputs, at=at)

    def _repr_svg_(self) -> str:
        """The picture ``cosim draw`` writes, for Jupyter."""
        return svg_text(self)

    def __enter__(self) -> Diagram:
        return self
