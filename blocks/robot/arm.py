"""TwoLinkPlanarArm: the manipulator of Gierlak's example in joint space."""

from __future__ import annotations

import math

import sympy as sp

from blocks.base import Port, State
from blocks.parameters import Parameter, ParameterError
from blocks.symbolic import Equations, SymbolicBlock, smooth_sign

__all__ = ["TABLE_1", "TwoLinkPlanarArm"]

#: Table 1 of the paper: a1..a9 (kg.m2, kg.m2, kg.m2, N.m.s, N.m.s, N.m, N.m, N.m, N.m), l1, l2 (m),
#: Ke (N/m), mu (1), xi (N.m).
TABLE_1 = {
    "a1": 0.036, "a2": 6e-5, "a3": 0.031, "a4": 0.54, "a5": 0.51, "a6": 0.02, "a7": 0.02,
    "a8": 0.05, "a9": 0.025, "l1": 0.22, "l2": 0.22, "Ke": 1333.0, "mu": 0.04, "xi": 0.01,
}

_UNITS = {"a1": "kg.m2", "a2": "kg.m2", "a3": "kg.m2", "a4": "N.m.s", "a5": "N.m.s", "a6": "N.m", "a7": "N.m",
          "a8": "N.m", "a9": "N.m"}
_MEANING = {
    "a1": "l_c1^2 m1 + l1^2 m2 + I1", "a2": "l1 l_c2 m2", "a3": "l_c2^2 m2 + I2",
    "a4": "viscous friction of joint 1", "a5": "viscous friction of joint 2",
    "a6": "dry friction of joint 1", "a7": "dry friction of joint 2",
    "a8": "(l_c1 m1 + l1 m2) g", "a9": "l_c2 m2 g",
}


class TwoLinkPlanarArm(SymbolicBlock):
    """Two-link planar manipulator with friction, gravity and a constant disturbance
    (Gierlak, eqs. (1), (22)-(25)); q2 is the absolute angle of link 2.

    M(q) ddq + C(q, dq) dq + F(dq) + G(q) + xi = u + J(q)^T lam          # eq. (1)
    M = [[a1, a2 cos(q2 - q1)], [a2 cos(q2 - q1), a3]]
    C = [[0, -a2 sin(q2 - q1) dq2], [a2 sin(q2 - q1) dq1, 0]]
    F = [a4 dq1 + a6 sgn(dq1), a5 dq2 + a7 sgn(dq2)]
    G = [a8 cos(q1), a9 cos(q2)],  xi = [xi, xi]
    c = [l1 cos(q1) + l2 cos(q2), l1 sin(q1) + l2 sin(q2)],  dc = J(q) dq   # eqs. (24), (25)
    J = [[-l1 sin(q1), -l2 sin(q2)], [l1 cos(q1), l2 cos(q2)]]

    lam = [F_tau, F_n] is the task-space force on the end point, added as J^T lam exactly as
    eq. (1) writes it; which sign the surface gives it is FlexibleSurface's ``force_on_arm``.
    ``friction_width`` > 0 replaces sgn(dq) by tanh(dq / width) (0 = exact sgn, as the paper).
    """

    parameters = (
        *(Parameter(k, TABLE_1[k], unit=_UNITS[k], description=_MEANING[k] + " (Table 1)")
          for k in ("a1", "a2", "a3", "a4", "a5", "a6", "a7", "a8", "a9")),
        Parameter("l1", TABLE_1["l1"], unit="m", minimum=0.0, exclusive_minimum=True, description="link 1 length"),
        Parameter("l2", TABLE_1["l2"], unit="m", minimum=0.0, exclusive_minimum=True, description="link 2 length"),
        Parameter("xi", TABLE_1["xi"], unit="N.m", description="constant disturbance on both joints (Table 1)"),
        Parameter("q0", [math.pi / 3, -math.pi / 3], "vector", unit="rad",
                  description="initial joint angles; the default puts the end point at (0.22, 0) m"),
        Parameter("dq0", [0.0, 0.0], "vector", unit="rad/s", description="initial joint velocities"),
        Parameter("friction_width", 0.0, unit="rad/s", minimum=0.0,
                  description="dry-friction sign regularisation: 0 = exact sgn"),
    )

    def setup(self) -> None:

        for name in ("q0", "dq0"):
            if self.params[name].size != 2:
                raise ParameterError(name, "needs 2 elements")

    def input_ports(self) -> tuple[Port, ...]:
        return (
            Port("u", 2, "N.m", "joint torques"),
            Port("lam", 2, "N", "task-space force on the end point [F_tau, F_n]", default=(0.0, 0.0)),
        )

    def output_ports(self) -> tuple[Port, ...]:
        return (
            Port("q", 2, "rad", "joint angles (q2 absolute)"),
            Port("dq", 2, "rad/s", "joint velocities"),
            Port("c", 2, "m", "end point [c_tau, c_n] = [x, y]"),
            Port("dc", 2, "m/s", "end-point velocity"),
        )

    def states(self) -> tuple[State, ...]:
        return (
            State("q", 2, tuple(self.params.q0), "rad", "joint angles"),
            State("dq", 2, tuple(self.params.dq0), "rad/s", "joint velocities"),
        )

    def equations(self) -> Equations:
        t = sp.Symbol("t", real=True)
        q1, q2, dq1, dq2 = sp.symbols("q1 q2 dq1 dq2", real=True)
        u1, u2, lam_t, lam_n = sp.symbols("u1 u2 lam_t lam_n", real=True)
        names = ("a1", "a2", "a3", "a4", "a5", "a6", "a7", "a8", "a9", "l1", "l2", "xi", "friction_width")
        p = {name: sp.Symbol(name, real=True) for name in names}
        a1, a2, a3, a4, a5, a6, a7, a8, a9 = (p[f"a{i}"] for i in range(1, 10))
        l1, l2, xi, w = p["l1"], p["l2"], p["xi"], p["friction_width"]
        s21, c21 = sp.sin(q2 - q1), sp.cos(q2 - q1)
        # u + J^T lam - C dq - F - G - xi, eqs. (1), (22), (25)
        rhs1 = (u1 + (-l1 * sp.sin(q1) * lam_t + l1 * sp.cos(q1) * lam_n) + a2 * s21 * dq2**2
                - a4 * dq1 - a6 * smooth_sign(dq1, w) - a8 * sp.cos(q1) - xi)
        rhs2 = (u2 + (-l2 * sp.sin(q2) * lam_t + l2 * sp.cos(q2) * lam_n) - a2 * s21 * dq1**2
                - a5 * dq2 - a7 * smooth_sign(dq2, w) - a9 * sp.cos(q2) - xi)
        m12 = a2 * c21
        det = a1 * a3 - m12**2  # M(q)^-1 written out, eq. (22)
        return Equations(
            time=t,
            states=[q1, q2, dq1, dq2],
            inputs={"u": [u1, u2], "lam": [lam_t, lam_n]},
            parameters=p,
            outputs={
                "q": [q1, q2],
                "dq": [dq1, dq2],
                "c": [l1 * sp.cos(q1) + l2 * sp.cos(q2), l1 * sp.sin(q1) + l2 * sp.sin(q2)],  # eq. (24)
                "dc": [-l1 * sp.sin(q1) * dq1 - l2 * sp.sin(q2) * dq2,
                       l1 * sp.cos(q1) * dq1 + l2 * sp.cos(q2) * dq2],  # J dq, eq. (25)
            },
            derivatives=[dq1, dq2, (a3 * rhs1 - m12 * rhs2) / det, (a1 * rhs2 - m12 * rhs1) / det],
        )
