"""The compiled engine: diagrams whose blocks all have equations run as one generated C loop that
rounds like the interpreted master (Python, block by block)."""

from __future__ import annotations

import numpy as np
import pytest

import cosim
from cosim.engines.codegen.c import CompiledModel
from cosim.engines.codegen.model import structure_key, why_not_compiled
from tests.conftest import DIAGRAMS, PYTHON_BLOCK_DIAGRAM


def scaled_difference(a: cosim.Result, b: cosim.Result) -> float:
    """max over signals of max |a - b| / max |b| (each signal against its own scale)."""
    assert a.columns == b.columns and a.data.shape == b.data.shape and np.array_equal(a.time, b.time)
    scale = np.maximum(np.max(np.abs(b.data), axis=0), 1e-300)
    return float(np.max(np.abs(a.data - b.data) / scale))


def test_the_benchmark_model_compiled_equals_the_interpreted_master_over_10_s():
    diagram = cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml", ["simulation.t_end=10"])
    compiled = diagram.simulate()
    interpreted = diagram.simulate(engine="interpreted")
    assert compiled.info["engine"] == "compiled" and interpreted.info["engine"] == "interpreted"
    assert compiled.data.shape == (10001, 8)
    assert scaled_difference(compiled, interpreted) <= 1e-12


def test_the_papers_scenario_compiled_equals_the_interpreted_master_over_its_first_3_s():
    diagram = cosim.load(DIAGRAMS / "gierlak2019.yaml", overrides=["simulation.t_end=3"])
    assert why_not_compiled(diagram) is None
    compiled, interpreted = diagram.simulate(), diagram.simulate(engine="interpreted")
    assert compiled.info["engine"] == "compiled" and len(compiled.columns) == 44  # with ddc_free, mobility
    assert scaled_difference(compiled, interpreted) <= 1e-12


def test_a_second_load_reuses_the_compiled_library_without_generating_code(monkeypatch, fresh_cache):
    first = cosim.load(DIAGRAMS / "gierlak2019.yaml").simulate(t_end=0.1)

    def no_generation(*args):
        raise AssertionError("generated again")

    monkeypatch.setattr(CompiledModel, "_generate", no_generation)
    again = cosim.load(DIAGRAMS / "gierlak2019.yaml").simulate(t_end=0.1)
    assert first.info["cached"] is False and again.info["cached"] is True
    assert np.array_equal(first.data, again.data)


def test_values_are_run_time_arguments_and_structure_is_the_cache_key():
    base = cosim.load(DIAGRAMS / "gierlak2019.yaml")
    stiffer = cosim.load(DIAGRAMS / "gierlak2019.yaml", overrides=["surface.Ke=2000", "controller.seed=7"])
    layer = cosim.load(DIAGRAMS / "gierlak2019.yaml", overrides=["controller.robust=boundary_layer"])
    wider = cosim.load(DIAGRAMS / "gierlak2019.yaml", overrides=["controller.n_neurons=16"])
    assert structure_key(base) == structure_key(stiffer)
    assert len({structure_key(base), structure_key(layer), structure_key(wider)}) == 3
    model = CompiledModel(base)
    sim = cosim.Simulation(t_end=1.0, step=1e-3)
    on_base_code = model.run(sim, stiffer)
    interpreted = stiffer.simulate(t_end=1.0, engine="interpreted")
    assert scaled_difference(on_base_code, interpreted) <= 1e-12
    assert not np.allclose(on_base_code["surface.F_n"], model.run(sim)["surface.F_n"])
    with pytest.raises(cosim.CosimError, match="does not have the structure"):
        model.run(sim, layer)


HELD_SINE = """
diagram: held_sine
blocks:
  wave: {type: Sine, params: {amplitude: 1.0, frequency_hz: 3.0}}
  held: {type: ZeroOrderHold, params: {period: 0.001}}
  memory: {type: Integrator}
  limit: {type: Saturation, params: {lower: -1.0e-4, upper: 1.0e-4}}
connections:
  - [wave.y, held.u]
  - [held.y, memory.u]
  - [memory.y, limit.u]
simulation: {t_end: 0.05, step: 0.001}
"""


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_held_block_whose_period_is_one_step_in_one_run_and_four_in_the_next_holds_in_both(engine):
    """The generated code is cached by structure; the hit of a held block is a run-time value."""
    diagram = cosim.load_text(HELD_SINE)
    for step in (0.001, 0.00025, 0.001):
        ours, reference = diagram.simulate(step=step, engine=engine), diagram.simulate(step=step, engine="interpreted")
        assert np.array_equal(ours.data, reference.data)
        assert np.array_equal(ours["held.y"][1:4].ravel(), [0.0, 0.0, 0.0]) == (step < 0.001)


def test_element_connections_and_unconnected_defaults_compile():
    text = """
diagram: elements
blocks:
  arm: {type: TwoLinkPlanarArm}
  reference: {type: JointSineReference}
  pd: {type: JointPDGravityController}
  tip_height: {type: Gain, params: {k: [[0.0, 2.0]]}}
  second: {type: Gain, params: {k: -3.0}}
connections:
  - [pd.u, arm.u]
  - [arm.q, pd.q]
  - [arm.dq, pd.dq]
  - [reference.q_d, pd.q_d]
  - [reference.dq_d, pd.dq_d]
  - [arm.c, tip_height.u]
  - ["arm.q[1]", "second.u[0]"]
simulation: {t_end: 2.0, step: 0.001}
"""
    diagram = cosim.load_text(text)
    assert why_not_compiled(diagram) is None
    compiled, interpreted = diagram.simulate(), diagram.simulate(engine="interpreted")
    assert compiled.info["engine"] == "compiled"
    assert scaled_difference(compiled, interpreted) <= 1e-12
    assert np.allclose(compiled["second.y"], -3.0 * compiled["arm.q"][:, 1], rtol=1e-15)
    assert np.array_equal(diagram.simulate(engine="python").data, compiled.data)


