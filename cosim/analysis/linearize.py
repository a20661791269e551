"""Linearised analysis: the continuous part of a diagram at an operating point, as a
python-control ``StateSpace`` between any two sets of its signals (Simulink's linearisation
points), and the whole continuous part as a python-control ``NonlinearIOSystem``.

How: every continuous block is linearised on its own, exactly where it can say how
(``Block.jacobians``: every SymbolicBlock, i.e. every library block, by sympy), otherwise by
central differences with a per-variable step
(6e-6 max(1, |v|)); the blocks are then connected by the diagram's wiring. With S the signals,
u the stacked block inputs (u = G S) and w perturbations added to chosen signals where they leave
their blocks:  dS = Cb dx + Db G dS + E dw,  dx' = Ab dx + Bb G dS, so with
M = (I - Db G)^-1:  A = Ab + Bb G M Cb,  B = Bb G M E,  C = P M Cb,  D = P M E  (P picks the
measured signals). Discrete, constant and fixed-in-minor-step blocks (co-simulation FMUs
included) are held at their operating-point outputs. Each block's method is recorded in the
result (``sys.linearization["methods"]``).
"""

from __future__ import annotations

import difflib
import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.analysis.plotting import pyplot
from cosim.core.diagram import BlockDiagram, Endpoint, Simulation
from cosim.engines.interpreted import Master
from cosim.errors import CosimError

if TYPE_CHECKING:  # python-control (and scipy.signal under it) take 0.5-2 s to import, which every
    import control  # cosim command would pay: the functions that use it import it themselves

__all__ = ["OperatingPoint", "control_label", "linearize", "loop_transfer", "operating_point",
           "perturbation_response", "to_control"]


def control_label(name: str) -> str:
    """python-control forbids '.' in signal names (it means system.signal there); labels use its
    own subsystem delimiter instead: ``arm.c[0]`` -> ``arm_c[0]``."""
    return name.replace(".", "_")


@dataclass
class OperatingPoint:
    """Where to linearise: time (s), the continuous state and every signal's value there."""

    t: float
    x: np.ndarray
    signals: np.ndarray
    source: str
    master: Master = field(repr=False)

    def close(self) -> None:
        self.master.stop_blocks()


def operating_point(diagram: BlockDiagram, at: Any = None) -> OperatingPoint:
    """``at``: None (the initial state), a time t in s (the state and signals of a simulation
    run to t), a dict ``{"x": [...]}`` (an explicit continuous state; held signals as at t=0),
    or ``{"trim": {...}}``: an equilibrium found by ``control.find_operating_point`` from the
    initial state (or ``"x"``), the dict's items passed on as its constraints (``ix``, ``dx0``,
    ``idx``, ...). The blocks stay started (FMU instances alive) until ``close()``."""
    import control  # lazy: see TYPE_CHECKING above
    if isinstance(at, dict) and "trim" in at:
        start = operating_point(diagram, {"x": at["x"]} if "x" in at else None)
        system = to_control(diagram, at=start)
        found = control.find_operating_point(system, start.x, [], **at["trim"])
        x = np.asarray(found.states, dtype=float)
        residual = float(np.max(np.abs(_evaluate(start.master, start.t, x)))) if x.size else 0.0
        start.close()
        op = operating_point(diagram, {"x": x})
        op.source = f"trim point (max |dx/dt| = {residual:.3g})"
        return op
    sim = diagram.simulation
    t = float(at) if isinstance(at, (int, float)) else 0.0
    master = Master(diagram, Simulation(t_end=max(t, sim.step), step=sim.step, solver=sim.solver))
    master.steps = int(round(t / sim.step))
    result = master.run(keep_started=True)
    if result.status != "completed":
        raise CosimError(f"the run to the operating point stopped ({result.status}): {result.message}")
    source = f"simulation to t = {t:g} s" if t else "initial state"
    if isinstance(at, dict):
        x = np.asarray(at["x"], dtype=float)
        if x.shape != master.X.shape:
            master.stop_blocks()
            raise CosimError(f"the operating point needs {master.X.size} states, got {x.size}")
        master.X[:] = x
        source = "explicit state"
    _evaluate(master, t, master.X)
    return OperatingPoint(t, master.X.copy(), master.S.copy(), source, master)


