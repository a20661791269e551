"""Benchmark: exporting the paper's closed loop as one FMU (issue #17, point 3), as a user runs it.

    python benchmarks/export_speed.py [--repeat 3]

Each export is a fresh ``cosim export-fmu`` process (imports, sympy, the C compile: all of it
counted), the five blocks arm, surface, motion, force, controller; and, for comparison, the plant
alone (arm, surface) and the plant with end-point stiction (``diagrams/stick_slip.yaml``).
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
EXPORTS = {
    "closed loop (arm, surface, motion, force, controller)":
        ("gierlak2019.yaml", "arm,surface,motion,force,controller"),
    "plant (arm, surface)": ("gierlak2019.yaml", "arm,surface"),
    "plant with end-point stiction (stick_slip.yaml)": ("stick_slip.yaml", "arm,surface"),
}


def export_seconds(diagram: str, blocks: str, repeat: int) -> list[float]:
    """Wall seconds of ``repeat`` fresh ``cosim export-fmu`` processes."""
    times = []
    with tempfile.TemporaryDirectory() as folder:
        for k in range(repeat):
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "cosim.cli", "export-fmu", str(ROOT / "diagrams" / diagram),
                            "--blocks", blocks, "-o", str(Path(folder) / f"x{k}.fmu")], check=True,
                           capture_output=True, cwd=ROOT)
            times.append(time.perf_counter() - start)
    return times


def export_speed(repeat: int) -> dict:
    out = {}
    print("\n[17c] FMU export, a fresh `cosim export-fmu` process each (min / median of "
          f"{repeat}):")
    for name, (diagram, blocks) in EXPORTS.items():
        times = export_seconds(diagram, blocks, repeat)
        out[name] = {"min_s": min(times), "median_s": statistics.median(times)}
        print(f"  {name:58} {min(times):6.2f} s / {statistics.median(times):6.2f} s")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    export_speed(parser.parse_args().repeat)


if __name__ == "__main__":
    main()
