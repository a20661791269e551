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

from collections.abc import Collection

from fmu.exporting.build import FmuSpec
from fmu.exporting.errors import ExportError

__all__ = ["latch"]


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
