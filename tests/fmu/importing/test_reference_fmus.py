"""The Modelica Association's Reference FMUs (FMI 2.0 and 3.0) run here as fmpy runs them.

They are not ours to ship and CI has no GitHub: ``COSIM_REFERENCE_FMUS=DIR`` names either the
folder of a Reference-FMUs release (``DIR/2.0/*.fmu``, ``DIR/3.0/*.fmu``) or a checkout of
https://github.com/modelica/Reference-FMUs, which is built here with cmake for both versions.
Without it, the tests skip.

* alone, each model in each interface it offers: co-simulation gives fmpy's values (the same
  doStep calls); model exchange agrees with fmpy's CVode at rtol 1e-10, away from events;
* ``Feedthrough`` wired to a source per input type (a sine for each continuous input, a step for
  each discrete one: Float, Int8 ... UInt64, Boolean, Enumeration) gives fmpy's run of the same
  FMU from the same inputs, in both interfaces of both versions;
* the Real-only models wired to a native block run on the hybrid engine with the interpreted
  master's numbers.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

import cosim

MODELS = ("BouncingBall", "Dahlquist", "Feedthrough", "Resource", "Stair", "VanDerPol")
VERSIONS = ("2.0", "3.0")
T_END = 3.0


def _build(source: Path, out: Path) -> Path:
    """Both FMI versions of a Reference-FMUs checkout, in the release layout under ``out``."""
    for major in (2, 3):
        build = out / f"build{major}"
        configure = ["cmake", "-S", str(source), "-B", str(build), f"-DFMI_VERSION={major}",
                     "-DCMAKE_BUILD_TYPE=Release",
                     "-DCMAKE_C_FLAGS=-Wno-error=stringop-truncation",  # (gcc 12 on Resource/model.c)
                     f"-DCMAKE_INSTALL_PREFIX={out / f'{major}.0'}"]
        for command in (configure, ["cmake", "--build", str(build), "-j2"], ["cmake", "--install", str(build)]):
            subprocess.run(command, check=True, capture_output=True)
        shutil.rmtree(build)
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    given = os.environ.get("COSIM_REFERENCE_FMUS")
    if not given:
        pytest.skip("COSIM_REFERENCE_FMUS=DIR (a Reference-FMUs release or checkout) is not set")
    folder = Path(given)
    if (folder / "CMakeLists.txt").exists():
        folder = _build(folder, tmp_path_factory.mktemp("reference_fmus"))
    return folder


def _fmu(reference: Path, version: str, model: str) -> Path:
    path = reference / version / f"{model}.fmu"
    if not path.exists():
        pytest.skip(f"{path} is not there")
    return path


def _diagram(tmp_path: Path, blocks: dict, connections: list, step: float) -> cosim.Diagram:
    path = tmp_path / "diagram.yaml"
    path.write_text(yaml.safe_dump({"diagram": "reference", "blocks": blocks, "connections": connections,
                                    "simulation": {"t_end": T_END, "step": step}}))
    return cosim.load(path)


def _interfaces(path: Path) -> list[str]:
    from fmpy import read_model_description

    md = read_model_description(str(path))
    return [kind for kind, side in (("cs", md.coSimulation), ("me", md.modelExchange)) if side is not None]


def _fmpy(path: Path, interface: str, step: float, inputs=None):
    from fmpy import simulate_fmu

    kind = {"cs": "CoSimulation", "me": "ModelExchange"}[interface]
    return simulate_fmu(str(path), fmi_type=kind, stop_time=T_END, step_size=step if interface == "cs" else None,
                        output_interval=step, relative_tolerance=1e-10 if interface == "me" else None, input=inputs)


def _away_from_events(times: np.ndarray, theirs) -> np.ndarray:
    """A mask of ``times`` at least two samples from every event of fmpy's result (a time it
    records twice)."""
    t = theirs["time"]
    events = t[1:][np.diff(t) == 0.0]
    if not events.size:
        return np.ones(times.size, bool)
    gap = np.min(np.abs(times[:, None] - events[None, :]), axis=1)
    return gap > 2.5 * (times[1] - times[0])


def _at(theirs, name: str, times: np.ndarray) -> np.ndarray:
    """fmpy's signal at ``times``: the value after an event where it records a time twice."""
    t = theirs["time"]
    index = np.searchsorted(t, times, side="right") - 1
    assert np.allclose(t[index], times, rtol=0, atol=1e-9)
    return np.asarray(theirs[name], dtype=float)[index]


