from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DIAGRAMS = ROOT / "diagrams"

#: x' = 3000 x from x = 1: overflows to inf within the first second
UNSTABLE_DIAGRAM = """
diagram: unstable
blocks:
  plant: {type: StateSpace, params: {A: [[3000.0]], B: [[0.0]], C: [[1.0]], x0: [1.0]}}
  src: {type: Constant, params: {value: 0.0}}
connections: [[src.y, plant.u]]
simulation: {t_end: 1.0, step: 0.001}
"""


@pytest.fixture(autouse=True, scope="session")
def compiled_cache(tmp_path_factory):
    """Compiled diagrams go to a fresh cache: the tests build them, and leave ~/.cache alone."""
    import os

    previous = os.environ.get("COSIM_CACHE")
    os.environ["COSIM_CACHE"] = str(tmp_path_factory.mktemp("cosim_cache"))
    yield
    if previous is None:
        os.environ.pop("COSIM_CACHE", None)
    else:
        os.environ["COSIM_CACHE"] = previous


@pytest.fixture
def diagram_file(tmp_path):
    """Write YAML text to a file and return its path."""

    def write(text: str, name: str = "diagram.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write
