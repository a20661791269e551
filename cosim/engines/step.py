"""The fixed-step communication step, described once.

Every engine executes this description: the interpreted master block by block
(``cosim.engines.interpreted``), the code generators by printing it as C or Python
(``cosim.engines.codegen``). Semantics (README "How the master steps"), at each communication
point t_k = k h:

1. outputs in evaluation order: a block whose ``Timing.every`` is 1 at every point, m > 1 at
   its hits (k a multiple of m, held in between), 0 once before the run (constant blocks);
   guards of the blocks just evaluated, then a finite check of every signal and state;
2. the recorded signals are stored (``recorded(k)``);
3. blocks with a discrete update (``updates``) at their hits: x_d <- update(t_k, x_d, u);
4. one Runge-Kutta step of all continuous states together; stage i > 0 starts from
   x_k + h sum_j a_ij k_j at t_k + c_i h, re-evaluates the outputs of the ``minor`` blocks and
   checks their guards: the continuous blocks with continuous states and those whose outputs
   feed another minor block (a continuous block that feeds only held blocks or nothing, such as
   a reference profile read by a sampled controller, cannot change any derivative: it is
   evaluated at t_k only); the others stay held. Every stage ends with the derivatives of the
   ``continuous`` blocks; x_{k+1} = x_k + h sum_i b_i k_i.

The stop messages every engine writes into ``run.json`` are worded here too.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass

import numpy as np

from blocks.base import Block
from cosim.core.diagram import BlockDiagram, Simulation
from cosim.core.solvers import SOLVER_TABLEAUS, Tableau

__all__ = ["Stage", "StepPlan", "Timing", "diverged_message", "failed_message", "interrupted_message",
           "plan_step", "progress_bar", "where_not_finite"]


@dataclass(frozen=True)
class Timing:
    """When one block is evaluated: ``every`` communication points (1 each, m > 1 at hits,
    0 once before the run); a ``continuous`` block's states join the ODE, and ``at_stages`` its
    outputs are evaluated at every Runge-Kutta stage too."""

    name: str
    every: int
    continuous: bool
    at_stages: bool = False

    def due(self, k: int) -> bool:
        """Whether the block's outputs (or its update) are computed at t_k."""
        return self.every == 1 or (self.every > 1 and k % self.every == 0)


@dataclass(frozen=True)
class Stage:
    """Stage ``index`` of the tableau: at t_k + ``c`` h from x_k + h sum a_ij k_j over
    ``increments`` = ((j, a_ij), ...) with a_ij != 0."""

    index: int
    c: float
    increments: tuple[tuple[int, float], ...]


@dataclass(frozen=True)
class StepPlan:
    """One communication step of a diagram, for any engine."""

    h: float
    steps: int  # communication points 0..steps
    record_every: int
    outputs: tuple[Timing, ...]  # every block, in evaluation order
    updates: tuple[Timing, ...]  # blocks with a discrete update, in evaluation order
    continuous: tuple[str, ...]  # blocks whose states join the ODE, in evaluation order
    stages: tuple[Stage, ...]
    weights: tuple[float, ...]  # b_i
    tableau: Tableau

    @property
    def minor(self) -> tuple[Timing, ...]:
        return tuple(t for t in self.outputs if t.at_stages)

    @property
    def constants(self) -> tuple[Timing, ...]:
        return tuple(t for t in self.outputs if t.every == 0)

    def recorded(self, k: int) -> bool:
        return k % self.record_every == 0 or k == self.steps

    def recorded_points(self) -> list[int]:
        """The k of the rows of results.csv."""
        every = self.record_every
        return list(range(0, self.steps + 1, every)) + ([self.steps] if self.steps % every else [])


def timing(name: str, block: Block, h: float) -> Timing:
    """The timing of ``block``, called ``name`` in its diagram, at communication step ``h``."""
    kind = block.sample_time.kind
    every = {"continuous": 1, "fixed_in_minor_step": 1, "constant": 0}.get(kind)
    if kind == "discrete":
        every = int(round(block.sample_time.period / h))
    return Timing(name, every, kind == "continuous")


def plan_step(diagram: BlockDiagram, simulation: Simulation) -> StepPlan:
    h = float(simulation.step)
    tableau = SOLVER_TABLEAUS[simulation.solver]
    at_stages = _needed_at_stages(diagram)
    outputs = tuple(dataclasses.replace(t, at_stages=t.name in at_stages)
                    for t in (timing(name, diagram.blocks[name], h) for name in diagram.order))
    updates = tuple(t for t in outputs if not t.continuous and t.every and diagram.blocks[t.name].has_update())
    continuous = tuple(t.name for t in outputs if t.continuous)
    stages = tuple(Stage(i, tableau.c[i], tuple((j, a) for j, a in enumerate(tableau.a[i]) if a))
                   for i in range(len(tableau.b)))
    return StepPlan(h, int(round(simulation.t_end / h)), max(1, int(simulation.record_every)), outputs, updates,
                    continuous, stages, tableau.b, tableau)


def _needed_at_stages(diagram: BlockDiagram) -> set[str]:
    """Continuous blocks with continuous states or state events (their indicators are watched
    between communication points), and continuous blocks feeding one of these (through
    continuous blocks): the blocks whose stage outputs can reach a derivative or an indicator."""
    continuous = {n for n, b in diagram.blocks.items() if b.sample_time.kind == "continuous"}
    needed = {n for n in continuous if diagram.blocks[n].initial_state().size or diagram.blocks[n].has_state_events()}
    feeds: dict[str, set[str]] = {}
    for c in diagram.connections:
        feeds.setdefault(c.target.block, set()).add(c.source.block)
    todo = list(needed)
    while todo:
        for source in feeds.get(todo.pop(), ()):
            if source in continuous and source not in needed:
                needed.add(source)
                todo.append(source)
    return needed


# -- how a run stops: the words every engine writes ------------------------------------------------
def failed_message(block: str, t: float, text: str) -> str:
    """A block's ModelError, a failed guard or a failed FMI call."""
    return f"block '{block}' at t = {t:.6g} s: {text}"


def interrupted_message(t: float) -> str:
    return f"interrupted at t = {t:.6g} s"


def diverged_message(what: str, value: float, t: float) -> str:
    """``what``: ``signal arm.c[1]`` or ``state arm.q[0]``."""
    return f"{what} is {value} at t = {t:.6g} s"


def where_not_finite(layout: dict, S: np.ndarray, states: list[tuple[list, np.ndarray]], t: float) -> str:
    """The first signal (``layout``: (block, port) -> (start, size) in S), else the first state
    of ``states`` ((block, state) names, values), that is not finite."""
    for (block, port), (start, size) in layout.items():
        bad = np.flatnonzero(~np.isfinite(S[start:start + size]))
        if bad.size:
            element = "" if size == 1 else f"[{bad[0]}]"
            return diverged_message(f"signal {block}.{port}{element}", S[start + bad[0]], t)
    for names, values in states:
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            block, state = names[bad[0]]
            return diverged_message(f"state {block}.{state}", values[bad[0]], t)
    return f"a value is not finite at t = {t:.6g} s"


def progress_bar(total: int, wanted: bool, unit: str = "step", initial: int = 0, desc: str | None = None):
    """A tqdm bar on a terminal, shown once the work has taken more than a second."""
    if not wanted or not sys.stderr.isatty():
        return None
    from tqdm import tqdm  # only on a terminal: tqdm's import is not free

    return tqdm(total=total, initial=initial, delay=1.0, unit=unit, file=sys.stderr, leave=False, desc=desc)