def test_diagrams_with_python_blocks_run_on_the_interpreted_master_and_say_why(tmp_path):
    diagram = cosim.load_text(PYTHON_BLOCK_DIAGRAM)
    reason = why_not_compiled(diagram)
    assert reason == "block 'force' (ForceSource) has no symbolic equations"
    result = diagram.simulate(t_end=0.01)
    assert result.info["engine"] == "interpreted" and result.info["python_because"] == reason
    with pytest.raises(cosim.CosimError, match="the compiled engine cannot run diagram 'python_force'"):
        diagram.simulate(t_end=0.01, engine="compiled")
    cosim.run(DIAGRAMS / "gierlak2019.yaml", out=tmp_path, overrides=["simulation.t_end=0.1"])
    assert '"engine": "compiled"' in (tmp_path / "run.json").read_text()


def test_a_guard_stops_both_engines_at_the_same_step_with_the_block_named():
    diagram = cosim.load(DIAGRAMS / "gierlak2019.yaml", overrides=["motion.c0=0.45", "simulation.t_end=10"])
    compiled, interpreted = diagram.simulate(), diagram.simulate(engine="interpreted")
    assert compiled.status == interpreted.status == "failed"
    assert len(compiled.time) == len(interpreted.time) and 1.0 < compiled.time[-1] < 10.0
    assert compiled.message == interpreted.message  # the guard, its value and the configuration
    assert "block 'controller' at t = " in compiled.message and "near the kinematic singularity" in compiled.message
    assert scaled_difference(compiled, interpreted) <= 1e-12


def test_the_compiled_engine_stops_at_the_first_non_finite_value():
    text = (DIAGRAMS / "benchmark_arm_pd.yaml").read_text().replace("Kp: 20.0", "Kp: 1.0e9")  # RK4 unstable at h = 1 ms
    diagram = cosim.load_text(text)
    compiled, interpreted = diagram.simulate(), diagram.simulate(engine="interpreted")
    assert compiled.status == interpreted.status == "diverged"
    assert len(compiled.time) == len(interpreted.time)
    assert np.isfinite(compiled.data).all()


def test_a_sampled_python_block_beside_compiled_blocks_is_stepped_by_the_master_around_the_kernel():
    text = (DIAGRAMS / "benchmark_arm_pd.yaml").read_text().replace(
        "  - [controller.u, arm.u]", "  - [controller.u, delay.u]\n  - [delay.y, arm.u]").replace(
        "blocks:\n", "blocks:\n  delay: {type: 'tests.cosim.plugin_blocks:HeldDelay', params: {period: 0.002}}\n")
    diagram = cosim.load_text(text)
    hybrid, interpreted = diagram.simulate(t_end=5.0), diagram.simulate(t_end=5.0, engine="interpreted")
    assert hybrid.info["engine"] == "hybrid" and hybrid.info["external_blocks_stepped_by"] == "Python master"
    assert hybrid.info["compiled_blocks"] == ["arm", "controller", "reference"]
    assert np.array_equal(hybrid.data, interpreted.data)


def test_compiled_held_blocks_update_inside_the_kernel_around_which_the_master_steps_a_python_block():
    text = (DIAGRAMS / "benchmark_arm_pd.yaml").read_text().replace(
        "  - [controller.u, arm.u]", "  - [controller.u, delay.u]\n  - [delay.y, hold.u]\n  - [hold.y, arm.u]").replace(
        "blocks:\n", "blocks:\n  delay: {type: 'tests.cosim.plugin_blocks:HeldDelay', params: {period: 0.004}}\n"
        "  hold: {type: UnitDelay, params: {period: 0.002, x0: [0.01, -0.01]}}\n")
    diagram = cosim.load_text(text.replace("record: [", "record: [hold.y, "))
    hybrid, interpreted = diagram.simulate(t_end=3.0), diagram.simulate(t_end=3.0, engine="interpreted")
    assert hybrid.info["engine"] == "hybrid" and hybrid.info["compiled_blocks"] == ["arm", "controller", "hold",
                                                                                     "reference"]
    assert hybrid.status == "completed" and np.array_equal(hybrid.data, interpreted.data)
    u = interpreted["hold.y"]
    assert np.array_equal(u[0], [0.01, -0.01]) and len(np.unique(u[:, 0])) > 100  # held, then following


def test_the_sampled_paper_runs_compiled_and_equals_the_interpreted_engine():
    sign = ["arm.zero_crossings=false", "surface.zero_crossings=false"]  # (exact: Zeno-like at 2.284 s)
    diagram = cosim.load(DIAGRAMS / "gierlak2019.yaml", ["controller.sample_time=0.001", "simulation.t_end=3", *sign])
    compiled, interpreted = diagram.simulate(), diagram.simulate(engine="interpreted")
    assert compiled.info["engine"] == "compiled"
    assert np.array_equal(compiled.data, interpreted.data)
    continuous = cosim.load(DIAGRAMS / "gierlak2019.yaml", ["simulation.t_end=3", *sign]).simulate()
    assert 0 < np.max(np.abs(compiled["controller.u"] - continuous["controller.u"]))  # really sampled
