"""Our SSPs in OMSimulator (``OMSIMULATOR=path/to/OMSimulator``, built with
``../shared/tools/build-omsimulator.sh``; without it the tests skip). OMSimulator decides each
system's kind from its own annotation only: model-exchange components a strongly coupled system
under CVODE at the tolerance the annotation states, co-simulation ones a weakly coupled system at
our step. Run through its scripting API (``oms_importFile``, which keeps the SSD's settings) and
its command line (which sets its own default tolerance, 1e-4, over them)."""

from __future__ import annotations

import csv
import os
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

import cosim
from cosim.ssp.exporting import export_ssp
from tests.conftest import DIAGRAMS

OMSIMULATOR = os.environ.get("OMSIMULATOR")
pytestmark = pytest.mark.skipif(not OMSIMULATOR, reason="OMSIMULATOR=path/to/OMSimulator is not set")
T_END = 3.0


def _read(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    with open(path) as stream:
        reader = csv.reader(stream)
        header = [h.strip().strip('"') for h in next(reader)]
        data = np.array([[float(x) for x in row] for row in reader])
    return data[:, 0], {h: data[:, k] for k, h in enumerate(header)}


def _scripted(ssp: Path, tmp_path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """OMSimulator's Lua API: import, simulate to T_END, the result file."""
    result = tmp_path / f"{ssp.stem}_oms.csv"
    script = tmp_path / f"{ssp.stem}.lua"
    script.write_text(f'model = oms_importFile("{ssp}")\noms_setResultFile(model, "{result}")\n'
                      f"oms_setStopTime(model, {T_END})\noms_instantiate(model)\noms_initialize(model)\n"
                      "oms_simulate(model)\noms_terminate(model)\noms_delete(model)\n")
    done = subprocess.run([OMSIMULATOR, str(script)], capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert done.returncode == 0 and "error" not in done.stdout.lower(), done.stdout[-2000:]
    return _read(result)


def _at(times: np.ndarray, theirs: np.ndarray, ours_time: np.ndarray) -> np.ndarray:
    """Their value at our times (the last row at a time OMSimulator records twice: after an event)."""
    index = np.searchsorted(times, ours_time + 1e-12, side="right") - 1
    return theirs[index]


@pytest.mark.parametrize("implementation, kind, tolerance", [("me", "VariableStepSolver", 1e-7),
                                                              ("cs", "FixedStepMaster", 1e-12)])
def test_the_spring_mass_ssp_runs_in_omsimulator_as_here(tmp_path, implementation, kind, tolerance):
    with cosim.load(DIAGRAMS / "spring_mass.yaml") as diagram:
        native = diagram.simulate(t_end=T_END)
        ssp = export_ssp(diagram, tmp_path / f"spring_mass_{implementation}.ssp", implementation=implementation)
    with zipfile.ZipFile(ssp) as archive:
        ssd = etree.fromstring(archive.read("SystemStructure.ssd"))
    first = ssd.find("{*}System/{*}Annotations/{*}Annotation")
    assert first.get("type") == "org.openmodelica" and first.find(f".//{{*}}{kind}") is not None
    times, theirs = _scripted(ssp, tmp_path)
    assert times[-1] == pytest.approx(T_END)
    plant = next(v for k, v in theirs.items() if k.endswith(".plant.y"))
    # model exchange: CVODE at 1e-10 against our RK4 at 1 ms; co-simulation: the same FMU calls
    assert np.max(np.abs(_at(times, plant, native.time) - native["plant.y"])) < tolerance


def test_the_papers_ssp_runs_in_omsimulator_from_its_command_line(tmp_path):
    """The issue's command: `cosim export-ssp diagrams/gierlak2019.yaml -o paper.ssp`,
    `OMSimulator paper.ssp --stopTime=3`. Measured: c within 7.3e-4 m of ours at 3 s, 1.7e-6 m
    over the first 0.5 s (its tolerance 1e-4; KINSol reports failures on the arm-surface-controller
    loop and goes on)."""
    with cosim.load(DIAGRAMS / "gierlak2019.yaml") as diagram:
        native = diagram.simulate(t_end=T_END)
        ssp = export_ssp(diagram, tmp_path / "paper.ssp")
    result = tmp_path / "paper_cli.csv"
    done = subprocess.run([OMSIMULATOR, str(ssp), f"--stopTime={T_END}", f"--resultFile={result}"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:]
    times, theirs = _read(result)
    assert times[-1] == pytest.approx(T_END)
    c = _at(times, theirs["gierlak2019.gierlak2019.arm.c[1]"], native.time)
    early = native.time <= 0.5
    assert np.max(np.abs(c[early] - native["arm.c"][early, 0])) < 1e-5
    assert np.max(np.abs(c - native["arm.c"][:, 0])) < 2e-3
