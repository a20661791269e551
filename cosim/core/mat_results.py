"""Result files in the layout Dymola and OpenModelica write and OMEdit plots and the DyMat
package reads: a MAT-file of level 4 holding

- ``Aclass``: the rows ``Atrajectory``, ``1.1``, ``""``, ``binTrans`` (the version of the layout
  and "each matrix stored transposed");
- ``name`` and ``description``: character matrices of one column per variable (``time`` first);
- ``dataInfo``: int32, 4 x variables: the data matrix of each (0 for time, 1 for values constant
  over the run, 2 for trajectories), its row there (1-based, negative for a negated alias), 0,
  and -1 (or 0 for the constant ones);
- ``data_1``: the constant values at the start and the end time (the first row: those two times);
- ``data_2``: the trajectories, one row per variable, time the first.

Checked against a file OMSimulator writes (``--resultFile=x.mat``; tests/cosim/core/references).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["MatResults", "read_mat", "write_mat"]

_ACLASS = ("Atrajectory", "1.1", "", "binTrans")


def _characters(strings: list[str]) -> np.ndarray:
    """One string per column, padded with spaces (as Dymola pads them)."""
    width = max([len(s) for s in strings] + [1])
    matrix = np.full((width, len(strings)), " ", dtype="U1")
    for column, text in enumerate(strings):
        matrix[: len(text), column] = list(text)
    return matrix


def _strings(matrix: np.ndarray) -> list[str]:
    matrix = np.atleast_2d(matrix)
    return ["".join(matrix[:, column]).rstrip(" \x00") for column in range(matrix.shape[1])]


def write_mat(path: str | Path, time: np.ndarray, columns: list[str], data: np.ndarray,
              descriptions: list[str], constants: dict[str, tuple[float, str]] | None = None) -> None:
    """``data`` (samples x columns) against ``time`` [s]; ``constants``: name -> (value,
    description) of values that do not change over the run (the parameters)."""
    import scipy.io  # lazy: scipy.io (0.3 s) only where a .mat file is written or read
    constants = constants or {}
    time = np.asarray(time, dtype=float)
    data = np.asarray(data, dtype=float).reshape(len(time), len(columns))
    names = ["time", *columns, *constants]
    info = np.zeros((4, len(names)), dtype=np.int32)
    info[:, 0] = (0, 1, 0, -1)
    for k in range(len(columns)):
        info[:, 1 + k] = (2, k + 2, 0, -1)
    for j in range(len(constants)):
        info[:, 1 + len(columns) + j] = (1, j + 2, 0, 0)
    span = (time[0], time[-1]) if len(time) else (0.0, 0.0)
    data_1 = np.array([span, *[(v, v) for v, _ in constants.values()]], dtype=float)
    data_2 = np.vstack([time[np.newaxis, :], data.T]) if len(time) else np.zeros((1 + len(columns), 0))
    scipy.io.savemat(str(path), {
        "Aclass": np.ascontiguousarray(_characters(list(_ACLASS)).T),  # Aclass alone is stored by rows
        "name": _characters(names),
        "description": _characters(["Time in s", *descriptions, *[d for _, d in constants.values()]]),
        "dataInfo": info,
        "data_1": data_1,
        "data_2": data_2,
    }, format="4")


class MatResults:
    """What a result file of this layout holds: the time [s], each trajectory by name (in the
    file's order) with its description, and the constants (parameters) with theirs."""

    def __init__(self, time: np.ndarray, trajectories: dict[str, np.ndarray], constants: dict[str, float],
                 descriptions: dict[str, str]) -> None:
        self.time, self.trajectories, self.constants, self.descriptions = time, trajectories, constants, descriptions


def read_mat(path: str | Path) -> MatResults:
    """Read a Dymola/OpenModelica result file (ours or another tool's)."""
    import scipy.io  # lazy: scipy.io (0.3 s) only where a .mat file is written or read
    matrices = scipy.io.loadmat(str(path), chars_as_strings=False)
    missing = [k for k in ("name", "dataInfo", "data_2") if k not in matrices]
    if missing:
        raise ValueError(f"{path}: not a Modelica result file (no {', '.join(missing)})")
    aclass = _strings(np.atleast_2d(matrices["Aclass"]).T) if "Aclass" in matrices else []
    if len(aclass) > 3 and aclass[3] != "binTrans":
        raise ValueError(f"{path}: Aclass '{aclass[3]}': only the transposed layout (binTrans) is read")
    names, info = _strings(matrices["name"]), np.atleast_2d(matrices["dataInfo"]).astype(int)
    descriptions = _strings(matrices["description"]) if "description" in matrices else [""] * len(names)
    data = {1: np.atleast_2d(matrices.get("data_1", np.zeros((1, 2)))), 2: np.atleast_2d(matrices["data_2"])}
    time = data[2][0].astype(float)
    trajectories: dict[str, np.ndarray] = {}
    constants: dict[str, float] = {}
    for k, name in enumerate(names):
        which, row = int(info[0, k]), int(info[1, k])
        if which == 0:
            continue  # the abscissa, time
        values = np.sign(row) * data[which][abs(row) - 1]
        if which == 2:
            trajectories[name] = values.astype(float)
        else:
            constants[name] = float(values[0])
    return MatResults(time, trajectories, constants, dict(zip(names, descriptions)))
