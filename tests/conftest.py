from __future__ import annotations

import os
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


#: the mass-spring-damper driven by a force written in plain Python (no symbolic form)
PYTHON_BLOCK_DIAGRAM = """
diagram: python_force
blocks:
  force: {type: "tests.cosim.plugin_blocks:ForceSource", params: {force: 2.0}}
  plant: {type: StateSpace, params: {A: [[0, 1], [-40.0, -0.4]], B: [[0], [1]], C: [[1, 0]], x0: [0.1, 0]}}
connections: [[force.f, plant.u]]
simulation: {t_end: 2.0, step: 0.001}
"""


@pytest.fixture(autouse=True, scope="session")
def compiled_cache(tmp_path_factory):
    """Compiled diagrams go to a fresh cache of this test session, which the xdist workers share
    (its writes are atomic renames): the tests build them once, and leave ~/.cache alone."""
    previous = os.environ.get("COSIM_CACHE")
    base = tmp_path_factory.getbasetemp()
    shared = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "cosim_cache_session"
    shared.mkdir(exist_ok=True)
    os.environ["COSIM_CACHE"] = str(shared)
    yield
    if previous is None:
        os.environ.pop("COSIM_CACHE", None)
    else:
        os.environ["COSIM_CACHE"] = previous


def built_once(tmp_path_factory, name: str, build) -> Path:
    """``build(path)`` run by one xdist worker of the session, the others waiting for it and then
    taking its file (an FMU several modules' tests read): ``path`` under the session's shared
    base folder, guarded by a lock file."""
    import fcntl

    base = tmp_path_factory.getbasetemp()
    shared = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "built_once"
    shared.mkdir(exist_ok=True)
    path = shared / name
    with open(shared / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not path.exists():
            build(path)
    return path


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch) -> Path:
    """A cache of generated code of this test's own: what it compiles, it compiles itself."""
    folder = tmp_path / "cosim_cache"
    monkeypatch.setenv("COSIM_CACHE", str(folder))
    return folder


@pytest.fixture
def diagram_file(tmp_path):
    """Write YAML text to a file and return its path."""

    def write(text: str, name: str = "diagram.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write
