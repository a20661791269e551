"""Sampled-data blocks: ZeroOrderHold and UnitDelay."""

from __future__ import annotations

import numpy as np

from blocks.arithmetic import memoryless, time_symbol
from blocks.base import Port, SampleTime, State
from blocks.parameters import Parameter
from blocks.symbolic import Equations, SymbolicBlock, port_symbols

__all__ = ["UnitDelay", "ZeroOrderHold"]

_PERIOD = Parameter("period", 0.01, unit="s", minimum=0.0, exclusive_minimum=True, description="sample period")


class ZeroOrderHold(SymbolicBlock):
    """Zero-order hold: samples u at the hits t = k * period and holds it.

    y(t) = u(t_k)  for t_k <= t < t_k + period
    """

    parameters = (_PERIOD,)
    sample_times = frozenset({"discrete"})

    def default_sample_time(self) -> SampleTime:
        return SampleTime("discrete", self.params.period)

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("u", self.width),)

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.all_on_all()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self.width),)

    def equations(self) -> Equations:
        return memoryless(self, {"y": port_symbols(self.input_ports())["u"]})


class UnitDelay(SymbolicBlock):
    """Unit delay: the input of the previous hit.

    y[k] = x[k],  x[k+1] = u[k],  x[0] = x0
    """

    parameters = (_PERIOD, Parameter("x0", 0.0, "vector", description="output before the first update"))
    sample_times = frozenset({"discrete"})

    def default_sample_time(self) -> SampleTime:
        return SampleTime("discrete", self.params.period)

    def _size(self) -> int | None:
        return self.params.x0.size if self.params.x0.size > 1 else self.width

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("u", self._size()),)

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.none_on_any()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self._size()),)

    def states(self) -> tuple[State, ...]:
        n = self._size() or 1
        return (State("x", n, tuple(np.broadcast_to(self.params.x0, (n,)))),)

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        u = port_symbols(self.input_ports())["u"]
        x = list(sp.symbols(f"x_0:{len(u)}", real=True))
        return Equations(time=time_symbol(), states=x, inputs={"u": u}, parameters={}, outputs={"y": x},
                         updates=list(u))
