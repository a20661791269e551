"""Outputs latched as a co-simulation step ends: until the next step the FMU gives each as it
was when the step (or Initialization Mode) ended, under the inputs held over that step; inputs
set at the communication point act in the next step, not on it.

Where it serves: a plant whose output feeds through from an input that a sampled block sets,
and that the sampled block reads (the contact force of the paper's arm, from the torque of its
digital controller). The sampled block takes its sample at the hit before its new output acts
(a digital controller samples, computes, then its torque holds for the period): our master
breaks the loop there. Exported as FMUs, both feeding through, the loop is declared, and an
importer that solves the loops its FMUs declare (OMSimulator's weakly coupled master, KINSOL at
each communication point) solves torque = g(f(x, torque)), another system, which in the stuck
phase of the paper's arm is singular (the controller compensates the contact force one for
one: no solution, KINSOL's flag -7). Latched, the output says it depends on no input at a
communication point (ModelStructure Outputs), which is what the FMU then computes, so there is
no loop to solve and every importer reads what ours does. Co-simulation only: a model-exchange
FMU has no steps. The directional derivatives of a latched output are 0 (outside
Initialization Mode, where it follows the inputs as the InitialUnknowns say).
"""

from __future__ import annotations

from collections.abc import Callable, Collection

from cosim.core.diagram import BlockDiagram
from fmu.exporting.build import FmuSpec
from fmu.exporting.errors import ExportError

__all__ = ["latch", "sampled_readers"]


def latch(spec: FmuSpec, names: Collection[str], interfaces: tuple[str, ...]) -> None:
    """Make the outputs ``names`` of ``spec`` latched (see the module docstring)."""
    outputs = {v.name: v for v in spec.variables if v.causality == "output"}
    unknown = [n for n in names if n not in outputs]
    if unknown:
        raise ExportError(f"latched outputs {', '.join(unknown)}: not outputs of the FMU")
    if spec.sample_period is not None:
        raise ExportError("a sampled model's outputs hold between its hits already: nothing to latch")
    if "me" in interfaces:
        raise ExportError(f"latched outputs {', '.join(names)}: co-simulation only (--interface cs); "
                          "model exchange has no steps to latch them at")
    for name in names:
        spec.dependencies[name] = []
        variable = outputs[name]
        variable.description = (variable.description + " " if variable.description else "") + \
            "(latched: as the last step ended, under the inputs held over it)"
    spec.latched_outputs = [n for n in outputs if n in set(names)]


def _elements(diagram: BlockDiagram, ports: dict[tuple[str, str], str], block: str, port: str,
              index: int | None) -> list[str]:
    from fmu.exporting.export import _element_names  # (export imports this module)
    size = next(p.size for p in (*diagram.blocks[block].output_ports(), *diagram.blocks[block].input_ports())
                if p.name == port)
    names = _element_names(ports[(block, port)], size)
    return names if index is None else [names[index]]


def sampled_readers(diagram: BlockDiagram, names: list[str],
                    sampled: Collection[str]) -> Callable[[FmuSpec], list[str]]:
    """For ``export_fmu(latched_outputs=...)``: the outputs of the selection ``names`` to latch
    for the blocks ``sampled`` (which run sampled, outside it): those a sampled block reads that
    feed through from inputs set by sampled blocks only (an output that also feeds through from
    another block's is left as it is: latched, it would lag that one by a step)."""
    from fmu.exporting.export import fmu_ports  # (export imports this module)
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
