"""The master's settings are checked once: a script's ``simulate(...)`` refuses what the YAML
file and ``--set`` refuse, with the same words, before any engine runs."""

from __future__ import annotations

import dataclasses
import math

import pytest

import cosim
from cosim.core.settings import SettingError, checked_simulation
from tests.conftest import DIAGRAMS

#: (keyword arguments of simulate, the setting named, words of the message); spring_mass: t_end 10 s, step 1 ms
BAD = [
    ({"step": 0.3}, "t_end", "not a whole number of steps of 0.3 s"),
    ({"step": -1}, "step", "must be a number > 0 in s, got -1"),
    ({"step": 0}, "step", "must be a number > 0 in s, got 0"),
    ({"step": math.nan}, "step", "must be a number > 0"),
    ({"step": math.inf}, "step", "must be a number > 0"),
    ({"step": 20.0}, "step", "exceeds t_end"),
    ({"t_end": -5}, "t_end", "must be a number > 0 in s, got -5"),
    ({"t_end": 0}, "t_end", "must be a number > 0"),
    ({"t_end": "x"}, "t_end", "got 'x'"),
    ({"t_end": True}, "t_end", "got True"),
    ({"t_end": 2.0005}, "t_end", "not a whole number of steps"),
    ({"solver": "rk45"}, "solver", "unknown solver 'rk45'"),
    ({"solver": "RK4"}, "solver", "unknown solver 'RK4'"),
]


@pytest.fixture(scope="module")
def spring_mass():
    return cosim.load(DIAGRAMS / "spring_mass.yaml")


@pytest.mark.parametrize(("settings", "key", "words"), BAD, ids=[repr(b[0]) for b in BAD])
def test_simulate_refuses_a_setting_that_cannot_run(spring_mass, settings, key, words):
    with pytest.raises(SettingError) as caught:
        spring_mass.simulate(**settings)
    assert caught.value.key == key
    assert words in str(caught.value)
    assert isinstance(caught.value, cosim.CosimError)  # the CLI's one-line error, exit 2


def test_simulate_and_the_loader_say_the_same(spring_mass):
    with pytest.raises(SettingError) as api:
        spring_mass.simulate(step=0.3)
    with pytest.raises(cosim.DiagramError) as cli:
        cosim.load(DIAGRAMS / "spring_mass.yaml", ["simulation.step=0.3"])
    assert cli.value.message == api.value.message and cli.value.hint == api.value.hint
    assert "the nearest are 9.9 s and 10.2 s" in api.value.hint
    assert "spring_mass.yaml:" in cli.value.where  # the t_end that the new step does not divide


@pytest.mark.parametrize(("t_end", "step", "samples"),
                         [(1.0, 1e-3, 1001), (0.3, 0.1, 4), (2, 0.5, 5), (0.01, 1e-3, 11)])
def test_settings_that_fit_run_to_t_end(spring_mass, t_end, step, samples):
    result = spring_mass.simulate(t_end=t_end, step=step)
    assert result.status == "completed"
    assert len(result.time) == samples and result.time[-1] == pytest.approx(t_end, abs=1e-12)


def test_the_diagrams_other_settings_are_checked_too(spring_mass):
    for key, value in [("record_every", 0), ("record_every", 1.5), ("loop_max_iterations", 0),
                       ("event_tolerance", -1e-10), ("loop_tolerance", 0.0), ("loop_solver", "kinsol")]:
        with pytest.raises(SettingError) as caught:
            checked_simulation(dataclasses.replace(spring_mass.simulation, **{key: value}))
        assert caught.value.key == key
