"""The benchmark model (2-link arm in joint space, PD with gravity compensation, sinusoidal
reference) written for peer tools, each in its own idiom, for benchmarks/run.py."""

from __future__ import annotations

import math

import numpy as np

A = (0.036, 6e-5, 0.031, 0.54, 0.51, 0.02, 0.02, 0.05, 0.025)
XI, KP, KD, AMP, FREQ = 0.01, 20.0, 2.0, 0.2, 0.2
Q0 = (math.pi / 3, -math.pi / 3)


def arm_rhs(x, u1, u2):
    """M(q) ddq + C dq + F + G + xi = u (eqs. (1), (22)) as [dq, ddq]."""
    q1, q2, dq1, dq2 = x[0], x[1], x[2], x[3]
    a1, a2, a3, a4, a5, a6, a7, a8, a9 = A
    s21, c21 = math.sin(q2 - q1), math.cos(q2 - q1)
    rhs1 = u1 + a2 * s21 * dq2 * dq2 - a4 * dq1 - a6 * math.copysign(dq1 != 0, dq1) - a8 * math.cos(q1) - XI
    rhs2 = u2 - a2 * s21 * dq1 * dq1 - a5 * dq2 - a7 * math.copysign(dq2 != 0, dq2) - a9 * math.cos(q2) - XI
    m12 = a2 * c21
    det = a1 * a3 - m12 * m12
    return np.array([dq1, dq2, (a3 * rhs1 - m12 * rhs2) / det, (a1 * rhs2 - m12 * rhs1) / det])


def pd_law(q1, q2, dq1, dq2, r, dr):
    return (KP * (Q0[0] + r - q1) + KD * (dr - dq1) + A[7] * math.cos(q1) + XI,
            KP * (Q0[1] + r - q2) + KD * (dr - dq2) + A[8] * math.cos(q2) + XI)


def pathsim_run(t_end: float, h: float):
    """PathSim: ODE (arm) + Function (PD) + two Sources (reference and its rate), its RK4."""
    from pathsim import Connection, Simulation
    from pathsim.blocks import ODE, Function, Source
    from pathsim.solvers import RK4

    w = 2 * math.pi * FREQ
    ref, dref = Source(lambda t: AMP * math.sin(w * t)), Source(lambda t: AMP * w * math.cos(w * t))
    pd = Function(pd_law)
    arm = ODE(lambda x, u, t: arm_rhs(x, u[0], u[1]), initial_value=np.array([Q0[0], Q0[1], 0.0, 0.0]))
    connections = [Connection(arm[i], pd[i]) for i in range(4)] + [
        Connection(ref, pd[4]), Connection(dref, pd[5]), Connection(pd[0], arm[0]), Connection(pd[1], arm[1])]
    sim = Simulation([arm, pd, ref, dref], connections, dt=h, Solver=RK4, log=False)
    sim.run(t_end, adaptive=False)
    return np.asarray(arm.engine.state[:2])


class _FixedStepRK4:
    """A fixed-step classic RK4 as a scipy ``OdeSolver`` (``first_step`` = h), for tools that
    integrate through ``solve_ivp``; built lazily so that scipy is imported only when used."""

    @staticmethod
    def solver():
        from scipy.integrate import OdeSolver

        class FixedStepRK4(OdeSolver):
            def __init__(self, fun, t0, y0, t_bound, vectorized=False, first_step=1e-3, **_options):
                super().__init__(fun, t0, y0, t_bound, vectorized, support_complex=False)
                self.h = first_step

            def _step_impl(self):
                t, y = self.t, self.y
                h = min(self.h, self.t_bound - t)
                k1 = self.fun(t, y)
                k2 = self.fun(t + 0.5 * h, y + 0.5 * h * k1)
                k3 = self.fun(t + 0.5 * h, y + 0.5 * h * k2)
                k4 = self.fun(t + h, y + h * k3)
                self.y_old = y
                self.t, self.y = t + h, y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                return True, None

            def _dense_output_impl(self):  # not needed: no t_eval is passed
                raise NotImplementedError

        return FixedStepRK4


def bdsim_run(t_end: float, h: float):
    """bdsim: INTEGRATOR (arm state) fed by a FUNCTION (arm dynamics), FUNCTION (PD), TIME and
    two FUNCTION sources (reference and its rate); solve_ivp with the fixed-step RK4 above."""
    import bdsim

    w = 2 * math.pi * FREQ
    sim = bdsim.BDSim(animation=False, graphics=False, progress=False, banner=False, toolboxes=False)
    bd = sim.blockdiagram()
    clock = bd.TIME()
    ref = bd.FUNCTION(lambda t: AMP * math.sin(w * t), nin=1, nout=1)
    dref = bd.FUNCTION(lambda t: AMP * w * math.cos(w * t), nin=1, nout=1)
    state = bd.INTEGRATOR(x0=np.array([Q0[0], Q0[1], 0.0, 0.0]))
    pd = bd.FUNCTION(lambda x, r, dr: pd_law(x[0], x[1], x[2], x[3], r, dr), nin=3, nout=2)
    dynamics = bd.FUNCTION(lambda x, u1, u2: arm_rhs(x, u1, u2), nin=3, nout=1)
    bd.connect(clock, ref, dref)
    bd.connect(state, pd[0], dynamics[0])
    bd.connect(ref, pd[1])
    bd.connect(dref, pd[2])
    bd.connect(pd[0], dynamics[1])
    bd.connect(pd[1], dynamics[2])
    bd.connect(dynamics, state)
    bd.compile(report=False)
    out = sim.run(bd, t_end, solver_args={"method": _FixedStepRK4.solver(), "first_step": h})
    return np.asarray(out.x[-1][:2])
