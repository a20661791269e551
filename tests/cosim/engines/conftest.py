"""What the engines' step-control tests share: a lightly damped plant, native and as a
co-simulation FMU, in a loop with a native gain."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

import cosim
from fmu.exporting.export import export_fmu

#: a lightly damped plant as a co-simulation FMU in a loop with a native gain, driven by a sine
LOOP = """
diagram: coupled
blocks:
  wave: {type: Sine, params: {frequency_hz: 2.0, amplitude: 3.0}}
  error: {type: Sum, params: {signs: "+-"}}
  feedback: {type: Gain, params: {k: 20.0}}
  plant: PLANT
connections: [[wave.y, error.u1], [plant.y, feedback.u], [feedback.y, error.u2], [error.y, plant.u]]
simulation: {t_end: 2.0, step: 0.01}
"""
NATIVE = "{type: StateSpace, params: {A: [[0, 1], [-40.0, -0.4]], B: [[0], [1]], C: [[1, 0]], x0: [0.1, 0]}}"


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory):
    """The plant as a co-simulation FMU (RK4 sub-steps of 0.1 ms inside)."""
    out = tmp_path_factory.mktemp("plant") / "plant.fmu"
    with cosim.load_text(LOOP.replace("PLANT", NATIVE)) as diagram:
        export_fmu(diagram, ["plant"], out, interfaces=("cs",), solver_step=1e-4)
    return out


def with_capability_off(fmu: Path, out: Path, flag: str) -> Path:
    """A copy of ``fmu`` at ``out`` whose modelDescription.xml says ``flag="false"`` (a capability
    the binary still has: what a master does when an FMU declares it lacks it)."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(out, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(f'{flag}="true"'.encode(), f'{flag}="false"'.encode())
            target.writestr(item, data)
    return out
