"""ModelBasedForcePositionController: Gierlak's control law with the exact model in place of the
networks, the upper bound of what they can learn."""

from __future__ import annotations

import sympy as sp

from blocks.base import Port
from blocks.parameters import Parameter
from blocks.robot.arm import TABLE_1
from blocks.robot.controller import NeuralForcePositionController
from blocks.robot.task_space import (
    CONTROLLER_INPUTS,
    controller_input_ports,
    joint_torques,
    robust_term,
    task_space_error,
    task_space_model,
)
from blocks.symbolic import Equations, SymbolicBlock

__all__ = ["ModelBasedForcePositionController"]

_SHARED = ("Lambda_tau", "Lambda_n", "K_D_tau", "K_D_n", "K_tau", "K_n", "robust", "boundary_width", "l1", "l2",
           "singularity_threshold")


class ModelBasedForcePositionController(SymbolicBlock):
    """Task-space computed torque with the force loop: eq. (15) with f_hat replaced by the true f
    of eq. (13) and the disturbance Psi of eq. (33) (Gierlak's arm in task coordinates, eqs. (4)-(5),
    (26)-(33)):

    E = diag(1, 1 / Ke)                                                # eq. (8), P_e = Ke^-1
    f = A(q) E dv + H(q, dq) E v + B(q, dq)                            # eq. (13)
    U = K_D s + f + Psi - lam - r,   u = J(q)^T U                      # eq. (15), f_hat = f + Psi

    With the model equal to the plant (a1..a9, xi, l1, l2 of the arm, Ke of the surface) eq. (14)
    becomes A E ds = -(H E + K_D) s + r: s decays and e with it, whatever the trajectory. The
    errors, filter, robust term and gains are the neural controller's (same names, same Table 2
    defaults); ``friction_width`` > 0 models sgn(dq) as tanh(dq / width).
    Outputs as NeuralForcePositionController, with U_model = f + Psi in place of U_nn.
    """

    parameters = (
        *(p for p in NeuralForcePositionController.parameters if p.name in _SHARED),
        *(Parameter(k, TABLE_1[k], unit=unit, description=f"the model's {k} (Table 1)")
          for k, unit in (("a1", "kg.m2"), ("a2", "kg.m2"), ("a3", "kg.m2"), ("a4", "N.m.s"), ("a5", "N.m.s"),
                          ("a6", "N.m"), ("a7", "N.m"), ("a8", "N.m"), ("a9", "N.m"), ("xi", "N.m"))),
        Parameter("Ke", TABLE_1["Ke"], unit="N/m", minimum=0.0, exclusive_minimum=True,
                  description="the model's surface stiffness (Table 1)"),
        Parameter("friction_width", 0.0, unit="rad/s", minimum=0.0,
                  description="the model's dry-friction sign: 0 = exact sgn(dq)"),
    )

    def input_ports(self) -> tuple[Port, ...]:
        return controller_input_ports()

    def output_ports(self) -> tuple[Port, ...]:
        return (
            Port("u", 2, "N.m", "joint torques J^T U"),
            Port("U", 2, "N", "task-space control, eq. (15)"),
            Port("U_pd", 2, "N", "PD part K_D s"),
            Port("U_model", 2, "N", "model compensation f + Psi"),
            Port("U_robust", 2, "N", "robust part -r"),
            Port("U_lambda", 2, "N", "interaction compensation -lam"),
            Port("e", 2, None, "tracking error [c_tau_d - c_tau (m), F_d - F_n (N)]"),
            Port("s", 2, None, "filtered error [s_tau (m/s), s_n (N/s)]"),
            Port("singularity_margin", 1, "1", "|sin(q2 - q1)| = |det J| / (l1 l2), 0 at the singularity"),
        )

    def equations(self) -> Equations:
        names = ("Lambda_tau", "Lambda_n", "K_D_tau", "K_D_n", "K_tau", "K_n", "boundary_width", "l1", "l2",
                 "singularity_threshold", *(f"a{i}" for i in range(1, 10)), "xi", "Ke", "friction_width")
        p = {name: sp.Symbol(name, real=True) for name in names}
        inputs = {name: list(sp.symbols(f"{name}_0:{size}", real=True)) for name, size, *_ in CONTROLLER_INPUTS}
        (q1, q2), lam = inputs["q"], inputs["lam"]
        error = task_space_error(inputs, (p["Lambda_tau"], p["Lambda_n"]), inputs["dF_n"][0])
        model = task_space_model(inputs["q"], inputs["dq"], [p[f"a{i}"] for i in range(1, 10)], p["l1"], p["l2"],
                                 p["xi"], p["friction_width"])
        E = (1, 1 / p["Ke"])  # eq. (8)
        f = [sum(model.A[i][j] * E[j] * error.dv[j] + model.H[i][j] * E[j] * error.v[j] for j in range(2))
             + model.B[i] for i in range(2)]  # eq. (13)
        U_model = [f[i] + model.Psi[i] for i in range(2)]
        r = robust_term(error.s, (p["K_tau"], p["K_n"]), self.params.robust, p["boundary_width"])
        U_pd = [p["K_D_tau"] * error.s[0], p["K_D_n"] * error.s[1]]
        U_robust = [-r[0], -r[1]]
        U_lambda = [-lam[0], -lam[1]]
        U = [U_pd[i] + U_model[i] + U_lambda[i] + U_robust[i] for i in range(2)]  # eq. (15)
        return Equations(
            time=sp.Symbol("t", real=True), states=[], inputs=inputs, parameters=p,
            outputs={"u": joint_torques(inputs["q"], U, p["l1"], p["l2"]), "U": U, "U_pd": U_pd,
                     "U_model": U_model, "U_robust": U_robust, "U_lambda": U_lambda, "e": error.e, "s": error.s,
                     "singularity_margin": [sp.Abs(sp.sin(q2 - q1))]},
            derivatives=[],
            guards=[(sp.Abs(sp.sin(q2 - q1)) - p["singularity_threshold"], "near the kinematic singularity")],
        )
