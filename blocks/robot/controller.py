"""NeuralForcePositionController: Gierlak's task-space position/force controller."""

from __future__ import annotations

import numpy as np
import sympy as sp

from blocks.base import Port, State
from blocks.parameters import Parameter
from blocks.robot.neural import draw_input_weights
from blocks.symbolic import Equations, SymbolicBlock, element_symbols

__all__ = ["NeuralForcePositionController"]

_N_INPUTS = 8  # x = [q1, q2, dq1, dq2, v_tau, v_n, dv_tau, dv_n]


class NeuralForcePositionController(SymbolicBlock):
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
    Stops with ModelError when |sin(q2 - q1)| < singularity_threshold (J(q) nearly singular; a
    guard of the equations, so the compiled engine stops there too).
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
        Parameter("seed", 0, "integer", minimum=0, structural=False,
                  description="seed of the input-weight draw (V_tau, V_n)"),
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

    def derived_parameters(self) -> dict[str, np.ndarray]:
        return {"V_tau": self.V_tau, "V_n": self.V_n}

    def equations(self) -> Equations:
        n = self._n
        p = {name: sp.Symbol(name, real=True) for name in (
            "Lambda_tau", "Lambda_n", "K_D_tau", "K_D_n", "k_tau", "k_n", "K_tau", "K_n", "Gamma_tau", "Gamma_n",
            "beta", "boundary_width", "l1", "l2", "singularity_threshold", "force_rate_tau")}
        V = {key: element_symbols(key, (_N_INPUTS, n)) for key in ("V_tau", "V_n")}
        p.update({str(s): s for key in V for s in V[key].flat})
        inputs = {name: list(sp.symbols(f"{name}_0:{size}", real=True)) for name, size, *_ in self._INPUTS}
        (q1, q2), (dq1, dq2), (c_tau, _), (dc_tau, _) = (inputs[k] for k in ("q", "dq", "c", "dc"))
        F_n, dF_n, lam = inputs["F_n"][0], inputs["dF_n"][0], inputs["lam"]
        c_d, dc_d, ddc_d, F_d, dF_d, ddF_d = (inputs[k][0] for k in ("c_d", "dc_d", "ddc_d", "F_d", "dF_d", "ddF_d"))
        W = {key: list(sp.symbols(f"{key}_0:{n}", real=True)) for key in ("W_tau", "W_n")}
        states = W["W_tau"] + W["W_n"]
        derivatives_extra = []
        if self.params.force_rate == "dirty_derivative":
            F_filter = sp.Symbol("F_filter", real=True)
            states.append(F_filter)
            dF_n = (F_n - F_filter) / p["force_rate_tau"]
            derivatives_extra.append(dF_n)
        Lambda = (p["Lambda_tau"], p["Lambda_n"])
        e = [c_d - c_tau, F_d - F_n]  # eq. (10)
        de = [dc_d - dc_tau, dF_d - dF_n]
        s = [de[i] + Lambda[i] * e[i] for i in range(2)]  # eq. (11)
        v = [dc_d + Lambda[0] * e[0], dF_d + Lambda[1] * e[1]]  # eq. (12)
        dv = [ddc_d + Lambda[0] * de[0], ddF_d + Lambda[1] * de[1]]  # eq. (37)
        x = [q1, q2, dq1, dq2, *v, *dv]
        phi = {key: [sp.tanh(p["beta"] / 2 * sum(V[key][j, i] * x[j] for j in range(_N_INPUTS)))  # eqs. (39), (40)
                     for i in range(n)] for key in V}
        f_hat = [sum(w * f for w, f in zip(W[key], phi[key.replace("W", "V")])) for key in W]  # eq. (17)
        gains = (p["K_tau"], p["K_n"])
        if self.params.robust == "boundary_layer":
            r = [-gains[i] * sp.Max(-1, sp.Min(1, s[i] / p["boundary_width"])) for i in range(2)]
        else:
            r = [-gains[i] * sp.sign(s[i]) for i in range(2)]  # eq. (38)
        U_pd = [p["K_D_tau"] * s[0], p["K_D_n"] * s[1]]
        U_robust = [-r[0], -r[1]]
        U_lambda = [-lam[0], -lam[1]]
        U = [U_pd[i] + f_hat[i] + U_lambda[i] + U_robust[i] for i in range(2)]  # eq. (15)
        l1, l2 = p["l1"], p["l2"]
        torques = [-l1 * sp.sin(q1) * U[0] + l1 * sp.cos(q1) * U[1],
                   -l2 * sp.sin(q2) * U[0] + l2 * sp.cos(q2) * U[1]]  # u = J^T U
        gamma, damping = {"W_tau": p["Gamma_tau"], "W_n": p["Gamma_n"]}, {"W_tau": p["k_tau"], "W_n": p["k_n"]}
        rates = [gamma[key] * (f * s[i] - damping[key] * sp.Abs(s[i]) * w)  # eq. (20)
                 for i, key in enumerate(W) for w, f in zip(W[key], phi[key.replace("W", "V")])]
        return Equations(
            time=sp.Symbol("t", real=True), states=states, inputs=inputs, parameters=p,
            outputs={"u": torques, "U": U, "U_pd": U_pd, "U_nn": f_hat, "U_robust": U_robust, "U_lambda": U_lambda,
                     "e": e, "s": s,
                     "W_norm": [sp.sqrt(sum(w**2 for w in W[key])) for key in W]},
            derivatives=rates + derivatives_extra,
            guards=[(sp.Abs(sp.sin(q2 - q1)) - p["singularity_threshold"],
                     "near the kinematic singularity")],
        )
