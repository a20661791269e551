"""State and time events of model-exchange FMUs are located in time inside a communication step
(the grid stays t_k = k h) and handled there, as a variable-step importer would."""

from __future__ import annotations

import numpy as np
import pytest

import cosim

G, E, H0 = 9.81, 0.7, 1.0  # the BouncingBall test model's defaults


def exact_bounces(n: int) -> tuple[list[float], list[float]]:
    """Bounce times and the upward speeds right after them."""
    times, speeds = [np.sqrt(2 * H0 / G)], [E * G * np.sqrt(2 * H0 / G)]
    for _ in range(n - 1):
        times.append(times[-1] + 2 * speeds[-1] / G)
        speeds.append(E * speeds[-1])
    return times, speeds


def exact_height(t: float, times: list[float], speeds: list[float]) -> float:
    if t < times[0]:
        return H0 - G * t * t / 2
    k = max(i for i, tb in enumerate(times) if tb <= t)
    s = t - times[k]
    return speeds[k] * s - G * s * s / 2


def ball(fmus, fmu_diagram, key: str, **simulation) -> cosim.Result:
    settings = {"t_end": 2.0, "step": 0.01, **simulation}
    path = fmu_diagram(f"diagram: ball\nblocks:\n  ball: {{type: fmu, path: {fmus[key]}, interface: me}}\n"
                       f"simulation: {settings}\n".replace("'", ""))
    with cosim.load(path) as diagram:
        return diagram.simulate()


@pytest.mark.parametrize("key", ["ball", "ball3"], ids=["FMI 2.0", "FMI 3.0"])
def test_a_bouncing_ball_at_a_10_ms_step_follows_the_exact_solution_over_four_bounces(fmus, fmu_diagram, key):
    result = ball(fmus, fmu_diagram, key)
    times, speeds = exact_bounces(5)
    assert times[3] < 2.0 < times[4]  # four bounces in the run
    assert result.status == "completed" and result.info["events"] == 4
    located = [row[0] for row in result.info["event_log"]]
    assert np.max(np.abs(np.array(located) - times[:4])) <= 1e-9
    height = np.array([exact_height(t, times, speeds) for t in result.time])
    assert np.max(np.abs(result["ball.h"] - height)) <= 1e-8
    assert np.array_equal(result.time, np.arange(201) * 0.01)  # the grid did not move


def test_the_time_tolerance_is_a_simulation_setting(fmus, fmu_diagram):
    coarse = ball(fmus, fmu_diagram, "ball", event_tolerance=1e-4)
    fine = ball(fmus, fmu_diagram, "ball")
    times, _ = exact_bounces(1)
    first_coarse, first_fine = coarse.info["event_log"][0][0], fine.info["event_log"][0][0]
    assert abs(first_fine - times[0]) <= 1e-9 < abs(first_coarse - times[0]) <= 1e-4
    assert first_coarse >= times[0]  # located just after the crossing, where the FMU sees it


def test_run_json_counts_the_events(fmus, fmu_diagram, tmp_path):
    path = fmu_diagram(f"diagram: ball\nblocks:\n  ball: {{type: fmu, path: {fmus['ball']}, interface: me}}\n"
                       "simulation: {t_end: 1.0, step: 0.01}\n")
    cosim.run(path, out=tmp_path / "out")
    assert '"events": 1,' in (tmp_path / "out" / "run.json").read_text()  # bounces at 0.45 s and 1.08 s


def test_events_that_accumulate_stop_the_run_at_the_accumulation_point(fmus, fmu_diagram):
    path = fmu_diagram(f"diagram: ball\nblocks:\n  ball: {{type: fmu, path: {fmus['ball']}, interface: me, "
                       "params: {e: 0.5}}\nsimulation: {t_end: 2.0, step: 0.01}\n")
    with cosim.load(path) as diagram:
        result = diagram.simulate()
    first = np.sqrt(2 * H0 / G)
    zeno = first * (1 + 2 * 0.5 / (1 - 0.5))  # the bounces' times add up to this
    assert result.status == "failed" and "events accumulate (Zeno-like)" in result.message
    assert "block 'ball'" in result.message
    stopped = float(result.message.split("at t = ")[1].split(" s")[0])
    assert abs(stopped - zeno) < 1e-4 and result.time[-1] <= zeno  # what was computed is kept
    assert result["ball.h"].min() > -1e-6  # it never fell through the floor


@pytest.mark.parametrize("key", ["latched", "latched3"], ids=["FMI 2.0", "FMI 3.0"])
@pytest.mark.parametrize("t_step", [0.0, 0.25, 0.2549, 0.97])
def test_a_discrete_input_of_a_model_exchange_fmu_takes_each_new_value_through_an_event(fmus, fmu_diagram,
                                                                                        key, t_step):
    """FMI: a discrete input may change only in event mode. The test FMU acts on ``level`` only
    through its discrete update (``y`` = the level latched at the last event, x' = y): set in
    continuous-time mode, the new level would never act. It takes effect at the first
    communication point that sees it."""
    path = fmu_diagram(f"diagram: latched\nblocks:\n  src: {{type: Step, params: {{t_step: {t_step}, final: 2.0}}}}\n"
                       f"  fmu: {{type: fmu, path: {fmus[key]}, interface: me}}\n"
                       "connections:\n  - [src.y, fmu.level]\nsimulation: {t_end: 1.0, step: 0.01}\n")
    with cosim.load(path) as diagram:
        result = diagram.simulate()
    t, y, x = result.time, result["fmu.y"].ravel(), result["fmu.x"].ravel()
    seen = np.ceil(t_step / 0.01 - 1e-9) * 0.01  # the first grid point at or after the step
    np.testing.assert_array_equal(y, np.where(t >= seen - 1e-12, 2.0, 0.0))
    assert x[-1] == pytest.approx(2.0 * (1.0 - seen), rel=1e-12, abs=1e-12)
