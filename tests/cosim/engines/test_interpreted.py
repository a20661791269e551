"""The master's numerics and stepping semantics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

import cosim
from blocks import Block, ModelError, Port
from tests.conftest import DIAGRAMS, UNSTABLE_DIAGRAM

A = np.array([[0.0, 1.0], [-40.0, -0.4]])
B = np.array([0.0, 1.0])
X0 = np.array([0.1, 0.0])


def exact_position(t: np.ndarray, t_step: float = 1.0, force: float = 2.0) -> np.ndarray:
    """x(t) of m x'' + 0.4 x' + 40 x = F(t), F a step of `force` at `t_step`, by matrix exponentials."""
    out = np.empty_like(t)
    x_step = expm(A * t_step) @ X0
    particular = np.linalg.solve(A, B * force)  # A^-1 B F
    for i, ti in enumerate(t):
        if ti < t_step:
            out[i] = (expm(A * ti) @ X0)[0]
        else:
            e = expm(A * (ti - t_step))
            out[i] = (e @ x_step + (e - np.eye(2)) @ particular)[0]
    return out


def relative_error(result: cosim.Result, signal: str) -> float:
    exact = exact_position(result.time)
    return float(np.max(np.abs(result[signal] - exact)) / np.max(np.abs(exact)))


@pytest.mark.parametrize("name, signal", [("spring_mass", "plant.y"), ("spring_mass_integrators", "position.y")])
def test_mass_spring_damper_matches_the_matrix_exponential_with_fourth_order_convergence(name, signal):
    diagram = cosim.load(DIAGRAMS / f"{name}.yaml")
    coarse = relative_error(diagram.simulate(step=1e-3), signal)
    fine = relative_error(cosim.load(DIAGRAMS / f"{name}.yaml").simulate(step=5e-4), signal)
    assert coarse <= 1e-6
    assert 12.0 < coarse / fine < 20.0  # rk4: 2^4 = 16


@pytest.mark.parametrize("solver, order", [("euler", 1), ("heun", 2)])
def test_lower_order_solvers_converge_at_their_order(solver, order):
    errors = [relative_error(cosim.load(DIAGRAMS / "spring_mass.yaml").simulate(t_end=4.0, step=h, solver=solver),
                             "plant.y") for h in (1e-3, 5e-4)]
    assert errors[0] / errors[1] == pytest.approx(2.0**order, rel=0.15)


SAMPLED = """
diagram: sampled
blocks:
  wave: {type: Sine, params: {amplitude: 1.0, frequency_hz: 2.0}}
  hold: {type: ZeroOrderHold, params: {period: 0.01}}
  delay: {type: UnitDelay, params: {period: 0.01, x0: 5.0}}
connections:
  - [wave.y, hold.u]
  - [wave.y, delay.u]
simulation: {t_end: 0.1, step: 0.001}
"""


