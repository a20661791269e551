"""Result files as Apache Parquet (through pyarrow): one float64 column per recorded element,
``time`` first; each field's metadata holds its ``unit`` and ``description``, the schema's
``cosim`` entry the signals (name, size, unit, description) as JSON. pandas, polars, DuckDB and
Spark read it; ``cosim.read_results`` reads it back bit for bit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["read_parquet", "write_parquet"]


def write_parquet(path: str | Path, time: np.ndarray, columns: list[str], data: np.ndarray,
                  units: list[str | None], descriptions: list[str], signals: dict) -> None:
    """``data`` (samples x columns) against ``time`` [s]; ``units`` and ``descriptions`` per
    column; ``signals``: name -> {size, unit, description}, kept in the schema's metadata."""
    import pyarrow as pa  # lazy: pyarrow takes 0.3 s to import; only this format needs it
    import pyarrow.parquet as pq  # lazy, as above

    fields = [pa.field("time", pa.float64(), metadata={"unit": "s", "description": "time"})]
    arrays = [pa.array(np.asarray(time, dtype=float))]
    for k, name in enumerate(columns):
        meta = {"description": descriptions[k]} | ({"unit": units[k]} if units[k] else {})
        fields.append(pa.field(name, pa.float64(), metadata=meta))
        arrays.append(pa.array(np.ascontiguousarray(data[:, k], dtype=float)))
    schema = pa.schema(fields, metadata={"cosim": json.dumps({"signals": signals})})
    pq.write_table(pa.Table.from_arrays(arrays, schema=schema), str(path))


def read_parquet(path: str | Path) -> tuple[np.ndarray, list[str], np.ndarray, dict]:
    """(time, column names, data (samples x columns), the signals of the schema's metadata)."""
    import pyarrow.parquet as pq  # lazy: see write_parquet

    table = pq.read_table(str(path))
    names = table.column_names
    if not names or names[0] != "time":
        raise ValueError(f"{path}: the first column is not 'time'")
    meta = (table.schema.metadata or {}).get(b"cosim")
    signals = json.loads(meta)["signals"] if meta else {}
    columns = [np.asarray(table.column(k).to_numpy(), dtype=float) for k in range(table.num_columns)]
    data = np.column_stack(columns[1:]) if len(columns) > 1 else np.zeros((len(columns[0]), 0))
    return columns[0], names[1:], data, signals