def _evaluate(master: Master, t: float, X: np.ndarray, inject: dict[int, float] | None = None) -> np.ndarray:
    """Continuous outputs at (t, X) with perturbations added to signals; returns dX/dt."""
    master.Xs[:] = X
    S = master.S
    if inject:  # held signals are not recomputed: perturb them once (callers reset S first)
        minor = [_span(master, e.name) for e in master.continuous_evals]
        for index, value in inject.items():
            if not any(a <= index < b for a, b in minor):
                S[index] += value
    for e in master.continuous_evals:
        for buffer, pos, idx in e.gathers:
            buffer[pos] = S[idx]
        for view, value in zip(e.y, e.block.outputs(t, e.x, e.u)):
            view[:] = value
        if inject:
            start, stop = _span(master, e.name)
            for index, value in inject.items():
                if start <= index < stop:
                    S[index] += value
    dX = np.zeros_like(X)
    for block, x, u, gathers, dxs in master.derivs:
        for buffer, pos, idx in gathers:
            buffer[pos] = S[idx]
        dxs[0][:] = block.derivatives(t, x, u)
    dX[:] = master.K[0]
    return dX


def _span(master: Master, block: str) -> tuple[int, int]:
    spans = [(a, a + s) for (b, _), (a, s) in master.signals.items() if b == block]
    return (min(a for a, _ in spans), max(b for _, b in spans)) if spans else (0, 0)


def _check_signals(diagram: BlockDiagram, names: list[str]) -> None:
    """Every name a block's output (or one of its elements), as ``_signal_indices`` says it."""
    sizes = {(b, port.name): port.size for b, block in diagram.blocks.items() for port in block.output_ports()}
    _signal_indices_in(sizes, names)


def _signal_indices(master: Master, names: list[str]) -> tuple[list[int], list[str]]:
    return _signal_indices_in(master.signals, names)


def _signal_indices_in(signals: dict, names: list[str]) -> tuple[list[int], list[str]]:
    """``signals``: (block, port) -> (first index, size), or -> size (then the indices are 0)."""
    indices, labels = [], []
    for name in names:
        try:
            end = Endpoint.parse(name)
        except ValueError as exc:
            raise CosimError(str(exc)) from None
        if (end.block, end.port) not in signals:
            known = sorted({f"{b}.{p}" for b, p in signals})
            close = difflib.get_close_matches(f"{end.block}.{end.port}", known, n=3, cutoff=0.5)
            hint = f"did you mean: {', '.join(close)}?" if close else \
                f"signals are block outputs: {', '.join(known[:12])}{', ...' if len(known) > 12 else ''}"
            raise CosimError(f"no signal '{name}'\n  {hint}")
        where = signals[(end.block, end.port)]
        start, size = where if isinstance(where, tuple) else (0, where)
        if end.index is not None:
            if end.index >= size:
                raise CosimError(f"index {end.index} out of range: '{end.port_name}' has size {size}")
            indices.append(start + end.index)
            labels.append(str(end))
        else:
            indices += list(range(start, start + size))
            labels += [end.port_name] if size == 1 else [f"{end.port_name}[{i}]" for i in range(size)]
    return indices, labels


