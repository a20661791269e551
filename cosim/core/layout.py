"""The signal layout every engine shares: the output ports of the blocks in diagram order make
one signal vector S; an input element reads one slot of S or, unconnected, its port's default.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.core.diagram import BlockDiagram
from cosim.core.result import SignalInfo

__all__ = ["SignalLayout", "signal_layout", "view_range"]


@dataclass
class SignalLayout:
    """``signals[(block, port)] = (start, size)`` in S; ``slots[(block, input port)]`` the S
    index of each element of that input (None: unconnected)."""

    signals: dict[tuple[str, str], tuple[int, int]]
    slots: dict[tuple[str, str], list[int | None]]
    size: int

    def columns(self, block: str, port: str, index: int | None = None) -> list[int]:
        start, size = self.signals[(block, port)]
        return list(range(start, start + size)) if index is None else [start + index]

    def recorded(self, diagram: BlockDiagram) -> tuple[list[int], dict[str, SignalInfo]]:
        """The S indices of ``diagram.record``, in order, and each recorded signal's columns."""
        columns: list[int] = []
        infos: dict[str, SignalInfo] = {}
        for e in diagram.record:
            picked = self.columns(e.block, e.port, e.index)
            port = diagram.output_port(e)
            infos[str(e)] = SignalInfo(str(e), slice(len(columns), len(columns) + len(picked)), port.unit,
                                       port.description)
            columns += picked
        return columns, infos


def signal_layout(diagram: BlockDiagram) -> SignalLayout:
    signals: dict[tuple[str, str], tuple[int, int]] = {}
    n = 0
    for name in diagram.order:
        for port in diagram.blocks[name].output_ports():
            signals[(name, port.name)] = (n, port.size)
            n += port.size
    slots: dict[tuple[str, str], list[int | None]] = {
        (name, port.name): [None] * port.size
        for name in diagram.order for port in diagram.blocks[name].input_ports()}
    for c in diagram.connections:  # element by element
        start, size = signals[(c.source.block, c.source.port)]
        sources = list(range(start, start + size)) if c.source.index is None else [start + c.source.index]
        target = slots[(c.target.block, c.target.port)]
        positions = range(len(target)) if c.target.index is None else [c.target.index]
        for position, source in zip(positions, sources):
            target[position] = source
    return SignalLayout(signals, slots, n)


def view_range(S: np.ndarray, view: np.ndarray) -> tuple[int, int]:
    """The indices of the signal vector ``S`` that ``view``, a view of it, covers."""
    start = (view.__array_interface__["data"][0] - S.__array_interface__["data"][0]) // S.itemsize
    return start, start + view.size
