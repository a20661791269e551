"""Every block `cosim blocks` lists runs on the compiled and the python engine, alone in a small
diagram driven by sine sources, giving the interpreted engine's numbers bit for bit; so does
every block that may run sampled, given ``sample_time: P``."""

from __future__ import annotations

import io
from contextlib import redirect_stdout

import numpy as np
import pytest
import yaml

import cosim
from blocks.library import available_blocks
from cosim.cli import main

#: parameters a block needs (or that make it interesting) in the test diagram
PARAMS = {
    "StateSpace": {"A": [[0.0, 1.0], [-4.0, -0.6]], "B": [[0.0], [1.0]], "C": [[1.0, 0.0]], "D": [[0.3]],
                   "x0": [0.1, 0.0]},
    "TransferFunction": {"num": [2.0, 8.0], "den": [1.0, 3.0, 2.0]},
    "Gain": {"k": [[1.0, -2.0], [0.5, 3.0], [0.25, 0.0]]},
    "Sum": {"signs": "+-+"},
    "Product": {"ops": "*/"},
    "Saturation": {"lower": -0.3, "upper": 0.4},
    "Mux": {"sizes": [2, 1]},
    "Demux": {"sizes": [1, 2]},
    "Constant": {"value": [1.5, -2.0]},
    "Step": {"t_step": 0.2505, "initial": -1.0, "final": 2.0},
    "Sine": {"amplitude": 0.7, "frequency_hz": 3.0, "phase": 0.2, "offset": 0.1},
    "Integrator": {"x0": [0.5, -0.5]},
    "UnitDelay": {"period": 0.02, "x0": [0.25, -0.5]},
    "ZeroOrderHold": {"period": 0.03},
    "SigmoidMotionProfile": {"segments": [[0.0, 0.1, 0.2, 0.4]], "w": 40.0},
    "SigmoidForceProfile": {"windows": [[0.05, 0.3]], "w": 40.0},
}
INHERITED_WIDTH = 2  # for ports that take their size from the signal


def listed_blocks() -> list[str]:
    with redirect_stdout(io.StringIO()) as out:
        assert main(["blocks"]) == 0
    names = [line.split(":")[0] for line in out.getvalue().splitlines() if line and not line.startswith(" ")]
    assert names[-1] == "fmu"  # (type: fmu, no class: `cosim blocks fmu` explains it)
    assert set(names[:-1]) == set(available_blocks())
    return names[:-1]


def small_diagram(name: str, sample_time: float | None = None) -> str:
    """``name`` under test, each input element fed by its own sine (through a Mux for vectors)."""
    block = available_blocks()[name](name="probe", **PARAMS.get(name, {}))
    if block.inherits_width:
        block.width = INHERITED_WIDTH
    blocks = {"probe": {"type": name, "params": PARAMS.get(name, {})}}
    if sample_time is not None:
        blocks["probe"]["sample_time"] = sample_time
    connections, element = [], 0
    for port in block.input_ports():
        sources = []
        for _ in range(port.size):
            source = f"sine{element}"
            blocks[source] = {"type": "Sine", "params": {"amplitude": 0.1 * (element + 1), "offset": 0.3 * element,
                                                         "frequency_hz": 0.7 + 0.35 * element}}
            sources.append(source)
            element += 1
        if port.size == 1:
            connections.append([f"{sources[0]}.y", f"probe.{port.name}"])
        else:
            mux = f"mux_{port.name}"
            blocks[mux] = {"type": "Mux", "params": {"sizes": [1] * port.size}}
            connections += [[f"{s}.y", f"{mux}.u{i + 1}"] for i, s in enumerate(sources)]
            connections.append([f"{mux}.y", f"probe.{port.name}"])
    return yaml.safe_dump({"diagram": f"every_{name}", "blocks": blocks, "connections": connections,
                           "simulation": {"t_end": 0.5, "step": 0.001}}, sort_keys=False)


def cases() -> list[tuple[str, float | None]]:
    out = []
    for name in listed_blocks():
        cls = available_blocks()[name]
        out.append((name, None))
        if "discrete" in cls.sample_times and "continuous" in cls.sample_times:
            out.append((name, 0.01))
    return out


def test_every_listed_block_is_covered():
    listed = listed_blocks()
    assert len(listed) >= 21
    assert {name for name, _ in cases()} == set(listed)


@pytest.mark.parametrize(("name", "sample_time"), cases())
def test_the_block_gives_the_interpreted_engines_numbers_on_the_generated_engines(name, sample_time):
    text = small_diagram(name, sample_time)
    results = {engine: cosim.load_text(text).simulate(engine=engine)
               for engine in ("interpreted", "compiled", "python")}
    reference = results["interpreted"]
    assert reference.status == "completed", reference.message
    assert len(reference.time) == 501
    for engine in ("compiled", "python"):
        result = results[engine]
        assert result.info["engine"] == engine
        assert result.columns == reference.columns
        assert np.array_equal(result.data, reference.data), \
            f"{engine}: max difference {np.max(np.abs(result.data - reference.data)):.3g}"
    probe = np.column_stack([reference[c] for c in reference.columns if c.startswith("probe.")])
    assert np.all(np.isfinite(probe))
    assert name == "Constant" or np.ptp(probe, axis=0).max() > 1e-3  # the block did something
