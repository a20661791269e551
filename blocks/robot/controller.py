"""NeuralForcePositionController: Gierlak's task-space position/force controller."""

from __future__ import annotations

import math

import numpy as np

from blocks.base import Block, ModelError, Port, State
from blocks.parameters import Parameter
from blocks.robot.neural import draw_input_weights, hidden_layer, weight_rate

__all__ = ["NeuralForcePositionController"]

_N_INPUTS = 8  # x = [q1, q2, dq1, dq2, v_tau, v_n, dv_tau, dv_n]


class NeuralForcePositionController(Block):
    """Task-space neural-network position/force controller (Gierlak, eqs. (9)-(21), (36)-(41)).

    theta = [c_tau, F_n], theta_d = [c_tau_d, F_d]                     # eq. (9)
    e = theta_d - theta                                                # eq. (10)
    s = de + Lambda e,  v = dtheta_d + Lambda e,  dv = ddtheta_d + Lambda de   # eqs. (11), (12), (37)
    x = [q1, q2, dq1, dq2, v_tau, v_n, dv_tau, dv_n]
    f_hat = [W_tau^T S(V_tau^T x), W_n^T S(V_n^T x)]                   # eqs. (17), (39), (40)
    r = [-K_tau sgn(s_tau), -K_n sgn(s_n)]                             # eq. (38)
    U = K_D s + f_hat - lam - r                                        # eq. (15)
    u = J(q)^T U                                                       # U = J^-T u, eq. (5)
    dW_tau = Gamma_tau (Phi_tau s_tau - k_tau |s_tau| W_tau)           # eq. (20), same for n

    States: W_tau, W_n (n_neurons each, start W0); V_tau, V_n are fixed (eq. (20) adapts W only;
    Table 2's V-hat(0) is read as the random draw), from ``seed``.
    Outputs for plots: U = U_pd + U_nn + U_robust + U_lambda with U_pd = K_D s, U_nn = f_hat,
    U_robust = -r, U_lambda = -lam.
    ``robust = boundary_layer`` replaces sgn(s) by sat(s / boundary_width) (per direction).
    Runs ``continuous`` (default: inside the joint ODE, as the paper's analysis) or sampled
    (``sample_time: h``): outputs held over each period, W advanced by forward Euler.
    Stops with ModelError when |sin(q2 - q1)| < singularity_threshold (J(q) nearly singular).
    ``force_rate``: the force rate in s_n is the dF_n input (``sensor``: wired to the surface's
    ideal Ke dc_n in the paper's diagram) or a dirty derivative of F_n, (F_n - F_f) / tau with
    F_f' = (F_n - F_f) / tau (one more state), for a controller without a force-rate signal.
    """

    parameters = (
        Parameter("Lambda_tau", 3.0, unit="1/s", minimum=0.0, exclusive_minimum=True, description="Table 2"),
        Parameter("Lambda_n", 34.6, unit="1/s", minimum=0.0, exclusive_minimum=True, description="Table 2"),
        Parameter("K_D_tau", 8.0, unit="kg/s", minimum=0.0, description="PD gain, tangent (Table 2)"),
        Parameter("K_D_n", 0.00173, unit="s", minimum=0.0, description="PD gain, normal (Table 2)"),
        Parameter("k_tau", 0.2, unit="1", minimum=0.0, description="weight damping, tangent (Table 2)"),
        Parameter("k_n", 0.2, unit="1", minimum=0.0, description="weight damping, normal (Table 2)"),
        Parameter("K_tau", 0.001, unit="N", minimum=0.0, description="robust gain, tangent (Table 2)"),
        Parameter("K_n", 0.01, unit="N", minimum=0.0, description="robust gain, normal (Table 2)"),
        Parameter("Gamma_tau", 4.0, unit="1", minimum=0.0, description="adaptation gain Gamma_tau = g I (Table 2)"),
        Parameter("Gamma_n", 0.0008, unit="1", minimum=0.0, description="adaptation gain Gamma_n = g I (Table 2)"),
        Parameter("n_neurons", 15, "integer", minimum=1, maximum=10_000, description="hidden neurons (Table 2)"),
        Parameter("beta", 2.0, unit="1", minimum=0.0, exclusive_minimum=True, description="sigmoid steepness"),
        Parameter("V_range", 0.5, unit="1", minimum=0.0, description="input weights uniform in +-V_range"),
        Parameter("seed", 0, "integer", minimum=0, description="seed of the input-weight draw"),
        Parameter("W0", 0.0, unit="1", description="initial output weights W_tau(0) = W_n(0) (Table 2: 0)"),
        Parameter("robust", "sign", "choice", choices=("sign", "boundary_layer"),
                  description="robust term: exact sgn (paper) or a boundary layer"),
        Parameter("boundary_width", 0.01, minimum=0.0, exclusive_minimum=True,
                  description="boundary-layer width, in the units of s (m/s and N/s)"),
        Parameter("l1", 0.22, unit="m", minimum=0.0, exclusive_minimum=True, description="link 1 length (for J)"),
        Parameter("l2", 0.22, unit="m", minimum=0.0, exclusive_minimum=True, description="link 2 length (for J)"),
        Parameter("singularity_threshold", 0.05, unit="1", minimum=0.0, maximum=1.0,
                  description="stop when |sin(q2 - q1)| falls below this"),
        Parameter("force_rate", "sensor", "choice", choices=("sensor", "dirty_derivative"),
                  description="dF_n used in s_n: the dF_n input (sensor), or (F_n - F_f)/tau with "
                              "F_f' = (F_n - F_f)/tau from F_n alone (dirty_derivative)"),
        Parameter("force_rate_tau", 0.005, unit="s", minimum=0.0, exclusive_minimum=True,
                  description="time constant of the dirty derivative"),
    )
    sample_times = frozenset({"continuous", "discrete"})

    def setup(self) -> None:
        p = self.params
        self.V_tau, self.V_n = draw_input_weights(p.seed, _N_INPUTS, p.n_neurons, p.V_range)
        self._n = p.n_neurons

    _INPUTS = (
        ("q", 2, "rad", "joint angles"), ("dq", 2, "rad/s", "joint velocities"),
        ("c", 2, "m", "end point [c_tau, c_n]"), ("dc", 2, "m/s", "end-point velocity"),
        ("F_n", 1, "N", "measured normal force"), ("dF_n", 1, "N/s", "its rate"),
        ("lam", 2, "N", "measured task-space force [F_tau, F_n]"),
        ("c_d", 1, "m", "desired tangential position"), ("dc_d", 1, "m/s", "its rate"),
        ("ddc_d", 1, "m/s2", "its second rate"),
        ("F_d", 1, "N", "desired normal force"), ("dF_d", 1, "N/s", "its rate"),
        ("ddF_d", 1, "N/s2", "its second rate"),
    )

    def input_ports(self) -> tuple[Port, ...]:
        return tuple(Port(name, size, unit, description) for name, size, unit, description in self._INPUTS)

    def output_ports(self) -> tuple[Port, ...]:
        return (
            Port("u", 2, "N.m", "joint torques J^T U"),
            Port("U", 2, "N", "task-space control, eq. (15)"),
            Port("U_pd", 2, "N", "PD part K_D s"),
            Port("U_nn", 2, "N", "neural compensation f_hat"),
            Port("U_robust", 2, "N", "robust part -r"),
            Port("U_lambda", 2, "N", "interaction compensation -lam"),
            Port("e", 2, None, "tracking error [c_tau_d - c_tau (m), F_d - F_n (N)]"),
            Port("s", 2, None, "filtered error [s_tau (m/s), s_n (N/s)]"),
            Port("W_norm", 2, "1", "[|W_tau|, |W_n|]"),
        )

    def states(self) -> tuple[State, ...]:
        w0 = (float(self.params.W0),) * self._n
        weights = (State("W_tau", self._n, w0, "1", "output weights, tangent"),
                   State("W_n", self._n, w0, "1", "output weights, normal"))
        if self.params.force_rate == "dirty_derivative":
            return (*weights, State("F_filter", 1, (0.0,), "N", "low-passed F_n of the dirty derivative"))
        return weights

    def feedthrough(self) -> dict[str, tuple[str, ...]]:
        every = tuple(name for name, *_ in self._INPUTS)
        return {p.name: (() if p.name == "W_norm" else every) for p in self.output_ports()}

    # -- equations ---------------------------------------------------------------------------
    def _force_rate(self, x, F_n: float, dF_n: float) -> float:
        if self.params.force_rate == "dirty_derivative":
            return (F_n - x[2 * self._n]) / self.params.force_rate_tau
        return dF_n

    def _errors(self, x, u) -> tuple[np.ndarray, ...]:
        """s, v, dv, e and the network input x. # eqs. (10)-(12), (37)"""
        p = self.params
        q, dq, c, dc, F_n, dF_n, _lam, c_d, dc_d, ddc_d, F_d, dF_d, ddF_d = u
        lam_vec = np.array([p.Lambda_tau, p.Lambda_n])
        e = np.array([c_d[0] - c[0], F_d[0] - F_n[0]])
        de = np.array([dc_d[0] - dc[0], dF_d[0] - self._force_rate(x, F_n[0], dF_n[0])])
        s = de + lam_vec * e
        v = np.array([dc_d[0], dF_d[0]]) + lam_vec * e
        dv = np.array([ddc_d[0], ddF_d[0]]) + lam_vec * de
        x = np.concatenate((q, dq, v, dv))
        return s, e, x

    def _robust(self, s: np.ndarray) -> np.ndarray:
        """r of eq. (38)."""
        p = self.params
        gains = np.array([p.K_tau, p.K_n])
        if p.robust == "boundary_layer":
            return -gains * np.clip(s / p.boundary_width, -1.0, 1.0)
        return -gains * np.sign(s)

    def _check_singularity(self, t: float, q: np.ndarray) -> None:
        margin = abs(math.sin(q[1] - q[0]))
        if margin < self.params.singularity_threshold:
            raise ModelError(
                f"near the kinematic singularity: |sin(q2 - q1)| = {margin:.4g} < "
                f"{self.params.singularity_threshold:g} at q = [{q[0]:.6g}, {q[1]:.6g}] rad"
            )

    def outputs(self, t, x, u):
        p = self.params
        q, lam = u[0], u[6]
        self._check_singularity(t, q)
        s, e, nn_input = self._errors(x, u)
        n = self._n
        f_hat = np.array([x[:n] @ hidden_layer(self.V_tau, nn_input, p.beta),
                          x[n:2 * n] @ hidden_layer(self.V_n, nn_input, p.beta)])  # eqs. (17), (39)
        U_pd = np.array([p.K_D_tau, p.K_D_n]) * s
        U_robust = -self._robust(s)
        U_lambda = -lam
        U = U_pd + f_hat + U_lambda + U_robust  # eq. (15)
        l1, l2 = p.l1, p.l2
        s1, c1, s2, c2 = math.sin(q[0]), math.cos(q[0]), math.sin(q[1]), math.cos(q[1])
        torques = (-l1 * s1 * U[0] + l1 * c1 * U[1], -l2 * s2 * U[0] + l2 * c2 * U[1])  # J^T U
        w_norm = (float(np.linalg.norm(x[:n])), float(np.linalg.norm(x[n:2 * n])))
        return (torques, U, U_pd, f_hat, U_robust, U_lambda, e, s, w_norm)

    def derivatives(self, t, x, u):
        p = self.params
        s, _e, nn_input = self._errors(x, u)
        n = self._n
        rates = [
            weight_rate(x[:n], hidden_layer(self.V_tau, nn_input, p.beta), s[0], p.Gamma_tau, p.k_tau),
            weight_rate(x[n:2 * n], hidden_layer(self.V_n, nn_input, p.beta), s[1], p.Gamma_n, p.k_n),
        ]  # eq. (20)
        if p.force_rate == "dirty_derivative":
            rates.append([(u[4][0] - x[2 * n]) / p.force_rate_tau])
        return np.concatenate(rates)
