"""Linearised analysis with python-control: between any two signals of a diagram, at an operating point."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest

import cosim
from blocks.robot.arm import TABLE_1
from cosim.analysis.linearize import linearize, loop_transfer, perturbation_response
from cosim.cli import main
from tests.blocks.robot.reference.two_link import coriolis, friction, gravity, inertia, jacobian
from tests.conftest import DIAGRAMS

OMEGA = np.logspace(-2, 3, 40)


def frequency_response(sys: control.StateSpace) -> np.ndarray:
    return np.asarray(control.frequency_response(sys, OMEGA).complex)


def test_a_state_space_block_gives_back_its_matrices():
    sys = linearize(cosim.load(DIAGRAMS / "spring_mass.yaml"), ["force.y"], ["plant.y"])
    assert np.max(np.abs(sys.A - [[0, 1], [-40, -0.4]])) <= 1e-9
    assert np.max(np.abs(sys.B - [[0], [1]])) <= 1e-9 and np.max(np.abs(sys.C - [[1, 0]])) <= 1e-9
    assert np.max(np.abs(sys.D)) <= 1e-9
    assert sys.input_labels == ["force_y"] and sys.output_labels == ["plant_y"]
    assert sys.state_labels == ["plant_x[0]", "plant_x[1]"]
    assert sys.linearization["methods"]["plant"] == "symbolic"  # its Jacobians from its equations


def test_a_loop_of_integrators_gains_and_a_sum_gives_the_same_transfer_function():
    direct = linearize(cosim.load(DIAGRAMS / "spring_mass.yaml"), ["force.y"], ["plant.y"])
    looped = linearize(cosim.load(DIAGRAMS / "spring_mass_integrators.yaml"), ["force.y"], ["position.y"])
    a, b = frequency_response(direct), frequency_response(looped)
    assert np.max(np.abs(a - b) / np.abs(a)) <= 1e-9


def test_transfer_functions_in_a_feedback_loop_linearise_to_the_closed_loop():
    text = """
diagram: loop
blocks:
  r: {type: Constant, params: {value: 0.0}}
  e: {type: Sum, params: {signs: "+-"}}
  k: {type: Gain, params: {k: 2.0}}
  plant: {type: TransferFunction, params: {num: [1.0], den: [1.0, 1.0]}}
  lead: {type: TransferFunction, params: {num: [1.0, 2.0], den: [1.0, 5.0]}}
connections: [[r.y, e.u1], [lead.y, e.u2], [e.y, k.u], [k.y, plant.u], [plant.y, lead.u]]
"""
    sys = linearize(cosim.load_text(text), ["r.y"], ["plant.y"])
    s = 1j * OMEGA
    expected = 2 / (s + 1) / (1 + 2 / (s + 1) * (s + 2) / (s + 5))
    assert np.max(np.abs(frequency_response(sys).ravel() - expected) / np.abs(expected)) <= 1e-9
    loop = loop_transfer(cosim.load_text(text), "k.y")
    assert np.max(np.abs(frequency_response(loop).ravel() - 2 / (s + 1) * (s + 2) / (s + 5))) <= 1e-9


def _independent_derivatives(x, u, lam):
    a = np.array([TABLE_1[f"a{i}"] for i in range(1, 10)])
    q, dq = x[:2], x[2:]
    rhs = u + jacobian(q, 0.22, 0.22).T @ lam - coriolis(q, dq, a) @ dq - friction(dq, a) - gravity(q, a) - 0.01
    return np.concatenate((dq, np.linalg.solve(inertia(q, a), rhs)))


def test_the_arm_linearisation_matches_finite_differences_and_its_structure():
    text = """
diagram: arm_alone
blocks:
  arm: {type: TwoLinkPlanarArm, params: {q0: [0.9, -0.4], dq0: [0.3, -0.2]}}
  torque: {type: Constant, params: {value: [0.1, -0.05]}}
  push: {type: Constant, params: {value: [0.5, -2.0]}}
