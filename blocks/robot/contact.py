"""FlexibleSurface: the flexible environment along y = height (eqs. (6), (34))."""

from __future__ import annotations

import numpy as np
import sympy as sp

from blocks.base import Port
from blocks.parameters import Parameter
from blocks.symbolic import Equations, Mode, SymbolicBlock, smooth_sign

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

    With ``zero_crossings`` (the default) the switches are located events: sgn(dc_tau) is a mode
    m_tau = sgn(dc_tau) set at the events where dc_tau crosses or leaves zero (the surface has no
    stiction of its own: at dc_tau = 0 its friction is 0, the arm's joints stick); unilateral
    contact is a mode closed/open, closed while c_n <= height and F_n <= 0 (indicators
    c_n - height and F_n). ``zero_crossings: false`` evaluates both at every solver stage.

    ``stiction`` (with located events) lets the end point stick to the surface: from the arm's
    ``ddc_free`` and ``mobility`` (TwoLinkPlanarArm ``tip_dynamics``) the surface computes the
    tangential force that holds the end point, H = -(ddc_free_tau + W_tau,n lam_n) / W_tau,tau, and
    m_tau is 0 (stuck, lam_tau = H) while |H| <= mu |F_n|; else the end point slides (m_tau = -sgn(H)
    when it starts). Without it, an end point that would stick makes the friction chatter, which the
    master stops as Zeno-like.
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
        Parameter("zero_crossings", True, "boolean",
                  description="friction sign and contact switch at located events (false: at every stage)"),
        Parameter("stick_margin", 1e-9, unit="1", minimum=0.0,
                  description="relative margin below mu |F_n| a sliding end point needs to stick (stiction)"),
        Parameter("stiction", False, "boolean",
                  description="the end point sticks (needs the arm's ddc_free and mobility; located events)"),
    )

    def switches_at_events(self) -> bool:
        return self.params.zero_crossings and (self.params.friction_width == 0 or self.params.contact == "unilateral")

    def mode_starts(self) -> np.ndarray:
        if not self.has_state_events():
            return np.zeros(0)
        p = self.params
        exact = p.friction_width == 0
        return np.array([1.0] * (p.contact == "unilateral") + [0.0] * (exact and (p.force_on_arm == "reaction"
                                                                                    or p.stiction)) + [0.0] * exact)

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("c", 2, "m", "end point [c_tau, c_n]"), Port("dc", 2, "m/s", "end-point velocity"),
                *((Port("ddc_free", 2, "m/s2", "the arm's end-point acceleration were lam zero"),
                   Port("mobility", 4, "m/(N.s2)", "the arm's d ddc / d lam, row-major"))
                  if self.params.stiction else ()))

    def output_ports(self) -> tuple[Port, ...]:
        return (
            Port("lam", 2, "N", "task-space force on the end point [F_tau, F_n] (see force_on_arm)"),
            Port("F_n", 1, "N", "normal force Ke (c_n - height) (+ De dc_n); negative = pressing"),
            Port("dF_n", 1, "N/s", "ideal force-sensor derivative Ke dc_n"),
        )

    def equations(self) -> Equations:
        c_tau, c_n, dc_tau, dc_n = sp.symbols("c_tau c_n dc_tau dc_n", real=True)
        names = ("Ke", "mu", "height", "De", "friction_width", "stick_margin")
        p = {name: sp.Symbol(name, real=True) for name in names}
        depth = c_n - p["height"]
        force = p["Ke"] * depth + p["De"] * dc_n  # eq. (6)
        rate = p["Ke"] * dc_n
        events = self.switches_at_events()
        modes, indicators = [], []
        if self.params.contact == "unilateral":  # no force above the surface, never a pull
            if events:
                closed = sp.Symbol("m_contact", real=True)
                modes.append(Mode(closed, sp.Piecewise((1, sp.And(depth <= 0, force <= 0)), (0, True)), 1.0))
                indicators += [depth, force]
                force, rate = closed * force, closed * rate
            else:
                force = sp.Piecewise((0, depth > 0), (sp.Min(force, 0), True))
                rate = sp.Piecewise((0, depth > 0), (rate, True))
        exact = events and self.params.friction_width == 0
        magnitude = sp.Abs(force)
        if exact and (self.params.force_on_arm == "reaction" or self.params.stiction):
            pressing = sp.Symbol("m_normal", real=True)  # sgn(F_n): |F_n| is smooth between its events
            modes.append(Mode(pressing, sp.sign(force)))
            indicators.append(force)
            magnitude = pressing * force
        friction = sp.Symbol("m_friction", real=True) if exact else smooth_sign(dc_tau, p["friction_width"])
        if self.params.force_on_arm == "literal":
            lam = [p["mu"] * force * friction, force]  # eq. (34)
        else:
            lam = [-p["mu"] * magnitude * friction, -force]
        inputs = {"c": [c_tau, c_n], "dc": [dc_tau, dc_n]}
        if self.params.stiction:
            inputs["ddc_free"] = list(sp.symbols("ddc_free_tau ddc_free_n", real=True))
            inputs["mobility"] = list(sp.symbols("W_tt W_tn W_nt W_nn", real=True))
        if exact and self.params.stiction:
            w_tt, w_tn = inputs["mobility"][:2]
            # the tangential force that keeps the end point still (W_tt = 0: it cannot move that way)
            hold = -(inputs["ddc_free"][0] + w_tn * lam[1]) / sp.Max(w_tt, sp.Float(1e-300))
            limit = p["mu"] * magnitude
            grip = sp.Piecewise((limit, sp.Eq(friction, 0)), (limit * (1 - p["stick_margin"]), True))  # as the arm's
            starts = sp.Piecewise((0, sp.Abs(hold) <= grip), (-sp.sign(hold), True))
            update = sp.Piecewise((friction, sp.And(sp.Ne(friction, 0), sp.Eq(sp.sign(dc_tau), friction))),
                                  (starts, True))
            indicators.append(sp.Piecewise((dc_tau, sp.Ne(friction, 0)), (limit - sp.Abs(hold), True)))
            lam[0] = sp.Piecewise((hold, sp.Eq(friction, 0)), (lam[0], True))
            modes.append(Mode(friction, update))
        elif exact:
            modes.append(Mode(friction, sp.sign(dc_tau)))
            indicators.append(dc_tau)
        return Equations(
            time=sp.Symbol("t", real=True),
            states=[],
            inputs=inputs,
            parameters=p,
            outputs={"lam": lam, "F_n": [force], "dF_n": [rate]},
            modes=modes, indicators=indicators,
        )
