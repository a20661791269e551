"""Figures of recorded signals (matplotlib, no display needed)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from cosim.core.result import Result
from cosim.errors import CosimError

__all__ = ["drawn_points", "plot_signals", "pyplot", "write_figures"]


def pyplot():
    """matplotlib.pyplot on the Agg backend (files only, no display)."""
    import matplotlib  # lazy: about 0.3 s to import, needed only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy, as above

    return plt


#: points per curve beyond which a curve is drawn from its envelope (figures are about 700-2000 px wide)
_MOST_POINTS = 4000


def drawn_points(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points of a curve that a figure draws: all of a short one; of a long one against an
    increasing x (time), the first, last, lowest and highest point of each of _MOST_POINTS / 4
    bins, in order, which draws the same picture at a figure's resolution (every peak kept);
    against another x (a path), every k-th point and the last."""
    x, y = np.asarray(x), np.asarray(y)
    n = y.size
    if n <= _MOST_POINTS:
        return x, y
    if not np.all(np.diff(x) >= 0):
        keep = np.unique(np.append(np.arange(0, n, math.ceil(n / _MOST_POINTS)), n - 1))
        return x[keep], y[keep]
    bins = _MOST_POINTS // 4
    edges = np.linspace(0, n, bins + 1).astype(int)
    finite = np.where(np.isfinite(y), y, 0.0)
    low = np.minimum.reduceat(finite, edges[:-1])
    high = np.maximum.reduceat(finite, edges[:-1])
    keep = [edges[:-1], edges[1:] - 1]
    for extreme in (low, high):  # the first index in each bin where the extreme is
        hit = finite == np.repeat(extreme, np.diff(edges))
        first = np.flatnonzero(hit)
        keep.append(first[np.searchsorted(first, edges[:-1])])
    keep = np.unique(np.concatenate(keep))
    return x[keep], y[keep]


def _label(result: Result, name: str) -> str:
    unit = result.unit(name)
    return f"{name} [{unit}]" if unit else name


def _check(result: Result, names: list[str]) -> None:
    for name in names:
        if name not in result:
            raise CosimError(f"no recorded signal '{name}' (recorded: {', '.join(result.signals)})")


def plot_signals(result: Result, signals: list[str], path: str | Path) -> Path:
    """One panel per signal (a port's elements share a panel) against time."""
    _check(result, signals)
    plt = pyplot()
    n = len(signals)
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.2 * n + 0.6), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], signals):
        values = result[name]
        values = values.reshape(len(result.time), -1)
        for i in range(values.shape[1]):
            ax.plot(*drawn_points(result.time, values[:, i]), label=f"[{i}]" if values.shape[1] > 1 else None)
        ax.set_ylabel(_label(result, name))
        ax.grid(True, alpha=0.3)
        if values.shape[1] > 1:
            ax.legend(loc="best", fontsize="small")
    axes[-1, 0].set_xlabel("time [s]")
    if result.status != "completed":
        fig.suptitle(f"{result.status}: {result.message}", fontsize="small", color="red")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _x_signals(panel: dict[str, Any]) -> list[str]:
    x = panel.get("x", [])
    return [x] if isinstance(x, str) else list(x)


def write_figures(result: Result, figures: dict[str, Any], out: str | Path) -> list[Path]:
    """The figures a diagram declares under ``figures:`` (file name -> panels), into ``out``."""
    if not figures:  # (no matplotlib import for nothing to draw)
        return []
    plt = pyplot()
    written = []
    for filename, spec in figures.items():
        panels = spec["panels"]
        for panel in panels:
            _check(result, [*panel["y"], *_x_signals(panel)])
        columns = spec.get("columns", 1 if len(panels) < 3 else 2)
        rows = math.ceil(len(panels) / columns)
        fig, axes = plt.subplots(rows, columns, figsize=(6 * columns, 2.8 * rows + 0.6), squeeze=False)
        for ax, panel in zip(axes.flat, panels):
            xs = _x_signals(panel)
            labels = panel.get("labels", [])
            curve = 0
            for i, name in enumerate(panel["y"]):
                x = result[xs[min(i, len(xs) - 1)]] if xs else result.time
                y = np.asarray(result[name]).reshape(len(result.time), -1)
                for j in range(y.shape[1]):
                    label = labels[curve] if curve < len(labels) else name + (f"[{j}]" if y.shape[1] > 1 else "")
                    ax.plot(*drawn_points(x, y[:, j]), label=label)
                    curve += 1
            ax.set_xlabel(panel.get("xlabel", _label(result, xs[0]) if xs else "time [s]"))
            ax.set_ylabel(panel.get("ylabel", _label(result, panel["y"][0])))
            if "title" in panel:
                ax.set_title(panel["title"], fontsize="medium")
            if panel.get("equal_axes"):
                ax.set_aspect("equal", adjustable="datalim")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best", fontsize="small")
        for ax in list(axes.flat)[len(panels):]:
            ax.set_visible(False)
        if "title" in spec:
            fig.suptitle(spec["title"])
        fig.tight_layout()
        path = Path(out) / filename
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
