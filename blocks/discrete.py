"""Sampled-data blocks: ZeroOrderHold and UnitDelay."""

from __future__ import annotations

import numpy as np

from blocks.base import Block, Port, SampleTime, State
from blocks.parameters import Parameter

__all__ = ["UnitDelay", "ZeroOrderHold"]


class ZeroOrderHold(Block):
    """Zero-order hold: samples u at the hits t = k * period and holds it.

    y(t) = u(t_k)  for t_k <= t < t_k + period
    """

    parameters = (
        Parameter("period", 0.01, unit="s", minimum=0.0, exclusive_minimum=True, description="sample period"),
    )
    sample_times = frozenset({"discrete"})

    def default_sample_time(self) -> SampleTime:
        return SampleTime("discrete", self.params.period)

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("u", self.width),)

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self.width),)

    def outputs(self, t, x, u):
        return (u[0],)


class UnitDelay(Block):
    """Unit delay: the input of the previous hit.

    y[k] = x[k],  x[k+1] = u[k],  x[0] = x0
    """

    parameters = (
        Parameter("period", 0.01, unit="s", minimum=0.0, exclusive_minimum=True, description="sample period"),
        Parameter("x0", 0.0, "vector", description="output before the first update"),
    )
    sample_times = frozenset({"discrete"})

    def default_sample_time(self) -> SampleTime:
        return SampleTime("discrete", self.params.period)

    def _size(self) -> int | None:
        return self.params.x0.size if self.params.x0.size > 1 else self.width

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("u", self._size()),)

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self._size()),)

    def states(self) -> tuple[State, ...]:
        n = self._size() or 1
        return (State("x", n, tuple(np.broadcast_to(self.params.x0, (n,)))),)

    def feedthrough(self) -> dict[str, tuple[str, ...]]:
        return {"y": ()}

    def outputs(self, t, x, u):
        return (x,)

    def update(self, t, x, u):
        return u[0]
