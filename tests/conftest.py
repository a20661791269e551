from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DIAGRAMS = ROOT / "diagrams"


@pytest.fixture
def diagram_file(tmp_path):
    """Write YAML text to a file and return its path."""

    def write(text: str, name: str = "diagram.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write
