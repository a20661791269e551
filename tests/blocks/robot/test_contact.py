"""FlexibleSurface: eqs. (6) and (34), the sign conventions and the documented choices."""

from __future__ import annotations

import numpy as np
import pytest

from blocks.robot import FlexibleSurface


def contact(c, dc, **params):
    """eq. (34) itself: sgn(dc_tau) without the stuck mode (``stiction`` below)."""
    params.setdefault("stiction", False)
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


def stiction(dc_tau, ddc_free_tau, modes, lam_n_sign=-1.0, W=(1.3, 0.1, 0.1, 2.0)):
    """The default surface (literal eq. (34), stiction), pressed in (F_n = -4 N: |limit| = 0.16 N),
    its modes [m_normal, m_tau, m_start] set, after one event pass: its modes and lam."""
    surface = FlexibleSurface()
    c, dc = np.array([0.1, -0.003]), np.array([dc_tau, 0.0])
    inputs = (c, dc, np.array([ddc_free_tau, 0.0]), np.array(W))
    surface.modes[:] = modes
    surface.on_event(0.0, np.zeros(0), inputs)
    return surface.modes.tolist(), np.asarray(surface.outputs(0.0, np.zeros(0), inputs)[0], float)


# a grid with zero and beyond both thresholds (|H| = mu |F_n| at ddc_free_tau = 0.192 and 0.608), and
# seeded random draws: 7 + 20 values, each for both sliding directions
CROSSINGS = [-1.0, -0.5, -0.1, 0.0, 0.1, 0.5, 1.0, *np.random.default_rng(34).uniform(-2.0, 2.0, 20).round(6)]


@pytest.mark.parametrize("direction", [1.0, -1.0])
@pytest.mark.parametrize("ddc_free_tau", CROSSINGS)
def test_an_end_point_whose_velocity_met_zero_tries_the_other_way_then_its_own_then_sticks_where_neither_is(
        ddc_free_tau, direction):
    """Filippov: with H = -(ddc_free_tau + W_tn lam_n) / W_tt it sticks where |H| < mu |F_n|, else
    it slides the way the acceleration goes, whichever way it slid before; each decision by the
    acceleration the trial mode gives. (A velocity can meet zero where the acceleration does not
    oppose the motion: at another block's event, a joint coming to rest; sticking there would
    need a force beyond mu |F_n|.)"""
    W_tt, W_tn, lam_n, limit = 1.3, 0.1, 1333 * -0.003, 0.04 * 1333 * 0.003
    hold = -(ddc_free_tau + W_tn * lam_n) / W_tt
    velocity = -1e-12 * direction  # just past zero, the way it slid
    modes, _ = stiction(velocity, ddc_free_tau, [-1.0, direction, 0.0])
    assert modes == [-1.0, -direction, 3.0]  # the other direction tried first (m_start 3: a reversal)
    for _ in range(3):  # (the event iteration: each pass from the values its modes give)
        modes, lam = stiction(velocity, ddc_free_tau, modes)
    if abs(hold) < limit:
        assert modes[1:] == [0.0, 0.0] and lam[0] == pytest.approx(hold - velocity / (W_tt * 0.01), rel=1e-6)
    else:
        assert modes[1] == -np.sign(hold) and lam[0] == pytest.approx(0.04 * lam_n * modes[1])


def test_a_stuck_end_point_slides_once_the_holding_force_exceeds_mu_f_n():
    modes, _ = stiction(0.0, -1.0, [-1.0, 0.0, 0.0])  # H = -(-1 + 0.1 (-4)) / 1.3 = 1.08 > 0.16
    assert modes == [-1.0, -1.0, 1.0]
    modes, _ = stiction(0.0, 0.5, [-1.0, 0.0, 0.0])  # H = -(0.5 - 0.4) / 1.3 = -0.08: within the limit
    assert modes == [-1.0, 0.0, 0.0]


def test_an_end_point_the_arm_cannot_move_rests_holding_nothing_and_tries_when_it_can():
    """Both joints stuck (W = 0): at rest, lam_tau = 0 (the joints hold the load); once the arm can
    move it (W_tt > 0), it tries the direction of its acceleration."""
    modes, lam = stiction(0.0, 0.0, [-1.0, 1.0, 1.0], W=(0.0, 0.0, 0.0, 0.0))
    assert modes == [-1.0, 0.0, 2.0] and lam[0] == 0.0
    modes, _ = stiction(0.0, 0.6, modes)  # its acceleration 0.6 + 0.1 (-4) > 0
    assert modes == [-1.0, 1.0, 6.0]  # (6: a direction chosen from rest)


_SURFACE = FlexibleSurface()
# the velocity of an end point on trial from rest: zero, within the dead band (1e-12 m/s) either way,
# beyond it either way
FROM_REST_VELOCITIES = [0.0, 5e-13, -5e-13, 1e-9, -1e-9]


@pytest.mark.parametrize("velocity", FROM_REST_VELOCITIES)
@pytest.mark.parametrize("direction", [1.0, -1.0])
@pytest.mark.parametrize("ddc_free_tau", [-2.0, 2.0, *CROSSINGS])
def test_a_direction_from_rest_is_kept_while_it_agrees_and_slides_the_way_the_end_point_moves(
        ddc_free_tau, direction, velocity):
    """m_start 6, chosen where a joint was released (its net torque zero, so perhaps from a rounding
    residue): moving its way it slides on; moving the other way beyond the dead band, its
    acceleration disagreeing, it slides that way (a moving end point's friction opposes its velocity,
    eq. (34)); within the dead band it is kept while it agrees, else it sticks (the other way
    decelerates it by 2 W_tt mu |F_n| more). 29 accelerations x 2 directions x 5 velocities."""
    W_tt, W_tn, lam_n, limit = 1.3, 0.1, 1333 * -0.003, 0.04 * 1333 * 0.003
    acceleration = ddc_free_tau + W_tn * lam_n + W_tt * 0.04 * lam_n * direction  # eq. (34) in this direction
    agrees = acceleration * direction > -1e-9 * W_tt * limit
    surface = _SURFACE  # (one instance: its equations are built once)
    inputs = (np.array([0.1, -0.003]), np.array([velocity, 0.0]), np.array([ddc_free_tau, 0.0]),
              np.array([W_tt, W_tn, 0.1, 2.0]))
    surface.modes[:] = [-1.0, direction, 6.0]
    beyond = surface.event_indicators(0.0, np.zeros(0), inputs)[-1]  # the other way out of the dead band
    assert (beyond < 0) == (velocity * direction < -1e-12)
    surface.on_event(0.0, np.zeros(0), inputs)
    modes, lam = surface.modes.tolist(), np.asarray(surface.outputs(0.0, np.zeros(0), inputs)[0], float)
    if velocity * direction > 1e-12:
        assert modes == [-1.0, direction, 0.0]
    elif velocity * direction < -1e-12 and not agrees:
        assert modes == [-1.0, -direction, 0.0] and lam[0] == pytest.approx(0.04 * lam_n * -direction)
    elif agrees:
        assert modes == [-1.0, direction, 6.0] and lam[0] == pytest.approx(0.04 * lam_n * direction)
    else:
        assert modes == [-1.0, 0.0, 0.0]
