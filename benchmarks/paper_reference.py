"""The paper's scenario (diagrams/gierlak2019.yaml with its defaults) hand-written in one numba loop:
the reference the compiled engine is measured against. Same equations as the blocks (eqs. (1),
(6), (9)-(20), (22)-(25), (34)-(43)), written out by hand, not generated."""

from __future__ import annotations

import math

import numpy as np

from blocks.robot.neural import draw_input_weights

A = (0.036, 6e-5, 0.031, 0.54, 0.51, 0.02, 0.02, 0.05, 0.025)
L1 = L2 = 0.22
XI, KE, MU = 0.01, 1333.0, 0.04
LAM = (3.0, 34.6)
KD = (8.0, 0.00173)
KW = (0.2, 0.2)
KR = (0.001, 0.01)
GAMMA = (4.0, 0.0008)
BETA, N = 2.0, 15
SEGMENTS = np.array([[5, 10, 12, 17], [19, 24, 26, 31], [33, 38, 40, 45]], dtype=float)
WINDOWS = np.array([[3, 16], [3, 28], [3, 3]], dtype=float)
C0, VMAX, WT, FMAX, WN = 0.22, 0.03, 5.0, -10.0, 5.0


def sgn(v):
    return (v > 0.0) - (v < 0.0)


def sig(z):
    return 0.5 * (1.0 + math.tanh(0.5 * z))


def controller(t, x, V_tau, V_n, out, dW):
    """Joint torques (u1, u2) from the plant's state x[:4] and the weights x[4:] at t; the
    weights' rates into dW (2 N); out = [c_tau, c_n, F_n, e_tau, e_n]."""
    q1, q2, dq1, dq2 = x[0], x[1], x[2], x[3]
    s1, c1, s2, c2 = math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2)
    c_tau, c_n = L1 * c1 + L2 * c2, L1 * s1 + L2 * s2  # eq. (24)
    dc_tau, dc_n = -L1 * s1 * dq1 - L2 * s2 * dq2, L1 * c1 * dq1 + L2 * c2 * dq2  # eq. (25)
    F_n = KE * c_n  # eq. (6)
    dF_n = KE * dc_n
    lam_t, lam_n = MU * F_n * sgn(dc_tau), F_n  # eq. (34), literal
    c_d = dc_d = ddc_d = 0.0
    for i in range(SEGMENTS.shape[0]):  # eq. (42)
        for k in range(4):
            sign = 1.0 if k == 0 or k == 3 else -1.0
            z = WT * (t - SEGMENTS[i, k])
            s = sig(z)
            c_d += sign * -(max(-z, 0.0) + math.log1p(math.exp(-abs(z))))
            dc_d += sign * (1.0 - s)
            ddc_d -= sign * s * (1.0 - s)
    c_d, dc_d, ddc_d = C0 + VMAX / WT * c_d, VMAX * dc_d, VMAX * WT * ddc_d
    F_d = dF_d = ddF_d = 0.0
    for i in range(WINDOWS.shape[0]):  # eq. (43)
        for k in range(2):
            sign = 1.0 if k == 0 else -1.0
            s = sig(WN * (t - WINDOWS[i, k]))
            F_d += sign * s
            dF_d += sign * s * (1.0 - s)
            ddF_d += sign * s * (1.0 - s) * (1.0 - 2.0 * s)
    F_d, dF_d, ddF_d = FMAX * F_d, FMAX * WN * dF_d, FMAX * WN * WN * ddF_d
    e = (c_d - c_tau, F_d - F_n)  # eq. (10)
    de = (dc_d - dc_tau, dF_d - dF_n)
    s_err = (de[0] + LAM[0] * e[0], de[1] + LAM[1] * e[1])  # eq. (11)
    v = (dc_d + LAM[0] * e[0], dF_d + LAM[1] * e[1])  # eq. (12)
    dv = (ddc_d + LAM[0] * de[0], ddF_d + LAM[1] * de[1])  # eq. (37)
    nn_in = (q1, q2, dq1, dq2, v[0], v[1], dv[0], dv[1])
    f_hat = [0.0, 0.0]
    for net in range(2):
        V = V_tau if net == 0 else V_n
        for i in range(N):
            a = 0.0
            for j in range(8):
                a += V[j, i] * nn_in[j]
            phi = math.tanh(0.5 * BETA * a)  # eqs. (39), (40)
            w = x[4 + net * N + i]
            f_hat[net] += w * phi  # eq. (17)
            dW[net * N + i] = GAMMA[net] * (phi * s_err[net] - KW[net] * abs(s_err[net]) * w)  # eq. (20)
    U_t = KD[0] * s_err[0] + f_hat[0] - lam_t + KR[0] * sgn(s_err[0])  # eq. (15), r of eq. (38)
    U_n = KD[1] * s_err[1] + f_hat[1] - lam_n + KR[1] * sgn(s_err[1])
    out[0], out[1], out[2], out[3], out[4] = c_tau, c_n, F_n, e[0], e[1]
    return -L1 * s1 * U_t + L1 * c1 * U_n, -L2 * s2 * U_t + L2 * c2 * U_n  # J^T U


