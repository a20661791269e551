"""Signal routing: Mux and Demux."""

from __future__ import annotations

import numpy as np

from blocks.arithmetic import memoryless
from blocks.base import Port
from blocks.parameters import Parameter, ParameterError
from blocks.symbolic import Equations, SymbolicBlock, port_symbols

__all__ = ["Demux", "Mux"]

MAX_PORT_SIZE = 1_000_000
_ANY = frozenset({"continuous", "discrete"})


def _check_sizes(sizes: np.ndarray) -> tuple[int, ...]:
    if sizes.size == 0 or (sizes < 1).any() or not all(float(s).is_integer() for s in sizes):
        raise ParameterError("sizes", "expected a list of whole numbers >= 1")
    if sizes.sum() > MAX_PORT_SIZE:
        raise ParameterError("sizes", f"the sizes add up to more than {MAX_PORT_SIZE}")
    return tuple(int(s) for s in sizes)


class Mux(SymbolicBlock):
    """Concatenate u1, u2, ... into one vector.

    y = [u1; u2; ...]
    """

    parameters = (Parameter("sizes", [1, 1], "vector", description="size of each input"),)
    sample_times = _ANY

    def setup(self) -> None:
        self._sizes = _check_sizes(self.params.sizes)

    def input_ports(self) -> tuple[Port, ...]:
        return tuple(Port(f"u{i + 1}", n) for i, n in enumerate(self._sizes))

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.all_on_all()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", sum(self._sizes)),)

    def equations(self) -> Equations:
        return memoryless(self, {"y": [v for port in port_symbols(self.input_ports()).values() for v in port]})


class Demux(SymbolicBlock):
    """Split u into y1, y2, ... of the given sizes.

    [y1; y2; ...] = u
    """

    parameters = (Parameter("sizes", [1, 1], "vector", description="size of each output"),)
    sample_times = _ANY

    def setup(self) -> None:
        self._sizes = _check_sizes(self.params.sizes)

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("u", sum(self._sizes)),)

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.all_on_all()

    def output_ports(self) -> tuple[Port, ...]:
        return tuple(Port(f"y{i + 1}", n) for i, n in enumerate(self._sizes))

    def equations(self) -> Equations:
        u = port_symbols(self.input_ports())["u"]
        starts = np.cumsum((0, *self._sizes)).tolist()
        return memoryless(self, {f"y{i + 1}": u[a:b] for i, (a, b) in enumerate(zip(starts, starts[1:]))})