def _local_jacobians(block, t, x, u) -> tuple[tuple[np.ndarray, ...], str]:
    fallback = "central differences"
    try:
        exact = block.jacobians(t, x, u)
    except ZeroDivisionError:  # not differentiable here (|W| at W = 0): the symmetric difference is 0 there
        exact, fallback = None, "central differences (exact Jacobian divides by zero here)"
    if exact is not None:
        method = getattr(block, "jacobian_method", "symbolic" if hasattr(block, "symbolic") else "analytic")
        return tuple(np.atleast_2d(np.asarray(m, dtype=float)) if np.size(m) else np.asarray(m, float).reshape(
            np.shape(m)) for m in exact), method
    sizes = [p.size for p in block.input_ports()]
    u_flat = np.concatenate([np.asarray(v, float) for v in u]) if u else np.zeros(0)
    n_y = sum(p.size for p in block.output_ports())

    def split(flat):
        out, k = [], 0
        for n in sizes:
            out.append(flat[k:k + n].copy())
            k += n
        return tuple(out)

    def f(xv, uv):
        uu = split(uv)
        y = np.concatenate([np.ravel(np.asarray(v, float)) for v in block.outputs(t, xv, uu)]) if n_y else np.zeros(0)
        dx = np.asarray(block.derivatives(t, xv, uu), float) if xv.size else np.zeros(0)
        return dx, y

    nx, nu = x.size, u_flat.size
    A, B = np.zeros((nx, nx)), np.zeros((nx, nu))
    C, D = np.zeros((n_y, nx)), np.zeros((n_y, nu))
    for j in range(nx):
        h = 6e-6 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        (fp, yp), (fm, ym) = f(xp, u_flat), f(xm, u_flat)
        A[:, j], C[:, j] = (fp - fm) / (2 * h), (yp - ym) / (2 * h)
    for j in range(nu):
        h = 6e-6 * max(1.0, abs(u_flat[j]))
        up, um = u_flat.copy(), u_flat.copy()
        up[j] += h
        um[j] -= h
        (fp, yp), (fm, ym) = f(x.copy(), up), f(x.copy(), um)
        B[:, j], D[:, j] = (fp - fm) / (2 * h), (yp - ym) / (2 * h)
    f(x.copy(), u_flat)  # leave stateful blocks (FMUs) at the operating point
    return (A, B, C, D), fallback


def linearize(diagram: BlockDiagram, inputs: list[str], outputs: list[str], at: Any = None,
              open_loops: list[str] | None = None) -> control.StateSpace:
    """The linearisation between ``inputs`` (perturbations added to these signals where they
    leave their blocks) and ``outputs`` (signals measured), named as in results.csv
    (``controller.u[0]``, ``arm.c``), at ``at`` (see ``operating_point``; or an
    OperatingPoint). ``open_loops`` are signals cut open (Simulink's loop openings): their
    value is the perturbation alone, while measuring one gives what its block computes, so
    ``inputs = outputs = open_loops = [s]`` is the loop transfer at s (positive feedback; the
    negative-feedback loop gain is its negative, see ``loop_transfer``).
    Returns a ``control.StateSpace`` with named inputs, outputs and states (labels with '_' for
    '.', python-control's delimiter); ``sys.linearization`` holds the results.csv names, the
    operating point and the method used for each block."""
    _check_signals(diagram, [*inputs, *outputs, *(open_loops or [])])  # before a run to the operating point
    op = at if isinstance(at, OperatingPoint) else operating_point(diagram, at)
    try:
        return _linearize(op, inputs, outputs, open_loops or [])
    finally:
        if not isinstance(at, OperatingPoint):
            op.close()


