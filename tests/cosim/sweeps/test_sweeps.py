"""Sweeps on Dask: a grid (and random draws) of cases, one row per case in OUT/cases.csv, the
same rows whatever runs them, nothing lost to a dead worker, a failing case or an interruption."""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import re
import signal
import threading
import time

import numpy as np
import pytest

import cosim
from cosim.cli import main
from cosim.errors import DiagramError
from cosim.sweeps.runner import case_row, run_case
from cosim.sweeps.spec import SweepSpec, parse_distribution
from tests.conftest import DIAGRAMS

BENCHMARK = DIAGRAMS / "benchmark_arm_pd.yaml"
METRICS = """
metrics:
  tracking_rms: {rms: ["arm.q[0]", "reference.q_d[0]"], window: [1, 5]}
  final_q2: {final: "arm.q[1]"}
  peak_torque: {max_abs: "controller.u[0]", window: [0, 2]}
"""


def sweep_file(tmp_path, grid: str, t_end: float = 5.0, engine: str = "auto", extra: str = "") -> SweepSpec:
    path = tmp_path / "sweep.yaml"
    path.write_text(f"sweep:\n  diagram: {BENCHMARK}\n  set: [simulation.t_end={t_end}]\n  engine: {engine}\n"
                    f"  grid:\n{grid}{extra}{METRICS}")
    return SweepSpec.from_file(path)


def one_by_one(spec: SweepSpec) -> list[list[str]]:
    """The rows of the spec's cases run one after the other in this process, wall time blanked."""
    columns = _columns(spec)
    rows = []
    for case in spec.cases():
        row = run_case(str(spec.diagram), spec.overrides, case, spec.metrics, spec.engine)
        rows.append(case_row({**row, "wall_s": ""}, columns))
    return rows


def _columns(spec: SweepSpec) -> list[str]:
    return ["case", "index", *spec.parameters, "status", "message", "wall_s", "engine", *spec.metrics]


def table_rows(result: cosim.SweepResult) -> list[list[str]]:
    """cases.csv rows in case order, wall time blanked."""
    rows = sorted(result.rows, key=lambda r: int(r["index"]))
    return [[("" if column == "wall_s" else r[column]) for column in result.columns] for r in rows]


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as local:
        yield local


def test_a_sweep_on_two_workers_gives_the_rows_of_its_cases_run_one_by_one(tmp_path, cluster):
    spec = sweep_file(tmp_path, "    controller.Kp: [10.0, 20.0, 40.0]\n    controller.Kd: [1.0, 2.0]\n")
    result = cosim.sweep(spec, tmp_path / "out", scheduler=cluster.scheduler_address)
    assert len(result.rows) == 6 and result.ran == 6 and not result.failed()
    assert table_rows(result) == one_by_one(spec)
    # the metrics are what they say, against a run of the case made here
    case = next(r for r in result.rows if r["controller.Kp"] == "40.0" and r["controller.Kd"] == "2.0")
    run = cosim.load(BENCHMARK, ["simulation.t_end=5", "controller.Kp=40.0", "controller.Kd=2.0"]).simulate()
    inside = (run.time >= 1.0) & (run.time < 5.0)
    error = run["arm.q"][inside, 0] - run["reference.q_d"][inside, 0]
    assert float(case["tracking_rms"]) == pytest.approx(math.sqrt(np.mean(error**2)), rel=1e-12)
    assert float(case["final_q2"]) == run["arm.q"][-1, 1]
    assert float(case["peak_torque"]) == np.max(np.abs(run["controller.u"][run.time < 2.0, 0]))
    assert (tmp_path / "out" / "summary.png").stat().st_size > 0
    parquet = pytest.importorskip("pyarrow.parquet").read_table(tmp_path / "out" / "cases.parquet")
    assert parquet.num_rows == 6 and parquet.column("tracking_rms").to_pylist() == [
        float(r["tracking_rms"]) for r in result.rows]


