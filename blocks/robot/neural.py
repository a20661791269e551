"""The fixed random input weights V of Gierlak's functional-link networks (eqs. (17), (39), Table 2);
the networks themselves are equations of NeuralForcePositionController."""

from __future__ import annotations

import numpy as np

__all__ = ["draw_hidden_biases", "draw_input_weights"]


def draw_input_weights(seed: int, n_inputs: int, n_neurons: int, half_range: float) -> tuple[np.ndarray, np.ndarray]:
    """V_tau and V_n (n_inputs x n_neurons each), uniform in [-half_range, half_range]: V_tau
    first, then V_n, from numpy's default generator seeded with ``seed`` (Table 2: rand{+-0.5})."""
    rng = np.random.default_rng(seed)
    return (rng.uniform(-half_range, half_range, (n_inputs, n_neurons)),
            rng.uniform(-half_range, half_range, (n_inputs, n_neurons)))


def draw_hidden_biases(seed: int, n_inputs: int, n_neurons: int, half_range: float) -> tuple[np.ndarray, np.ndarray]:
    """The weights of a constant input 1 (the hidden neurons' biases), b_tau and b_n (n_neurons
    each), uniform in [-half_range, half_range]: drawn after V_tau and V_n from the same generator,
    so a network with a bias keeps the input weights of the one without."""
    rng = np.random.default_rng(seed)
    rng.uniform(-half_range, half_range, (2, n_inputs, n_neurons))  # V_tau, V_n: the same draws
    return rng.uniform(-half_range, half_range, n_neurons), rng.uniform(-half_range, half_range, n_neurons)
