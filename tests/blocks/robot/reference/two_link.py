"""The 2-link planar arm of Gierlak's example in joint space (eqs. (22)-(25)).

q2 is the absolute angle of link 2 (measured from the x axis, like q1), which is why M and C
depend on q2 - q1. Parameters ``a`` = (a1, ..., a9) as in eq. (23) / Table 1.
All functions are pure and take numpy arrays; they serve the tests, the task-space checks and
analysis. The arm block itself uses the same equations in scalar form for speed, and a test
compares the two.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "coriolis",
    "end_point",
    "friction",
    "gravity",
    "inertia",
    "jacobian",
    "jacobian_rate",
    "kinetic_energy",
    "potential_energy",
    "sign",
]


def sign(x: np.ndarray | float, width: float = 0.0) -> np.ndarray | float:
    """sgn(x) (with sgn(0) = 0); with ``width`` > 0, the smooth tanh(x / width) instead."""
    return np.tanh(np.divide(x, width)) if width > 0 else np.sign(x)


def inertia(q: np.ndarray, a: np.ndarray) -> np.ndarray:
    """M(q), kg.m2. # eq. (22)"""
    m12 = a[1] * np.cos(q[1] - q[0])
    return np.array([[a[0], m12], [m12, a[2]]])


def coriolis(q: np.ndarray, dq: np.ndarray, a: np.ndarray) -> np.ndarray:
    """C(q, dq), kg.m2/s, with C(q, dq) dq the centrifugal and Coriolis torques. # eq. (22)"""
    s21 = np.sin(q[1] - q[0])
    return np.array([[0.0, -a[1] * s21 * dq[1]], [a[1] * s21 * dq[0], 0.0]])


def friction(dq: np.ndarray, a: np.ndarray, width: float = 0.0) -> np.ndarray:
    """F(dq), N.m: viscous a4, a5 and dry a6, a7. # eq. (22)"""
    return np.array([a[3] * dq[0] + a[5] * sign(dq[0], width), a[4] * dq[1] + a[6] * sign(dq[1], width)])


def gravity(q: np.ndarray, a: np.ndarray) -> np.ndarray:
    """G(q), N.m. # eq. (22)"""
    return np.array([a[7] * np.cos(q[0]), a[8] * np.cos(q[1])])


def potential_energy(q: np.ndarray, a: np.ndarray) -> float:
    """V(q) with dV/dq = G(q), J."""
    return float(a[7] * np.sin(q[0]) + a[8] * np.sin(q[1]))


def kinetic_energy(q: np.ndarray, dq: np.ndarray, a: np.ndarray) -> float:
    """dq^T M(q) dq / 2, J."""
    return float(0.5 * dq @ inertia(q, a) @ dq)


def end_point(q: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """c = k(q) = [c_tau, c_n], m. # eq. (24)"""
    return np.array([l1 * np.cos(q[0]) + l2 * np.cos(q[1]), l1 * np.sin(q[0]) + l2 * np.sin(q[1])])


def jacobian(q: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """J(q) = dk/dq, m. # eq. (25)"""
    return np.array([[-l1 * np.sin(q[0]), -l2 * np.sin(q[1])], [l1 * np.cos(q[0]), l2 * np.cos(q[1])]])


def jacobian_rate(q: np.ndarray, dq: np.ndarray, l1: float, l2: float) -> np.ndarray:
    """dJ/dt, m/s."""
    return np.array([
        [-l1 * np.cos(q[0]) * dq[0], -l2 * np.cos(q[1]) * dq[1]],
        [-l1 * np.sin(q[0]) * dq[0], -l2 * np.sin(q[1]) * dq[1]],
    ])