def test_a_worker_killed_in_the_middle_of_a_sweep_still_yields_every_row(tmp_path, cluster):
    from distributed import Client

    spec = sweep_file(tmp_path, "    controller.Kp: [10.0, 20.0, 30.0, 40.0, 45.0, 50.0]\n",
                      t_end=8.0, engine="python")  # a second or two a case: the kill lands mid-sweep
    table = tmp_path / "out" / "cases.csv"
    with Client(cluster) as client:
        victim = next(iter(client.run(os.getpid).values()))
        killed = []

        def kill_after_the_first_row() -> None:
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                if table.exists() and len(table.read_text().splitlines()) >= 2:
                    os.kill(victim, signal.SIGKILL)
                    killed.append(victim)
                    return
                time.sleep(0.005)

        killer = threading.Thread(target=kill_after_the_first_row)
        killer.start()
        result = cosim.sweep(spec, tmp_path / "out", scheduler=cluster.scheduler_address)
        killer.join()
        client.wait_for_workers(2, timeout=60)  # the nanny started a new one
        assert killed and victim not in client.run(os.getpid).values()
    assert len(result.rows) == 6 and not result.failed()
    # every engine gives the same numbers: the rows against the cases run one by one, compiled (fast)
    engine = result.columns.index("engine")
    assert {row[engine] for row in table_rows(result)} == {"python"}
    again = one_by_one(dataclasses.replace(spec, engine="compiled"))
    assert [r[:engine] + r[engine + 1:] for r in table_rows(result)] == [r[:engine] + r[engine + 1:] for r in again]


def test_a_result_lost_with_a_dead_worker_is_waited_for_again_not_written_as_an_error(tmp_path, cluster,
                                                                                   monkeypatch):
    """The race the killed-worker test can hit: a case finished on a worker that dies before
    its result is gathered; Dask recomputes it, and the sweep must wait for it."""
    from distributed import Future

    spec = sweep_file(tmp_path, "    controller.Kp: [10.0, 20.0, 30.0]\n")
    real, lost = Future.result, []

    def first_gather_fails(self, *args, **kwargs):
        if not lost:
            lost.append(self.key)
            raise RuntimeError("<asyncio.locks.Event object> is bound to a different event loop")  # as seen
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Future, "result", first_gather_fails)
    result = cosim.sweep(spec, tmp_path / "out", scheduler=cluster.scheduler_address)
    assert lost and len(result.rows) == 3 and not result.failed()
    assert table_rows(result) == one_by_one(spec)


def test_resume_after_an_interrupted_sweep_runs_only_the_missing_cases(tmp_path, cluster, monkeypatch):
    spec = sweep_file(tmp_path, "    controller.Kp: [10.0, 20.0, 30.0, 40.0, 50.0, 60.0]\n")
    import cosim.sweeps.runner as sweeping

    written = []

    def interrupt_after_two_rows(row, columns):
        if len(written) == 2:
            raise KeyboardInterrupt
        written.append(row["case"])
        return case_row(row, columns)

    monkeypatch.setattr(sweeping, "case_row", interrupt_after_two_rows)
    first = cosim.sweep(spec, tmp_path / "out", scheduler=cluster.scheduler_address)
    monkeypatch.undo()
    assert first.interrupted and len(first.rows) == 2
    before = {r["case"]: r for r in first.rows}
    with (tmp_path / "out" / "cases.csv").open("a") as f:
        f.write(",".join(case_row(first.rows[0], first.columns))[:-3])  # a row cut short by a crash
    with pytest.raises(cosim.CosimError, match="exists: --resume"):
        cosim.sweep(spec, tmp_path / "out", scheduler=cluster.scheduler_address)
    again = cosim.sweep(spec, tmp_path / "out", scheduler=cluster.scheduler_address, resume=True)
    assert again.ran == 4 and len(again.rows) == 6 and not again.failed()
    assert all(r == before[r["case"]] for r in again.rows if r["case"] in before)  # kept, wall time and all
    assert table_rows(again) == one_by_one(spec)
    done = cosim.sweep(spec, tmp_path / "out", scheduler=cluster.scheduler_address, resume=True)
    assert done.ran == 0 and len(done.rows) == 6