def _linearize(op: OperatingPoint, inputs: list[str], outputs: list[str], open_loops: list[str]) -> control.StateSpace:
    import control  # lazy: see TYPE_CHECKING above
    master, t = op.master, op.t
    master.X[:] = op.x
    _evaluate(master, t, op.x)
    w_index, w_names = _signal_indices(master, inputs)
    y_index, y_names = _signal_indices(master, outputs)
    n_s, n_x = master.S.size, master.X.size
    state_offsets, offset = {}, 0
    for block, x, *_ in master.derivs:
        state_offsets[block.name] = offset
        offset += x.size
    input_layout: list[tuple[str, str, int]] = []  # stacked block inputs, in order
    blocks_u: dict[str, tuple[int, int]] = {}
    for e in master.evals:
        start = len(input_layout)
        for p in e.block.input_ports():
            input_layout += [(e.name, p.name, i) for i in range(p.size)]
        blocks_u[e.name] = (start, len(input_layout))
    n_u = len(input_layout)
    G = np.zeros((n_u, n_s))
    for k, (name, port, i) in enumerate(input_layout):
        slot = master.input_slots[(name, port)][i]
        if slot is not None:
            G[k, slot] = 1.0
    Ab, Bb = np.zeros((n_x, n_x)), np.zeros((n_x, n_u))
    Cb, Db = np.zeros((n_s, n_x)), np.zeros((n_s, n_u))
    methods = {}
    for e in master.continuous_evals:
        for buffer, pos, idx in e.gathers:
            buffer[pos] = master.S[idx]
        (A, B, C, D), methods[e.name] = _local_jacobians(e.block, t, e.x, e.u)
        s0, s1 = _span(master, e.name)
        u0, u1 = blocks_u[e.name]
        xs = state_offsets.get(e.name, 0)
        nx = e.x.size
        if nx:
            Ab[xs:xs + nx, xs:xs + nx] = A
            Bb[xs:xs + nx, u0:u1] = B
            Cb[s0:s1, xs:xs + nx] = C
        Db[s0:s1, u0:u1] = D
    for e in master.evals:
        if not e.continuous:
            methods[e.name] = f"held ({e.block.sample_time})"
    cut, _ = _signal_indices(master, open_loops)
    Cb0, Db0 = Cb.copy(), Db.copy()
    Cb[cut, :] = 0.0
    Db[cut, :] = 0.0
    M = np.linalg.inv(np.eye(n_s) - Db @ G)
    E = np.zeros((n_s, len(w_index)))
    E[w_index, range(len(w_index))] = 1.0
    A = Ab + Bb @ G @ M @ Cb
    B = Bb @ G @ M @ E
    # a measured signal: dS_i; at a cut, what its block computes from dS
    C = np.array([(Cb0[i] + Db0[i] @ G @ M @ Cb) if i in cut else (M @ Cb)[i] for i in y_index]).reshape(-1, n_x)
    D = np.array([(Db0[i] @ G @ M @ E) if i in cut else (M @ E)[i] for i in y_index]).reshape(-1, len(w_index))
    state_names = [f"{b}.{s}" for b, s in master.state_names]
    sys = control.ss(A, B, C, D, inputs=[control_label(n) for n in w_names],
                     outputs=[control_label(n) for n in y_names], states=[control_label(n) for n in state_names])
    sys.linearization = {
        "signals": {"inputs": w_names, "outputs": y_names, "states": state_names},
        "operating_point": {"t": op.t, "source": op.source, "x": op.x.tolist(),
                            "inputs": {n: float(op.signals[i]) for n, i in zip(w_names, w_index)},
                            "outputs": {n: float(op.signals[i]) for n, i in zip(y_names, y_index)}},
        "methods": methods,
        "open_loops": list(open_loops),
    }
    return sys


def loop_transfer(diagram: BlockDiagram, signal: str, at: Any = None) -> control.StateSpace:
    """The loop gain L at ``signal`` for negative feedback, 1 + L = 0 on the closed loop (the
    form python-control's margins and Bode plots expect): the loop cut at ``signal``."""
    sys = linearize(diagram, [signal], [signal], at=at, open_loops=[signal])
    loop = -sys
    loop.linearization = sys.linearization
    return loop


