"""The random-vector functional-link networks of Gierlak's controller (eqs. (17), (20), (39)-(40)):
fixed random input weights V, adapted output weights W."""

from __future__ import annotations

import numpy as np

__all__ = ["bipolar_sigmoid", "draw_input_weights", "hidden_layer", "weight_rate"]


def bipolar_sigmoid(z: np.ndarray, beta: float) -> np.ndarray:
    """S(z) = 2 / (1 + exp(-beta z)) - 1 = tanh(beta z / 2), in (-1, 1). # eq. (40)"""
    return np.tanh(0.5 * beta * z)


def draw_input_weights(seed: int, n_inputs: int, n_neurons: int, half_range: float) -> tuple[np.ndarray, np.ndarray]:
    """V_tau and V_n (n_inputs x n_neurons each), uniform in [-half_range, half_range]: V_tau
    first, then V_n, from numpy's default generator seeded with ``seed`` (Table 2: rand{+-0.5})."""
    rng = np.random.default_rng(seed)
    return (rng.uniform(-half_range, half_range, (n_inputs, n_neurons)),
            rng.uniform(-half_range, half_range, (n_inputs, n_neurons)))


def hidden_layer(V: np.ndarray, x: np.ndarray, beta: float) -> np.ndarray:
    """Phi(x) = S(V^T x). # eq. (39)"""
    return bipolar_sigmoid(V.T @ x, beta)


def weight_rate(W: np.ndarray, phi: np.ndarray, s: float, gamma: float, k: float) -> np.ndarray:
    """dW/dt = Gamma Phi s - k |s| Gamma W, with Gamma = gamma I. # eq. (20)"""
    return gamma * (phi * s - k * abs(s) * W)
