"""A run's output folder holds one run: its results, its ``run.json`` and the figures drawn from
those results, never files of an earlier run beside them. A folder that already holds a run is
reused only when asked (``--overwrite``); then the files that run wrote (``run.json``'s ``files``)
are removed first, and nothing else in the folder is touched."""

from __future__ import annotations

import json
from pathlib import Path

from cosim.errors import CosimError

__all__ = ["RUN_FILES", "OutputFolderError", "claim", "files_written"]

#: what a run writes besides its figures (a run.json of a version before ``files`` lists these)
RUN_FILES = ("results.csv", "results.parquet", "results.mat", "run.json", "events.csv", "plot.png", "batch.csv")


class OutputFolderError(CosimError):
    """An output folder that holds another run."""


def _earlier_run(out: Path) -> list[Path]:
    """The files of the run in ``out`` (empty: none there)."""
    record = out / "run.json"
    names: list[str] = [name for name in RUN_FILES if (out / name).is_file()]
    if record.is_file():
        try:
            listed = json.loads(record.read_text()).get("files", [])
        except (ValueError, AttributeError):
            listed = []
        names += [name for name in listed if isinstance(name, str) and name not in names]
    if (out / "variant_0000").is_dir():
        names += sorted(p.name for p in out.glob("variant_[0-9][0-9][0-9][0-9]") if p.is_dir())
    # only names inside the folder: a run.json edited by hand never points outside it
    return [out / name for name in dict.fromkeys(names) if Path(name).name == name and (out / name).exists()]


def claim(out: str | Path, overwrite: bool = False) -> Path:
    """``out`` ready for a new run: made where missing; where it holds a run, refused (an
    ``OutputFolderError`` naming its files and the fix) unless ``overwrite``, which removes
    that run's files."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputFolderError(f"output folder {out} is a file")
    earlier = _earlier_run(out) if out.is_dir() else []
    if earlier and not overwrite:
        shown = ", ".join(p.name for p in earlier[:4]) + (f" and {len(earlier) - 4} more" if len(earlier) > 4 else "")
        raise OutputFolderError(f"{out} holds another run ({shown}); --overwrite replaces it "
                                f"(overwrite=True in Python), or choose another --out")
    for path in earlier:
        if path.is_dir():
            for inner in sorted(path.rglob("*"), reverse=True):
                inner.rmdir() if inner.is_dir() else inner.unlink()
            path.rmdir()
        else:
            path.unlink()
    out.mkdir(parents=True, exist_ok=True)
    return out


def files_written(out: Path, paths: list[Path]) -> None:
    """Record in ``out/run.json`` the files this run wrote (what ``--overwrite`` removes next time)."""
    record = out / "run.json"
    info = json.loads(record.read_text())
    info["files"] = sorted({Path(p).name for p in paths} | {"run.json"})
    record.write_text(json.dumps(info, indent=2) + "\n")