def perturbation_response(diagram: BlockDiagram, inputs: list[str], outputs: list[str], at: Any = None,
                          amplitude: float = 1e-4, t_end: float = 1.0) -> dict[str, np.ndarray]:
    """A step of ``amplitude`` added to every input signal, simulated nonlinearly (fixed-step
    RK4 at the diagram's step, held signals frozen, as the linearisation has them) and by the
    linear model; both as changes from the unperturbed nonlinear run. Returns time, nonlinear,
    linear (N, n_outputs)."""
    import control  # lazy: see TYPE_CHECKING above
    op = at if isinstance(at, OperatingPoint) else operating_point(diagram, at)
    try:
        sys = _linearize(op, inputs, outputs, [])
        master = op.master
        w_index, _ = _signal_indices(master, inputs)
        y_index, _ = _signal_indices(master, outputs)
        h = diagram.simulation.step
        steps = int(round(t_end / h))

        def f(x, inject):
            master.S[:] = op.signals  # held signals at the operating point, perturbed once
            return _evaluate(master, op.t, x, inject)

        def run(inject):
            x = op.x.copy()
            ys = []
            for _ in range(steps + 1):
                f1 = f(x, inject)
                ys.append(master.S[y_index].copy())
                f2 = f(x + 0.5 * h * f1, inject)
                f3 = f(x + 0.5 * h * f2, inject)
                f4 = f(x + h * f3, inject)
                x = x + h / 6.0 * (f1 + 2 * f2 + 2 * f3 + f4)
            return np.array(ys)

        base = run(None)
        pert = run({i: amplitude for i in w_index})
        time = np.arange(steps + 1) * h
        u = np.full((len(w_index), time.size), amplitude)
        linear = control.forced_response(sys, time, u).outputs
        return {"time": time, "nonlinear": pert - base, "linear": np.atleast_2d(linear).T.reshape(time.size, -1)}
    finally:
        if not isinstance(at, OperatingPoint):
            op.close()


def to_control(diagram: BlockDiagram, inputs: list[str] | None = None, at: Any = None) -> control.NonlinearIOSystem:
    """The continuous part of the diagram as a python-control ``NonlinearIOSystem`` (states named
    ``arm.q[0]``...). Its inputs are perturbations added to the signals ``inputs`` (default: none;
    held signals stay at their values at ``at``); its outputs are every signal, named as in
    results.csv. Blocks stay started while the system is used; ``sys.close()`` frees them."""
    import control  # lazy: see TYPE_CHECKING above
    op = at if isinstance(at, OperatingPoint) else operating_point(diagram, at)
    master = op.master
    w_index, w_names = _signal_indices(master, inputs or [])
    all_names = [f"{b}.{p}" if s == 1 else f"{b}.{p}[{i}]" for (b, p), (_, s) in master.signals.items()
                 for i in range(s)]
    held = op.signals.copy()

    def prepare(u):
        master.S[:] = held
        return {i: float(v) for i, v in zip(w_index, np.atleast_1d(u))} if w_index else None

    def update(t, x, u, params):
        return _evaluate(master, op.t, np.asarray(x, float), prepare(u))

    def output(t, x, u, params):
        _evaluate(master, op.t, np.asarray(x, float), prepare(u))
        return master.S.copy()

    sys = control.nlsys(update, output, states=[control_label(f"{b}.{s}") for b, s in master.state_names],
                        inputs=[control_label(n) for n in w_names], outputs=[control_label(n) for n in all_names],
                        name=diagram.name)
    sys.operating_point = op
    sys.close = op.close
    return sys


def _fmt(values) -> str:
    return ", ".join(f"{v.real:.6g}" + (f"{v.imag:+.6g}j" if abs(v.imag) > 0 else "") for v in values)


