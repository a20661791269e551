"""A co-simulation FMU's Real inputs followed over a step (``simulation.input_extrapolation``,
rates from ``cosim.engines.input_rates``): as input derivatives where the FMU takes them (FMI 2.0
``canInterpolateInputs``, ``fmi2SetRealInputDerivatives``), else as the mean over the step of the
extrapolating polynomial. Methods of ``FmuBlock`` (``self``), kept apart as
``fmu.importing.discrete_inputs`` keeps those inputs."""

from __future__ import annotations

import numpy as np

from fmu.importing.interface import _REAL_TYPES

__all__ = ["interpolates_inputs", "set_input_rates", "step_inputs", "takes_input_rates"]


def takes_input_rates(self) -> bool:
    """A co-simulation FMU stepped at every communication point with Real inputs."""
    return self.kind == "cs" and self.sample_time.kind != "discrete" and \
        any(p.type in _REAL_TYPES for p in self.fmu_interface.inputs)


def interpolates_inputs(self) -> bool:
    """Whether it takes input derivatives (FMI 2.0 canInterpolateInputs; FMI 3.0 has no such call)."""
    cs = self.fmu_interface.description.coSimulation
    return self.fmu_interface.version.startswith("2") and bool(cs and cs.canInterpolateInputs)


def set_input_rates(self, first: np.ndarray, second: np.ndarray) -> None:
    """The first and second time derivatives of the inputs (flattened in port order) at the next
    ``update``'s start: given to the FMU as input derivatives where it takes them, else its Real
    inputs are set to the mean over the step of u + r1 tau + r2 tau^2 / 2."""
    self._input_rates = (first, second)


def step_inputs(self, u) -> None:
    """The inputs for the doStep now: as given, and their rates where ``set_input_rates`` gave them."""
    rates, self._input_rates = self._input_rates, None
    if rates is None:
        self._set_inputs(u)
        return
    first, second = rates
    reals, at = [], 0  # each port's (first element, size) where it is Real
    for port in self.fmu_interface.inputs:
        reals.append((at, port.size) if port.type in _REAL_TYPES else None)
        at += port.size
    h = self.update_interval
    if not interpolates_inputs(self):
        self._set_inputs(tuple(value if real is None else value + h / 2 * first[real[0]:real[0] + real[1]]
                               + h * h / 6 * second[real[0]:real[0] + real[1]] for value, real in zip(u, reals)))
        return
    self._set_inputs(u)
    vrs = [vr for port, real in zip(self.fmu_interface.inputs, reals) if real for vr in port.value_references]
    index = [k for real in reals if real for k in range(real[0], real[0] + real[1])]
    self._instance.setRealInputDerivatives(vrs, [1] * len(vrs), [float(first[k]) for k in index])
    if np.any(second[index]):
        self._instance.setRealInputDerivatives(vrs, [2] * len(vrs), [float(second[k]) for k in index])
