"""``cosim.sweep()``: the cases of a ``SweepSpec`` run on Dask, one task per case, their rows
written to ``OUT/cases.csv`` as they arrive.

By default on a ``distributed.LocalCluster`` of processes (one per core, one thread each); with
``scheduler="tcp://host:8786"`` on that cluster instead, nothing else changed (its workers need
cosim installed and the diagram's files at the same paths: a shared file system, as for any
Dask job). Every case is a row: parameters, status (completed, diverged, failed, interrupted,
or error: the case could not be built, e.g. a bad parameter value), message, wall time, engine,
metrics. A failed case does not stop the sweep; a worker that dies is replaced and its case
rerun by Dask; Ctrl-C stops the sweep with every finished row on disk, and ``resume=True``
(``--resume``) runs only the cases without a row. At the end: ``OUT/cases.parquet`` (where
pyarrow is installed) and ``OUT/summary.png`` (each metric against each swept parameter).
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.analysis.metrics import Metric
from cosim.analysis.plotting import pyplot
from cosim.core.diagram import Endpoint
from cosim.engines.step import progress_bar
from cosim.errors import CosimError
from cosim.load.loader import load
from cosim.running import run_info
from cosim.sweeps.spec import Case, SweepSpec

__all__ = ["SweepResult", "case_row", "run_case", "sweep"]

FIXED_COLUMNS = ("case", "index")
OUTCOME_COLUMNS = ("status", "message", "wall_s", "engine")


def run_case(diagram: str, overrides: list[str], case: Case, metrics: dict[str, Metric], engine: str = "auto",
             series: str | None = None, start: str | None = None) -> dict[str, Any]:
    """Run one case (on a worker); its row, whatever happened. ``series``: a folder for the
    case's results.csv and run.json; ``start``: a state file every case goes on from."""

    started = time.perf_counter()
    row: dict[str, Any] = {"case": case.id, "index": case.index, **case.values}
    values = {name: math.nan for name in metrics}
    try:
        with load(diagram, [*overrides, *case.overrides()]) as d:
            for metric in metrics.values():
                metric.check(d)
                for e in metric.signals:
                    if e not in d.record and Endpoint(e.block, e.port) not in d.record:
                        d.record.append(e)
            result = d.simulate(engine=engine, start=start)
            for name, metric in metrics.items() if result.status == "completed" else ():  # else NaN
                values[name] = metric.evaluate(result.time, [_samples(result, e) for e in metric.signals])
            if series is not None:
                result.write(Path(series) / f"case_{case.index:05d}_{case.id}",
                             {**run_info(d, [*overrides, *case.overrides()]), "case": case.id})
        row.update(status=result.status, message=result.message, engine=result.info.get("engine", ""))
    except CosimError as exc:
        row.update(status="error", message=" ".join(str(exc).split()), engine="")
    except Exception as exc:  # a bug or an FMU crash in Python: still a row, the sweep goes on
        row.update(status="error", message=f"{type(exc).__name__}: {' '.join(str(exc).split())}", engine="")
    row["wall_s"] = time.perf_counter() - started
    row.update(values)
    return row


def _samples(result, e):
    if str(e) in result.signals:
        return result[str(e)].reshape(len(result.time), -1)[:, 0]
    return result[e.port_name].reshape(len(result.time), -1)[:, e.index or 0]


def case_row(row: dict[str, Any], columns: list[str]) -> list[str]:
    """A row as cases.csv writes it (floats as repr: they read back exactly)."""
    out = []
    for column in columns:
        value = row.get(column, "")
        out.append(repr(value) if isinstance(value, float) else str(value))
    return out


