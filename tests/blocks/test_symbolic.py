"""SymbolicBlock: the equations are written once and checked against the block's declarations;
numeric code, feedthrough and held updates are derived from them."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from blocks import Parameter, Port, State
from blocks.symbolic import Equations, EquationsError, SymbolicBlock, equations_of

T = sp.Symbol("t", real=True)


class Filter(SymbolicBlock):
    """x' = (u - x) / tau, y = x, z = 2 u (z feeds through, y does not)."""

    parameters = (Parameter("tau", 0.5, unit="s"),)
    sample_times = frozenset({"continuous", "discrete"})
    outputs_given = ("y", "z")
    size_of_u = 1

    def input_ports(self):
        return (Port("u", self.size_of_u),)

    def output_ports(self):
        return (Port("y"), Port("z"))

    def states(self):
        return (State("x", 1, (0.25,)),)

    def equations(self):
        u, x, tau = sp.symbols("u x tau", real=True)
        outputs = {"y": [x], "z": [2 * u]}
        return Equations(T, [x], {"u": [u]}, {"tau": tau}, {k: outputs[k] for k in self.outputs_given},
                         [(u - x) / tau])


def test_feedthrough_is_derived_from_the_expressions():
    assert Filter().feedthrough() == {"y": (), "z": ("u",)}


def test_numeric_outputs_derivatives_and_jacobians_come_from_the_equations():
    block = Filter()
    y, z = block.outputs(0.0, np.array([0.25]), (np.array([1.0]),))
    assert (y, z) == ([0.25], [2.0])
    assert block.derivatives(0.0, np.array([0.25]), (np.array([1.0]),)).tolist() == [1.5]
    A, B, C, D = block.jacobians(0.0, np.array([0.25]), (np.array([1.0]),))
    assert A.tolist() == [[-2.0]] and B.tolist() == [[2.0]] and C.tolist() == [[1.0], [0.0]]
    assert D.tolist() == [[0.0], [2.0]]


def test_a_held_block_without_updates_steps_by_forward_euler_over_its_period():
    block = Filter(sample_time=0.1)
    assert block.update(0.0, np.array([0.25]), (np.array([1.0]),)).tolist() == [0.25 + 0.1 * 1.5]


def test_equations_that_miss_an_output_port_name_the_block_and_the_port():
    block = Filter(name="lag")
    block.outputs_given = ("y",)
    with pytest.raises(EquationsError, match=r"block 'lag' \(Filter\): its equations give nothing for output port 'z'"):
        equations_of(block)


def test_equations_of_the_wrong_size_name_the_port_and_both_sizes():
    block = Filter(name="lag")
    block.size_of_u = 2
    with pytest.raises(EquationsError, match=r"block 'lag' \(Filter\): input port 'u' has size 2, its equations 1"):
        equations_of(block)


def test_an_undeclared_symbol_in_the_equations_is_named():
    class Leaky(Filter):
        def equations(self):
            eq = super().equations()
            eq.derivatives = [eq.derivatives[0] + sp.Symbol("gain", real=True)]
            return eq

    with pytest.raises(EquationsError, match="its equations use gain, which is not a declared"):
        equations_of(Leaky(name="leaky"))


def test_the_equations_are_built_once_per_width():
    block = Filter()
    assert equations_of(block) is equations_of(block) is block.symbolic
