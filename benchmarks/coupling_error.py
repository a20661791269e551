"""Benchmark: the master's coupling error (issue #28, point 4). The paper with the plant (arm +
surface) as a co-simulation FMU, against the native run at the same step (continuous controller,
the same equations, so what differs is the coupling: the torque held or extrapolated over each
step, the contact force read as the last doStep left it), over 3 s, for communication steps of
1, 0.5, 0.25, 0.125 and 0.0625 ms and input extrapolation orders 0 (held), 1 and 2; with the wall time
of each run, side by side in one run.

    PYTHONPATH=. python benchmarks/coupling_error.py [--plot docs/coupling_error.png] [--step-control]
        [--engine auto|python-master|both] [--no-fixed]

``--step-control`` adds the error-controlled step (``simulation.step_control``, output every
1 ms) at tolerances 1e-4 and 1e-6, held and extrapolated, with its accepted and rejected macro
steps, beside the fastest fixed step that reaches the same error (each run steps the FMU three
times per accepted step). ``--engine``: who takes those macro steps: ``auto`` (the hybrid
engine's compiled macro steps, FMU and compiled blocks in one C call each), ``python-master``
(the Python master around the same compiled kernel, the FMU stepped from Python: minutes) or
``both``, their walls side by side and whether they agree bit for bit. ``--no-fixed``: the
step-controlled runs only (no fixed-step table to compare their errors with).

The FMU is exported here (``cosim export-fmu diagrams/gierlak2019.yaml --blocks arm,surface``);
it takes input derivatives (FMI 2.0 canInterpolateInputs), so orders 1 and 2 reach it as
fmi2SetRealInputDerivatives and its RK4 sub-steps follow them.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import cosim
from cosim.engines.choose import generated_model
from cosim.engines.interpreted import Master
from fmu.exporting.export import export_fmu

ROOT = Path(__file__).resolve().parent.parent
T_END = 3.0
STEPS = (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5)
ORDERS = (0, 1, 2)


def measure(fmu: Path) -> list[dict]:
    rows = []
    for h in STEPS:
        common = [f"simulation.t_end={T_END}", f"simulation.step={h}"]
        with cosim.load(ROOT / "diagrams" / "gierlak2019.yaml", common) as diagram:
            native = diagram.simulate()
        for order in ORDERS:
            overrides = [f"plant.path={fmu}", "plant.interface=cs", f"plant.solver_step={h}", *common,
                         f"simulation.input_extrapolation={order}"]
            with cosim.load(ROOT / "diagrams" / "gierlak2019_fmu_plant.yaml", overrides) as diagram:
                diagram.simulate(t_end=10 * h)  # (compiled, or read from the cache, outside the timing)
                start = time.perf_counter()
                result = diagram.simulate()
                wall = time.perf_counter() - start
            error = float(np.max(np.abs(result["plant.c"] - native["arm.c"])))
            rows.append({"step": h, "order": order, "status": result.status, "error": error, "wall": wall,
                         "steps": result.time.size - 1})
            print(f"{h * 1e3:7.3f} ms  order {order}  {result.status:9s}  max |c - c_native| {error:9.3e} m"
                  f"  wall {wall:6.2f} s", flush=True)
    return rows


#: (tolerance, extrapolation order, max_step, min_step; None: the defaults, the output interval and
#: 1/64 of it); the last with the default min_step before issue #28's last change, 1/1024 of the
#: output interval, at which the chattering stick phase takes about 48,000 steps
CONTROLLED = ((1e-4, 0, None, None), (1e-4, 1, None, None), (1e-6, 1, None, None), (1e-6, 1, 2.5e-4, None),
              (1e-6, 1, 2.5e-4, 1e-3 / 1024))


def _controlled(overrides: list[str], engine: str) -> tuple[cosim.Result, float]:
    """One step-controlled run and its wall time [s]: the macro steps compiled (``auto``) or on the
    Python master around the same compiled kernel (``python-master``)."""
    with cosim.load(ROOT / "diagrams" / "gierlak2019_fmu_plant.yaml", overrides) as diagram:
        kernel = generated_model(diagram, "hybrid")  # (compiled, or read from the cache, outside the timing)
        start = time.perf_counter()
        if engine == "auto":
            result = diagram.simulate()
        else:
            result = Master(diagram, diagram.simulation, kernel=kernel).run()
        return result, time.perf_counter() - start


def measure_step_control(fmu: Path, fixed: list[dict], engines: tuple[str, ...] = ("auto",)) -> list[dict]:
    common = [f"simulation.t_end={T_END}", "simulation.step=0.001"]
    with cosim.load(ROOT / "diagrams" / "gierlak2019.yaml", common) as diagram:
        native = diagram.simulate()
    rows = []
    for tolerance, order, largest, smallest in CONTROLLED:
        overrides = [f"plant.path={fmu}", "plant.interface=cs", "plant.solver_step=0.001", *common,
                     f"simulation.input_extrapolation={order}", f"simulation.step_control.tolerance={tolerance}"]
        if largest:
            overrides.append(f"simulation.step_control.max_step={largest}")
        if smallest:
            overrides.append(f"simulation.step_control.min_step={smallest}")
        runs = {engine: _controlled(overrides, engine) for engine in engines}
        result, wall = runs[engines[0]]
        control = result.info["step_control"]
        error = float(np.max(np.abs(result["plant.c"] - native["arm.c"])))
        rows.append({"tolerance": tolerance, "order": order, "error": error, "wall": wall, **control})
        reached = [r for r in fixed if r["error"] <= error]
        beside = min(reached, key=lambda r: r["wall"]) if reached else None
        print(f"step control tol {tolerance:g} order {order} max_step {(largest or 1e-3) * 1e3:g} ms min_step "
              f"{(smallest or 1e-3 / 64) * 1e6:.3g} us  {result.status}"
              f"  max |c - c_native| {error:9.3e} m  accepted {control['accepted']}  rejected {control['rejected']}"
              f"  (at min_step over the tolerance {control['at_min_step_over_tolerance']}, with a jump "
              f"{control['discontinuous']})", flush=True)
        for engine, (other, other_wall) in runs.items():
            same = other.info["step_control"] == control and np.array_equal(other.data, result.data)
            print(f"    {engine:13s} macro steps by the {other.info.get('external_blocks_stepped_by')}: "
                  f"wall {other_wall:6.1f} s" + ("" if engine == engines[0] else
                                                 f"  (the same steps and numbers bit for bit: {same})"), flush=True)
        if beside:
            print(f"    fastest fixed step as close: {beside['step'] * 1e3:g} ms order {beside['order']}, "
                  f"{beside['steps']} steps, {beside['wall']:.2f} s wall (the controlled run: "
                  f"{wall / beside['wall']:.1f}x that wall time)")
        elif fixed:
            print("    no fixed step of the table comes as close")
    return rows


def plot(rows: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for order in ORDERS:
        mine = [r for r in rows if r["order"] == order]
        label = "held" if order == 0 else f"extrapolation order {order}"
        a.loglog([r["step"] * 1e3 for r in mine], [r["error"] for r in mine], "o-", label=label)
        b.loglog([r["wall"] for r in mine], [r["error"] for r in mine], "o-", label=label)
    a.set(xlabel="communication step [ms]", ylabel="max |c - c_native| over 3 s [m]", title="coupling error")
    a.set_xticks([h * 1e3 for h in STEPS], [f"{h * 1e3:g}" for h in STEPS])
    a.minorticks_off()
    b.set(xlabel="wall time [s]", ylabel="max |c - c_native| [m]", title="error against cost")
    for axes in (a, b):
        axes.grid(True, which="both", alpha=0.3)
        axes.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plot", type=Path, help="write the figure here")
    parser.add_argument("--step-control", action="store_true", help="add the error-controlled step")
    parser.add_argument("--engine", choices=("auto", "python-master", "both"), default="auto",
                        help="who takes the step-controlled runs' macro steps (both: walls side by side)")
    parser.add_argument("--no-fixed", action="store_true", help="the step-controlled runs only")
    args = parser.parse_args()
    engines = ("auto", "python-master") if args.engine == "both" else (args.engine,)
    with tempfile.TemporaryDirectory() as folder:
        fmu = Path(folder) / "plant.fmu"
        with cosim.load(ROOT / "diagrams" / "gierlak2019.yaml") as diagram:
            export_fmu(diagram, ["arm", "surface"], fmu)
        rows = [] if args.no_fixed else measure(fmu)
        if args.step_control:
            measure_step_control(fmu, rows, engines)
    if not rows:
        return
    held = {r["step"]: r["error"] for r in rows if r["order"] == 0}
    for order in ORDERS[1:]:
        gains = [held[r["step"]] / r["error"] for r in rows if r["order"] == order and r["error"] > 0]
        print(f"order {order}: error {min(gains):.1f}x to {max(gains):.1f}x below held")
    reached = [r for r in rows if r["error"] < 1e-6]
    if reached:
        best = min(reached, key=lambda r: r["wall"])
        print(f"error < 1e-6 m: fastest fixed step {best['step'] * 1e3:g} ms, order {best['order']}, "
              f"{best['steps']} steps, {best['wall']:.2f} s wall")
    if args.plot:
        plot(rows, args.plot)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