@dataclass
class SweepResult:
    """What a sweep left in ``folder``: every row of cases.csv (as text, this run's and any
    earlier ones'), how many cases this run ran, and whether it was interrupted."""

    folder: Path
    columns: list[str]
    rows: list[dict[str, str]]
    ran: int
    interrupted: bool = False
    figures: list[Path] = field(default_factory=list)

    @property
    def table(self) -> Path:
        return self.folder / "cases.csv"

    def failed(self) -> list[dict[str, str]]:
        return [r for r in self.rows if r["status"] != "completed"]


def _read_rows(table: Path) -> tuple[list[str], list[dict[str, str]]]:
    """Header and rows; a last line without its line end (a write cut short) is not a row."""
    with table.open(newline="") as f:
        text = f.read()
    if not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader, [])
    return header, [dict(zip(header, r)) for r in reader if len(r) == len(header)]


def _rewrite(table: Path, columns: list[str], rows: list[dict[str, str]]) -> None:
    temporary = table.with_suffix(f".{os.getpid()}.tmp")
    with temporary.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        writer.writerows([[r[c] for c in columns] for r in rows])
    temporary.replace(table)


def _client(workers: int | None, scheduler: str | None):
    """A dask.distributed Client: of the scheduler at ``scheduler``, or of a new LocalCluster."""
    try:
        from distributed import Client, LocalCluster  # lazy: about 1 s to import, for sweeps only
    except ImportError:
        raise CosimError("sweeps run on dask.distributed: pip install 'dask[distributed]'") from None
    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except OSError as exc:
            raise CosimError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    try:
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                               dashboard_address=None)
    except Exception as exc:  # e.g. spawned workers that cannot import the caller's __main__
        raise CosimError(f"cannot start a Dask LocalCluster: {type(exc).__name__}: {exc}") from None
    return Client(cluster), cluster


def sweep(spec: SweepSpec | str | Path, out: str | Path, workers: int | None = None, scheduler: str | None = None,
          resume: bool = False, keep_series: bool = False, progress: bool = False) -> SweepResult:
    """Run every case of ``spec`` (a SweepSpec, or a sweep file / diagram path) and write
    ``out/cases.csv``; see the module docstring. ``workers``: LocalCluster processes (default:
    one per core); ``scheduler``: the address of a running Dask scheduler instead."""
    if not isinstance(spec, SweepSpec):
        spec = SweepSpec.from_file(spec)
    spec.check()  # a bad diagram, override or metric fails here, once
    cases = spec.cases()
    folder = Path(out)
    table = folder / "cases.csv"
    columns = [*FIXED_COLUMNS, *spec.parameters, *OUTCOME_COLUMNS, *spec.metrics]
    done: dict[str, dict[str, str]] = {}
    if table.exists() and not _read_rows(table)[1]:
        table.unlink()  # a header and no row (a sweep that could not start): nothing to keep
    if table.exists():
        if not resume:
            raise CosimError(f"{table} exists: --resume to run only its missing cases, or choose another --out")
        header, rows = _read_rows(table)
        if header != columns:
            raise CosimError(f"{table} has other columns than this sweep ({', '.join(header)}): not the same sweep")
        done = {r["case"]: r for r in rows}
        _rewrite(table, columns, rows)  # without a row cut short by a crash, before appending
    todo = [c for c in cases if c.id not in done]
    folder.mkdir(parents=True, exist_ok=True)
    series = str((folder / "series").resolve()) if keep_series else None
    new = not table.exists()
    interrupted = False
    ran = 0
    with table.open("a", newline="") as f:
        writer = csv.writer(f)
        if new:
            writer.writerow(columns)
            f.flush()
        if todo:
            ran, interrupted = _run_on_dask(spec, todo, writer, f, columns, workers, scheduler, series, progress,
                                            total=len(cases), already=len(done))
    header, rows = _read_rows(table)
    result = SweepResult(folder, columns, rows, ran, interrupted)
    _write_parquet(table)
    result.figures = _summary_plot(result, spec)
    return result


