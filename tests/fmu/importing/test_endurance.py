"""1,000 load-simulate-free cycles of a small FMU in one process: no crash, no unbounded growth
(users of other masters report crashes after about a thousand runs, which breaks sweeps)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import cosim


def _rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _open_files() -> set[str]:
    out = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            out.add(os.readlink(f"/proc/self/fd/{fd}"))
        except OSError:
            pass
    return out


def test_a_thousand_load_simulate_free_cycles(fmus, fmu_diagram, tmp_path, monkeypatch):
    path = fmu_diagram(f"""
diagram: endurance
blocks:
  plant: {{type: fmu, path: {fmus["msd"]}, interface: INTERFACE}}
  force: {{type: Step, params: {{t_step: 0.005, final: 1.0}}}}
connections: [[force.y, plant.F]]
simulation: {{t_end: 0.01, step: 0.001}}
""")
    text = Path(path).read_text()
    # this process's extractions in a folder of its own (another xdist worker's FMUs come and go in /tmp)
    own = tmp_path / "tmp"
    own.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(own))
    samples = {}
    for cycle in range(1000):
        Path(path).write_text(text.replace("INTERFACE", "me" if cycle % 2 else "cs"))
        with cosim.load(path) as diagram:
            result = diagram.simulate()
        assert result.status == "completed", result.message
        if cycle in (99, 999):
            samples[cycle] = (_rss_mib(), _open_files())
    (rss_100, files_100), (rss_1000, files_1000) = samples[99], samples[999]
    assert rss_1000 - rss_100 < 16.0, (rss_100, rss_1000)
    assert len(files_1000) <= len(files_100), files_1000 - files_100
    assert not list(own.glob("cosim-fmu-*"))
    print(f"RSS after 100 cycles {rss_100:.1f} MiB, after 1000 {rss_1000:.1f} MiB; "
          f"open files {len(files_100)} -> {len(files_1000)}")