def _outputs(path: Path) -> list[str]:
    from fmpy import read_model_description

    md = read_model_description(str(path))
    return [v.name for v in md.modelVariables if v.causality == "output" and v.type not in ("String", "Binary")]


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model", MODELS)
def test_a_reference_fmu_alone_gives_fmpys_run_in_each_interface(reference, tmp_path, version, model):
    path = _fmu(reference, version, model)
    checked = 0
    for interface in _interfaces(path):
        step = 0.01 if interface == "cs" else 1e-3
        result = _diagram(tmp_path, {"m": {"type": "fmu", "path": str(path), "interface": interface}}, [],
                          step).simulate()
        assert result.status == "completed" and result.time[-1] == pytest.approx(T_END)
        theirs = _fmpy(path, interface, step)
        keep = _away_from_events(result.time, theirs)
        for name in _outputs(path):
            ours = result[f"m.{name.replace('.', '_')}"].ravel()
            expected = _at(theirs, name, result.time)
            if interface == "cs":
                np.testing.assert_array_equal(ours, expected, err_msg=f"{version} {model} cs {name}")
            else:  # our RK4 at 1 ms against CVode at rtol 1e-10
                np.testing.assert_allclose(ours[keep], expected[keep], rtol=1e-6, atol=1e-6,
                                           err_msg=f"{version} {model} me {name}")
            checked += 1
    assert checked  # every model has outputs to compare


def _feedthrough_sources(path: Path):
    """A source block per input (sine: continuous, step at t = 1.005 s: discrete) and fmpy's
    input table of the same signals (a discrete one: a step, held; a continuous one: sampled at
    1 ms and interpolated, exact at the communication points)."""
    from fmpy import read_model_description

    md = read_model_description(str(path))
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type not in ("String", "Binary")]
    blocks, connections, columns = {}, [], []
    t = np.round(np.arange(0.0, T_END + 5e-4, 1e-3), 12)
    t = np.sort(np.concatenate([t, [1.005, 1.005]]))
    for k, v in enumerate(inputs):
        if v.variability == "continuous":
            blocks[f"s{k}"] = {"type": "Sine", "params": {"amplitude": 2.0, "frequency_hz": 0.5}}
            values = 2.0 * np.sin(2 * np.pi * 0.5 * t)
        else:
            initial, final = {"Boolean": (0.0, 1.0), "Enumeration": (1.0, 2.0)}.get(
                v.type, (0.0, 1.25) if v.type.startswith("Float") else (0.0, 3.0 if v.type.startswith("U") else -3.0))
            blocks[f"s{k}"] = {"type": "Step", "params": {"t_step": 1.005, "initial": initial, "final": final}}
            values = np.where(t < 1.005, initial, final)
            values[np.flatnonzero(t == 1.005)[0]] = initial  # the step: the first 1.005 row before it
        connections.append([f"s{k}.y", f"ft.{v.name}"])
        columns.append((v.name, v.type, values))
    kinds = {"Boolean": bool, "Real": float, "Float64": float, "Float32": np.float32}
    table = np.zeros(t.size, dtype=[("time", float)] + [(n, kinds.get(kind, np.int64)) for n, kind, _ in columns])
    table["time"] = t
    for name, _kind, values in columns:
        table[name] = values
    return blocks, connections, table


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("interface", ["cs", "me"])
def test_feedthrough_wired_to_a_source_of_each_type_gives_fmpys_outputs(reference, tmp_path, version, interface):
    path = _fmu(reference, version, "Feedthrough")
    blocks, connections, table = _feedthrough_sources(path)
    # co-simulation: outputs as the last doStep left them, which is what fmpy records
    blocks["ft"] = {"type": "fmu", "path": str(path), "interface": interface, "direct_feedthrough": False}
    result = _diagram(tmp_path, blocks, connections, 0.01).simulate()
    assert result.status == "completed" and result.time[-1] == pytest.approx(T_END)
    theirs = _fmpy(path, interface, 0.01, table)
    keep = _away_from_events(result.time, theirs) & (np.abs(result.time - 1.005) > 0.02)
    outputs = _outputs(path)
    assert len(outputs) == len(connections)  # one output per input: each type reaches the far side
    for name in outputs:
        ours = result[f"ft.{name}"].ravel()
        expected = _at(theirs, name, result.time)
        np.testing.assert_allclose(ours[keep], expected[keep], rtol=1e-7 if "Float32" in name else 1e-12, atol=0,
                                   err_msg=f"{version} {interface} {name}")
        assert not np.array_equal(ours[:50], ours[-50:]), f"{name} never changed"


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model", ["BouncingBall", "Dahlquist", "VanDerPol"])
def test_a_real_reference_fmu_wired_to_a_native_block_runs_on_the_hybrid_engine_as_interpreted(
        reference, tmp_path, version, model):
    path = _fmu(reference, version, model)
    output = _outputs(path)[0]
    for interface in _interfaces(path):
        blocks = {"m": {"type": "fmu", "path": str(path), "interface": interface},
                  "k": {"type": "Gain", "params": {"k": 2.0}}}
        diagram = _diagram(tmp_path, blocks, [[f"m.{output}", "k.u"]], 1e-3)
        fast, reference_run = diagram.simulate(engine="auto"), diagram.simulate(engine="interpreted")
        assert fast.info["engine"] != "interpreted", fast.info
        assert fast.status == reference_run.status == "completed"
        np.testing.assert_allclose(fast["k.y"], reference_run["k.y"], rtol=1e-12, atol=1e-12)
