"""Result files in the formats the field reads (issue #29): CSV, Parquet and the Dymola/
OpenModelica ``.mat`` layout, each read back by ``cosim.read_results`` to the same frame, ours in
the layout OMSimulator writes and another tool's read to its names and values."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.io

import cosim
from cosim.cli import main
from tests.conftest import DIAGRAMS

#: written by OMSimulator v3.0.0.post111: `OMSimulator import_export_parameters1.ssp
#: --resultFile=x.mat --stopTime=0.01` (the SSP from its testsuite/resources)
OMS_MAT = Path(__file__).parent / "references" / "omsimulator_import_export_parameters1.mat"
ROOT = "import_export_parameters.co_sim."

VECTORS = """
diagram: vectors
blocks:
  wave: {type: Sine, params: {amplitude: 2.0, frequency_hz: 1.5}}
  levels: {type: Constant, params: {value: [1.5, -2.0, 3.0e-300, 0.1]}}
  gain: {type: Gain, params: {k: -7.25}}
connections: [[wave.y, gain.u]]
simulation: {t_end: 0.75, step: 0.003}
"""


def _run(tmp_path: Path, source: str, format: str, *sets: str) -> Path:
    out = tmp_path / format
    assert main(["run", source, "--out", str(out), "--format", format, "--no-progress", *sets]) == 0
    return out


@pytest.mark.parametrize("source, sets", [(str(DIAGRAMS / "spring_mass.yaml"), ("--set", "simulation.t_end=2")),
                                          ("vectors", ()),
                                          (str(DIAGRAMS / "gierlak2019.yaml"), ("--set", "simulation.t_end=0.5"))])
def test_every_format_reads_back_to_the_same_frame(tmp_path, source, sets):
    if source == "vectors":
        source = str(tmp_path / "vectors.yaml")
        Path(source).write_text(VECTORS)
    frames = {f: cosim.read_results(_run(tmp_path, source, f, *sets)) for f in ("csv", "parquet", "mat")}
    reference = frames["csv"]
    assert len(reference.time) > 100 and reference.columns
    for format, result in frames.items():
        assert np.array_equal(result.time, reference.time), format
        assert np.array_equal(result.data, reference.data), format  # bit for bit
        assert result.columns == reference.columns and result.units() == reference.units(), format
        pd.testing.assert_frame_equal(result.to_pandas(), reference.to_pandas(), check_exact=True)
    assert (tmp_path / "mat" / "results.mat").is_file() and not (tmp_path / "mat" / "results.csv").exists()


def test_omsimulators_mat_file_reads_to_its_names_and_values():
    result = cosim.read_results(OMS_MAT)
    assert list(result.time[:3]) == [0.0, 0.001, 0.001] and result.time[-1] == pytest.approx(0.01)
    assert np.all(result[ROOT + "addP.y"] == -600.0) and np.all(result[ROOT + "addP.u1"] == -20.0)
    assert len(result.signals) == 14 and result.info["constants"][ROOT + "addP.k1"] == 30.0
    assert result.signals[ROOT + "addP.y"].description == "Connector of Real output signal"


def _layout(path: Path) -> dict:
    m = scipy.io.loadmat(str(path), chars_as_strings=False)
    strings = {k: ["".join(m[k][:, j]).rstrip(" \x00") for j in range(m[k].shape[1])] for k in ("name", "description")}
    info = m["dataInfo"]
    return {
        "matrices": sorted(k for k in m if not k.startswith("__")),
        "types": {k: m[k].dtype.kind for k in m if not k.startswith("__")},
        "Aclass": ["".join(row).rstrip(" \x00") for row in m["Aclass"]],
        "one column per variable": m["name"].shape[1] == m["description"].shape[1] == info.shape[1],
        "time first": strings["name"][0] == "time" and list(info[:, 0]) == [0, 1, 0, -1],
        "trajectories": m["data_2"].shape[0] == 1 + int(np.sum(info[0] == 2))
        and bool(np.all(np.diff(m["data_2"][0]) >= 0)) and set(info[3, info[0] == 2]) == {-1},
        "constants": m["data_1"].shape == (1 + int(np.sum(info[0] == 1)), 2) and set(info[3, info[0] == 1]) <= {0}
        and m["data_1"][0, 0] == m["data_2"][0, 0] and m["data_1"][0, 1] == m["data_2"][0, -1],
    }


def test_ours_has_the_matrices_and_layout_omsimulator_writes(tmp_path):
    out = _run(tmp_path, str(DIAGRAMS / "spring_mass.yaml"), "mat", "--set", "simulation.t_end=0.01")
    ours, theirs = _layout(out / "results.mat"), _layout(OMS_MAT)
    assert ours == theirs
    assert theirs["Aclass"] == ["Atrajectory", "1.1", "", "binTrans"]
    assert cosim.read_results(out / "results.mat").info["constants"]["scale.k"] == 100.0


def test_dymat_reads_our_file_as_it_reads_omsimulators(tmp_path):
    dymat = pytest.importorskip("DyMat")
    out = _run(tmp_path, str(DIAGRAMS / "spring_mass.yaml"), "mat", "--set", "simulation.t_end=0.5")
    ours = dymat.DyMatFile(str(out / "results.mat"))
    native = cosim.read_results(out)
    assert np.array_equal(ours.data("plant.y"), native["plant.y"])
    assert np.array_equal(ours.abscissa("plant.y", valuesOnly=True), native.time)
    theirs = dymat.DyMatFile(str(OMS_MAT))
    assert np.all(theirs.data(ROOT + "addP.y") == -600.0)


def test_parquet_carries_the_units_in_its_schema_and_pandas_reads_it(tmp_path):
    import pyarrow.parquet as pq

    out = _run(tmp_path, str(DIAGRAMS / "gierlak2019.yaml"), "parquet", "--set", "simulation.t_end=0.2")
    schema = pq.read_schema(out / "results.parquet")
    assert schema.field("arm.c[0]").metadata[b"unit"] == b"m" and schema.field("time").metadata[b"unit"] == b"s"
    frame = pd.read_parquet(out / "results.parquet")
    assert np.array_equal(frame["surface.F_n"].to_numpy(), cosim.read_results(out)["surface.F_n"])


def test_an_unknown_format_is_refused_before_the_run(tmp_path, capsys):
    with pytest.raises(SystemExit) as stopped:
        main(["run", str(DIAGRAMS / "spring_mass.yaml"), "--out", str(tmp_path / "x"), "--format", "xlsx"])
    assert stopped.value.code == 2 and "invalid choice: 'xlsx'" in capsys.readouterr().err
    with pytest.raises(cosim.CosimError, match="results format 'hdf5'"):
        cosim.run(DIAGRAMS / "spring_mass.yaml", out=tmp_path / "y", results_format="hdf5")
    assert not (tmp_path / "y").exists()


def test_the_diagram_names_its_format_and_the_command_line_overrides_it(tmp_path, capsys):
    diagram = tmp_path / "wave.yaml"
    diagram.write_text("diagram: wave\nblocks:\n  wave: {type: Sine}\n"
                       "simulation: {t_end: 0.1, step: 0.01, results: {format: parquet}}\n")
    runs = {"own": [], "flag": ["--format", "mat"], "set": ["--set", "simulation.results.format=csv"]}
    for name, options in runs.items():
        assert main(["run", str(diagram), "--out", str(tmp_path / name), "--no-progress", *options]) == 0
    assert [p.name for p in sorted((tmp_path / "own").glob("results.*"))] == ["results.parquet"]
    assert [p.name for p in sorted((tmp_path / "flag").glob("results.*"))] == ["results.mat"]
    assert [p.name for p in sorted((tmp_path / "set").glob("results.*"))] == ["results.csv"]
    assert "wrote " + str(tmp_path / "flag" / "results.mat") in capsys.readouterr().out
    diagram.write_text(diagram.read_text().replace("format:", "formt:"))
    with pytest.raises(cosim.DiagramError, match="unknown key 'formt' in simulation.results") as refused:
        cosim.load(diagram)
    assert "did you mean: format?" in str(refused.value)


@pytest.mark.parametrize("name", ["results.mat", "results.parquet"])
def test_a_damaged_results_file_is_named_in_one_line(tmp_path, capsys, name):
    (tmp_path / name).write_bytes(b"junk")
    assert main(["plot", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{tmp_path / name}: cannot read it as" in err[0]
