"""Issue #25's speed targets: the paper's default (end-point stiction, its algebraic loop solved at
every point) and the paper with a 1 kHz digital controller (exact friction: the end point sticks
between samples), compiled, 50 s at 1 ms, against the runs that stood for them before:

* in this checkout, the same diagrams without the end point's stiction (``surface.stiction=false
  arm.tip_dynamics=false``: the physics before, on today's runtime) and the sampled run with the
  plant's sgn at every stage (how the sampled controller ran before: with exact friction it
  stopped at 2.284 s);
* with ``--against DIR`` also in another checkout (an older commit), the same cases run there in
  a subprocess, alternating with ours: ``git worktree add /tmp/before 7869203 && python
  benchmarks/held_inputs.py --against /tmp/before``.

Each figure is the fastest of ``--runs`` simulations after one that compiles (load and compile
excluded: ``Result.wall_time``), the two sides alternating round by round.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SIGN = ["arm.zero_crossings=false", "surface.zero_crossings=false"]
CASES = {
    "paper default": ([], ["surface.stiction=false", "arm.tip_dynamics=false"]),
    "sampled 1 ms": (["controller.sample_time=0.001"], ["controller.sample_time=0.001", *SIGN]),
}
BEFORE = {"paper default": [], "sampled 1 ms": ["controller.sample_time=0.001", *SIGN]}  # what ran 50 s then

TIMER = """
import json, sys
import cosim
overrides, runs = json.loads(sys.argv[1]), int(sys.argv[2])
diagram = cosim.load("diagrams/gierlak2019.yaml", overrides)
diagram.simulate(engine="compiled", t_end=0.01)
times = []
for _ in range(runs):
    result = diagram.simulate(engine="compiled")
    times.append(result.wall_time)
print(json.dumps({"s": min(times), "status": result.status, "t_end": float(result.time[-1]),
                  "events": result.info.get("events")}))
"""


def timed(checkout: Path, overrides: list[str], runs: int) -> dict:
    """The fastest of ``runs`` 50 s simulations of the paper with ``overrides``, in ``checkout``."""
    done = subprocess.run([sys.executable, "-c", TIMER, json.dumps(overrides), str(runs)], cwd=checkout,
                          capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(checkout)}, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="simulations per round and side")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--against", type=Path, help="another checkout to time the cases in, side by side")
    args = parser.parse_args()
    sides = {"now": (ROOT, 0), "now, as before": (ROOT, 1)}
    if args.against:
        sides["--against"] = (args.against.resolve(), None)
    best: dict[tuple[str, str], dict] = {}
    for _ in range(args.rounds):
        for case, pair in CASES.items():
            for side, (checkout, which) in sides.items():
                overrides = BEFORE[case] if which is None else pair[which]
                figure = timed(checkout, overrides, args.runs)
                key = (case, side)
                if key not in best or figure["s"] < best[key]["s"]:
                    best[key] = figure
    print(f"the paper, 50 s at 1 ms, compiled; fastest of {args.rounds} x {args.runs} runs per figure")
    for case in CASES:
        now = best[(case, "now")]
        print(f"\n{case}: now {now['s']:.3f} s ({now['status']} at {now['t_end']:g} s, {now['events']} events)")
        for side in list(sides)[1:]:
            other = best[(case, side)]
            overrides = BEFORE[case] if sides[side][1] is None else CASES[case][1]
            print(f"  {side} ({' '.join(overrides) or 'the default'}): {other['s']:.3f} s ({other['status']} at "
                  f"{other['t_end']:g} s, {other['events']} events); ratio now / that {now['s'] / other['s']:.2f}")


if __name__ == "__main__":
    main()
