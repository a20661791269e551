"""Joint-space blocks for the performance benchmark model: a sinusoidal joint reference and a PD
controller with gravity compensation for TwoLinkPlanarArm."""

from __future__ import annotations

from blocks.base import Port
from blocks.parameters import Parameter
from blocks.symbolic import Equations, SymbolicBlock

__all__ = ["JointPDGravityController", "JointSineReference"]


class JointSineReference(SymbolicBlock):
    """Sinusoidal joint reference.

    q_d = q_mid + amplitude sin(2 pi frequency_hz t),  dq_d = d(q_d)/dt
    """

    parameters = (
        Parameter("q1_mid", 1.0471975511965976, unit="rad", description="joint 1 centre"),
        Parameter("q2_mid", -1.0471975511965976, unit="rad", description="joint 2 centre"),
        Parameter("amplitude", 0.2, unit="rad", description="amplitude (both joints)"),
        Parameter("frequency_hz", 0.2, unit="Hz", minimum=0.0, description="frequency"),
    )

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.none_on_any()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("q_d", 2, "rad", "desired joint angles"), Port("dq_d", 2, "rad/s", "their rates"))

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        t = sp.Symbol("t", real=True)
        p = {p.name: sp.Symbol(p.name, real=True) for p in self.parameters}
        w = 2 * sp.pi * p["frequency_hz"]
        return Equations(time=t, states=[], inputs={}, parameters=p, outputs={
            "q_d": [p["q1_mid"] + p["amplitude"] * sp.sin(w * t), p["q2_mid"] + p["amplitude"] * sp.sin(w * t)],
            "dq_d": [p["amplitude"] * w * sp.cos(w * t)] * 2,
        })


class JointPDGravityController(SymbolicBlock):
    """Joint PD control with gravity and disturbance compensation (eq. (22)'s G and xi).

    u = Kp (q_d - q) + Kd (dq_d - dq) + [a8 cos(q1), a9 cos(q2)] + xi
    """

    parameters = (
        Parameter("Kp", 20.0, unit="N.m/rad", minimum=0.0, description="proportional gain"),
        Parameter("Kd", 2.0, unit="N.m.s/rad", minimum=0.0, description="derivative gain"),
        Parameter("a8", 0.05, unit="N.m", description="gravity term of joint 1 (Table 1)"),
        Parameter("a9", 0.025, unit="N.m", description="gravity term of joint 2 (Table 1)"),
        Parameter("xi", 0.01, unit="N.m", description="constant disturbance compensated"),
    )

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("q", 2, "rad"), Port("dq", 2, "rad/s"), Port("q_d", 2, "rad"), Port("dq_d", 2, "rad/s"))

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.all_on_all()

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("u", 2, "N.m", "joint torques"),)

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        q1, q2, dq1, dq2, r1, r2, dr1, dr2 = sp.symbols("q1 q2 dq1 dq2 r1 r2 dr1 dr2", real=True)
        p = {p.name: sp.Symbol(p.name, real=True) for p in self.parameters}
        gravity = [p["a8"] * sp.cos(q1), p["a9"] * sp.cos(q2)]
        u = [p["Kp"] * (r - q) + p["Kd"] * (dr - dq) + g + p["xi"]
             for r, q, dr, dq, g in ((r1, q1, dr1, dq1, gravity[0]), (r2, q2, dr2, dq2, gravity[1]))]
        return Equations(time=sp.Symbol("t", real=True), states=[],
                         inputs={"q": [q1, q2], "dq": [dq1, dq2], "q_d": [r1, r2], "dq_d": [dr1, dr2]},
                         parameters=p, outputs={"u": u})