def test_a_discrete_block_with_period_ten_steps_holds_its_output_between_hits():
    result = cosim.load_text(SAMPLED).simulate()
    held, wave = result["hold.y"], result["wave.y"]
    for k in range(len(result.time)):
        hit = (k // 10) * 10
        assert held[k] == wave[hit]
    assert len(np.unique(held[:10])) == 1 and held[10] != held[9]


def test_a_unit_delay_outputs_the_input_of_the_previous_hit():
    result = cosim.load_text(SAMPLED).simulate()
    delayed, wave = result["delay.y"], result["wave.y"]
    assert np.all(delayed[:10] == 5.0)
    for k in range(10, len(result.time)):
        assert delayed[k] == wave[(k // 10 - 1) * 10]


def test_a_continuous_block_run_sampled_integrates_by_forward_euler_over_its_period():
    text = """
diagram: sampled_integrator
blocks:
  ramp_rate: {type: Sine, params: {amplitude: 1.0, frequency_hz: 1.0}}
  integral: {type: Integrator, sample_time: 0.05}
connections: [[ramp_rate.y, integral.u]]
simulation: {t_end: 1.0, step: 0.01}
"""
    result = cosim.load_text(text).simulate()
    y = result["integral.y"]
    expected, x = [], 0.0
    for k in range(len(result.time)):
        expected.append(x)
        if k % 5 == 4:  # the update at the hit k - 4 becomes visible at the next hit
            x += 0.05 * np.sin(2 * np.pi * result.time[k - 4])
    assert np.allclose(y, expected, atol=1e-15)


def test_element_connections_are_gathered_into_the_input():
    text = """
diagram: gather
blocks:
  a: {type: Constant, params: {value: [1.0, 2.0, 3.0]}}
  b: {type: Constant, params: {value: [10.0, 20.0]}}
  pick: {type: Gain, params: {k: [[1, 0], [0, 1]]}}
  join: {type: Mux, params: {sizes: [2, 1]}}
connections:
  - ["a.y[2]", "pick.u[0]"]
  - ["b.y[0]", "pick.u[1]"]
  - [pick.y, join.u1]
  - ["a.y[0]", join.u2]
simulation: {t_end: 0.01, step: 0.001}
"""
    result = cosim.load_text(text).simulate()
    assert result["join.y"][-1].tolist() == [3.0, 10.0, 1.0]
    assert result["join.y[1]"][0] == 10.0


def test_divergence_stops_the_run_naming_the_signal_and_keeps_the_good_samples():
    result = cosim.load_text(UNSTABLE_DIAGRAM).simulate()
    assert result.status == "diverged"
    assert "plant.y" in result.message and "t = " in result.message
    assert np.isfinite(result.data).all()
    assert 0.1 < result.time[-1] < 1.0


class _Explodes(Block):
    """Raises at t >= 0.5 s (``error`` chooses what)."""

    def output_ports(self):
        return (Port("y", 1),)

    def feedthrough(self):
        return {"y": ()}

    def outputs(self, t, x, u):
        if t >= 0.5:
            raise self.error
        return (t,)


@pytest.mark.parametrize("error, status", [(KeyboardInterrupt(), "interrupted"),
                                           (ModelError("singular configuration"), "failed"),
                                           (ZeroDivisionError("bug"), "failed")])
def test_an_interrupted_or_failing_run_keeps_what_it_computed(error, status):
    block = _Explodes(name="boom")
    block.error = error
    diagram = cosim.Diagram(name="d", blocks={"boom": block}, connections=[], simulation=cosim.Simulation(1.0, 0.01),
                            order=["boom"], record=[cosim.Endpoint("boom", "y")])
    result = diagram.simulate()
    assert result.status == status
    assert result.time[-1] == pytest.approx(0.49)
    assert "t = 0.5" in result.message
    if status == "failed":
        assert "boom" in result.message


def test_results_round_trip_through_csv_exactly(tmp_path):
    result = cosim.run(DIAGRAMS / "spring_mass.yaml", out=tmp_path, overrides=["simulation.t_end=0.5"])
    back = cosim.read_results(tmp_path)
    assert np.array_equal(back.time, result.time)
    assert np.array_equal(back["plant.y"], result["plant.y"])
    assert back.unit("plant.y") == result.unit("plant.y")
    header = (tmp_path / "results.csv").read_text().splitlines()[0]
    assert header == "time,plant.y,scale.y"


@pytest.mark.parametrize("engine", ["interpreted", "python", "compiled"])
def test_record_every_keeps_every_kth_sample_and_the_last(engine, fresh_cache):
    overrides = ["simulation.t_end=1", "simulation.record_every=7"]
    sparse = cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml", overrides).simulate(engine=engine)
    full = cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml", ["simulation.t_end=1"]).simulate(engine=engine)
    assert sparse.time.tolist() == [*full.time[::7].tolist(), 1.0]
    assert np.array_equal(sparse.data[:-1], full.data[::7]) and np.array_equal(sparse.data[-1], full.data[-1])
    with pytest.raises(cosim.DiagramError, match="record_every must be a whole number >= 1"):
        cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml", ["simulation.record_every=0"])
