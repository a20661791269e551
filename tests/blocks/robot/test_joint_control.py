"""The benchmark model's joint-space blocks: sinusoidal reference and PD with gravity compensation."""

from __future__ import annotations

import numpy as np
import pytest

from blocks.robot import JointPDGravityController, JointSineReference


def test_the_reference_rate_is_the_derivative_of_the_reference():
    ref = JointSineReference(amplitude=0.3, frequency_hz=0.7)
    t, h = 1.3, 1e-6
    q = lambda s: np.array(ref.outputs(s, np.zeros(0), ())[0])  # noqa: E731
    numeric = (q(t + h) - q(t - h)) / (2 * h)
    assert np.array(ref.outputs(t, np.zeros(0), ())[1]) == pytest.approx(numeric, rel=1e-8)
    assert q(0.0) == pytest.approx([np.pi / 3, -np.pi / 3], abs=1e-15)


def test_the_controller_is_pd_plus_gravity_and_disturbance_compensation():
    ctrl = JointPDGravityController(Kp=20.0, Kd=2.0)
    q, dq, qd, dqd = np.array([0.9, -0.7]), np.array([0.1, -0.3]), np.array([1.0, -1.0]), np.array([0.2, 0.0])
    u = np.array(ctrl.outputs(0.0, np.zeros(0), (q, dq, qd, dqd))[0])
    expected = 20.0 * (qd - q) + 2.0 * (dqd - dq) + np.array([0.05 * np.cos(q[0]), 0.025 * np.cos(q[1])]) + 0.01
    assert u == pytest.approx(expected, rel=1e-14)
    A, B, C, D = ctrl.jacobians(0.0, np.zeros(0), (q, dq, qd, dqd))
    assert D[:, 4:6] == pytest.approx(20.0 * np.eye(2)) and D[:, 0] == pytest.approx([-20.0 - 0.05 * np.sin(0.9), 0])
