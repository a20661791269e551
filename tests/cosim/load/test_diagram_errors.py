"""Every broken diagram is rejected with exit code 2 and one or two lines naming file:line:column."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import cosim
from cosim.cli import main
from tests.conftest import DIAGRAMS

BROKEN = Path(__file__).parents[1] / "broken"

# file, line of the offending text, a fragment the message must contain
CASES = [
    ("yaml_syntax.yaml", 5, "invalid YAML"),
    ("duplicate_key.yaml", 4, "duplicate key 'src'"),
    ("unknown_block_type.yaml", 5, "did you mean: Gain"),
    ("unknown_port.yaml", 6, "has no input 'uu'"),
    ("unknown_parameter.yaml", 7, "has no parameter 'kk'"),
    ("wrong_size.yaml", 6, "size mismatch: src.y has size 2 but plant.u has size 1"),
    ("wrong_type.yaml", 6, "parameter 'k' expected numbers, got 'fast'"),
    ("out_of_range.yaml", 7, "value -3 out of range (>= 0)"),
    ("unit_mismatch.yaml", 6, "unit mismatch: push.f is in 'N' but probe.x expects 'mm'"),
    ("input_connected_twice.yaml", 8, "input gain.u is connected twice"),
    ("unconnected_input.yaml", 4, "input total.u2 of block 'total' is not connected"),
    ("algebraic_loop.yaml", 8, "algebraic loop: error.y -> gain.u -> gain.y -> error.u2 -> error.y"),
    ("undefined_reference.yaml", 8, "'${gain_valu}' is not defined"),
    ("missing_required.yaml", 5, "needs parameter 'A'"),
    ("bad_endpoint.yaml", 6, "'src' is not a signal"),
    ("connection_reversed.yaml", 6, "'gain.u' is an input"),
    ("unknown_top_key.yaml", 4, "unknown key 'simulaton'"),
    ("bad_solver.yaml", 6, "expected one of rk4, heun, euler, got 'rk5'"),
    ("period_not_multiple.yaml", 6, "period 0.0015 s is not a whole multiple of the step 0.001 s"),
    ("index_out_of_range.yaml", 6, "index 2 out of range: 'src.y' has size 2"),
    ("negative_step.yaml", 6, "simulation.step must be a number > 0"),
    ("not_a_mapping.yaml", 1, "a diagram is a mapping"),
    ("bad_sample_time.yaml", 6, "Gain cannot run constant"),
    ("unknown_block_key.yaml", 5, "unknown key 'parms'"),
    ("tab_indent.yaml", 4, "a tab character where YAML allows only spaces"),
    ("missing_fmu.yaml", 6, "VanDerPoll.fmu (relative to the diagram's folder)\n  did you mean: VanDerPol.fmu?"),
]


def test_the_table_covers_every_broken_file():
    assert sorted(name for name, *_ in CASES) == sorted(p.name for p in BROKEN.glob("*.yaml"))
    assert len(CASES) >= 15


@pytest.mark.parametrize("name, line, fragment", CASES, ids=[c[0] for c in CASES])
def test_cosim_check_rejects_it_with_position_and_exit_code_2(name, line, fragment, capsys):
    code = main(["check", str(BROKEN / name)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"{BROKEN / name}:{line}:"), err
    assert fragment in err
    assert "Traceback" not in err
    assert 1 <= len(err.strip().splitlines()) <= 2


@pytest.mark.parametrize("name, line, fragment", CASES[:3], ids=[c[0] for c in CASES[:3]])
def test_the_api_raises_diagram_error_with_the_same_position(name, line, fragment):
    with pytest.raises(cosim.DiagramError) as info:
        cosim.load(BROKEN / name)
    assert info.value.where.startswith(f"{BROKEN / name}:{line}:")


def test_the_console_script_prints_no_traceback_unless_debug():
    path = str(BROKEN / "algebraic_loop.yaml")
    plain = subprocess.run([sys.executable, "-m", "cosim.cli", "run", path], capture_output=True, text=True)
    assert plain.returncode == 2
    assert "Traceback" not in plain.stderr and "algebraic loop" in plain.stderr
    debug = subprocess.run([sys.executable, "-m", "cosim.cli", "--debug", "run", path], capture_output=True,
                           text=True)
    assert debug.returncode == 2 and "Traceback" in debug.stderr


def test_a_missing_file_is_a_clear_error(tmp_path, capsys):
    assert main(["check", str(tmp_path / "nope.yaml")]) == 2
    assert "cannot read the diagram" in capsys.readouterr().err


def test_the_column_points_at_the_offending_key():
    with pytest.raises(cosim.DiagramError) as info:
        cosim.load(BROKEN / "unknown_parameter.yaml")
    assert info.value.where.endswith(":7:7")


def test_a_master_setting_given_as_a_parameter_points_to_simulation(capsys):
    assert main(["check", str(DIAGRAMS / "spring_mass.yaml"), "--set", "t_end=5"]) == 2
    assert "did you mean: simulation.t_end?" in capsys.readouterr().err

