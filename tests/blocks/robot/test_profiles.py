"""The desired trajectories, eqs. (42) and (43)."""

from __future__ import annotations

import numpy as np
import pytest

from blocks.robot import SigmoidForceProfile, SigmoidMotionProfile

TIMES = np.linspace(0.0, 50.0, 401)


def evaluate(block, t):
    times = np.atleast_1d(t)
    return np.array([block.outputs(ti, None, ()) for ti in times], dtype=float).reshape(len(times), -1)


@pytest.mark.parametrize("block", [SigmoidMotionProfile(), SigmoidForceProfile()], ids=["motion", "force"])
def test_derivatives_match_central_differences(block):
    delta = 1e-5
    values = evaluate(block, TIMES)
    ahead, behind = evaluate(block, TIMES + delta), evaluate(block, TIMES - delta)
    for k in (0, 1):
        numeric = (ahead[:, k] - behind[:, k]) / (2 * delta)
        scale = np.max(np.abs(values[:, k + 1]))
        assert np.max(np.abs(numeric - values[:, k + 1])) <= 1e-6 * scale


def test_motion_profile_follows_table_3():
    motion = SigmoidMotionProfile()
    c, dc, _ = evaluate(motion, [0.0, 7.5, 11.0, 14.5, 18.0, 50.0]).T
    assert c[0] == pytest.approx(0.22, abs=1e-6) and c[-1] == pytest.approx(0.22, abs=1e-6)
    assert dc[1] == pytest.approx(-0.03, rel=1e-4) and dc[3] == pytest.approx(0.03, rel=1e-4)
    assert abs(dc[2]) < 1e-3 and c[2] == pytest.approx(0.22 - 0.03 * 5, abs=2e-3)


def test_force_profile_uses_table_3_as_printed():
    force = SigmoidForceProfile()
    assert force.params.windows.tolist() == [[3, 16], [3, 28], [3, 3]]
    F = evaluate(force, [0.0, 10.0, 22.0, 40.0])[:, 0]
    assert F[1] == pytest.approx(-20.0, rel=1e-6)  # two windows overlap from 3 s to 16 s
    assert F[2] == pytest.approx(-10.0, rel=1e-6)
    assert abs(F[0]) < 1e-5 and abs(F[3]) < 1e-12


def test_profiles_are_finite_far_from_their_transitions():
    for block in (SigmoidMotionProfile(), SigmoidForceProfile()):
        values = evaluate(block, [-1e4, 1e4, 1e6])
        assert np.isfinite(values).all()
    assert evaluate(SigmoidMotionProfile(), [1e6])[0, 0] == pytest.approx(0.22, abs=1e-12)
