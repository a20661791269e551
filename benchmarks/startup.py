"""Start-up time of the command line and the package (issue #29), run by hand:

    python benchmarks/startup.py [--repeat 5]

Each figure is the median wall time of ``--repeat`` fresh processes (after one that is not
counted, which warms the compile cache and the file cache), as a user meets it: ``import
cosim``, ``cosim --help``, ``cosim check`` of the paper and ``cosim run`` of the paper (20 s, its
results and figures written), beside ``import fmpy`` for scale. ``benchmarks/run.py`` prints them
with the other targets.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAPER = str(ROOT / "diagrams" / "gierlak2019.yaml")


def _commands(out: str) -> dict[str, list[str]]:
    python = sys.executable
    script = Path(python).parent / "cosim"  # the console script a user types
    cosim = [str(script)] if script.is_file() else [python, "-m", "cosim.cli"]
    return {
        "python -c 'import fmpy' (for scale)": [python, "-c", "import fmpy"],
        "python -c 'import cosim'": [python, "-c", "import cosim"],
        "cosim --help": [*cosim, "--help"],
        "cosim check diagrams/gierlak2019.yaml": [*cosim, "check", PAPER],
        "cosim run diagrams/gierlak2019.yaml": [*cosim, "run", PAPER, "--out", out, "--overwrite", "--no-progress"],
    }


def wall_times(command: list[str], repeat: int) -> list[float]:
    """Wall seconds of ``repeat`` fresh processes of ``command`` after one uncounted run."""
    times = []
    for k in range(repeat + 1):
        start = time.perf_counter()
        done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
        elapsed = time.perf_counter() - start
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(command)} exited {done.returncode}: {done.stderr.strip()[-500:]}")
        if k:
            times.append(elapsed)
    return times


def startup(repeat: int = 5) -> dict[str, dict[str, float]]:
    """Median, min and max wall seconds of each command (see the module's docstring)."""
    with tempfile.TemporaryDirectory(prefix="cosim-startup-") as folder:
        figures = {}
        for name, command in _commands(str(Path(folder) / "r")).items():
            times = wall_times(command, repeat)
            figures[name] = {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times)}
    return figures


TARGETS = {"python -c 'import cosim'": 0.3, "cosim --help": 0.3, "cosim check diagrams/gierlak2019.yaml": 0.5,
           "cosim run diagrams/gierlak2019.yaml": 1.5}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    for name, figure in startup(args.repeat).items():
        target = TARGETS.get(name)
        verdict = "" if target is None else f"target {target:g} s: {'PASS' if figure['median_s'] <= target else 'FAIL'}"
        print(f"  {name:42} {figure['median_s']:6.2f} s (min {figure['min_s']:.2f}, max {figure['max_s']:.2f})"
              f"  {verdict}")


if __name__ == "__main__":
    main()
