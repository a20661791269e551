"""Figures of recorded signals (matplotlib, no display needed)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from cosim.core.result import Result
from cosim.errors import CosimError

__all__ = ["plot_signals", "pyplot", "write_figures"]


def pyplot():
    """matplotlib.pyplot on the Agg backend (files only, no display)."""
    import matplotlib  # lazy: about 0.3 s to import, needed only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy, as above

    return plt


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
            ax.plot(result.time, values[:, i], label=f"[{i}]" if values.shape[1] > 1 else None)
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
                    ax.plot(x, y[:, j], label=label)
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
