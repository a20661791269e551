"""Start-up time of the command line and the package (issue #29), run by hand:

    python benchmarks/startup.py [--repeat 5] [--no-bytecode-cache]

Each figure is the median wall time of ``--repeat`` fresh processes (after one that is not
counted, which warms the compile cache, the file cache and the byte-code cache), as a user meets
it: ``import cosim``, ``cosim --help``, ``cosim check`` of the paper and ``cosim run`` of the paper
(50 s simulated, the compiled engine from its cache), beside ``import fmpy`` for scale.
``cosim run`` is timed with ``-v``: the time it says it spent writing the results (results.csv,
run.json) and the figures is reported on its own line, and the run's target is met by the rest
(start-up, loading, the cached engine and the simulation); the whole wall time is printed too,
and beside each wall time the processes' median CPU time (user + system), which another
program's work on a shared machine inflates less.

The processes write and read byte-code (``.pyc``) as Python does by default, in a folder of
their own (``PYTHONPYCACHEPREFIX``, so that no ``__pycache__`` lands in the tree), also where
the calling shell sets ``PYTHONDONTWRITEBYTECODE`` (this machine's agents do); an installed
package has its byte-code from pip. ``--no-bytecode-cache`` measures every module compiled from
source at every start instead. ``benchmarks/run.py`` prints them with the other targets.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAPER = str(ROOT / "diagrams" / "gierlak2019.yaml")
RUN = "cosim run diagrams/gierlak2019.yaml"
#: what ``cosim run -v`` says it spent writing: results and run.json, then the figures
_WRITING = re.compile(r"write \S+ and run\.json ([0-9.]+) s, \d+ figure\(s\) ([0-9.]+) s")


def _commands(out: str) -> dict[str, list[str]]:
    python = sys.executable
    script = Path(python).parent / "cosim"  # the console script a user types
    cosim = [str(script)] if script.is_file() else [python, "-m", "cosim.cli"]
    return {
        "python -c 'import fmpy' (for scale)": [python, "-c", "import fmpy"],
        "python -c 'import cosim'": [python, "-c", "import cosim"],
        "cosim --help": [*cosim, "--help"],
        "cosim check diagrams/gierlak2019.yaml": [*cosim, "check", PAPER],
        RUN: [*cosim, "run", PAPER, "--out", out, "--overwrite", "--no-progress", "-v"],
    }


def _environment(pycache: str | None) -> dict[str, str]:
    env = dict(os.environ)
    if pycache is None:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
        env.pop("PYTHONPYCACHEPREFIX", None)
    else:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = pycache
    return env


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def wall_times(command: list[str], repeat: int, env: dict[str, str] | None = None
               ) -> tuple[list[float], list[str], list[float]]:
    """Wall seconds, standard output and CPU seconds (user + system) of ``repeat`` fresh
    processes of ``command`` after one uncounted run."""
    times, outputs, cpu = [], [], []
    for k in range(repeat + 1):
        start, start_cpu = time.perf_counter(), _children_cpu()
        done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, env=env)
        elapsed = time.perf_counter() - start
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(command)} exited {done.returncode}: {done.stderr.strip()[-500:]}")
        if k:
            times.append(elapsed)
            outputs.append(done.stdout)
            cpu.append(_children_cpu() - start_cpu)
    return times, outputs, cpu


def _figure(times: list[float], cpu: list[float] | None = None) -> dict[str, float]:
    figure = {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times)}
    if cpu:  # less sensitive than wall time to a shared machine's other work (not to its caches)
        figure["median_cpu_s"] = statistics.median(cpu)
    return figure


def startup(repeat: int = 5, bytecode_cache: bool = True) -> dict[str, dict[str, float]]:
    """Median, min and max wall seconds of each command (see the module's docstring); for
    ``cosim run`` also the time it spent writing (``... writing results and figures``) and the
    wall time without it (``... without writing``, the figure its target applies to)."""
    with tempfile.TemporaryDirectory(prefix="cosim-startup-") as folder:
        env = _environment(str(Path(folder) / "pycache") if bytecode_cache else None)
        figures = {}
        for name, command in _commands(str(Path(folder) / "r")).items():
            times, outputs, cpu = wall_times(command, repeat, env)
            figures[name] = _figure(times, cpu)
            if name == RUN:
                writing = [sum(float(v) for v in _WRITING.search(out).groups()) for out in outputs]
                figures[f"{RUN} writing results and figures"] = _figure(writing)
                figures[f"{RUN} without writing"] = _figure([t - w for t, w in zip(times, writing)])
    return figures


TARGETS = {"python -c 'import cosim'": 0.3, "cosim --help": 0.3, "cosim check diagrams/gierlak2019.yaml": 0.5,
           f"{RUN} without writing": 1.5}


def report(figures: dict[str, dict[str, float]]) -> list[str]:
    lines = []
    for name, figure in figures.items():
        target = TARGETS.get(name)
        verdict = "" if target is None else f"target {target:g} s: {'PASS' if figure['median_s'] <= target else 'FAIL'}"
        cpu = f", cpu {figure['median_cpu_s']:.2f}" if "median_cpu_s" in figure else ""
        spread = f"min {figure['min_s']:.2f}, max {figure['max_s']:.2f}{cpu}"
        lines.append(f"  {name:58} {figure['median_s']:6.2f} s ({spread})  {verdict}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--no-bytecode-cache", action="store_true",
                        help="compile every module from source at every start (PYTHONDONTWRITEBYTECODE=1)")
    args = parser.parse_args()
    cached = not args.no_bytecode_cache
    print(f"median of {args.repeat} fresh processes, byte-code {'cached' if cached else 'compiled at every start'}"
          f" (load average {os.getloadavg()[0]:.1f}: the machine may be shared)")
    print("\n".join(report(startup(args.repeat, cached))))


if __name__ == "__main__":
    main()
