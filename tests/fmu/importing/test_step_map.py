"""Co-simulation FMUs: discrete-time linearisation of the step map through get/set FMU state."""

from __future__ import annotations

import control
import numpy as np
import pytest

from cosim.errors import CosimError
from fmu.importing.block import FmuBlock
from fmu.importing.step_map import step_map_linearization

NATIVE = control.ss([[0, 1], [-40, -0.4]], [[0], [1]], [[1, 0], [0, 1]], [[0], [0]])


def test_the_step_map_of_a_cs_fmu_is_the_zero_order_hold_discretisation(fmus):
    block = FmuBlock("plant", fmus["msd"], interface="cs", params={"solver_step": 0.001})
    try:
        sys = step_map_linearization(block, [0.0], step=0.01, at=0.5)
    finally:
        block.close()
    reference = control.c2d(NATIVE, 0.01, method="zoh")
    assert sys.dt == 0.01 and sys.linearization["order"] == 2
    assert np.sort_complex(sys.poles()) == pytest.approx(np.sort_complex(reference.poles()), abs=1e-8)
    w = np.logspace(-1, 2, 30)
    ours, theirs = control.frequency_response(sys, w).complex, control.frequency_response(reference, w).complex
    assert np.max(np.abs(ours - theirs)) <= 1e-6 * np.max(np.abs(theirs))
    assert sys.input_labels == ["plant_F"] and sys.output_labels == ["plant_position", "plant_velocity"]


def test_direct_feedthrough_of_a_cs_fmu_is_its_d_matrix(fmus):
    block = FmuBlock("lag", fmus["lag"], interface="cs", params={"k": 2.0})
    try:
        sys = step_map_linearization(block, [0.3], step=0.01)
    finally:
        block.close()
    assert sys.D[0, 0] == pytest.approx(2.0, rel=1e-8)
    assert np.real(sys.poles())[0] == pytest.approx(np.exp(-0.01), abs=1e-6)  # x' = -x + u


def test_a_model_exchange_fmu_is_sent_to_linearize(fmus):
    block = FmuBlock("plant", fmus["msd"], interface="me")
    try:
        with pytest.raises(CosimError, match="model-exchange FMU: use cosim.analysis.linearize"):
            step_map_linearization(block, [0.0], step=0.01)
    finally:
        block.close()
