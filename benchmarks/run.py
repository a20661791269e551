"""Benchmark: cosim against hand-written loops of the same model (run by hand, not in the tests).

    python benchmarks/run.py [--repeat 3] [--json benchmarks/results.json]

The model is diagrams/benchmark_arm_pd.yaml: the 2-link arm in joint space, a PD controller with
gravity compensation and a sinusoidal joint reference; RK4, h = 1 ms, 50 s = 50,000 steps.
Variants, in one process and one run: cosim's normal API (``diagram.simulate``), the same
equations hand-written in one numba ``@njit`` loop (the reference; if numba is installed, the
``bench`` extra), and in a plain Python loop. Each variant's q(50) is compared with cosim's; the
table gives microseconds per step (median of ``--repeat`` runs) and ratios.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from pathlib import Path

import numpy as np

import cosim

ROOT = Path(__file__).resolve().parent.parent
DIAGRAM = ROOT / "diagrams" / "benchmark_arm_pd.yaml"
H, STEPS = 1e-3, 50_000
A = (0.036, 6e-5, 0.031, 0.54, 0.51, 0.02, 0.02, 0.05, 0.025)
L1 = L2 = 0.22
XI, KP, KD, AMP, FREQ = 0.01, 20.0, 2.0, 0.2, 0.2
Q0 = (math.pi / 3, -math.pi / 3)


def derivatives(t, x):
    """The model in one function: reference, PD with gravity compensation, arm (eqs. (1), (22))."""
    q1, q2, dq1, dq2 = x[0], x[1], x[2], x[3]
    a1, a2, a3, a4, a5, a6, a7, a8, a9 = A
    w = 2.0 * math.pi * FREQ
    r = AMP * math.sin(w * t)
    dr = AMP * w * math.cos(w * t)
    u1 = KP * (Q0[0] + r - q1) + KD * (dr - dq1) + a8 * math.cos(q1) + XI
    u2 = KP * (Q0[1] + r - q2) + KD * (dr - dq2) + a9 * math.cos(q2) + XI
    s21, c21 = math.sin(q2 - q1), math.cos(q2 - q1)
    sgn1 = (dq1 > 0.0) - (dq1 < 0.0)
    sgn2 = (dq2 > 0.0) - (dq2 < 0.0)
    rhs1 = u1 + a2 * s21 * dq2 * dq2 - a4 * dq1 - a6 * sgn1 - a8 * math.cos(q1) - XI
    rhs2 = u2 - a2 * s21 * dq1 * dq1 - a5 * dq2 - a7 * sgn2 - a9 * math.cos(q2) - XI
    m12 = a2 * c21
    det = a1 * a3 - m12 * m12
    return (dq1, dq2, (a3 * rhs1 - m12 * rhs2) / det, (a1 * rhs2 - m12 * rhs1) / det)


def python_loop():
    x = [Q0[0], Q0[1], 0.0, 0.0]
    for k in range(STEPS):
        t = k * H
        k1 = derivatives(t, x)
        k2 = derivatives(t + 0.5 * H, [x[i] + 0.5 * H * k1[i] for i in range(4)])
        k3 = derivatives(t + 0.5 * H, [x[i] + 0.5 * H * k2[i] for i in range(4)])
        k4 = derivatives(t + H, [x[i] + H * k3[i] for i in range(4)])
        x = [x[i] + H / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(4)]
    return np.array(x[:2])


def numba_loop_factory():
    try:
        import numba
    except ImportError:
        return None
    f = numba.njit(cache=True)(derivatives)

    @numba.njit(cache=True)
    def loop():
        x = np.array([Q0[0], Q0[1], 0.0, 0.0])
        for k in range(STEPS):
            t = k * H
            k1 = np.array(f(t, x))
            k2 = np.array(f(t + 0.5 * H, x + 0.5 * H * k1))
            k3 = np.array(f(t + 0.5 * H, x + 0.5 * H * k2))
            k4 = np.array(f(t + H, x + H * k3))
            x = x + H / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x[:2]

    return loop


def cosim_python():
    result = cosim.load(DIAGRAM).simulate(engine="python")
    return result["arm.q"][-1]


_COMPILED = {}


def cosim_compiled():
    """diagram.simulate on the compiled engine (load and compile outside the timing: reported apart)."""
    if "diagram" not in _COMPILED:
        start = time.perf_counter()
        _COMPILED["diagram"] = cosim.load(DIAGRAM)
        _COMPILED["diagram"].simulate(t_end=0.001)
        _COMPILED["first_s"] = time.perf_counter() - start
        return None
    return _COMPILED["diagram"].simulate()["arm.q"][-1]


def timed(function, repeat):
    times, value = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - start)
    return statistics.median(times), np.asarray(value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "results.json")
    args = parser.parse_args()
    cosim_compiled()  # load + compile (or load from the disk cache), timed apart
    variants = {"cosim diagram.simulate (compiled engine)": cosim_compiled,
                "cosim diagram.simulate (Python path)": cosim_python, "plain Python loop": python_loop}
    numba_loop = numba_loop_factory()
    compile_time = None
    if numba_loop is not None:
        start = time.perf_counter()
        numba_loop()
        compile_time = time.perf_counter() - start
        variants["numba @njit loop (reference)"] = numba_loop
    rows = {}
    for name, function in variants.items():
        seconds, q_end = timed(function, args.repeat)
        rows[name] = {"us_per_step": 1e6 * seconds / STEPS, "q_50": q_end.tolist()}
    ours = np.array(rows["cosim diagram.simulate (Python path)"]["q_50"])  # differences against this
    reference = rows.get("numba @njit loop (reference)")
    print(f"model: {DIAGRAM.name}, {STEPS} RK4 steps of {H} s; median of {args.repeat} runs")
    print(f"{'variant':40} {'us/step':>10} {'x numba':>9} {'|q(50) - cosim py|':>18}")
    for name, row in rows.items():
        row["q_difference_to_cosim"] = float(np.max(np.abs(np.array(row["q_50"]) - ours)))
        ratio = row["us_per_step"] / reference["us_per_step"] if reference else float("nan")
        row["ratio_to_numba"] = ratio
        print(f"{name:40} {row['us_per_step']:10.2f} {ratio:9.1f} {row['q_difference_to_cosim']:18.3e}")
    if compile_time is not None:
        print(f"numba first call (compile or load from cache): {compile_time:.2f} s")
    print(f"cosim compiled engine: load + compile (or load from the disk cache) {_COMPILED['first_s']:.2f} s")
    target = rows["cosim diagram.simulate (compiled engine)"]["ratio_to_numba"] if reference else float("nan")
    print(f"target 1 (benchmark model, cosim within 5x of numba): {target:.2f}x -> "
          f"{'PASS' if target <= 5 else 'FAIL'}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"steps": STEPS, "step": H, "repeat": args.repeat, "variants": rows,
                                     "numba_first_call_s": compile_time,
                                     "cosim_compile_s": _COMPILED["first_s"]}, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
