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
    index = np.searchsorted(times, ours_time + 1e-9, side="right") - 1  # its times are sums of steps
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


def _cli(ssp: Path, tmp_path: Path, *options: str) -> tuple[np.ndarray, dict[str, np.ndarray], str]:
    """``OMSimulator ssp --stopTime=3 options``: its result and what it printed."""
    result = tmp_path / f"{ssp.stem}_cli.csv"
    done = subprocess.run([OMSIMULATOR, str(ssp), f"--stopTime={T_END}", f"--resultFile={result}", *options],
                          capture_output=True, text=True, cwd=tmp_path, timeout=900)
    assert done.returncode == 0, done.stdout[-2000:]
    return (*_read(result), done.stdout)


def _theirs(columns: dict[str, np.ndarray], signal: str) -> np.ndarray:
    """OMSimulator's column of our signal ``block.port`` or ``block.port[i]`` (it counts from 1)."""
    name, _, index = signal.partition("[")
    name = f"{name}[{int(index.rstrip(']')) + 1}]" if index else name
    return next(v for k, v in columns.items() if k.endswith(f".{name}"))


def test_the_papers_model_exchange_ssp_runs_in_omsimulator_as_here_until_the_end_point_breaks_away(tmp_path):
    """The issue's command at CVODE's tolerance 1e-10: `cosim export-ssp diagrams/gierlak2019.yaml
    -o paper.ssp`, `OMSimulator paper.ssp --stopTime=3 --tolerance=1e-10`. OMSimulator's strongly
    coupled system passes values between FMUs at the end of each of its steps only (the maximum
    step the SSD gives it, a tenth of ours by default), so its result carries that coupling error
    (first order: 1.2e-6 m at our step, 1.3e-7 m at a tenth) and it finds the events whose
    indicators read inputs on that grid: the end point's break-away at 2.2353 s lands at 2.2355 s
    there, and the sliding after it differs by up to 1.6e-4 m by 3 s. Its KINSol reports failures
    (flag -7) on the arm-surface-controller loop and goes on; nothing else is an error."""
    with cosim.load(DIAGRAMS / "gierlak2019.yaml") as diagram:
        native = diagram.simulate(t_end=T_END)
        ssp = export_ssp(diagram, tmp_path / "paper.ssp")
    times, theirs, printed = _cli(ssp, tmp_path, "--tolerance=1e-10")
    assert times[-1] == pytest.approx(T_END)
    errors = [line for line in printed.splitlines() if line.startswith("error:")]
    assert all("KINSol" in line or "KINSOL" in line for line in errors), errors
    before = native.time <= 2.2  # before the first break-away (our event log: 2.2353 s)
    for signal, bound in (("arm.c[0]", 3e-7), ("arm.c[1]", 3e-7), ("surface.F_n", 5e-4)):
        ours = native[signal.partition("[")[0]]
        ours = ours[:, int(signal[-2])] if "[" in signal else ours
        difference = np.abs(_at(times, _theirs(theirs, signal), native.time) - ours)
        assert np.max(difference[before]) < bound, signal  # measured 1.3e-7 m, 2.0e-7 m, 2.6e-4 N
    assert np.max(np.abs(_at(times, _theirs(theirs, "arm.c[0]"), native.time) - native["arm.c"][:, 0])) < 1e-3


def test_the_papers_co_simulation_ssp_runs_in_omsimulator_as_here_under_the_same_coupling(tmp_path):
    """`cosim export-ssp diagrams/gierlak2019.yaml --group plant=arm,surface --implementation
    cs`: OMSimulator's weakly coupled master steps every FMU from the inputs at t_k and then
    solves the loops between their outputs and inputs at t_k+1 (the contact force the plant
    feeds through to the controller's torque); ours does the same when the imported blocks keep
    their feedthrough (``direct_feedthrough=true``; the import's default is libcosim's Jacobi
    stepping). Measured: c within 3.2e-10 m over 0.5 s, 2.0e-9 m over 1 s. Beyond, the closed loop
    under held torques loses itself in both (ours reaches the controller's singularity guard at
    1.71 s, OMSimulator at 2.99 s), the last bits apart from the start amplified."""
    with cosim.load(DIAGRAMS / "gierlak2019.yaml") as diagram:
        ssp = export_ssp(diagram, tmp_path / "paper_cs.ssp", groups={"plant": ["arm", "surface"]},
                         implementation="cs")
    blocks = ("plant", "motion", "force", "controller", "desired_depth")
    with cosim.load(ssp, ["simulation.t_end=1", *(f"{b}.direct_feedthrough=true" for b in blocks)]) as again:
        ours = again.simulate()
    assert ours.status == "completed"
    times, theirs, _ = _cli(ssp, tmp_path)
    c = _at(times, _theirs(theirs, "plant.c[0]"), ours.time)
    assert np.max(np.abs(c - ours["plant.c"][:, 0])) < 1e-8
    assert np.ptp(ours["plant.c"][:, 0]) > 1e-4  # it moves: 3.8e-4 m


def test_an_omsimulator_test_ssp_imported_and_exported_again_runs_there_to_its_numbers(tmp_path):
    """`cosim import-ssp NAME.ssp -o d/diagram.yaml`, `cosim export-ssp d/diagram.yaml -o again.ssp`,
    `OMSimulator again.ssp`: the final values OMSimulator gives the originals
    (references/omsimulator_final_values.csv), for each of them found in COSIM_FOREIGN_SSP."""
    from cosim.cli import main
    from tests.cosim.ssp.test_foreign import FOLDER, OMS_REFERENCES, ours_of_system_connector

    present = [name for name in sorted(OMS_REFERENCES) if (FOLDER / name).is_file()]
    if not present:
        pytest.skip("COSIM_FOREIGN_SSP holds none of OMSimulator's test SSPs")
    for name in present:
        folder = tmp_path / Path(name).stem
        assert main(["import-ssp", str(FOLDER / name), "-o", str(folder / "diagram.yaml")]) == 0
        assert main(["export-ssp", str(folder / "diagram.yaml"), "-o", str(folder / "again.ssp")]) == 0
        result = folder / "again.csv"
        done = subprocess.run([OMSIMULATOR, str(folder / "again.ssp"), f"--resultFile={result}"],
                              capture_output=True, text=True, cwd=folder, timeout=600)
        assert done.returncode == 0 and "error:" not in done.stdout, f"{name}: {done.stdout[-1500:]}"
        times, theirs = _read(result)
        for signal, time, expected in OMS_REFERENCES[name]:
            try:
                column = _theirs(theirs, signal)
            except StopIteration:  # a system connector, a Constant block's FMU after the round trip
                column = _theirs(theirs, ours_of_system_connector(signal))
            value = _at(times, column, np.array([time]))[0]
            assert value == pytest.approx(expected, rel=1e-9, abs=1e-12), f"{name}: {signal}"


def test_the_papers_ssp_runs_in_omsimulator_from_its_command_line(tmp_path):
    """The issue's command as written: `cosim export-ssp diagrams/gierlak2019.yaml -o paper.ssp`,
    `OMSimulator paper.ssp --stopTime=3` (its own tolerance, 1e-4, over the SSD's). Measured:
    c within 1.4e-7 m of ours over the first 2.2 s, 1.2e-4 m at 3 s."""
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
    early = native.time <= 2.2
    assert np.max(np.abs(c[early] - native["arm.c"][early, 0])) < 5e-7
    assert np.max(np.abs(c - native["arm.c"][:, 0])) < 1e-3
