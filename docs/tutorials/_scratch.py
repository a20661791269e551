"""The tutorials' first (hidden) cell: work in a scratch folder laid out like the repository.

The notebooks run where the site is built (``tests/test_docs.py`` builds it into a temporary
folder); what their commands write (``results/...``) goes to a fresh temporary folder holding
links to the checkout's ``diagrams/`` (each file), ``examples/`` and ``docs/``, never into the checkout.
Their ``%%bash`` cells stop at the first command that fails (``set -e`` through ``BASH_ENV``),
and the cell then fails the build.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def enter() -> Path:
    folder = Path(tempfile.mkdtemp(prefix="cosim-tutorial-"))
    for name in ("examples", "docs"):
        (folder / name).symlink_to(ROOT / name)
    # a folder of links, not a link: ``diagrams/../results`` (the FMU-plant diagram's FMU) is here
    (folder / "diagrams").mkdir()
    for entry in (ROOT / "diagrams").iterdir():
        (folder / "diagrams" / entry.name).symlink_to(entry)
    strict = folder / ".bash_env"
    strict.write_text("set -euo pipefail\n")
    os.environ["BASH_ENV"] = str(strict)
    # the cosim command of the Python running the notebook, activated or not
    os.environ["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])
    os.environ.setdefault("MPLBACKEND", "Agg")
    os.chdir(folder)
    return folder