def write_linearization(diagram: BlockDiagram, inputs: list[str], outputs: list[str], at: Any, out,
                        open_loops: list[str] | None = None, loop: bool = False, bode: bool = False,
                        step: bool = False, amplitude: float = 1e-4) -> str:
    """What ``cosim linearize`` does: ``out/linear.json`` (and plots); returns the printed report.
    ``at`` may be an OperatingPoint already computed (it is left open for the caller)."""
    import control  # lazy: see TYPE_CHECKING above

    if loop and (len(inputs) != 1):
        raise CosimError("--loop takes exactly one signal in --inputs")
    _check_signals(diagram, [*inputs, *outputs, *(open_loops or [])])  # before a run to the operating point
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    given = isinstance(at, OperatingPoint)
    op = at if given else operating_point(diagram, at)
    try:
        if loop:
            cut = _linearize(op, inputs, inputs, [inputs[0]])
            sys, info = -cut, cut.linearization
        else:
            sys = _linearize(op, inputs, outputs, open_loops or [])
            info = sys.linearization
        poles = np.sort_complex(np.linalg.eigvals(sys.A)) if sys.nstates else np.zeros(0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                dc = np.atleast_2d(control.dcgain(sys))
            except Exception:  # singular A: integrators
                dc = np.full((sys.noutputs, sys.ninputs), np.inf)
        lines = [f"linearised {diagram.name} at {info['operating_point']['source']}: {sys.nstates} states, "
                 f"{sys.ninputs} inputs, {sys.noutputs} outputs",
                 "methods: " + ", ".join(f"{b} {m}" for b, m in info["methods"].items()),
                 f"poles: {_fmt(poles)}",
                 "DC gain: " + "; ".join(f"{o} <- {i}: {dc[r, c]:.6g}" for r, o in enumerate(info["signals"]["outputs"])
                                          for c, i in enumerate(info["signals"]["inputs"]))]
        record = {"A": sys.A.tolist(), "B": sys.B.tolist(), "C": sys.C.tolist(), "D": sys.D.tolist(),
                  "inputs": info["signals"]["inputs"], "outputs": info["signals"]["outputs"],
                  "states": info["signals"]["states"], "operating_point": info["operating_point"],
                  "methods": info["methods"], "open_loops": info["open_loops"], "loop": loop,
                  "poles": [[p.real, p.imag] for p in poles]}
        if loop:
            gm, pm, _, wpc, wgc, _ = control.stability_margins(sys)
            record["margins"] = {"gain_margin": float(gm), "phase_margin_deg": float(pm),
                                 "phase_crossover_rad_s": float(wpc), "gain_crossover_rad_s": float(wgc)}
            gm_db = 20 * np.log10(gm) if gm > 0 else float("nan")
            lines.append(f"loop at {inputs[0]}: gain margin {gm:.6g} ({gm_db:.3g} dB) at {wpc:.6g} rad/s, "
                         f"phase margin {pm:.6g} deg at {wgc:.6g} rad/s")
        (out / "linear.json").write_text(json.dumps(record, indent=2, default=float) + "\n")
        lines.append(f"wrote {out / 'linear.json'}")
        if bode or step:
            plt = pyplot()
        if bode:
            size = (4.5 * max(1, sys.ninputs) + 1.5, 3.0 * sys.noutputs + 1.0)
            with warnings.catch_warnings(), plt.rc_context({"figure.figsize": size}):
                warnings.simplefilter("ignore")  # log of a zero magnitude, at integrators
                control.bode_plot(sys, dB=True, Hz=False, deg=True)
            plt.gcf().suptitle(f"{diagram.name}: {', '.join(info['signals']['outputs'])} <- "
                               f"{', '.join(info['signals']['inputs'])}", fontsize="small")
            plt.savefig(out / "bode.png", dpi=110)
            plt.close("all")
            lines.append(f"wrote {out / 'bode.png'}")
        if step:
            response = perturbation_response(diagram, inputs, outputs, at=op, amplitude=amplitude)
            n = response["linear"].shape[1]
            fig, axes = plt.subplots(n, 1, figsize=(7, 2.2 * n + 0.6), sharex=True, squeeze=False)
            for k, name in enumerate(info["signals"]["outputs"]):
                axes[k, 0].plot(response["time"], response["nonlinear"][:, k], label="nonlinear")
                axes[k, 0].plot(response["time"], response["linear"][:, k], "--", label="linear")
                axes[k, 0].set_ylabel(f"d {name}")
                axes[k, 0].grid(True, alpha=0.3)
            axes[0, 0].legend()
            axes[-1, 0].set_xlabel("time [s]")
            fig.suptitle(f"step of {amplitude:g} on {', '.join(inputs)}", fontsize="small")
            fig.tight_layout()
            fig.savefig(out / "step.png", dpi=110)
            plt.close(fig)
            lines.append(f"wrote {out / 'step.png'}")
        return "\n".join(lines)
    finally:
        if not given:
            op.close()