connections: [[torque.y, arm.u], [push.y, arm.lam]]
"""
    sys = linearize(cosim.load_text(text), ["torque.y", "push.y"], ["arm.dq"])
    assert sys.linearization["methods"]["arm"] == "symbolic"
    x0, u0, lam0 = np.array([0.9, -0.4, 0.3, -0.2]), np.array([0.1, -0.05]), np.array([0.5, -2.0])
    A_fd, B_fd = np.zeros((4, 4)), np.zeros((4, 2))
    for j in range(4):
        h = 1e-6
        e = np.eye(4)[j] * h
        A_fd[:, j] = (_independent_derivatives(x0 + e, u0, lam0) - _independent_derivatives(x0 - e, u0, lam0)) / (2 * h)
    for j in range(2):
        e = np.eye(2)[j] * 1e-6
        B_fd[:, j] = (_independent_derivatives(x0, u0 + e, lam0) - _independent_derivatives(x0, u0 - e, lam0)) / 2e-6
    assert np.max(np.abs(sys.A - A_fd)) <= 1e-6 * np.max(np.abs(A_fd))
    assert np.max(np.abs(sys.B[:, :2] - B_fd)) <= 1e-6 * np.max(np.abs(B_fd))
    a = np.array([TABLE_1[f"a{i}"] for i in range(1, 10)])
    M_inv = np.linalg.inv(inertia(x0[:2], a))
    assert np.max(np.abs(sys.B[2:, :2] - M_inv)) <= 1e-12 * np.max(np.abs(M_inv))  # d(ddq)/du = M(q)^-1
    assert np.max(np.abs(sys.B[2:, 2:] - M_inv @ jacobian(x0[:2], 0.22, 0.22).T)) <= 1e-9  # d(ddq)/dlam
    assert np.all(sys.B[:2] == 0.0)


EQUILIBRIUM = """
diagram: arm_at_rest
blocks:
  arm: {type: TwoLinkPlanarArm, params: {a6: 0.0, a7: 0.0}}
  torque: {type: Constant, params: {value: [0.035, 0.0225]}}   # G(q0) + xi: at rest at q0
