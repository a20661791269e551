"""FlexibleSurface: the flexible environment along y = height (eqs. (6), (34))."""

from __future__ import annotations

import numpy as np

from blocks.base import Port
from blocks.parameters import Parameter
from blocks.symbolic import Equations, Mode, SymbolicBlock, smooth_sign

__all__ = ["FlexibleSurface"]


class FlexibleSurface(SymbolicBlock):
    """Flexible flat surface y = height with Coulomb friction along it (Gierlak, eqs. (6), (34)).

    F_n = Ke (c_n - height) + De dc_n                 # eq. (6); negative = pressing in
    dF_n = Ke dc_n                                    # ideal force-sensor derivative
    lam = [mu F_n sgn(dc_tau), F_n]                   # eq. (34), force_on_arm = literal
    lam = [-mu abs(F_n) sgn(dc_tau), -F_n]            # force_on_arm = reaction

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

    With ``zero_crossings`` (the default) the switches are located events. Unilateral contact is
    a mode closed/open, closed while c_n <= height and F_n <= 0 (indicators c_n - height and F_n).
    ``zero_crossings: false`` evaluates sgn(dc_tau) and the contact at every solver stage instead.

    ``stiction`` (the default, with located events) is the Filippov solution of eq. (34)'s
    sgn(dc_tau): static = kinetic = mu, so the sliding phases keep eq. (34) exactly. The arm's
    ``ddc_free`` and ``mobility`` (TwoLinkPlanarArm's outputs) give the tangential acceleration
    a = ddc_free_tau + W_tn lam_n + W_tt lam_tau and the force that holds the end point still,
    H = -(ddc_free_tau + W_tn lam_n) / W_tt; both inputs follow ``dc`` (``Port.follows``): wired
    from the block that feeds ``dc`` without being written in the diagram. The state machine
    (docs/howto/events.md "Friction and contact as events") has m_tau in {+1, -1} (sliding), 0 (stuck,
    lam_tau = H) and m_start: 1 for a sliding direction chosen at a release, kept only if the
    acceleration it gives agrees with it; 2 for an end point at rest that holds nothing
    (lam_tau = 0) because the arm cannot move it (both joints stuck, W_tt = 0) or at the start,
    which tries the direction of its acceleration as soon as it can move (m_start = 6: kept as 1,
    and one whose velocity leaves the dead band the other way, its acceleration disagreeing,
    slides that way: the direction was chosen where a joint was released, its net torque zero,
    so from a rounding residue, and a moving end point's friction opposes its velocity). A sliding end point
    whose velocity reaches zero tries the other direction (m_start = 3), then, if that one
    decelerates it (by more than ``stick_margin`` of W_tt mu abs(F_n)), the way it slid (m_start = 4:
    its velocity may have met zero at a joint's event, not by decelerating); a reversal's direction
    that agreed (m_start = 5, not yet moving) and that another block's event makes disagree gives
    way to the other one alike. If that one decelerates it as well, it sticks. So it sticks exactly
    where neither sliding direction is consistent: with abs(H) < mu abs(F_n) when nothing feeds lam
    back, never where a controller cancels lam (there the acceleration does not depend on
    lam_tau: docs/howto/events.md; the master takes no modes under which a loop has no unique
    solution, such as the stuck mode there). A stuck end point slides (m_start = 1, direction -sgn(H)) once
    abs(H) > mu abs(F_n) (indicator mu abs(F_n) - abs(H)). Its velocity, located to the event tolerance where
    it stuck, decays with ``stick_relaxation`` (lam_tau = H - dc_tau / (W_tt tau): Baumgarte's
    stabilisation of the constraint dc_tau = 0, so that no residual creep is left).
    ``stiction: false`` keeps m_tau = sgn(dc_tau), which chatters where the end point would stick
    (the master stops it as Zeno-like).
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
        Parameter("stick_relaxation", 0.01, unit="s", minimum=0.0,
                  description="a stuck end point's residual velocity decays with this time constant (0: kept)"),
        Parameter("reversal_velocity", 1e-12, unit="m/s", minimum=0.0,
                  description="an end point leaving zero velocity slides once faster than this (stiction; below "
                              "it, its velocity is what a stuck phase and rounding left)"),
        Parameter("stiction", True, "boolean",
                  description="the end point sticks (Filippov; reads the arm's ddc_free and mobility)"),
    )

    def switches_at_events(self) -> bool:
        return self.params.zero_crossings and (self.params.friction_width == 0 or self.params.contact == "unilateral")

    def mode_starts(self) -> np.ndarray:
        if not self.has_state_events():
            return np.zeros(0)
        p = self.params
        exact = p.friction_width == 0
        return np.array([1.0] * (p.contact == "unilateral") + [0.0] * (exact and (p.force_on_arm == "reaction"
                                                                                    or p.stiction))
                        + [0.0] * exact + [2.0] * (exact and p.stiction))

    def input_ports(self) -> tuple[Port, ...]:
        return (Port("c", 2, "m", "end point [c_tau, c_n]"), Port("dc", 2, "m/s", "end-point velocity"),
                *((Port("ddc_free", 2, "m/s2", "the arm's end-point acceleration were lam zero", follows="dc",
                        tear=True),
                   Port("mobility", 4, "m/(N.s2)", "the arm's d ddc / d lam, row-major", follows="dc", tear=True))
                  if self.params.stiction else ()))

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        p = self.params
        holding = ("ddc_free", "mobility") if self.switches_at_events() and p.friction_width == 0 and p.stiction else ()
        # unilateral without located events: the rate is 0 above the surface, so it reads c too
        rate = ("c", "dc") if p.contact == "unilateral" and not self.switches_at_events() else ("dc",)
        return {"lam": ("c", "dc", *holding), "F_n": ("c", "dc"), "dF_n": rate}

    def output_ports(self) -> tuple[Port, ...]:
        return (
            Port("lam", 2, "N", "task-space force on the end point [F_tau, F_n] (see force_on_arm)"),
            Port("F_n", 1, "N", "normal force Ke (c_n - height) (+ De dc_n); negative = pressing"),
            Port("dF_n", 1, "N/s", "ideal force-sensor derivative Ke dc_n"),
        )

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        c_tau, c_n, dc_tau, dc_n = sp.symbols("c_tau c_n dc_tau dc_n", real=True)
        names = ("Ke", "mu", "height", "De", "friction_width", "stick_margin", "stick_relaxation", "reversal_velocity")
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
            # (0 where F_n was exactly zero, as at the start: |F_n| itself until its sign is decided)
            magnitude = sp.Piecewise((sp.Abs(force), sp.Eq(pressing, 0)), (pressing * force, True))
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
            # m_start: 1 the sliding direction was chosen at this event; 2 at rest holding nothing
            # (the arm cannot move its end point, or nothing decided yet)
            started = sp.Symbol("m_start", real=True)
            ddc_free_tau = inputs["ddc_free"][0]
            w_tt, w_tn = inputs["mobility"][:2]
            # the tangential force that keeps the end point still (W_tt = 0: it cannot move that way)
            hold = -(ddc_free_tau + w_tn * lam[1]) / sp.Max(w_tt, sp.Float(1e-300))
            limit = p["mu"] * magnitude
            sliding = lam[0]
            # the end point sticks where its velocity crossed zero, located to the event tolerance: the
            # velocity left (up to that tolerance times the acceleration) decays (Baumgarte's stabilisation)
            tau = p["stick_relaxation"]
            relax = sp.Piecewise((dc_tau / (sp.Max(w_tt, sp.Float(1e-300)) * tau), tau > 0), (0, True))
            resting = sp.Eq(started, 2)
            lam[0] = sp.Piecewise((0, resting), (hold - relax, sp.Eq(friction, 0)), (sliding, True))
            # the tangential acceleration as the modes are now (a controller's feedback of lam included)
            free = ddc_free_tau + w_tn * lam[1]
            acceleration = free + w_tt * sliding
            agrees = acceleration * friction > -p["stick_margin"] * w_tt * limit
            # moving the way it slides: a residual velocity of a stuck phase or of rounding (which
            # differs between implementations of the same equations) decides nothing
            moving = dc_tau * friction > p["reversal_velocity"]
            # m_start 6: a direction chosen from rest (W_tt was 0: both joints stuck) where a joint is
            # released, its net torque zero there: the acceleration that chose it may be a rounding
            # residue. Its velocity starts at zero exactly, so one that leaves the dead band the other
            # way, not driven back, is motion that way: it slides that way (eq. (34): a moving end
            # point's friction opposes its velocity)
            from_rest = sp.Eq(started, 6)
            backwards = sp.And(dc_tau * friction < -p["reversal_velocity"], sp.Not(agrees))
            released = sp.Abs(hold) > limit
            mobile = w_tt > 0
            stuck = sp.Piecewise((0, mobile), (2, True))
            modes.append(Mode(friction, sp.Piecewise(
                (sp.Piecewise((sp.sign(free), mobile), (0, True)), resting),
                (sp.Piecewise((-sp.sign(hold), released), (0, True)), sp.Eq(friction, 0)),
                (sp.Piecewise((friction, moving), (-friction, True)), sp.Eq(started, 0)),
                # a reversal (3) or its agreed direction (5) that disagrees: back the way it slid (4)
                # before it sticks (its velocity met zero at another block's event, not by decelerating)
                (sp.Piecewise((friction, agrees), (-friction, True)), sp.Or(sp.Eq(started, 3), sp.Eq(started, 5))),
                (sp.Piecewise((friction, moving), (-friction, backwards), (friction, agrees), (0, True)), from_rest),
                (sp.Piecewise((friction, agrees), (0, True)), True))))
            modes.append(Mode(started, sp.Piecewise(
                (sp.Piecewise((sp.Piecewise((6, sp.Ne(free, 0)), (2, True)), mobile), (2, True)), resting),
                (sp.Piecewise((1, released), (0, True)), sp.Eq(friction, 0)),
                (sp.Piecewise((0, moving), (3, True)), sp.Eq(started, 0)),
                (sp.Piecewise((0, sp.Or(moving, backwards)), (6, agrees), (stuck, True)), from_rest),
                (sp.Piecewise((sp.Piecewise((0, moving), (5, True)), agrees), (4, True)),
                 sp.Or(sp.Eq(started, 3), sp.Eq(started, 5))),
                (sp.Piecewise((sp.Piecewise((0, moving), (5, True)), agrees), (stuck, True)), sp.Eq(started, 4)),
                (sp.Piecewise((sp.Piecewise((0, moving), (1, True)), agrees), (stuck, True)), True)), 2.0))
            # a direction chosen, not yet moving (m_start 1): the event where it moves that way faster
            # than the dead band (its velocity at release is a residue, not a direction)
            # at rest, free to move but not driven (a joint released where its net torque is zero):
            # free, left at zero, so that it is looked at again a little later, driven then
            on_trial = sp.Or(*(sp.Eq(started, k) for k in (1, 3, 4, 5, 6)))  # a direction, not yet moving
            indicators.append(sp.Piecewise((dc_tau * friction - p["reversal_velocity"], on_trial),
                                           (dc_tau, sp.Ne(friction, 0)),
                                           (sp.Piecewise((free, mobile), (1, True)), resting),
                                           (limit - sp.Abs(hold), True)))
            # (from rest, a second indicator: out of the dead band the other way, ``backwards``; the first
            # is kept as it was, so that the events it locates do not move)
            indicators.append(sp.Piecewise((dc_tau * friction + p["reversal_velocity"], from_rest), (1, True)))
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
