"""The desired trajectories of Gierlak's example: sigmoid motion (eq. (42)) and force (eq. (43))."""

from __future__ import annotations

import math

from blocks.base import Block, Port
from blocks.parameters import Parameter, ParameterError

__all__ = ["SigmoidForceProfile", "SigmoidMotionProfile"]


def _sigmoid(z: float) -> float:
    """1 / (1 + exp(-z)) without overflow."""
    if z >= 0.0:
        return 1.0 / (1.0 + math.exp(-z))
    e = math.exp(z)
    return e / (1.0 + e)


def _log_sigmoid(z: float) -> float:
    """ln(1 / (1 + exp(-z))) = -softplus(-z), exact for large |z| (no log of 0)."""
    return -(max(-z, 0.0) + math.log1p(math.exp(-abs(z))))


def _rows(value, width: int, name: str) -> tuple[tuple[float, ...], ...]:
    if value.ndim != 2 or value.shape[1] != width:
        raise ParameterError(name, f"expected a list of [{', '.join(['t'] * width)}] rows, got shape {value.shape}")
    return tuple(tuple(float(v) for v in row) for row in value)


class SigmoidMotionProfile(Block):
    """Desired tangential position: a sum of smooth velocity plateaus (Gierlak, eq. (42)).

    c_d = c0 + v_max / w * sum_i ln( S(w (t - t1i)) S(w (t - t4i)) / (S(w (t - t2i)) S(w (t - t3i))) )
    S(z) = 1 / (1 + exp(-z)), evaluated as ln S(z) = -softplus(-z)
    dc_d = v_max sum_i [S(-z1i) + S(-z4i) - S(-z2i) - S(-z3i)],  zki = w (t - tki)
    ddc_d = -v_max w sum_i [S'(z1i) + S'(z4i) - S'(z2i) - S'(z3i)],  S' = S (1 - S)

    With t1 < t2 < t3 < t4 a segment moves at -v_max from t1 to t2 and at +v_max from t3 to t4.
    """

    parameters = (
        Parameter("c0", 0.22, unit="m", description="initial position c_tau_d(0) (Table 2)"),
        Parameter("v_max", 0.03, unit="m/s", description="maximum velocity (Table 2)"),
        Parameter("w", 5.0, unit="1/s", minimum=0.0, exclusive_minimum=True,
                  description="velocity rise and fall rate w_tau (Table 2)"),
        Parameter("segments", [[5, 10, 12, 17], [19, 24, 26, 31], [33, 38, 40, 45]], "matrix", unit="s",
                  description="[t_c1i, t_c2i, t_c3i, t_c4i] per motion cycle (Table 3)"),
    )

    def setup(self) -> None:
        self._segments = _rows(self.params.segments, 4, "segments")

    def output_ports(self) -> tuple[Port, ...]:
        return (
            Port("c_d", 1, "m", "desired tangential position"),
            Port("dc_d", 1, "m/s", "its first derivative"),
            Port("ddc_d", 1, "m/s2", "its second derivative"),
        )

    def feedthrough(self) -> dict[str, tuple[str, ...]]:
        return {"c_d": (), "dc_d": (), "ddc_d": ()}

    def outputs(self, t, x, u):
        p = self.params
        w = p.w
        position = velocity = acceleration = 0.0
        for t1, t2, t3, t4 in self._segments:
            for tk, sign in ((t1, 1.0), (t4, 1.0), (t2, -1.0), (t3, -1.0)):
                z = w * (t - tk)
                s = _sigmoid(z)
                position += sign * _log_sigmoid(z)
                velocity += sign * (1.0 - s)
                acceleration -= sign * s * (1.0 - s)
        return (p.c0 + p.v_max / w * position, p.v_max * velocity, p.v_max * w * acceleration)  # eq. (42)


class SigmoidForceProfile(Block):
    """Desired normal force: a sum of smooth windows (Gierlak, eq. (43)).

    F_d = F_max sum_i [S(w (t - tF1i)) - S(w (t - tF2i))],  S(z) = 1 / (1 + exp(-z))
    dF_d = F_max w sum_i [S'(z1i) - S'(z2i)],  S' = S (1 - S)
    ddF_d = F_max w^2 sum_i [S''(z1i) - S''(z2i)],  S'' = S (1 - S) (1 - 2 S)

    The default windows are Table 3 exactly as printed, [[3, 16], [3, 28], [3, 3]]: -20 N from
    3 s to 16 s, -10 N to 28 s, then 0 (the third window is empty). F_max < 0 presses, since
    F_n = Ke c_n < 0 below the surface.
    """

    parameters = (
        Parameter("F_max", -10.0, unit="N", description="maximum pressure force F_enmax (Table 2)"),
        Parameter("w", 5.0, unit="1/s", minimum=0.0, exclusive_minimum=True,
                  description="force rise and fall rate w_n (Table 2)"),
        Parameter("windows", [[3, 16], [3, 28], [3, 3]], "matrix", unit="s",
                  description="[t_F1i, t_F2i] per window (Table 3 as printed)"),
    )

    def setup(self) -> None:
        self._windows = _rows(self.params.windows, 2, "windows")

    def output_ports(self) -> tuple[Port, ...]:
        return (
            Port("F_d", 1, "N", "desired normal force"),
            Port("dF_d", 1, "N/s", "its first derivative"),
            Port("ddF_d", 1, "N/s2", "its second derivative"),
        )

    def feedthrough(self) -> dict[str, tuple[str, ...]]:
        return {"F_d": (), "dF_d": (), "ddF_d": ()}

    def outputs(self, t, x, u):
        p = self.params
        w = p.w
        force = rate = curvature = 0.0
        for t1, t2 in self._windows:
            for tk, sign in ((t1, 1.0), (t2, -1.0)):
                s = _sigmoid(w * (t - tk))
                force += sign * s
                rate += sign * s * (1.0 - s)
                curvature += sign * s * (1.0 - s) * (1.0 - 2.0 * s)
        return (p.F_max * force, p.F_max * w * rate, p.F_max * w * w * curvature)  # eq. (43)
