"""FlexibleSurface: eqs. (6) and (34), the sign conventions and the documented choices."""

from __future__ import annotations

import numpy as np
import pytest

from blocks.robot import FlexibleSurface


def contact(c, dc, **params):
    surface, inputs = FlexibleSurface(**params), (np.array(c, float), np.array(dc, float))
    surface.settle_modes(0.0, np.zeros(0), inputs)  # the switches as the master sets them at an event
    lam, F_n, dF_n = surface.outputs(0.0, np.zeros(0), inputs)
    return np.array(lam, float), float(np.ravel(F_n)[0]), float(np.ravel(dF_n)[0])


def test_literal_equation_34_when_pressing():
    lam, F_n, dF_n = contact([0.1, -0.003], [0.02, -0.001])
    assert F_n == pytest.approx(1333 * -0.003)  # eq. (6): negative when pressing in
    assert lam.tolist() == pytest.approx([0.04 * F_n * 1.0, F_n])  # eq. (34)
    assert lam[0] < 0  # friction against the motion (dc_tau > 0) while F_n < 0
    assert dF_n == pytest.approx(1333 * -0.001)


def test_reaction_pushes_out_and_friction_always_opposes_motion():
    lam, F_n, _ = contact([0.1, -0.003], [-0.02, 0.0], force_on_arm="reaction")
    assert lam[1] == pytest.approx(-F_n) and lam[1] > 0
    assert lam[0] == pytest.approx(0.04 * abs(F_n))  # motion to -x, friction to +x
    lam_above, F_above, _ = contact([0.1, 0.002], [0.02, 0.0], force_on_arm="reaction")
    assert F_above > 0 and lam_above[0] < 0  # bilateral: still against the motion


def test_bilateral_pulls_above_the_surface_and_unilateral_does_not():
    _, F_bi, _ = contact([0.1, 0.002], [0.0, 0.01])
    assert F_bi == pytest.approx(1333 * 0.002)
    lam, F_uni, dF_uni = contact([0.1, 0.002], [0.0, 0.01], contact="unilateral")
    assert lam.tolist() == [0.0, 0.0] and F_uni == 0.0 and dF_uni == 0.0
    assert contact([0.1, -0.002], [0.01, 0.0], contact="unilateral")[1] == pytest.approx(-2.666)


def test_damping_height_and_sign_regularisation():
    _, F_n, dF_n = contact([0.0, 0.001], [0.0, -0.1], height=0.002, De=5.0)
    assert F_n == pytest.approx(1333 * -0.001 + 5.0 * -0.1) and dF_n == pytest.approx(1333 * -0.1)
    lam, F_n, _ = contact([0.0, -0.001], [0.001, 0.0], friction_width=0.01)
    assert lam[0] == pytest.approx(0.04 * F_n * np.tanh(0.1))
    assert contact([0.0, -0.001], [0.0, 0.0])[0][0] == 0.0  # sgn(0) = 0