def _run_on_dask(spec, todo, writer, f, columns, workers, scheduler, series, progress, total, already):
    from distributed import as_completed  # lazy: see _client

    client, cluster = _client(workers, scheduler)
    bar = progress_bar(total, progress, unit="case", initial=already, desc="sweep")
    ran, failed, interrupted = 0, 0, False  # this run's cases: done, not completed; Ctrl-C
    futures = []
    try:
        diagram = str(Path(spec.diagram).resolve())
        run = uuid.uuid4().hex[:8]  # task keys unique to this run, on a scheduler others share
        start = None if spec.start is None else str(Path(spec.start).resolve())
        futures = [client.submit(run_case, diagram, spec.overrides, case, spec.metrics, spec.engine, series, start,
                                 key=f"cosim-case-{case.id}-{run}", pure=False) for case in todo]
        by_key = {future.key: case for future, case in zip(futures, todo)}
        waits = {future.key: 3 for future in futures}
        pending = as_completed(futures)
        for future in pending:
            try:
                row = future.result()
            except Exception as exc:
                if future.status != "error" and waits[future.key] > 0:
                    # its result was lost with a worker that died after computing it (Dask
                    # recomputes it elsewhere): wait for it again
                    waits[future.key] -= 1
                    pending.add(future)
                    continue
                case = by_key[future.key]  # the task itself failed, e.g. its workers kept dying (KilledWorker)
                row = {"case": case.id, "index": case.index, **case.values, "status": "error",
                       "message": f"{type(exc).__name__}: {' '.join(str(exc).split())}", "wall_s": math.nan,
                       "engine": "", **{name: math.nan for name in spec.metrics}}
            writer.writerow(case_row(row, columns))
            f.flush()
            ran += 1
            failed += row["status"] != "completed"
            if bar is not None:
                bar.update(1)
                bar.set_postfix(failed=failed)
    except KeyboardInterrupt:
        interrupted = True
        for future in futures:
            future.cancel()
    finally:
        if bar is not None:
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    return ran, interrupted


def _write_parquet(table: Path) -> Path | None:
    """cases.parquet beside cases.csv, where pyarrow is installed (typed columns)."""
    try:
        import pyarrow.csv as pacsv  # optional (the test extra): cases.parquet only where installed
        import pyarrow.parquet as pq  # optional, as above
    except ImportError:
        return None
    path = table.with_suffix(".parquet")
    pq.write_table(pacsv.read_csv(table), path)
    return path


def _summary_plot(result: SweepResult, spec: SweepSpec) -> list[Path]:
    """summary.png: each metric (or the wall time, without metrics) against each swept
    parameter, completed cases only."""
    parameters = spec.parameters
    measures = list(spec.metrics) or ["wall_s"]
    rows = [r for r in result.rows if r["status"] == "completed"]
    if not parameters or not rows:
        return []
    plt = pyplot()
    fig, axes = plt.subplots(len(measures), len(parameters), squeeze=False,
                             figsize=(3.2 * len(parameters) + 1, 2.4 * len(measures) + 0.6))
    for j, parameter in enumerate(parameters):
        raw = [r[parameter] for r in rows]
        try:
            x = [float(v) for v in raw]
            ticks = None
        except ValueError:
            ticks = sorted(set(raw))
            x = [ticks.index(v) for v in raw]
        for i, measure in enumerate(measures):
            ax = axes[i][j]
            ax.plot(x, [float(r[measure]) if r[measure] else math.nan for r in rows], "o", ms=3, alpha=0.7)
            if ticks is not None:
                ax.set_xticks(range(len(ticks)), ticks)
            if i == len(measures) - 1:
                ax.set_xlabel(parameter)
            if j == 0:
                ax.set_ylabel(measure, fontsize=8)
            ax.grid(alpha=0.3)
    failed = len(result.rows) - len(rows)
    fig.suptitle(f"sweep: {len(rows)} completed cases" + (f" ({failed} not completed, not shown)" if failed else ""))
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    path = result.folder / "summary.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]
