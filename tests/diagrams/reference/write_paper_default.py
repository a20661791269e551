"""Write gierlak2019_paper_default.csv: the paper's default run (compiled engine) at every second.

    python tests/diagrams/reference/write_paper_default.py "why it was rewritten"

Run only where a change is meant to move the paper's numbers, and say so in the commit: the
test compares every signal bit for bit (the loop amplifies one changed rounding to 0.5 mm by 20 s).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

import cosim

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]


def main() -> None:
    why = sys.argv[1] if len(sys.argv) > 1 else "rewritten"
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    result = cosim.load(ROOT / "diagrams" / "gierlak2019.yaml").simulate(engine="compiled")
    assert result.status == "completed", result.message
    rows = np.arange(0, len(result.time), 1000)
    table = np.column_stack([result.time[rows], result.data[rows]])
    header = ("# diagrams/gierlak2019.yaml as the paper has it, compiled engine, every 1000th sample (1 s), %.17g:\n"
              f"# written on top of commit {commit}: {why}\n" + ",".join(["time", *result.columns]))
    np.savetxt(HERE / "gierlak2019_paper_default.csv", table, delimiter=",", header=header, comments="", fmt="%.17g")


if __name__ == "__main__":
    main()