connections: [[torque.y, arm.u]]
simulation: {t_end: 1.0, step: 0.001}
"""


def test_a_small_perturbation_simulated_nonlinearly_matches_the_linear_response():
    response = perturbation_response(cosim.load_text(EQUILIBRIUM), ["torque.y[0]"], ["arm.c"], at=0.0,
                                     amplitude=1e-4, t_end=1.0)
    linear, nonlinear = response["linear"], response["nonlinear"]
    assert np.max(np.abs(linear)) > 1e-6
    assert np.max(np.abs(nonlinear - linear)) <= 1e-3 * np.max(np.abs(linear))


def test_the_operating_point_can_be_a_time_of_a_run_or_an_explicit_state():
    diagram = cosim.load(DIAGRAMS / "spring_mass.yaml")
    at_2 = linearize(diagram, ["force.y"], ["scale.y"], at=2.0)
    run = cosim.load(DIAGRAMS / "spring_mass.yaml").simulate(t_end=2.0)
    assert at_2.linearization["operating_point"]["outputs"]["scale.y"] == pytest.approx(run["scale.y"][-1])
    assert at_2.linearization["operating_point"]["source"] == "simulation to t = 2 s"
    explicit = linearize(diagram, ["force.y"], ["scale.y"], at={"x": [0.5, 0.0]})
    assert explicit.linearization["operating_point"]["x"] == [0.5, 0.0]
    with pytest.raises(cosim.CosimError, match="no signal 'plant.z'"):
        linearize(diagram, ["force.y"], ["plant.z"])


def test_to_control_gives_a_python_control_system_that_its_tools_linearise_alike():
    diagram = cosim.load_text(EQUILIBRIUM)
    nonlinear = diagram.to_control(inputs=["torque.y"])
    try:
        assert isinstance(nonlinear, control.NonlinearIOSystem)
        assert nonlinear.state_labels == ["arm_q[0]", "arm_q[1]", "arm_dq[0]", "arm_dq[1]"]
        x0 = nonlinear.operating_point.x
        theirs = control.linearize(nonlinear, x0, [0.0, 0.0])
    finally:
        nonlinear.close()
    ours = linearize(cosim.load_text(EQUILIBRIUM), ["torque.y"], ["arm.q"])
    assert np.max(np.abs(theirs.A - ours.A)) <= 1e-4 * np.max(np.abs(ours.A))
    assert np.max(np.abs(theirs.B - ours.B)) <= 1e-4 * np.max(np.abs(ours.B))


def test_cli_writes_linear_json_and_margins_equal_python_controls(tmp_path, capsys):
    out = tmp_path / "lin"
    assert main(["linearize", str(DIAGRAMS / "spring_mass_integrators.yaml"), "--inputs", "spring.y", "--loop",
                 "--bode", "--step", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "poles: -0.4, 0" in printed and "phase margin" in printed
    record = json.loads((out / "linear.json").read_text())
    sys = control.ss(record["A"], record["B"], record["C"], record["D"])
    gm, pm, _, wpc, wgc, _ = control.stability_margins(sys)
    assert record["margins"]["phase_margin_deg"] == pytest.approx(pm, rel=1e-12)
    assert record["margins"]["gain_crossover_rad_s"] == pytest.approx(wgc, rel=1e-12)
    s = 1j * OMEGA
    assert np.max(np.abs(frequency_response(sys).ravel() - 40 / (s * s + 0.4 * s))) <= 1e-9 * 40 / 1e-4
    assert record["methods"]["spring"] == "symbolic" and record["operating_point"]["source"] == "initial state"
    for name in ("bode.png", "step.png"):
        assert (out / name).stat().st_size > 10_000


def test_a_trim_point_comes_from_python_controls_find_operating_point():
    text = EQUILIBRIUM.replace("params: {a6: 0.0, a7: 0.0}", "params: {a6: 0.0, a7: 0.0, q0: [1.2, -0.3]}")
    sys = linearize(cosim.load_text(text), ["torque.y"], ["arm.q"], at={"trim": {}})
    point = sys.linearization["operating_point"]
    assert point["source"].startswith("trim point")
    assert point["x"][:2] == pytest.approx([np.pi / 3, -np.pi / 3], abs=1e-9)  # where G(q) + xi = u
    assert point["x"][2:] == pytest.approx([0.0, 0.0], abs=1e-12)


def test_a_block_not_differentiable_at_the_point_is_differenced_and_says_so():
    """|W| at W = 0 (the paper's controller before it adapts): the exact Jacobian divides by zero."""
    diagram = cosim.load(DIAGRAMS / "gierlak2019.yaml")
    sys = cosim.linearize(diagram, ["controller.u"], ["arm.c"])
    methods = sys.linearization["methods"]
    assert methods["controller"] == "central differences (exact Jacobian divides by zero here)"
    assert methods["arm"] == "symbolic" and np.isfinite(sys.A).all()
    moved = cosim.linearize(diagram, ["controller.u"], ["arm.c"], at=2.0)  # W != 0 by then
    assert moved.linearization["methods"]["controller"] == "symbolic"


def test_a_report_written_at_a_computed_operating_point_leaves_it_open_for_more(tmp_path):
    from cosim.analysis.linearize import operating_point, write_linearization

    diagram = cosim.load(DIAGRAMS / "benchmark_arm_pd.yaml")
    point = operating_point(diagram, 0.5)
    try:
        write_linearization(diagram, ["controller.u"], ["arm.q"], point, tmp_path / "a")
        loop = loop_transfer(diagram, "controller.u[0]", at=point)  # the same point, still usable
        assert loop.nstates == 4
    finally:
        point.close()
    again = json.loads((tmp_path / "a" / "linear.json").read_text())
    fresh = linearize(diagram, ["controller.u"], ["arm.q"], at=0.5)
    assert again["operating_point"]["source"] == "simulation to t = 0.5 s"
    assert np.array_equal(np.array(again["A"]), fresh.A)
