"""The sampled paper as an SSP where the end point and a joint come to rest at one event (2 ms,
Ke 1941, mu 0.043, seed 17), run by our master against the native sampled run, no OMSimulator
needed. Two defects made it part at 2.025 s by 1.8e-7 m:

* (fixed in 1dba11c) the plant FMU decided its blocks' modes Jacobi within a pass of the event iteration (every
  block's new modes from the values before it), the engines Gauss-Seidel: at 2.0220000000552 s the
  end point decided from the joint's old modes (W_tt > 0: stuck, m_start 0, holding a force the
  arm cannot give) where the native run sees both joints stuck (m_start 2, holding nothing);
* a sliding joint's mode at another block's event followed the sign of its velocity within the
  dead band: after [2.020, 2.021] s joint 1 (m1 = -1, held still by the surface) had dq1 of
  +3.9e-19 rad/s in our master's run and -3.9e-19 in OMSimulator's (inputs 1e-14 apart), so at
  2.022 s it stuck in one and slid on in the other. Open: giving that decision the dead band
  (a sliding joint keeps its direction only beyond half of it) passes this case (4.7e-16 m) but
  makes the plain plant's released joint flip every 1e-9 s (tests/diagrams/
  test_gierlak2019_fmu_plant.py); the rule needs a band of the size of rounding, not of
  reversal_velocity. Hence the strict xfail: it fails the suite the day the case passes.
"""

from __future__ import annotations

import numpy as np
import pytest

import cosim
from cosim.cli import main
from tests.conftest import DIAGRAMS

PAPER = DIAGRAMS / "gierlak2019.yaml"
CASE = ["controller.sample_time=0.002", "surface.Ke=1941.0", "surface.mu=0.043", "controller.seed=17",
        "simulation.t_end=2.1"]
BLOCKS = ("plant", "motion", "force", "controller", "desired_depth")


@pytest.fixture(scope="module")
def stuck_ssp(tmp_path_factory):
    out = tmp_path_factory.mktemp("stuck_ssp") / "sampled.ssp"
    assert main(["export-ssp", str(PAPER), "--group", "plant=arm,surface", "-o", str(out),
                 *(f"--set={s}" for s in CASE)]) == 0
    return out


@pytest.mark.xfail(strict=True, reason="a sliding joint's mode at another block's event follows the sign of a "
                                       "rounding residue of its velocity (TwoLinkPlanarArm): 2.9e-7 m from 2.025 s")
def test_our_master_on_the_ssp_gives_the_native_sampled_run_where_joint_and_end_point_come_to_rest(stuck_ssp):
    with cosim.load(PAPER, CASE) as diagram:
        native = diagram.simulate()
    with cosim.load(stuck_ssp, [f"{b}.direct_feedthrough=true" for b in BLOCKS]) as diagram:
        ours = diagram.simulate()
    assert native.status == ours.status == "completed"
    # the event the runs parted at: joint 2 and the end point at rest holding nothing (m_start 2)
    assert any(abs(t - 2.022) < 1e-9 and block == "surface" and after == (-1.0, 0.0, 2.0)
               for t, block, _, _, after in native.info["event_log"])
    error = max(np.max(np.abs(np.interp(native.time, ours.time, ours["plant.c"][:, i]) - native["arm.c"][:, i]))
                for i in (0, 1))
    assert error < 1e-12  # (4.7e-16 m with the dead-band rule; 2.9e-7 m from 2.025 s on 1dba11c)
