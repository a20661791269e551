from __future__ import annotations

import pytest

from tests.fmu.models import build_all, build_fmi3


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """Every test FMU, compiled once per test session: key -> path."""
    folder = tmp_path_factory.mktemp("fmus")
    return {**build_all(folder), **build_fmi3(folder)}


@pytest.fixture
def fmu_diagram(tmp_path):
    """Write a diagram next to the tests' FMUs' paths (absolute) and return its path."""

    def write(text: str) -> str:
        path = tmp_path / "diagram.yaml"
        path.write_text(text)
        return str(path)

    return write