def test_a_diverging_case_and_a_bad_parameter_value_are_rows_and_the_sweep_goes_on(tmp_path, cluster):
    spec = sweep_file(tmp_path, "    controller.Kp: [20.0, 1.0e+9, fast]\n")  # 1e9: RK4 unstable at 1 ms
    result = cosim.sweep(spec, tmp_path / "out", scheduler=cluster.scheduler_address, keep_series=True)
    status = {r["controller.Kp"]: r for r in result.rows}
    assert status["20.0"]["status"] == "completed"
    assert status["1000000000.0"]["status"] == "diverged"  # worded as every engine words it: what, where, when
    assert re.fullmatch(r"(signal|state) arm\.\w+(\[\d\])? is (-?inf|nan) at t = [\d.]+ s",
                        status["1000000000.0"]["message"])
    assert status["1000000000.0"]["final_q2"] == "nan"
    assert status["fast"]["status"] == "error" and "Kp" in status["fast"]["message"]
    assert len(result.failed()) == 2
    series = {p.name.rsplit("_", 1)[1]: p for p in (tmp_path / "out" / "series").iterdir()}  # --keep-series
    assert sorted(series) == sorted([status["20.0"]["case"], status["1000000000.0"]["case"]])
    kept = cosim.read_results(series[status["20.0"]["case"]] / "results.csv")
    assert kept["arm.q"][-1, 1] == float(status["20.0"]["final_q2"])
    assert '"status": "diverged"' in (series[status["1000000000.0"]["case"]] / "run.json").read_text()


def test_random_draws_are_reproducible_and_within_their_bounds(tmp_path):
    spec = sweep_file(tmp_path, "    controller.Kd: [1.0, 2.0]\n",
                      extra="  random:\n    controller.Kp: uniform(10, 30)\n    reference.amplitude: "
                            "choice(0.1, 0.2)\n  samples: 5\n  seed: 7\n")
    cases = spec.cases()
    assert len(cases) == 10 and [c.values for c in cases] == [c.values for c in spec.cases()]
    assert all(10 <= c.values["controller.Kp"] <= 30 and c.values["reference.amplitude"] in (0.1, 0.2)
               for c in cases)
    spec.seed = 8
    assert [c.values for c in spec.cases()] != [c.values for c in cases]
    spec.add_random("controller.Kd=uniform(1, 3)")  # the command line moves a grid key to the draws
    assert "controller.Kd" not in spec.grid and len(spec.cases()) == 5
    rng = np.random.default_rng(0)
    draws = {parse_distribution("uniform_int(0, 3)", "x").draw(rng) for _ in range(200)}
    assert draws == {0, 1, 2, 3}