def plant(x, u1, u2, dx):
    """The arm on the surface, eqs. (1), (6), (34): dx[:4] of the joint state x[:4] under u."""
    q1, q2, dq1, dq2 = x[0], x[1], x[2], x[3]
    s1, c1, s2, c2 = math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2)
    dc_tau = -L1 * s1 * dq1 - L2 * s2 * dq2
    F_n = KE * (L1 * s1 + L2 * s2)
    lam_t, lam_n = MU * F_n * sgn(dc_tau), F_n  # eq. (34), literal
    a1, a2, a3, a4, a5, a6, a7, a8, a9 = A
    s21, c21 = math.sin(q2 - q1), math.cos(q2 - q1)
    rhs1 = (u1 + (-L1 * s1 * lam_t + L1 * c1 * lam_n) + a2 * s21 * dq2 * dq2 - a4 * dq1 - a6 * sgn(dq1)
            - a8 * c1 - XI)  # eq. (1)
    rhs2 = (u2 + (-L2 * s2 * lam_t + L2 * c2 * lam_n) - a2 * s21 * dq1 * dq1 - a5 * dq2 - a7 * sgn(dq2)
            - a9 * c2 - XI)
    m12 = a2 * c21
    det = a1 * a3 - m12 * m12  # eq. (22)
    dx[0], dx[1] = dq1, dq2
    dx[2], dx[3] = (a3 * rhs1 - m12 * rhs2) / det, (a1 * rhs2 - m12 * rhs1) / det


def closed_loop(t, x, V_tau, V_n, out):
    """dx of [q1, q2, dq1, dq2, W_tau (N), W_n (N)], the controller continuous; out = [c_tau,
    c_n, F_n, e_tau, e_n]."""
    dx = np.empty(4 + 2 * N)
    u1, u2 = controller(t, x, V_tau, V_n, out, dx[4:])
    plant(x, u1, u2, dx)
    return dx


def make_loop(steps: int, h: float, seed: int = 0):
    """A numba-compiled RK4 loop; returns (function, its arguments). The function returns the
    (steps + 1, 5) record of [c_tau, c_n, F_n, e_tau, e_n]."""
    import numba

    rhs = _compiled(numba)
    V_tau, V_n = draw_input_weights(seed, 8, N, 0.5)

    @numba.njit(cache=True)
    def loop(V_tau, V_n):
        x = np.zeros(4 + 2 * N)
        x[0], x[1] = math.pi / 3, -math.pi / 3
        rows = np.zeros((steps + 1, 5))
        out = np.zeros(5)
        for k in range(steps + 1):
            t = k * h
            k1 = rhs(t, x, V_tau, V_n, out)
            rows[k] = out
            if k == steps:
                break
            k2 = rhs(t + 0.5 * h, x + 0.5 * h * k1, V_tau, V_n, out)
            k3 = rhs(t + 0.5 * h, x + 0.5 * h * k2, V_tau, V_n, out)
            k4 = rhs(t + h, x + h * k3, V_tau, V_n, out)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return rows

    return loop, (V_tau, V_n)


def _compiled(numba):
    """numba versions of the functions above (the module's names rebound to them, so that they
    call each other compiled); returns the closed loop's right-hand side."""
    jit = numba.njit(cache=True)
    module = globals()
    if not hasattr(module["plant"], "py_func"):
        module.update(sgn=jit(sgn), sig=jit(sig), controller=jit(controller), plant=jit(plant),
                      closed_loop=jit(closed_loop))
    return module["closed_loop"]


def make_sampled_loop(steps: int, h: float, period: float, seed: int = 0):
    """The controller sampled every ``period`` (s, a multiple of h): its torques held between
    hits, its weights advanced by forward Euler over the period at each hit; the plant by RK4 at
    h. The digital implementation ``--set controller.sample_time=P`` describes. Returns
    (function, its arguments); the function returns the (steps + 1, 5) record."""
    import numba

    _compiled(numba)
    control, arm = globals()["controller"], globals()["plant"]
    every = int(round(period / h))
    V_tau, V_n = draw_input_weights(seed, 8, N, 0.5)

    @numba.njit(cache=True)
    def loop(V_tau, V_n):
        x = np.zeros(4 + 2 * N)
        x[0], x[1] = math.pi / 3, -math.pi / 3
        rows = np.zeros((steps + 1, 5))
        out, dW = np.zeros(5), np.zeros(2 * N)
        k1, k2, k3, k4, xs = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)
        u1 = u2 = 0.0
        for k in range(steps + 1):
            t = k * h
            if k % every == 0:
                u1, u2 = control(t, x, V_tau, V_n, out, dW)
            rows[k] = out
            if k == steps:
                break
            if k % every == 0:
                for i in range(2 * N):
                    x[4 + i] = x[4 + i] + period * dW[i]
            arm(x, u1, u2, k1)
            for i in range(4):
                xs[i] = x[i] + 0.5 * h * k1[i]
            arm(xs, u1, u2, k2)
            for i in range(4):
                xs[i] = x[i] + 0.5 * h * k2[i]
            arm(xs, u1, u2, k3)
            for i in range(4):
                xs[i] = x[i] + h * k3[i]
            arm(xs, u1, u2, k4)
            for i in range(4):
                x[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        return rows

    return loop, (V_tau, V_n)
