"""Benchmark: the FMU-plant scenario with the plant as a model-exchange FMU (issue #17, point 1),
against the native compiled diagram, side by side in one run; and the plant as an FMI 3.0
co-simulation FMU against the FMI 2.0 one.

    PYTHONPATH=. python benchmarks/me_plant.py [--repeat 3]

Two plants, both exported from diagrams/gierlak2019.yaml: the default (the plant's switches as
event indicators, located by the compiled loop; against the native diagram, whose switches are
located too) and with the plant's sgn at every stage (no indicators; against the native diagram
with the same setting). The compiled loop integrates both through the FMU's entry points.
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


def _seconds(function) -> tuple[float, object]:
    start = time.perf_counter()
    value = function()
    return time.perf_counter() - start, value


def _pair(fmu: Path, overrides: list[str], repeat: int) -> dict:
    """The FMU-plant scenario and the native one, fastest of ``repeat`` runs each, alternating."""
    native = cosim.load(ROOT / "diagrams" / "gierlak2019.yaml", overrides)
    native.simulate(t_end=0.001)  # compiled (or from the disk cache) outside the timing
    with cosim.load(ROOT / "diagrams" / "gierlak2019_fmu_plant.yaml", [f"plant.path={fmu}"]) as diagram:
        diagram.simulate(t_end=0.001)
        fmu_times, native_times = [], []
        for _ in range(repeat):
            seconds, result = _seconds(diagram.simulate)
            fmu_times.append(seconds)
            seconds, reference = _seconds(native.simulate)
            native_times.append(seconds)
        interpreted, check = _seconds(lambda: diagram.simulate(engine="interpreted"))
    first = result.time <= 3.0
    return {"fmu_s": min(fmu_times), "native_s": min(native_times), "ratio": min(fmu_times) / min(native_times),
            "engine": f"{result.info['engine']}, {result.info.get('external_blocks_stepped_by')}",
            "events": result.info.get("events", 0), "interpreted_s": interpreted,
            "equals_interpreted": bool(np.array_equal(result.data, check.data)),
            "c_vs_native_first_3s": float(np.max(np.abs(result["plant.c"][first] - reference["arm.c"][first])))}


def me_plant(repeat: int) -> dict:
    folder = Path(tempfile.mkdtemp(prefix="cosim_me_"))
    paper = ROOT / "diagrams" / "gierlak2019.yaml"
    out = {"default": _pair(export_fmu(cosim.load(paper), ["arm", "surface"], folder / "events.fmu"), [], repeat),
           "sign_at_stages": _pair(export_fmu(cosim.load(paper, SIGN), ["arm", "surface"], folder / "sign.fmu"),
                                   SIGN, repeat)}
    print(f"\n[17a] FMU-plant scenario, plant as model exchange, 50 s (fastest of {repeat}, alternating with native):")
    for name, r in out.items():
        print(f"  {name:15} FMU plant {r['fmu_s']:.3f} s ({r['engine']}, {r['events']} events) vs native compiled "
              f"{r['native_s']:.3f} s -> {r['ratio']:.2f}x; == interpreted engine ({r['interpreted_s']:.1f} s) bit for "
              f"bit: {r['equals_interpreted']}; c vs native over 3 s {r['c_vs_native_first_3s']:.1e} m")
    out["ratio"] = out["default"]["ratio"]
    return out


def fmi3_cs_plant(repeat: int) -> dict:
    """The plant as an FMI 3.0 co-simulation FMU against FMI 2.0, 50 s, fastest of ``repeat``, alternating."""
    folder = Path(tempfile.mkdtemp(prefix="cosim_fmi3_"))
    paper = cosim.load(ROOT / "diagrams" / "gierlak2019.yaml", SIGN)
    runs: dict = {}
    diagrams = {version: cosim.load(ROOT / "diagrams" / "gierlak2019_fmu_plant.yaml", [
        f"plant.path={export_fmu(paper, ['arm', 'surface'], folder / f'plant{version}.fmu', fmi_version=version)}",
        "plant.interface=cs"]) for version in (2, 3)}
    for diagram in diagrams.values():
        diagram.simulate(t_end=0.001)
    times: dict = {2: [], 3: []}
    for _ in range(repeat):
        for version, diagram in diagrams.items():
            seconds, runs[version] = _seconds(diagram.simulate)
            times[version].append(seconds)
    for diagram in diagrams.values():
        diagram.close()
    out = {"fmi2_s": min(times[2]), "fmi3_s": min(times[3]), "ratio": min(times[3]) / min(times[2]),
           "stepped_by": runs[3].info.get("external_blocks_stepped_by"),
           "equal": bool(np.array_equal(runs[2].data, runs[3].data))}
    print(f"\n[17b] plant as a co-simulation FMU, 50 s: FMI 3.0 {out['fmi3_s']:.3f} s (stepped by the "
          f"{out['stepped_by']}) vs FMI 2.0 {out['fmi2_s']:.3f} s -> {out['ratio']:.2f}x; equal: {out['equal']}")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    repeat = parser.parse_args().repeat
    me_plant(repeat)
    fmi3_cs_plant(repeat)


if __name__ == "__main__":
    main()
