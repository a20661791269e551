"""Algebraic loops solved by Newton's method, the reference (the interpreted and the Python
engine run it; the C runtime, ``cosim/engines/runtime/cosim_runtime.c``, performs the same
operations in the same order).

A loop (``cosim.core.schedule``) is a span of evaluations whose first ones read the values of
the torn signals (x, in the signal vector S) before the evaluations that produce them run. One
pass runs the span: G(x) is what the producers wrote, r = G(x) - x. The derivatives of every
evaluation's outputs by x are propagated through the span with each block's own dy/du
(``feedthrough_jacobian``: exact for symbolic blocks, an FMU's directional derivatives where it
provides them, central differences otherwise), evaluated only where du is not zero. Then:

* open where every evaluation that reads a torn value does not depend on it in the modes its
  block is in (``LoopStep.open``: its dy/du by it structurally zero, as a friction block that
  reads the torn signal only when stuck, now sliding): then nothing depends on x, and G(x) is
  the solution after one pass;
* converged where |r_i| <= tolerance (1 + |x_i|) for every i;
* else a Newton step, (I - dG/dx) dx = r by Gaussian elimination with partial pivoting, x += dx,
  and another pass, at most ``max_iterations`` times. A loop that does not converge, or whose
  matrix is singular, stops the run (``LoopError``) naming the loop, the time and the residual.

Every sum runs in index order from 0.0 (no BLAS), so that C gives the same bits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from blocks.base import Block, ModelError

__all__ = ["LoopError", "LoopSingular", "LoopSolver", "LoopStep", "feedthrough_jacobian", "feedthrough_open",
           "loop_statistics", "lu_solve", "with_loops"]


class LoopError(ModelError):
    """An algebraic loop that did not converge (or has no unique solution) at a point."""


class LoopSingular(LoopError):
    """An algebraic loop whose Newton matrix is singular: no unique solution (the event iteration
    takes no modes that give one, ``EventLocator.handle``)."""


@dataclass
class LoopStep:
    """One evaluation of a loop's span: ``run()`` evaluates the block's outputs into S where
    ``due()`` (a held block between its hits is not: its outputs stay); ``inputs``: the slots of
    S its input elements read that the loop writes; ``outputs``: the slots it writes;
    ``jacobian()``: dy/du by those inputs at the values ``run`` just used, row-major; ``open()``
    (the steps that read torn values): whether its outputs do not depend on them there, by form."""

    block: str
    run: Callable[[], None]
    inputs: list[int]
    outputs: list[int]
    jacobian: Callable[[], list[float]]
    due: Callable[[], bool] = staticmethod(lambda: True)
    open: Callable[[], bool] = staticmethod(lambda: False)


def lu_solve(a: list[list[float]], b: list[float]) -> list[float] | None:
    """x with a x = b (n small) by Gaussian elimination with partial pivoting, in place on
    copies; None where a pivot is zero (singular)."""
    n = len(b)
    a = [row[:] for row in a]
    b = b[:]
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(a[i][k]) > abs(a[p][k]):
                p = i
        if a[p][k] == 0.0:
            return None
        if p != k:
            a[k], a[p] = a[p], a[k]
            b[k], b[p] = b[p], b[k]
        for i in range(k + 1, n):
            f = a[i][k] / a[k][k]
            for j in range(k + 1, n):
                a[i][j] = a[i][j] - f * a[k][j]
            b[i] = b[i] - f * b[k]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s = s - a[i][j] * x[j]
        x[i] = s / a[i][i]
    return x


@dataclass
class LoopSolver:
    """One loop over the signal vector ``S``: the torn signals' slots, its span's steps."""

    name: str  # the loop as a cycle of connections, for messages
    slots: list[int]
    steps: list[LoopStep]
    tolerance: float
    max_iterations: int
    solves: int = 0  # statistics for run.json
    iterations: int = 0  # Newton steps in all
    most: int = 0  # Newton steps of the hardest solve

    def solve(self, S: np.ndarray, t: float) -> None:
        slots, n = self.slots, len(self.slots)
        torn = set(slots)
        x = [float(S[i]) for i in slots]
        self.solves += 1
        for iteration in range(self.max_iterations + 1):
            for step in self.steps:
                if step.due():
                    step.run()
            if iteration == 0 and all(step.open() for step in self.steps if step.due() and torn & set(step.inputs)):
                return self._done(0)  # open here: nothing read x
            g = [float(S[i]) for i in slots]
            r = [gi - xi for gi, xi in zip(g, x)]
            if all(abs(ri) <= self.tolerance * (1.0 + abs(xi)) for ri, xi in zip(r, x)):
                return self._done(iteration)
            if iteration == self.max_iterations:
                break
            gain = self._derivatives(S)
            a = [[(1.0 if i == j else 0.0) - gain[i][j] for j in range(n)] for i in range(n)]
            dx = lu_solve(a, r)
            if dx is None:
                raise LoopSingular(f"algebraic loop {self.name} has no unique solution at t = {t:.12g} s (its Newton "
                                f"matrix is singular; residual {max(map(abs, r)):.3g})")
            x = [xi + di for xi, di in zip(x, dx)]
            for i, xi in zip(slots, x):
                S[i] = xi
        raise LoopError(f"algebraic loop {self.name} does not converge at t = {t:.12g} s: residual "
                        f"{max(map(abs, r)):.3g} after {self.max_iterations} Newton iterations")

    def _done(self, iteration: int) -> None:
        self.iterations += iteration
        self.most = max(self.most, iteration)

    def _derivatives(self, S: np.ndarray) -> list[list[float]]:
        """d(S)/dx propagated through the span (seeds at the torn slots); dG/dx as rows by the
        torn slots, columns by the seeds."""
        n = len(self.slots)
        d: dict[int, list[float]] = {}
        for j, i in enumerate(self.slots):
            d[i] = [1.0 if k == j else 0.0 for k in range(n)]
        zero = [0.0] * n
        for step in self.steps:
            du = [d.get(i, zero) for i in step.inputs]
            if not step.due() or all(v == 0.0 for row in du for v in row):
                for i in step.outputs:
                    d[i] = zero
                continue
            jac, m = step.jacobian(), len(step.inputs)
            for o, i in enumerate(step.outputs):
                row = []
                for k in range(n):
                    acc = 0.0
                    for j in range(m):
                        acc += jac[o * m + j] * du[j][k]
                    row.append(acc)
                d[i] = row
        return [d[i] for i in self.slots]

    def info(self) -> dict:
        return {"loop": self.name, "solves": self.solves, "newton_iterations": self.iterations,
                "most_iterations": self.most}


def feedthrough_open(block: Block, t: float, x: np.ndarray, u: tuple[np.ndarray, ...],
                     columns: tuple[int, ...]) -> bool:
    """Whether ``block``'s outputs do not depend on the ``columns`` of its inputs at (t, x, u) by
    form (``SymbolicBlock.feedthrough_open``); never for a block without equations (an FMU)."""
    check = getattr(block, "feedthrough_open", None)
    return bool(check(t, x, u, columns)) if check is not None else False


def feedthrough_jacobian(block: Block, t: float, x: np.ndarray, u: tuple[np.ndarray, ...],
                         columns: tuple[int, ...]) -> list[float]:
    """dy/du of ``block`` at (t, x, u), row-major (its outputs stacked by the ``columns`` of its
    inputs stacked): exact for symbolic blocks (``SymbolicBlock.feedthrough_jacobian``), the D
    of ``block.jacobians`` where it gives one (an FMU's directional derivatives), else central
    differences, the block re-evaluated at u after."""
    exact = getattr(block, "feedthrough_jacobian", None)
    if exact is not None:
        return exact(t, x, u, columns)
    given = block.jacobians(t, x, u)
    if given is not None:
        return [float(v) for v in np.asarray(given[3], dtype=float)[:, list(columns)].reshape(-1)]
    flat = np.concatenate([np.asarray(p, dtype=float) for p in u]) if u else np.zeros(0)
    sizes = [len(p) for p in u]
    derivatives = []
    for j in columns:
        step = 1e-7 * max(1.0, abs(flat[j]))
        values = []
        for sign in (1.0, -1.0):
            moved = flat.copy()
            moved[j] += sign * step
            parts = np.split(moved, np.cumsum(sizes)[:-1]) if sizes else []
            values.append(np.concatenate([np.asarray(v, dtype=float).reshape(-1)
                                          for v in block.outputs(t, x, tuple(parts))]))
        derivatives.append((values[0] - values[1]) / (2.0 * step))
    block.outputs(t, x, u)  # back at the point (an FMU holds its inputs)
    if not derivatives:
        return []
    return np.column_stack(derivatives).reshape(-1).tolist()


def with_loops(items: list, loops, solvers: list[LoopSolver]) -> list:
    """``items`` (a sequence's evaluations) with each loop's span replaced by its solver."""
    program, i = [], 0
    starts = {loop.span[0]: (loop.span[1], solver) for loop, solver in zip(loops, solvers)}
    while i < len(items):
        if i in starts:
            i, solver = starts[i]
            program.append(solver)
            continue
        program.append(items[i])
        i += 1
    return program


def loop_statistics(loops: list[tuple[int, str, list[str], LoopSolver]]) -> list[dict]:
    """run.json's loops: per loop (its number, its cycle, its tears, a solver at t_k or at the
    stages) the solves, the Newton steps in all and the most of one solve, both solvers together."""
    out: dict[int, dict] = {}
    for index, text, tears, solver in loops:
        row = out.setdefault(index, {"loop": text, "solves": 0, "newton_iterations": 0, "most_iterations": 0,
                                     "tears": tears})
        row["solves"] += solver.solves
        row["newton_iterations"] += solver.iterations
        row["most_iterations"] = max(row["most_iterations"], solver.most)
    return list(out.values())
