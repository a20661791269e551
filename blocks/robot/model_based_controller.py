"""ModelBasedForcePositionController: Gierlak's control law with the exact model in place of the
networks, the upper bound of what they can learn."""

from __future__ import annotations

from blocks.base import Port
from blocks.parameters import Parameter
from blocks.robot.arm import TABLE_1
from blocks.robot.controller import NeuralForcePositionController
from blocks.robot.task_space import (
    CONTROLLER_INPUTS,
    control_law,
    controller_feedthrough,
    controller_input_ports,
    controller_output_ports,
    singularity_guard,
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

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return controller_feedthrough(self, rate_input=True)

    def output_ports(self) -> tuple[Port, ...]:
        return controller_output_ports(Port("U_model", 2, "N", "model compensation f + Psi"))

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        names = ("Lambda_tau", "Lambda_n", "K_D_tau", "K_D_n", "K_tau", "K_n", "boundary_width", "l1", "l2",
                 "singularity_threshold", *(f"a{i}" for i in range(1, 10)), "xi", "Ke", "friction_width")
        p = {name: sp.Symbol(name, real=True) for name in names}
        inputs = {name: list(sp.symbols(f"{name}_0:{size}", real=True)) for name, size, *_ in CONTROLLER_INPUTS}
        error = task_space_error(inputs, (p["Lambda_tau"], p["Lambda_n"]), inputs["dF_n"][0])
        model = task_space_model(inputs["q"], inputs["dq"], [p[f"a{i}"] for i in range(1, 10)], p["l1"], p["l2"],
                                 p["xi"], p["friction_width"])
        E = (1, 1 / p["Ke"])  # eq. (8)
        f = [sum(model.A[i][j] * E[j] * error.dv[j] + model.H[i][j] * E[j] * error.v[j] for j in range(2))
             + model.B[i] for i in range(2)]  # eq. (13)
        U_model = [f[i] + model.Psi[i] for i in range(2)]
        return Equations(
            time=sp.Symbol("t", real=True), states=[], inputs=inputs, parameters=p,
            outputs=control_law(inputs, error, ("U_model", U_model), p, self.params.robust),
            derivatives=[],
            guards=singularity_guard(inputs["q"], p["singularity_threshold"]),
        )
