"""The time derivatives of a co-simulation unit's inputs at a communication point, so that the
unit can follow them over its step instead of holding them (``simulation.input_extrapolation``).

Each input element takes its rates from where its value comes from:

* a held signal (a sampled or ``fixed_in_minor_step`` block such as a ``Step``, a constant, an
  unconnected input): 0, it is held;
* a continuous symbolic block's output that reads no input (a source, a state): exact,
  ``SymbolicBlock.output_rates`` (dy/dt = dg/dt + dg/dx f), the second derivative by the
  difference of the last two first derivatives;
* anything else (a feedthrough output, an FMU's output): the derivatives at t_k of the
  polynomial through the values at the last communication points, the line through two (order 1:
  (u_k - u_k-1) / h) or the parabola through three (order 2: (3 u_k - 4 u_k-1 + u_k-2) / 2h and
  (u_k - 2 u_k-1 + u_k-2) / h^2); lower orders where the points are not there yet (the first steps).
  Under step control the points are not evenly spaced: the same polynomials through the points
  where they are (``uniform`` False).

The unit takes them as input derivatives where it can (FMI 2.0 ``canInterpolateInputs``:
``fmi2SetRealInputDerivatives``), else as the mean of the extrapolating polynomial over the step
(``FmuBlock.set_input_rates``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["InputRates", "RateSource", "plan_input_rates"]


@dataclass(frozen=True)
class RateSource:
    """Where one input element's rates come from: ``held``, ``exact`` (``rates_of`` gives the
    source block's ``output_rates`` at t; ``port`` and ``element`` pick this one) or ``history``."""

    kind: str
    rates_of: Callable[[float], list[np.ndarray | None]] | None = None
    port: int = 0
    element: int = 0


class InputRates:
    """The first and second time derivatives of one unit's inputs (flattened, port by port)."""

    def __init__(self, sources: list[RateSource], order: int, step: float, uniform: bool = True) -> None:
        self.sources, self.order, self.h, self.uniform = sources, order, step, uniform
        self._exact = [k for k, s in enumerate(sources) if s.kind == "exact"]
        self._history = np.array([s.kind == "history" for s in sources])
        self._values: list[np.ndarray] = []  # the inputs at the last points, newest last
        self._times: list[float] = []  # (their times, for unevenly spaced points)
        self._exact_before: np.ndarray | None = None  # the exact first derivatives at the point before

    def saved(self) -> tuple:
        """What ``restore`` needs to go back to this point (a rejected step's points forgotten)."""
        return list(self._values), list(self._times), self._exact_before

    def restore(self, saved: tuple) -> None:
        values, times, self._exact_before = saved
        self._values, self._times = list(values), list(times)

    def rates(self, t: float, u: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(first, second) derivatives at t from the inputs ``u`` now (each input once per point)."""
        now = np.concatenate([np.asarray(p, dtype=float).ravel() for p in u]) if u else np.zeros(0)
        self._values = (self._values + [now])[-3:]
        self._times = (self._times + [t])[-3:]
        first, second = np.zeros(now.size), np.zeros(now.size)
        past, at = self._values, self._times
        if self.order >= 2 and len(past) >= 3:  # the parabola through the last three points
            if self.uniform:
                first[self._history] = ((3.0 * past[-1] - 4.0 * past[-2] + past[-3]) / (2.0 * self.h))[self._history]
                second[self._history] = ((past[-1] - 2.0 * past[-2] + past[-3]) / self.h ** 2)[self._history]
            else:
                a, b = at[-1] - at[-2], at[-2] - at[-3]
                first[self._history] = (past[-1] * (2.0 * a + b) / (a * (a + b)) - past[-2] * (a + b) / (a * b)
                                        + past[-3] * a / (b * (a + b)))[self._history]
                second[self._history] = (2.0 * (past[-1] / (a * (a + b)) - past[-2] / (a * b)
                                                + past[-3] / (b * (a + b))))[self._history]
        elif len(past) >= 2:  # the line through the last two
            span = self.h if self.uniform else at[-1] - at[-2]
            first[self._history] = ((past[-1] - past[-2]) / span)[self._history]
        if self._exact:
            exact = np.zeros(now.size)
            cache: dict[int, list[np.ndarray | None]] = {}
            for k in self._exact:
                source = self.sources[k]
                key = id(source.rates_of)
                if key not in cache:
                    cache[key] = source.rates_of(t)
                exact[k] = cache[key][source.port][source.element]
            first[self._exact] = exact[self._exact]
            if self.order >= 2 and self._exact_before is not None:
                span = self.h if self.uniform or len(at) < 2 else at[-1] - at[-2]
                second[self._exact] = ((exact - self._exact_before) / span)[self._exact]
            self._exact_before = exact
        return first, second


def plan_input_rates(master, views: dict[str, tuple]) -> dict[str, InputRates]:
    """The input rates of each co-simulation unit the interpreted ``master`` steps (a block with
    ``set_input_rates`` that ``takes_input_rates``), from where each input element's value comes;
    ``views``: each block's (block, x, inputs, outputs, gathers) there."""
    d = master.diagram
    owner = {}  # signal index -> (block, output port index, element)
    for name, block in d.blocks.items():
        for p, port in enumerate(block.output_ports()):
            start, size = master.signals[(name, port.name)]
            owner.update({start + i: (name, p, i) for i in range(size)})
    exact: dict[str, Callable[[float], list[np.ndarray | None]]] = {}

    def rates_of(name: str) -> Callable[[float], list[np.ndarray | None]]:
        if name not in exact:
            block, x, inputs, _, gathers = views[name]

            def rates(t: float, block=block, x=x, inputs=inputs, gathers=gathers) -> list[np.ndarray | None]:
                master.gather(gathers)
                return block.output_rates(t, x, inputs)
            exact[name] = rates
        return exact[name]

    def source(slot: int | None) -> RateSource:
        if slot is None or slot not in owner:
            return RateSource("held")
        name, p, i = owner[slot]
        block = d.blocks[name]
        kind = block.sample_time.kind
        if kind in ("constant", "discrete") or (kind == "fixed_in_minor_step" and not block.has_update()):
            return RateSource("held")  # (a Step; a co-simulation unit's outputs move: it has an update)
        if kind == "continuous" and hasattr(block, "output_rates") and not block.feedthrough().get(
                block.output_ports()[p].name):
            return RateSource("exact", rates_of(name), p, i)
        return RateSource("history")

    found = {}
    for block, *_ in master.updates:
        if hasattr(block, "set_input_rates") and block.takes_input_rates():
            slots = [s for port in block.input_ports() for s in master.input_slots[(block.name, port.name)]]
            found[block.name] = InputRates([source(s) for s in slots], master.sim.input_extrapolation, master.h)
    return found
