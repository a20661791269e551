"""Whole-simulation snapshots: everything a run needs to go on from a communication point, bit
for bit, in this process or a new one.

A ``SimulationState`` is taken at the last communication point of a run
(``diagram.simulate(t_end=20, keep_state=True).state``) and continued with
``diagram.simulate(t_end=50, start=state)``. It holds the engine's own arrays (signals, continuous
and discrete states, the event locator's state and log) and each block's ``Block.snapshot()``
(modes; an FMU's serialised FMU state), the communication point k and the step h. Saved as one
NumPy ``.npz`` (arrays, and the rest as JSON text), read back without pickle.

A state fits only a diagram of the same structure (``structure_digest``: blocks and their types,
state and port sizes, modes, sample times, connections, solver) run with the same step on the same
engine; parameter values may differ (a sweep of force gains from one trained network).
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.core.diagram import BlockDiagram, Simulation
from cosim.errors import CosimError

__all__ = ["SimulationState", "StateError", "structure_digest"]

FORMAT = "cosim-state/1"


class StateError(CosimError):
    """A state file that cannot be read, or that does not fit the diagram it is given to."""


def structure_digest(diagram: BlockDiagram) -> str:
    """What a state depends on: not parameter values, which a continued run may change."""
    blocks = []
    for name in diagram.order:
        block = diagram.blocks[name]
        ports = [[p.name, p.size] for p in (*block.input_ports(), *block.output_ports())]
        blocks.append([name, type(block).__name__, list(block.state_names()), int(block.modes.size), ports,
                       str(block.sample_time)])
    connections = sorted(f"{c.source} -> {c.target}" for c in diagram.connections)
    text = json.dumps([blocks, connections, diagram.simulation.solver])
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class SimulationState:
    """A run's state at communication point ``k`` (t = k h), taken by ``engine``."""

    engine: str
    digest: str
    diagram: str  # its name, for messages
    k: int
    h: float
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    blocks: dict[str, dict] = field(default_factory=dict)  # Block.snapshot() of each block that has one
    extra: dict = field(default_factory=dict)  # the engine's other values (JSON)

    @property
    def time(self) -> float:
        """t = k h in s."""
        return self.k * self.h

    def check(self, diagram: BlockDiagram, simulation: Simulation, engine: str) -> None:
        """Refuse a diagram, a step or an engine this state does not fit (StateError)."""
        if self.digest != structure_digest(diagram):
            raise StateError(f"the state was saved from diagram '{self.diagram}', whose structure differs from "
                             f"diagram '{diagram.name}' (blocks, ports, states or connections)")
        if self.h != simulation.step:
            raise StateError(f"the state was saved at step {self.h:g} s; this run's step is {simulation.step:g} s")
        if self.engine != engine:
            raise StateError(f"the state was saved by the {self.engine} engine; continue it with "
                             f"engine='{self.engine}' (this run chose {engine})")
        if round(simulation.t_end / simulation.step) < self.k:
            raise StateError(f"the state is at t = {self.time:g} s, after this run's end ({simulation.t_end:g} s)")

    def save(self, path: str | Path) -> Path:
        """Write the state to ``path`` (.npz)."""
        path = Path(path)
        meta = {"format": FORMAT, "engine": self.engine, "digest": self.digest, "diagram": self.diagram,
                "k": self.k, "h": self.h, "blocks": self.blocks, "extra": self.extra}
        with path.open("wb") as handle:  # (np.savez would append .npz to another suffix)
            np.savez(handle, __meta__=np.array(json.dumps(meta)), **self.arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimulationState:
        """Read a state ``save`` wrote (no pickle: arrays and JSON text only)."""
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                meta = json.loads(str(data["__meta__"]))
                arrays = {name: data[name] for name in data.files if name != "__meta__"}
        except OSError as exc:
            raise StateError(f"{path}: cannot read it ({exc.strerror or exc})") from None
        except zipfile.BadZipFile:  # cut short (a copy or a disk that filled up), or never one
            raise StateError(f"{path}: not a whole state file (truncated or damaged: its archive does not "
                             "read); write it again with --save-state") from None
        except (ValueError, KeyError, json.JSONDecodeError, EOFError):
            raise StateError(f"{path}: not a state file (one written by --save-state or state.save)") from None
        if meta.get("format") != FORMAT:
            raise StateError(f"{path}: not a state file of this version ({meta.get('format')!r}, expected {FORMAT})")
        return cls(meta["engine"], meta["digest"], meta["diagram"], int(meta["k"]), float(meta["h"]), arrays,
                   meta["blocks"], meta["extra"])
