"""Signal sources: Constant, Step, Sine."""

from __future__ import annotations

from typing import TYPE_CHECKING

from blocks.arithmetic import memoryless
from blocks.base import Port, SampleTime
from blocks.parameters import Parameter, ParameterError
from blocks.symbolic import Equations, SymbolicBlock, element_symbols

if TYPE_CHECKING:  # annotations only
    import sympy as sp

__all__ = ["Constant", "Sine", "Step"]


def _scalars(*names: str) -> dict[str, sp.Symbol]:
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    return {name: sp.Symbol(name, real=True) for name in names}


class Constant(SymbolicBlock):
    """Constant value.

    y = value
    """

    parameters = (Parameter("value", 1.0, "vector", description="output value (scalar or vector)"),)
    sample_times = frozenset({"constant"})

    def setup(self) -> None:
        if self.params.value.size == 0:
            raise ParameterError("value", "is empty")

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.none_on_any()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", self.params.value.size, description="the constant value"),)

    def equations(self) -> Equations:
        value = element_symbols("value", (self.params.value.size,))
        return memoryless(self, {"y": list(value)}, {str(s): s for s in value})


class Step(SymbolicBlock):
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

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.none_on_any()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", 1, description="step signal"),)

    def default_sample_time(self) -> SampleTime:
        return SampleTime("fixed_in_minor_step")

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        p = _scalars("t_step", "initial", "final")
        t = sp.Symbol("t", real=True)
        y = sp.Piecewise((p["initial"], t < p["t_step"]), (p["final"], True))
        return Equations(time=t, states=[], inputs={}, parameters=p, outputs={"y": [y]})


class Sine(SymbolicBlock):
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

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.none_on_any()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", 1, description="sine signal"),)

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        p = _scalars("amplitude", "frequency_hz", "phase", "offset")
        t = sp.Symbol("t", real=True)
        y = p["amplitude"] * sp.sin(2 * sp.pi * p["frequency_hz"] * t + p["phase"]) + p["offset"]
        return Equations(time=t, states=[], inputs={}, parameters=p, outputs={"y": [y]})
