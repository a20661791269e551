"""Benchmark: the FMU-plant scenario with the plant as a model-exchange FMU (issue #17, point 1),
against the native compiled diagram, side by side in one run.

    PYTHONPATH=. python benchmarks/me_plant.py [--repeat 3]

Two plants, both exported from diagrams/gierlak2019.yaml: with the plant's sgn at every stage (no
event indicators: the compiled loop integrates the FMU through its entry points) and with its
switches as event indicators (the default export: the interpreted master locates them).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import cosim
from fmu.exporting.export import export_fmu

ROOT = Path(__file__).resolve().parent.parent
SIGN = ["arm.zero_crossings=false", "surface.zero_crossings=false"]


def _fastest(function, repeat: int) -> tuple[float, object]:
    times, value = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - start)
    return min(times), value


def me_plant(repeat: int) -> dict:
    folder = Path(tempfile.mkdtemp(prefix="cosim_me_"))
    sign_fmu = export_fmu(cosim.load(ROOT / "diagrams" / "gierlak2019.yaml", SIGN), ["arm", "surface"],
                          folder / "sign.fmu")
    events_fmu = export_fmu(cosim.load(ROOT / "diagrams" / "gierlak2019.yaml"), ["arm", "surface"],
                            folder / "events.fmu")
    native = cosim.load(ROOT / "diagrams" / "gierlak2019.yaml", SIGN)
    native.simulate(t_end=0.001)  # compiled (or from the disk cache) outside the timing
    out: dict = {}
    with cosim.load(ROOT / "diagrams" / "gierlak2019_fmu_plant.yaml", [f"plant.path={sign_fmu}"]) as diagram:
        diagram.simulate(t_end=0.001)
        times_fmu, times_native = [], []
        for _ in range(repeat):  # alternating: both see the same machine
            t_fmu, result = _fastest(diagram.simulate, 1)
            t_native, reference = _fastest(native.simulate, 1)
            times_fmu.append(t_fmu)
            times_native.append(t_native)
        out["sign_plant_s"], out["native_s"] = min(times_fmu), min(times_native)
        out["ratio"] = out["sign_plant_s"] / out["native_s"]
        out["engine"] = f"{result.info['engine']}, {result.info.get('external_blocks_stepped_by')}"
        first = result.time <= 3.0
        out["c_vs_native_first_3s"] = float(np.max(np.abs(result["plant.c"][first] - reference["arm.c"][first])))
        python, _ = _fastest(lambda: diagram.simulate(engine="interpreted"), 1)
        out["sign_plant_interpreted_s"] = python
    with cosim.load(ROOT / "diagrams" / "gierlak2019_fmu_plant.yaml", [f"plant.path={events_fmu}"]) as diagram:
        out["events_plant_s"], result = _fastest(diagram.simulate, 1)
        out["events_engine"] = result.info["engine"]
    print(f"\n[17a] FMU-plant scenario, plant as model exchange, 50 s (fastest of {repeat}, alternating with native "
          f"runs): sgn-at-stages plant {out['sign_plant_s']:.3f} s ({out['engine']}) vs native compiled "
          f"{out['native_s']:.3f} s -> {out['ratio']:.2f}x (c vs native over 3 s {out['c_vs_native_first_3s']:.1e} m; "
          f"the same under the interpreted master {out['sign_plant_interpreted_s']:.2f} s); the default plant with "
          f"event indicators {out['events_plant_s']:.2f} s ({out['events_engine']})")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    me_plant(parser.parse_args().repeat)


if __name__ == "__main__":
    main()
