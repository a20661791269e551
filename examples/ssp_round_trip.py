"""The paper exported as an SSP (one model-exchange FMU per block) and run for its whole 50 s
against the native diagram: the largest difference in c and the per-cycle RMS errors (README
"SSP"):

    cosim export-ssp diagrams/gierlak2019.yaml -o results/gierlak2019.ssp
    python examples/ssp_round_trip.py results/gierlak2019.ssp
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import cosim
from cosim.analysis.metrics import windowed_rms

ROOT = Path(__file__).resolve().parent.parent
CYCLES = [(5.0, 17.0), (19.0, 31.0), (33.0, 45.0)]  # as examples/gierlak2019_report.py


def main(ssp: str) -> None:
    t0 = time.perf_counter()
    with cosim.load(ssp) as diagram:
        exchanged = diagram.simulate()
    t1 = time.perf_counter()
    native = cosim.load(ROOT / "diagrams" / "gierlak2019.yaml").simulate()
    t2 = time.perf_counter()
    a = windowed_rms(exchanged.time, exchanged["controller.e"], CYCLES)
    b = windowed_rms(native.time, native["controller.e"], CYCLES)
    print(f"status {exchanged.status}; wall {t1 - t0:.1f} s (SSP) vs {t2 - t1:.1f} s (native)")
    print(f"max |c difference| over {native.time[-1]:g} s: {np.abs(exchanged['arm.c'] - native['arm.c']).max():.2g} m")
    print(f"per-cycle RMS [position, force], largest relative difference: {np.max(np.abs(a - b) / np.abs(b)):.2g}")


if __name__ == "__main__":
    main(sys.argv[1])
