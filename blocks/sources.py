"""Signal sources: Constant, Step, Sine."""

from __future__ import annotations

import numpy as np

from blocks.base import Block, Port, SampleTime
from blocks.parameters import Parameter, ParameterError

__all__ = ["Constant", "Sine", "Step"]


class Constant(Block):
    """Constant value.

    y = value
    """

    parameters = (Parameter("value", 1.0, "vector", description="output value (scalar or vector)"),)
    sample_times = frozenset({"constant"})

    def setup(self) -> None:
        if self.params.value.size == 0:
            raise ParameterError("value", "is empty")

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self.params.value.size, description="the constant value"),)

    def feedthrough(self) -> dict[str, tuple[str, ...]]:
        return {"y": ()}

    def outputs(self, t, x, u):
        return (self.params.value,)


class Step(Block):
    """Step at t_step.

    y = initial  for t < t_step
    y = final    for t >= t_step
    Evaluated at communication points and held during solver stages (fixed_in_minor_step), so
    the jump is seen from the first communication point t_k >= t_step on.
    """

    sample_times = frozenset({"fixed_in_minor_step", "continuous", "discrete"})

    parameters = (
        Parameter("t_step", 1.0, unit="s", description="time of the step"),
        Parameter("initial", 0.0, description="value before the step"),
        Parameter("final", 1.0, description="value from the step on"),
    )

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", 1, description="step signal"),)

    def feedthrough(self) -> dict[str, tuple[str, ...]]:
        return {"y": ()}

    def default_sample_time(self) -> SampleTime:
        return SampleTime("fixed_in_minor_step")

    def outputs(self, t, x, u):
        p = self.params
        return (p.initial if t < p.t_step else p.final,)


class Sine(Block):
    """Sine wave.

    y = amplitude * sin(2 pi frequency_hz t + phase) + offset
    """

    sample_times = frozenset({"continuous", "discrete"})
    parameters = (
        Parameter("amplitude", 1.0, description="peak amplitude"),
        Parameter("frequency_hz", 1.0, unit="Hz", minimum=0.0, description="frequency"),
        Parameter("phase", 0.0, unit="rad", description="phase at t = 0"),
        Parameter("offset", 0.0, description="constant added to the wave"),
    )

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", 1, description="sine signal"),)

    def feedthrough(self) -> dict[str, tuple[str, ...]]:
        return {"y": ()}

    def outputs(self, t, x, u):
        p = self.params
        return (p.amplitude * np.sin(2.0 * np.pi * p.frequency_hz * t + p.phase) + p.offset,)
