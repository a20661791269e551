"""The task-space formulation, eqs. (4)-(5), (26)-(33), against the joint-space model."""

from __future__ import annotations

import numpy as np
import pytest

from blocks.robot import TwoLinkPlanarArm
from blocks.robot.arm import TABLE_1
from tests.blocks.robot.reference.task_space import (
    A_closed_form,
    B_closed_form,
    H_closed_form,
    Psi_closed_form,
    U_closed_form,
    task_space_terms,
)
from tests.blocks.robot.reference.two_link import jacobian, jacobian_rate

A_TABLE = np.array([TABLE_1[f"a{i}"] for i in range(1, 10)])
L1, L2 = 0.22, 0.25  # unequal lengths catch an l1/l2 mix-up
rng = np.random.default_rng(11)


def random_configuration():
    while True:
        q = rng.uniform(-np.pi, np.pi, 2)
        if abs(np.sin(q[1] - q[0])) > 0.2:
            return q, rng.uniform(-2, 2, 2)


@pytest.mark.parametrize("trial", range(25))
def test_closed_forms_equal_the_definitions_of_equation_5(trial):
    q, dq = random_configuration()
    a = A_TABLE * rng.uniform(0.5, 2.0, 9)
    u = rng.uniform(-1, 1, 2)
    terms = task_space_terms(q, dq, a, L1, L2, xi=0.01, u=u)
    assert A_closed_form(q, a, L1, L2) == pytest.approx(terms["A"], rel=1e-10, abs=1e-12)
    assert H_closed_form(q, dq, a, L1, L2) == pytest.approx(terms["H"], rel=1e-10, abs=1e-12)
    assert B_closed_form(q, dq, a, L1, L2) == pytest.approx(terms["B"], rel=1e-10, abs=1e-12)
    assert U_closed_form(q, u, L1, L2) == pytest.approx(terms["U"], rel=1e-10, abs=1e-12)
    assert Psi_closed_form(q, 0.01, L1, L2) == pytest.approx(terms["Psi"], rel=1e-10, abs=1e-12)
    J = jacobian(q, L1, L2)
    assert terms["A"] == pytest.approx(np.linalg.inv(J).T @ np.array(
        [[a[0], a[1] * np.cos(q[1] - q[0])], [a[1] * np.cos(q[1] - q[0]), a[2]]]) @ np.linalg.inv(J), rel=1e-12)


def test_the_printed_A12_differs_from_the_definition_by_its_a2_term():
    q, _ = random_configuration()
    a = np.array([0.0, 1.0, 0.0, 0, 0, 0, 0, 0, 0])  # only the a2 terms
    printed_a2_term = -2 * np.sin(q[0] + q[1]) * np.cos(q[1] - q[0]) / (L1 * L2) / np.sin(q[1] - q[0]) ** 2
    defined = task_space_terms(q, np.zeros(2), a, L1, L2)["A"][0, 1]
    assert defined == pytest.approx(printed_a2_term / 2, rel=1e-12)
    assert abs(defined - printed_a2_term) > 1e-3


@pytest.mark.parametrize("trial", range(10))
def test_equation_4_holds_along_the_joint_space_model(trial):
    q, dq = random_configuration()
    u, lam = rng.uniform(-1, 1, 2), rng.uniform(-5, 5, 2)
    arm = TwoLinkPlanarArm(l1=L1, l2=L2)
    arm.settle_modes(0.0, np.concatenate((q, dq)), (u, lam))
    ddq = arm.derivatives(0.0, np.concatenate((q, dq)), (u, lam))[2:]
    J = jacobian(q, L1, L2)
    dc = J @ dq
    ddc = J @ ddq + jacobian_rate(q, dq, L1, L2) @ dq
    t = task_space_terms(q, dq, A_TABLE, L1, L2, xi=TABLE_1["xi"], u=u)
    lhs = t["A"] @ ddc + t["H"] @ dc + t["B"] + t["Psi"]  # eq. (4)
    assert lhs == pytest.approx(t["U"] + lam, rel=1e-9, abs=1e-9)
