"""The generic blocks: equations, port sizes, feedthrough, parameter checks, registry."""

from __future__ import annotations

from importlib.metadata import EntryPoint

import numpy as np
import pytest

import blocks.library as library
import cosim
from blocks import BUILTIN_BLOCKS, ParameterError, resolve
from blocks.symbolic import EquationsError

a = np.array


def out(block, t=0.0, x=None, *u):
    return [np.asarray(v, dtype=float) for v in block.outputs(t, x, tuple(a(v, dtype=float) for v in u))]


def test_sources():
    assert out(resolve("Constant")(value=[1, 2]))[0].tolist() == [1, 2]
    step = resolve("Step")(t_step=2.0, initial=-1.0, final=3.0)
    assert out(step, 1.999)[0] == -1.0 and out(step, 2.0)[0] == 3.0
    assert step.sample_time.kind == "fixed_in_minor_step"
    sine = resolve("Sine")(amplitude=2.0, frequency_hz=0.5, phase=0.3, offset=1.0)
    assert out(sine, 0.7)[0] == pytest.approx(2.0 * np.sin(np.pi * 0.7 + 0.3) + 1.0, abs=1e-15)


def test_gain_scalar_vector_and_matrix():
    g = resolve("Gain")(k=[[1, 2], [3, 4], [5, 6]])
    assert [p.size for p in g.input_ports()] == [2] and [p.size for p in g.output_ports()] == [3]
    assert out(g, 0, None, [1, 1])[0].tolist() == [3, 7, 11]
    scalar = resolve("Gain")(k=2.5)
    assert scalar.inherits_width and scalar.input_ports()[0].size is None
    scalar.width = 3
    assert out(scalar, 0, None, [1, 2, 3])[0].tolist() == [2.5, 5, 7.5]


def wired(block, width: int):
    """As the loader leaves a block whose port sizes come from its connections."""
    block.width = width
    return block


def test_sum_product_saturation():
    s = wired(resolve("Sum")(signs="+-+"), 2)
    assert [p.name for p in s.input_ports()] == ["u1", "u2", "u3"]
    assert out(s, 0, None, [1, 1], [3, 1], [10, 0])[0].tolist() == [8, 0]
    assert out(wired(resolve("Product")(ops="*/"), 1), 0, None, [6], [4])[0].tolist() == [1.5]
    saturation = wired(resolve("Saturation")(lower=-1, upper=2), 3)
    saturation.settle_modes(0.0, np.zeros(0), (a([-3, 0.5, 9]),))
    assert saturation.modes.tolist() == [-1, 0, 1]  # at the lower limit, between, at the upper
    assert out(saturation, 0, None, [-3, 0.5, 9])[0].tolist() == [-1, 0.5, 2]
    saturation.modes[:] = 0  # the modes, not the input, choose the branch (they change only at events)
    assert out(saturation, 0, None, [-3, 0.5, 9])[0].tolist() == [-3, 0.5, 9]
    plain = wired(resolve("Saturation")(lower=-1, upper=2, zero_crossings=False), 3)
    assert out(plain, 0, None, [-3, 0.5, 9])[0].tolist() == [-1, 0.5, 2]
    with pytest.raises(EquationsError, match="'Sum' .* takes its port sizes from its connections"):
        resolve("Sum")(signs="+-").outputs(0.0, None, (a([1.0]), a([2.0])))
    with pytest.raises(ParameterError, match="signs"):
        resolve("Sum")(signs="+*")
    with pytest.raises(ParameterError, match="lower"):
        resolve("Saturation")(lower=3, upper=2)


def test_mux_and_demux():
    m = resolve("Mux")(sizes=[2, 1])
    assert out(m, 0, None, [1, 2], [3])[0].tolist() == [1, 2, 3]
    d = resolve("Demux")(sizes=[1, 2])
    assert [v.tolist() for v in out(d, 0, None, [1, 2, 3])] == [[1], [2, 3]]


