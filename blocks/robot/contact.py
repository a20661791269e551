"""FlexibleSurface: the flexible environment along y = height (eqs. (6), (34))."""

from __future__ import annotations

import sympy as sp

from blocks.base import Port
from blocks.parameters import Parameter
from blocks.symbolic import Equations, SymbolicBlock, smooth_sign

__all__ = ["FlexibleSurface"]


class FlexibleSurface(SymbolicBlock):
    """Flexible flat surface y = height with Coulomb friction along it (Gierlak, eqs. (6), (34)).

    F_n = Ke (c_n - height) + De dc_n                 # eq. (6); negative = pressing in
    dF_n = Ke dc_n                                    # ideal force-sensor derivative
    lam = [mu F_n sgn(dc_tau), F_n]                   # eq. (34), force_on_arm = literal
    lam = [-mu |F_n| sgn(dc_tau), -F_n]               # force_on_arm = reaction

    ``contact``: ``bilateral`` applies eq. (6) everywhere (as the paper: the surface also pulls
    when the end point is above it); ``unilateral`` gives F_n = dF_n = lam = 0 above the surface
    and never a pulling force.
    ``force_on_arm``: eq. (1) adds J^T lam; with eq. (34) taken ``literal`` the normal part pulls
    the end point further in (F_n < 0 when pressing), and the friction part opposes the motion
    only while F_n < 0. ``reaction`` gives the force a real surface exerts: pushing out, and
    friction always against the motion. The controller's -lam term cancels either.
    ``De`` (N.s/m) adds Kelvin-Voigt damping to F_n; dF_n stays Ke dc_n (the sensor rate of the
    elastic part: the exact rate would need the acceleration).
    ``friction_width`` > 0 replaces sgn(dc_tau) by tanh(dc_tau / width) (0 = exact sgn).
    """

    parameters = (
        Parameter("Ke", 1333.0, unit="N/m", minimum=0.0, exclusive_minimum=True, description="stiffness (Table 1)"),
        Parameter("mu", 0.04, unit="1", minimum=0.0, description="friction coefficient (Table 1)"),
        Parameter("height", 0.0, unit="m", description="surface position c_n at rest"),
        Parameter("contact", "bilateral", "choice", choices=("bilateral", "unilateral"),
                  description="bilateral: eq. (34) everywhere (paper); unilateral: no force above"),
        Parameter("force_on_arm", "literal", "choice", choices=("literal", "reaction"),
                  description="sign of lam on the arm: literal eq. (34), or the physical reaction"),
        Parameter("De", 0.0, unit="N.s/m", minimum=0.0, description="Kelvin-Voigt damping (0: none, as the paper)"),
        Parameter("friction_width", 0.0, unit="m/s", minimum=0.0,
                  description="friction sign regularisation: 0 = exact sgn"),
    )

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("c", 2, "m", "end point [c_tau, c_n]"), Port("dc", 2, "m/s", "end-point velocity"))

    def output_ports(self) -> tuple[Port, ...]:
        return (
            Port("lam", 2, "N", "task-space force on the end point [F_tau, F_n] (see force_on_arm)"),
            Port("F_n", 1, "N", "normal force Ke (c_n - height) (+ De dc_n); negative = pressing"),
            Port("dF_n", 1, "N/s", "ideal force-sensor derivative Ke dc_n"),
        )

    def equations(self) -> Equations:
        c_tau, c_n, dc_tau, dc_n = sp.symbols("c_tau c_n dc_tau dc_n", real=True)
        p = {name: sp.Symbol(name, real=True) for name in ("Ke", "mu", "height", "De", "friction_width")}
        depth = c_n - p["height"]
        force = p["Ke"] * depth + p["De"] * dc_n  # eq. (6)
        rate = p["Ke"] * dc_n
        if self.params.contact == "unilateral":  # no force above the surface, never a pull
            force = sp.Piecewise((0, depth > 0), (sp.Min(force, 0), True))
            rate = sp.Piecewise((0, depth > 0), (rate, True))
        friction = smooth_sign(dc_tau, p["friction_width"])
        if self.params.force_on_arm == "literal":
            lam = [p["mu"] * force * friction, force]  # eq. (34)
        else:
            lam = [-p["mu"] * sp.Abs(force) * friction, -force]
        return Equations(
            time=sp.Symbol("t", real=True),
            states=[],
            inputs={"c": [c_tau, c_n], "dc": [dc_tau, dc_n]},
            parameters=p,
            outputs={"lam": lam, "F_n": [force], "dF_n": [rate]},
        )
