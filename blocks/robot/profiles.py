"""The desired trajectories of Gierlak's example: sigmoid motion (eq. (42)) and force (eq. (43))."""

from __future__ import annotations

from typing import TYPE_CHECKING

from blocks.base import Port
from blocks.parameters import Parameter, ParameterError
from blocks.symbolic import Equations, SymbolicBlock, element_symbols

if TYPE_CHECKING:  # annotations only
    import sympy as sp

__all__ = ["SigmoidForceProfile", "SigmoidMotionProfile"]


def _sigmoid(z: sp.Expr) -> sp.Expr:
    """S(z) = 1 / (1 + exp(-z)) = (1 + tanh(z / 2)) / 2: no overflow, no branch."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    return (1 + sp.tanh(z / 2)) / 2


def _log_sigmoid(z: sp.Expr) -> sp.Expr:
    """ln S(z) = -softplus(-z) = -(max(-z, 0) + log1p(exp(-|z|))): exact for large |z|."""
    import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
    from sympy.codegen.cfunctions import log1p  # lazy: as the line above
    return -(sp.Max(-z, 0) + log1p(sp.exp(-sp.Abs(z))))


def _rows(value, width: int, name: str) -> tuple[tuple[float, ...], ...]:
    if value.ndim != 2 or value.shape[1] != width:
        raise ParameterError(name, f"expected a list of [{', '.join(['t'] * width)}] rows, got shape {value.shape}")
    return tuple(tuple(float(v) for v in row) for row in value)


class SigmoidMotionProfile(SymbolicBlock):
    """Desired tangential position: a sum of smooth velocity plateaus (Gierlak, eq. (42)).

    c_d = c0 + v_max / w * sum_i ln( S(w (t - t1i)) S(w (t - t4i)) / (S(w (t - t2i)) S(w (t - t3i))) )
    S(z) = 1 / (1 + exp(-z)), evaluated as ln S(z) = -softplus(-z)
    dc_d = v_max sum_i [(1 - S(z1i)) + (1 - S(z4i)) - (1 - S(z2i)) - (1 - S(z3i))],  zki = w (t - tki)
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

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.none_on_any()

    def output_ports(self) -> tuple[Port, ...]:
        return (
            Port("c_d", 1, "m", "desired tangential position"),
            Port("dc_d", 1, "m/s", "its first derivative"),
            Port("ddc_d", 1, "m/s2", "its second derivative"),
        )

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        t = sp.Symbol("t", real=True)
        p = {name: sp.Symbol(name, real=True) for name in ("c0", "v_max", "w")}
        times = element_symbols("segments", (len(self._segments), 4))
        p.update({str(s): s for s in times.flat})
        w = p["w"]
        position = velocity = acceleration = sp.S.Zero
        for t1, t2, t3, t4 in times:
            for tk, sign in ((t1, 1), (t4, 1), (t2, -1), (t3, -1)):
                z = w * (t - tk)
                s = _sigmoid(z)
                position += sign * _log_sigmoid(z)
                velocity += sign * (1 - s)
                acceleration -= sign * s * (1 - s)
        outputs = {"c_d": [p["c0"] + p["v_max"] / w * position], "dc_d": [p["v_max"] * velocity],
                   "ddc_d": [p["v_max"] * w * acceleration]}  # eq. (42)
        return Equations(time=t, states=[], inputs={}, parameters=p, outputs=outputs)


class SigmoidForceProfile(SymbolicBlock):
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

    def declared_feedthrough(self) -> dict[str, tuple[str, ...]]:
        return self.none_on_any()

    def output_ports(self) -> tuple[Port, ...]:
        return (
            Port("F_d", 1, "N", "desired normal force"),
            Port("dF_d", 1, "N/s", "its first derivative"),
            Port("ddF_d", 1, "N/s2", "its second derivative"),
        )

    def equations(self) -> Equations:
        import sympy as sp  # lazy: sympy (0.4-0.8 s) only where equations are built or code generated
        t = sp.Symbol("t", real=True)
        p = {name: sp.Symbol(name, real=True) for name in ("F_max", "w")}
        times = element_symbols("windows", (len(self._windows), 2))
        p.update({str(s): s for s in times.flat})
        w = p["w"]
        force = rate = curvature = sp.S.Zero
        for t1, t2 in times:
            for tk, sign in ((t1, 1), (t2, -1)):
                s = _sigmoid(w * (t - tk))
                force += sign * s
                rate += sign * s * (1 - s)
                curvature += sign * s * (1 - s) * (1 - 2 * s)
        outputs = {"F_d": [p["F_max"] * force], "dF_d": [p["F_max"] * w * rate],
                   "ddF_d": [p["F_max"] * w * w * curvature]}  # eq. (43)
        return Equations(time=t, states=[], inputs={}, parameters=p, outputs=outputs)
