"""ModelBasedForcePositionController: eq. (15) with the exact f of eq. (13) (eqs. (26)-(33))."""

from __future__ import annotations

import numpy as np
import pytest

import cosim
from blocks.robot import ModelBasedForcePositionController
from blocks.robot.arm import TABLE_1
from tests.blocks.robot.reference.task_space import task_space_terms
from tests.blocks.robot.reference.two_link import jacobian
from tests.blocks.robot.test_controller import filtered_error, random_inputs
from tests.conftest import DIAGRAMS

A_TABLE = np.array([TABLE_1[f"a{i}"] for i in range(1, 10)])
EXACT_FRICTIONLESS = ["controller.type=ModelBasedForcePositionController", "controller.Ke=${Ke}",
                      "arm.a6=0", "arm.a7=0", "controller.a6=0", "controller.a7=0",
                      "controller.K_tau=0", "controller.K_n=0", "simulation.t_end=10"]


@pytest.mark.parametrize("trial", range(10))
def test_its_compensation_is_f_plus_psi_by_the_definitions_of_equation_5(trial):
    Ke = 900.0 + 100 * trial
    ctrl = ModelBasedForcePositionController(Ke=Ke)
    u = random_inputs()
    q, dq = u[0], u[1]
    s, e = filtered_error(u)
    Lambda = np.array([3.0, 34.6])
    v = np.array([u[8][0], u[11][0]]) + Lambda * e
    dv = np.array([u[9][0], u[12][0]]) + Lambda * (s - Lambda * e)
    E = np.diag([1.0, 1.0 / Ke])  # eq. (8)
    t = task_space_terms(q, dq, A_TABLE, 0.22, 0.22, xi=TABLE_1["xi"])
    f = t["A"] @ E @ dv + t["H"] @ E @ v + t["B"]  # eq. (13)
    outputs = ctrl.outputs(0.0, np.zeros(0), u)
    U, U_pd, U_model, U_robust, U_lambda = (np.asarray(v) for v in outputs[1:6])
    assert U_model == pytest.approx(f + t["Psi"], rel=1e-10, abs=1e-12)
    assert U_pd == pytest.approx([8.0 * s[0], 0.00173 * s[1]], rel=1e-13)
    assert U_robust == pytest.approx([0.001 * np.sign(s[0]), 0.01 * np.sign(s[1])], rel=1e-13)
    assert U == pytest.approx(U_pd + U_model + U_robust + U_lambda, rel=1e-13) and U_lambda.tolist() == (-u[6]).tolist()
    assert np.asarray(outputs[0]) == pytest.approx(jacobian(q, 0.22, 0.22).T @ U, rel=1e-12)


def test_with_the_plants_model_and_no_dry_friction_the_errors_vanish():
    """eq. (14) with f_hat = f: A E ds = -(H E + K_D) s, so s and e decay to rounding."""
    exact = cosim.load(DIAGRAMS / "controller_study.yaml", EXACT_FRICTIONLESS).simulate()
    assert exact.status == "completed"
    late = exact.time >= 5.0  # measured: 1.1e-13 m, 8.8e-10 N over 5-10 s
    assert np.abs(exact["controller.e[0]"][late]).max() < 1e-11
    assert np.abs(exact["controller.e[1]"][late]).max() < 1e-7
    wrong = cosim.load(DIAGRAMS / "controller_study.yaml", [*EXACT_FRICTIONLESS, "controller.a1=0.04"]).simulate()
    assert np.abs(wrong["controller.e[0]"][late]).max() > 1e-6  # a model that is not the plant's does not


def test_it_shares_the_neural_controllers_ports_and_gains():
    from blocks.robot import NeuralForcePositionController

    model, network = ModelBasedForcePositionController(), NeuralForcePositionController()
    assert [(p.name, p.size) for p in model.input_ports()] == [(p.name, p.size) for p in network.input_ports()]
    for name in ("Lambda_tau", "Lambda_n", "K_D_tau", "K_D_n", "K_tau", "K_n"):
        assert model.params[name] == network.params[name]
    assert not model.states()
