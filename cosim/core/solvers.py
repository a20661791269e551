"""Fixed-step explicit Runge-Kutta methods as Butcher tableaus."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["SOLVER_TABLEAUS", "Tableau"]


@dataclass(frozen=True)
class Tableau:
    """x_{k+1} = x_k + h sum_i b_i k_i,  k_i = f(t_k + c_i h, x_k + h sum_j a_ij k_j)."""

    name: str
    order: int
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    c: tuple[float, ...]


SOLVER_TABLEAUS: dict[str, Tableau] = {
    "euler": Tableau("euler", 1, ((),), (1.0,), (0.0,)),
    "heun": Tableau("heun", 2, ((), (1.0,)), (0.5, 0.5), (0.0, 1.0)),
    "rk4": Tableau(
        "rk4", 4, ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)), (1 / 6, 1 / 3, 1 / 3, 1 / 6), (0.0, 0.5, 0.5, 1.0)
    ),
}
