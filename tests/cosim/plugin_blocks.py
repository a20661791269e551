"""Blocks used by the tests as third-party blocks (``tests.cosim.plugin_blocks:Class``)."""

from __future__ import annotations

from blocks import Block, Parameter, Port, SampleTime, State


class ForceSource(Block):
    """A constant force [N]."""

    parameters = (Parameter("force", 1.0, unit="N"),)

    def output_ports(self):
        return (Port("f", 1, unit="N", description="force"),)

    def feedthrough(self):
        return {"f": ()}

    def outputs(self, t, x, u):
        return (self.params.force,)


class PositionProbe(Block):
    """Passes a position [m] through; its input has a default."""

    def input_ports(self):
        return (Port("x", 1, unit="mm", description="position", default=0.0),)

    def output_ports(self):
        return (Port("y", 1, unit="m"),)

    def outputs(self, t, x, u):
        return (u[0] * 1e-3,)


class HeldDelay(Block):
    """A unit delay written in plain Python (no symbolic form): y[k] = x[k], x[k+1] = u[k]."""

    parameters = (Parameter("period", 0.002, unit="s"), Parameter("size", 2, "integer"))
    sample_times = frozenset({"discrete"})

    def default_sample_time(self):
        return SampleTime("discrete", self.params.period)

    def input_ports(self):
        return (Port("u", self.params.size),)

    def output_ports(self):
        return (Port("y", self.params.size),)

    def states(self):
        return (State("x", self.params.size, (0.0,) * self.params.size),)

    def feedthrough(self):
        return {"y": ()}

    def outputs(self, t, x, u):
        return (x,)

    def update(self, t, x, u):
        return u[0]
