"""Discrete-time linearisation of a co-simulation FMU's step map, using get/set FMU state.

A co-simulation FMU hides its states, so its step map x[k+1] = F(x[k], u[k]), y[k] = H(x[k], u[k])
is linearised from the outside: from the saved operating-point state, each input is perturbed
by +-delta over one communication step (held, as the master holds it) and the outputs are
followed for ``2 rows + 1`` steps, restoring the state between runs. The central differences
give the Markov parameters D = h0, C A^(k-1) B = hk; the eigensystem realisation algorithm
(SVD of their Hankel matrix) turns them into (A, B, C, D) with sample time = the step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from blocks.errors import CosimError
from fmu.importing.block import FmuBlock

if TYPE_CHECKING:
    import control

__all__ = ["step_map_linearization"]


def _outputs_after(block: FmuBlock, state, t0: float, step: float, u0: np.ndarray, kick: np.ndarray,
                   n_steps: int, split) -> np.ndarray:
    fmu = block._instance
    fmu.setFMUstate(state)
    rows = []
    for k in range(n_steps):
        u = u0 + kick if k == 0 else u0
        rows.append(np.concatenate([np.ravel(y) for y in block.outputs(t0 + k * step, np.zeros(0), split(u))]))
        block.update(t0 + k * step, np.zeros(0), split(u))
    return np.array(rows)


def step_map_linearization(block: FmuBlock, u0: Sequence[float], step: float, at: float = 0.0,
                           rows: int = 20, order: int | None = None, tolerance: float = 1e-6,
                           delta: float = 1e-6) -> control.StateSpace:
    """The co-simulation FMU ``block`` linearised about the state it reaches from its start
    under the constant input ``u0`` (all input ports stacked) at time ``at`` (s). ``order``
    fixes the realisation's order; by default the singular values above ``tolerance`` times the
    largest decide (1e-6: central differences over ``delta`` = 1e-6 leave a noise floor near
    1e-8 of the largest where the operating point's own motion is large, and the FMU's rounding
    decides where in it a spurious mode lands). Returns a discrete ``control.StateSpace`` (dt = ``step``)."""
    import control  # lazy: python-control and scipy.signal take 0.5-2 s to import; only linearising needs them
    if block.kind != "cs":
        raise CosimError(f"block '{block.name}' is a model-exchange FMU: use cosim.analysis.linearize")
    md = block.fmu_interface.description
    if not (md.coSimulation and md.coSimulation.canGetAndSetFMUstate):
        raise CosimError(f"block '{block.name}': the FMU cannot get and set its state (canGetAndSetFMUstate)")
    sizes = [p.size for p in block.input_ports()]
    u0 = np.asarray(u0, dtype=float).reshape(-1)
    if u0.size != sum(sizes):
        raise CosimError(f"block '{block.name}' has {sum(sizes)} inputs, u0 has {u0.size}")

    def split(flat):
        out, k = [], 0
        for n in sizes:
            out.append(flat[k:k + n])
            k += n
        return tuple(out)

    block.start(step)
    try:
        t = 0.0
        for _ in range(int(round(at / step))):
            block.outputs(t, np.zeros(0), split(u0))
            block.update(t, np.zeros(0), split(u0))
            t += step
        state = block._instance.getFMUstate()
        n_steps = 2 * rows + 2
        markov = []
        for j in range(u0.size):
            kick = np.zeros(u0.size)
            kick[j] = delta * max(1.0, abs(u0[j]))
            up = _outputs_after(block, state, t, step, u0, kick, n_steps, split)
            down = _outputs_after(block, state, t, step, u0, -kick, n_steps, split)
            markov.append((up - down) / (2 * kick[j]))
        block._instance.setFMUstate(state)
        block._instance.freeFMUstate(state)
    finally:
        block.stop()
    h = np.stack(markov, axis=2)  # (steps, outputs, inputs)
    p, m = h.shape[1], h.shape[2]
    H0 = np.block([[h[i + j + 1] for j in range(rows)] for i in range(rows)])
    H1 = np.block([[h[i + j + 2] for j in range(rows)] for i in range(rows)])
    U, s, Vt = np.linalg.svd(H0)
    n = order if order is not None else int(np.sum(s > tolerance * s[0])) if s[0] > 0 else 0
    if n == 0:
        return control.ss([], [], [], h[0], dt=step)
    root = np.sqrt(s[:n])
    A = (U[:, :n] / root).T @ H1 @ (Vt[:n].T / root)
    B = (root[:, None] * Vt[:n])[:, :m]
    C = (U[:, :n] * root)[:p]
    names_in = [f"{block.name}_{port.name}" + (f"[{i}]" if port.size > 1 else "") for port in block.input_ports()
                for i in range(port.size)]
    names_out = [f"{block.name}_{port.name}" + (f"[{i}]" if port.size > 1 else "") for port in block.output_ports()
                 for i in range(port.size)]
    sys = control.ss(A, B, C, h[0], dt=step, inputs=names_in, outputs=names_out)
    sys.linearization = {"method": "step map: central-difference impulse responses + ERA",
                         "singular_values": s[: max(n + 2, 4)].tolist(), "order": n, "at": at}
    return sys
