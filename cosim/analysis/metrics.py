"""Error measures over time windows, for comparing runs whose trajectories drift apart, and the
per-case metrics of a sweep (``metrics:`` in a sweep file)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.core.diagram import Endpoint
from cosim.errors import DiagramError

__all__ = ["Metric", "max_abs_difference", "parse_metrics", "windowed_rms"]


def windowed_rms(time: np.ndarray, values: np.ndarray, windows: Sequence[tuple[float, float]]) -> np.ndarray:
    """RMS of ``values`` (N,) or (N, m) over each window [start, end) in s: shape (len(windows), ...)."""
    out = []
    for start, end in windows:
        inside = (time >= start) & (time < end)
        if not inside.any():
            raise ValueError(f"no samples in the window [{start}, {end}) s")
        out.append(np.sqrt(np.mean(np.square(values[inside]), axis=0)))
    return np.array(out)


def max_abs_difference(time_a: np.ndarray, a: np.ndarray, time_b: np.ndarray, b: np.ndarray,
                       until: float) -> float:
    """max |a - b| over the common sample times t <= until (runs at different steps share every
    sample of the coarser one)."""
    common, ia, ib = np.intersect1d(np.round(time_a, 9), np.round(time_b, 9), return_indices=True)
    keep = common <= until
    return float(np.max(np.abs(a[ia[keep]] - b[ib[keep]])))


_KINDS = ("rms", "max_abs", "min_abs", "final")


@dataclass(frozen=True)
class Metric:
    """One number per run: ``kind`` (rms, max_abs, min_abs or final) of a signal element, or of the
    difference ``a - b`` of two, over ``window`` [start, end) s (None: the whole run)."""

    name: str
    kind: str
    signals: tuple[Endpoint, ...]
    window: tuple[float, float] | None = None
    where: str = ""  # file:line:column of its declaration, for errors

    def check(self, diagram) -> None:
        """Each signal exists and is one element (``port[i]`` or a port of size 1)."""
        for e in self.signals:
            block = diagram.blocks.get(e.block)
            port = next((p for p in block.output_ports() if p.name == e.port), None) if block else None
            if port is None:
                raise DiagramError(self.where, f"metric '{self.name}': the diagram has no output {e.port_name}")
            if e.index is None and port.size != 1:
                raise DiagramError(self.where, f"metric '{self.name}': {e.port_name} has {port.size} elements; "
                                               f"name one, e.g. {e.port_name}[0]")
            if e.index is not None and e.index >= port.size:
                raise DiagramError(self.where, f"metric '{self.name}': {e} is beyond the {port.size} elements")

    def evaluate(self, time: np.ndarray, values: Sequence[np.ndarray]) -> float:
        """From the signals' samples (one array per signal, aligned with ``time``)."""
        v = values[0] - values[1] if len(values) == 2 else values[0]
        if self.window is not None:
            inside = (time >= self.window[0]) & (time < self.window[1])
            v = v[inside]
        if v.size == 0:
            return float("nan")
        if self.kind == "rms":
            return float(np.sqrt(np.mean(np.square(v))))
        if self.kind == "max_abs":
            return float(np.max(np.abs(v)))
        if self.kind == "min_abs":
            return float(np.min(np.abs(v)))
        return float(v[-1])


def parse_metrics(section: Mapping[str, Any], where) -> dict[str, Metric]:
    """The ``metrics:`` section: ``name: {rms|max_abs|min_abs|final: SIGNAL or [A, B], window: [t0, t1]}``
    (``where`` is the file's ``cosim.load.yaml_source.Locations``)."""
    if not isinstance(section, dict):
        raise DiagramError(where.where(("metrics",)),
                           "metrics: is a mapping of names to {rms|max_abs|min_abs|final: ...}")
    out = {}
    for name, spec in section.items():
        at = where.where(("metrics", name))
        if not isinstance(spec, dict):
            raise DiagramError(at, f"metric '{name}' is a mapping like {{rms: 'controller.e[0]', window: [5, 17]}}")
        kinds = [k for k in spec if k in _KINDS]
        extra = [k for k in spec if k not in (*_KINDS, "window")]
        if len(kinds) != 1 or extra:
            raise DiagramError(at, f"metric '{name}' needs exactly one of {', '.join(_KINDS)} (and optionally window)",
                               f"got keys: {', '.join(map(str, spec))}")
        kind = kinds[0]
        targets = spec[kind] if isinstance(spec[kind], list) else [spec[kind]]
        if not 1 <= len(targets) <= 2:
            raise DiagramError(at, f"metric '{name}': one signal, or two for their difference a - b")
        try:
            signals = tuple(Endpoint.parse(str(t)) for t in targets)
        except ValueError as exc:
            raise DiagramError(at, f"metric '{name}': {exc}") from None
        window = spec.get("window")
        if window is not None:
            ok = isinstance(window, list) and len(window) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in window) and window[0] < window[1]
            if not ok:
                raise DiagramError(where.where(("metrics", name, "window")),
                                   f"metric '{name}': window is [start, end] in s with start < end")
            window = (float(window[0]), float(window[1]))
        out[str(name)] = Metric(str(name), kind, signals, window, at)
    return out