@pytest.mark.parametrize("text, message", [
    ("sweep:\n  diagram: d.yaml\n  grdi: {}\n", ":3:3: error: unknown key 'grdi' in sweep:"),
    ("sweep:\n  diagram: d.yaml\n  random:\n    a.b: uniform(3, 1)\n", ":4:10: error: uniform(3, 1): the lower"),
    ("sweep:\n  diagram: d.yaml\n  random:\n    a.b: gauss(0, 1)\n", ":4:10: error: 'gauss(0, 1)' is not a distri"),
    ("sweep: {diagram: d.yaml}\nmetrics:\n  m: {rms: a.b, window: [5, 1]}\n", ":3:25: error: metric 'm': window"),
    ("sweep: {diagram: d.yaml}\nmetrics:\n  m: {mean: a.b}\n", ":3:6: error: metric 'm' needs exactly one of"),
    ("sweep:\n  diagram: d.yaml\n  grid: {a.b: [1, 2]}\n  random: {a.b: uniform(0, 1)}\n",
     ":4:17: error: 'a.b' is both in grid: and in random:"),
])
def test_a_bad_sweep_file_names_file_line_and_column(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(DiagramError) as error:
        SweepSpec.from_file(path)
    assert f"{path}{message}" in str(error.value)


def test_the_command_line_sweeps_the_shipped_example_on_a_local_cluster(tmp_path, capsys):
    out = tmp_path / "sweep"
    code = main(["sweep", str(DIAGRAMS / "gierlak2019_sweep.yaml"), "--grid", "controller.seed=0:2",
                 "--set", "simulation.t_end=6", "--out", str(out), "--workers", "2", "--no-progress"])
    assert code == 0, capsys.readouterr().err
    with (out / "cases.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert sorted((r["surface.Ke"], r["controller.seed"]) for r in rows) == sorted(
        (ke, seed) for ke in ("800", "1333", "2000") for seed in ("0", "1"))
    assert all(r["status"] == "completed" and float(r["position_rms_cycle_1"]) > 0 for r in rows)
    assert all(r["position_rms_cycle_2"] == "nan" for r in rows)  # its window starts after 6 s
    assert (out / "summary.png").exists()
    assert "6 of 6 cases completed" in capsys.readouterr().out
    assert main(["sweep", str(DIAGRAMS / "gierlak2019_sweep.yaml"), "--out", str(out)]) == 2
    assert "exists: --resume" in capsys.readouterr().err
    assert main(["sweep", str(BENCHMARK), "--out", str(tmp_path / "x")]) == 2
    assert "nothing to sweep" in capsys.readouterr().err


def test_a_diagram_parameter_is_swept_by_its_name_and_min_abs_is_a_metric(tmp_path):
    """The study's sweep varies Ke and mu as diagram parameters (surface and model follow together)."""
    spec = SweepSpec.from_file(DIAGRAMS / "controller_study_sweep.yaml")
    assert spec.grid["Ke"] == [800, 1333, 2000] and spec.grid["mu"] == [0.02, 0.04, 0.08]
    assert len(spec.cases()) == 180
    spec.add_grid("Ke=900,1000")  # the --grid form takes a NAME too
    assert spec.grid["Ke"] == [900, 1000] and len(spec.cases()) == 120
    spec.grid = {"Ke": [900], "controller.seed": [0]}
    spec.overrides = ["simulation.t_end=1"]
    case = spec.cases()[0]
    row = run_case(str(spec.diagram), spec.overrides, case, spec.metrics, "compiled")
    assert row["status"] == "completed"
    with cosim.load(spec.diagram, ["simulation.t_end=1", "Ke=900"]) as diagram:
        result = diagram.simulate()
    assert diagram.blocks["surface"].params.Ke == 900
    margin = result["controller.singularity_margin"]
    assert float(row["min_singularity_margin"]) == margin.min() and margin.min() < margin.max()
    with pytest.raises(cosim.CosimError, match="--grid 'Ke': expected"):
        spec.add_grid("Ke")


@pytest.mark.parametrize(("option", "key", "words"), [
    ("--grid", "controller.kp=10,20", "block 'controller' (JointPDGravityController) has no parameter 'kp'\n"
                                      "  did you mean: Kp?"),
    ("--grid", "controler.Kp=10,20", "the diagram has no block 'controler'\n  did you mean: controller?"),
    ("--random", "controller.Kd=uniform(1, 3)", None),
    ("--random", "controller.kd=uniform(1, 3)", "has no parameter 'kd'\n  did you mean: Kd?"),
    ("--grid", "simulation.t_edn=1,2", "there is no setting simulation.t_edn\n  did you mean: t_end?"),
    ("--grid", "simulation.t_end=1,2", None),
    ("--grid", "controller.sample_time=0.001,0.002", None),
])
def test_every_sweep_key_is_checked_against_the_diagram_before_a_case_runs(tmp_path, capsys, option, key, words):
    out = tmp_path / "out"
    spec = SweepSpec.from_file(BENCHMARK)
    spec.add_grid(key) if option == "--grid" else spec.add_random(key)
    spec.samples = 2
    if words is None:
        assert spec.check() >= 2
        return
    with pytest.raises(DiagramError) as caught:
        spec.check()
    assert words in str(caught.value) and f"{option}/" in str(caught.value)
    capsys.readouterr()
    assert main(["sweep", str(BENCHMARK), option, key, "--samples", "2", "--out", str(out)]) == 2
    assert words.splitlines()[0] in capsys.readouterr().err
    assert not out.exists()  # nothing that refuses the corrected sweep


def test_cosim_check_of_a_sweep_file_checks_its_keys(tmp_path, capsys):
    path = tmp_path / "sweep.yaml"
    path.write_text(f"sweep:\n  diagram: {DIAGRAMS / 'gierlak2019.yaml'}\n  grid:\n    controller.sed: [0, 1]\n")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "has no parameter 'sed'" in err and "did you mean: seed?" in err
    path.write_text(f"sweep:\n  diagram: {DIAGRAMS / 'gierlak2019.yaml'}\n  grid:\n    controller.seed: [0, 1]\n")
    assert main(["check", str(path)]) == 0