def test_state_space_and_transfer_function():
    ss = resolve("StateSpace")(A=[[0, 1], [-2, -3]], B=[[0], [1]], C=[[1, 0]], D=[[0.5]], x0=[1, 0])
    assert ss.feedthrough() == {"y": ("u",)}
    assert ss.initial_state().tolist() == [1, 0]
    assert ss.derivatives(0, a([1.0, 2.0]), (a([1.0]),)).tolist() == [2, -7]
    assert out(ss, 0, a([1.0, 2.0]), [2.0])[0].tolist() == [2.0]
    strictly_proper = resolve("TransferFunction")(num=[1], den=[1, 3, 2])
    assert strictly_proper.feedthrough() == {"y": ()}
    # the realisation has the transfer function it was given: C (sI - A)^-1 B + D at s = 1j
    s = 1j
    tf = resolve("TransferFunction")(num=[2, 1], den=[1, 3, 2])
    value = tf.C @ np.linalg.solve(s * np.eye(2) - tf.A, tf.B) + tf.D
    assert value[0, 0] == pytest.approx((2 * s + 1) / (s * s + 3 * s + 2))
    with pytest.raises(ParameterError, match="not proper"):
        resolve("TransferFunction")(num=[1, 0, 0], den=[1, 1])
    with pytest.raises(ParameterError, match="B"):
        resolve("StateSpace")(A=[[0, 1], [-2, -3]], B=[[1]], C=[[1, 0]])


def test_integrator_and_discrete_blocks_declare_no_feedthrough():
    for name in ("Integrator", "UnitDelay"):
        assert resolve(name)().feedthrough() == {"y": ()}
    assert resolve("ZeroOrderHold")().feedthrough() == {"y": ("u",)}
    assert resolve("UnitDelay")(period=0.1, x0=[1, 2]).update(0, a([1.0, 2.0]), (a([5.0, 6.0]),)).tolist() == [5, 6]


def test_parameter_declarations_check_type_and_range():
    with pytest.raises(ParameterError, match="frequency_hz"):
        resolve("Sine")(frequency_hz=-1.0)
    with pytest.raises(ParameterError, match="expected a number"):
        resolve("Step")(t_step="soon")
    with pytest.raises(ParameterError, match="no such parameter"):
        resolve("Step")(t_stop=1.0)
    with pytest.raises(ParameterError, match="period"):
        resolve("ZeroOrderHold")(period=0.0)


def test_every_builtin_block_documents_its_equations_and_parameters():
    for name, cls in BUILTIN_BLOCKS.items():
        assert cls.__doc__ and "\n" in cls.__doc__.strip(), name
        assert all(p.description for p in cls.parameters), name


def test_plugins_come_from_the_cosim_blocks_entry_point_group(monkeypatch, diagram_file):
    plugin = EntryPoint("ForcePlugin", "tests.cosim.plugin_blocks:ForceSource", library.ENTRY_POINT_GROUP)
    monkeypatch.setattr(library, "entry_points", lambda group: [plugin] if group == library.ENTRY_POINT_GROUP else [])
    assert "ForcePlugin" in library.available_blocks()
    diagram = cosim.load(diagram_file("diagram: p\nblocks:\n  f: {type: ForcePlugin, params: {force: 3.0}}\n"))
    assert diagram.simulate(t_end=0.01)["f.f"][-1] == 3.0


def test_a_diagram_may_name_a_block_class_by_module_path(diagram_file):
    diagram = cosim.load(diagram_file(
        "diagram: p\nblocks:\n  f: {type: 'tests.cosim.plugin_blocks:ForceSource'}\n"
        "  probe: {type: 'tests.cosim.plugin_blocks:PositionProbe'}\n"))
    result = diagram.simulate(t_end=0.01)
    assert result["probe.y"][-1] == 0.0  # unconnected input with a default
    assert result.unit("f.f") == "N"
