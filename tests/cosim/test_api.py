"""The API a script needs is on ``cosim`` itself, as the docs list it (docs/architecture.md)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import cosim
import fmu.exporting.export
from tests.conftest import DIAGRAMS

README = Path(__file__).resolve().parents[2] / "docs" / "architecture.md"  # the README's "Layout" before


def test_every_name_the_docs_put_on_cosim_is_there():
    text = " ".join(README.read_text().split())
    listed = text.partition("The API a script needs is on `cosim` itself:")[2].partition(". ")[0]
    names = re.findall(r"`cosim\.(\w+)`", listed)
    assert "export_fmu" in names and len(names) >= 6
    missing = [name for name in names if not hasattr(cosim, name)]
    assert not missing


def test_cosim_export_fmu_writes_an_fmu_that_runs_as_the_block_did(tmp_path):
    assert cosim.export_fmu is fmu.exporting.export.export_fmu
    native = cosim.load(DIAGRAMS / "spring_mass.yaml")
    out = cosim.export_fmu(native, ["plant"], tmp_path / "plant.fmu", interfaces=("cs",))
    swapped = cosim.load_text(f"""
diagram: spring_mass_fmu
blocks:
  plant: {{type: fmu, path: {Path(out).as_posix()}}}
  force: {{type: Step, params: {{t_step: 1.0, final: 2.0}}}}
connections: [[force.y, plant.u]]
simulation: {{t_end: 0.5, step: 0.001}}
""")
    ours, theirs = native.simulate(t_end=0.5), swapped.simulate()
    assert theirs.status == "completed"
    assert abs(ours["plant.y"].ravel() - theirs["plant.y"].ravel()).max() < 1e-9
    with pytest.raises(cosim.ExportError, match="no blocks selected"):
        cosim.export_fmu(native, [], tmp_path / "none.fmu")
