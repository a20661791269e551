"""Lowering: each symbolic block's cse'd expressions over references into the signals, the
continuous and the discrete state, the parameters; held blocks with their updates."""

from __future__ import annotations

import numpy as np
import sympy as sp

import cosim
from cosim.core.layout import signal_layout
from cosim.engines.codegen.lowering import c_reference, lower
from tests.cosim.engines.test_step import MIXED


def by_name(lowered):
    return {lb.name: lb for lb in lowered.blocks}


def test_states_are_continuous_or_discrete_as_the_interpreted_master_lays_them_out():
    lowered = lower(cosim.load_text(MIXED))
    blocks = by_name(lowered)
    assert (lowered.n_x, lowered.n_d) == (1, 1)
    motor, controller = blocks["motor"], blocks["controller"]
    assert set(motor.refs.values()) >= {("x", 0), ("t",)}
    assert ("d", 0) in controller.refs.values() and ("x", 0) not in controller.refs.values()
    assert controller.updates is None and controller.interval == 0.01  # forward Euler over its period,
    assert controller.rates_first == 0 and not controller.derivatives.reduced  # on rates its outputs compute
    assert len(controller.outputs.reduced) == controller.n_outputs + 1 and lowered.n_r == 1
    assert controller.interval == 0.01 and motor.interval == 0.002
    assert lowered.held() == ["reference", "sampler", "controller"]  # hits every 1, 5, 5 points


def test_inputs_read_their_slots_and_parameters_are_run_time_values():
    diagram = cosim.load_text(MIXED)
    lowered = lower(diagram)
    error = by_name(lowered)["error"]
    inputs = sorted(ref for ref in error.refs.values() if ref[0] == "S")
    assert inputs == [("S", 0), ("S", 1), ("S", 2)]  # reference.y, offset.y, motor.y
    assert ["motor", "A_0_0"] in lowered.parameters and ["reference", "t_step"] in lowered.parameters
    assert c_reference(("p", 3)) == "p[3]" and c_reference(("d", 2)) == "d[2]" and c_reference(("c", 0.5)) == "(0.5)"


def test_a_unit_delay_updates_to_its_input():
    text = MIXED.replace("controller: {type: TransferFunction, sample_time: 0.01, params: {num: [2.0, 8.0], "
                         "den: [1.0, 0.0]}}", "controller: {type: UnitDelay, params: {period: 0.01, x0: 0.25}}")
    diagram = cosim.load_text(text)
    controller = by_name(lower(diagram))["controller"]
    assert controller.updates is not None
    (update,) = controller.updates.reduced
    assert controller.refs[update] == ("S", signal_layout(diagram).signals[("sampler", "y")][0])
    assert not controller.derivatives.reduced


def test_an_unconnected_input_reads_its_default_and_guards_name_their_symbols():
    diagram = cosim.load("diagrams/gierlak2019.yaml")
    lowered = lower(diagram)
    (guard,) = lowered.guards
    block, message, expression, symbols = guard
    assert block == "controller" and "singularity" in message
    assert {name for name, _ in symbols} <= {str(s) for s in sp.sympify(expression).free_symbols}
    assert all(ref.startswith("S[") or ref.startswith("p[") for _, ref in symbols)


def test_a_held_block_whose_rates_read_an_input_its_outputs_do_not_computes_them_at_its_update():
    text = MIXED.replace("controller: {type: TransferFunction, sample_time: 0.01, params: {num: [2.0, 8.0], "
                         "den: [1.0, 0.0]}}", "controller: {type: Integrator, sample_time: 0.01}")
    diagram = cosim.load_text(text)
    controller = by_name(lower(diagram))["controller"]  # y = x reads no input; x' = u does
    assert controller.rates_first is None and controller.derivatives.reduced
    results = [diagram.simulate(engine=e) for e in ("interpreted", "compiled", "python")]
    assert all(np.array_equal(r.data, results[0].data) for r in results)
    assert results[0]["controller.y"][-1] != 0.0
