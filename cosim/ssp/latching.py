"""Which outputs of an SSP's components are latched (``fmu.exporting.latched``): those a sampled
block reads that feed through only from inputs that sampled blocks set, so that no importer
solves a loop our master breaks at the sampled block (OMSimulator's weakly coupled master solves
every loop its FMUs declare)."""

from __future__ import annotations

from collections.abc import Callable, Collection

from cosim.core.diagram import BlockDiagram
from fmu.exporting.build import FmuSpec
from fmu.exporting.export import element_names, fmu_ports

__all__ = ["sampled_readers"]


def _elements(diagram: BlockDiagram, ports: dict[tuple[str, str], str], block: str, port: str,
              index: int | None) -> list[str]:
    size = next(p.size for p in (*diagram.blocks[block].output_ports(), *diagram.blocks[block].input_ports())
                if p.name == port)
    names = element_names(ports[(block, port)], size)
    return names if index is None else [names[index]]


def sampled_readers(diagram: BlockDiagram, names: list[str],
                    sampled: Collection[str]) -> Callable[[FmuSpec], list[str]]:
    """For ``export_fmu(latched_outputs=...)``: the outputs of the selection ``names`` to latch
    for the blocks ``sampled`` (which run sampled, outside it): those a sampled block reads that
    feed through from inputs set by sampled blocks only (an output that also feeds through from
    another block's is left as it is: latched, it would lag that one by a step)."""
    ports = fmu_ports(diagram, names)
    read, by_sampled, by_others = set(), set(), set()
    for link in diagram.connections:
        source, target = link.source, link.target
        if source.block in names and target.block in sampled and target.block not in names:
            read.update(_elements(diagram, ports, source.block, source.port, source.index))
        if target.block in names and source.block not in names:
            (by_sampled if source.block in sampled else by_others).update(
                _elements(diagram, ports, target.block, target.port, target.index))

    def choose(spec: FmuSpec) -> list[str]:
        inputs = {v.name for v in spec.variables if v.causality == "input"}
        chosen = []
        for v in spec.variables:
            deps = spec.dependencies.get(v.name)
            through = inputs if deps is None else set(deps) & inputs
            if v.causality == "output" and v.name in read and through and through <= by_sampled - by_others:
                chosen.append(v.name)
        return chosen
    return choose
