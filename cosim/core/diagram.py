"""A built block diagram as data: blocks, connections, evaluation order, simulation settings.

Every layer reads it; nothing here knows about files (beyond where the diagram came from) or
engines. ``cosim.Diagram`` (``cosim/diagram.py``) is this plus the user's verbs (simulate,
linearise)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from blocks.base import Block, Port
from cosim.core.schedule import Evaluation, Schedule

__all__ = ["BlockDiagram", "Connection", "Endpoint", "Simulation"]

_ENDPOINT = re.compile(r"^([A-Za-z_]\w*)\.([A-Za-z_]\w*)(?:\[(\d+)\])?$")


@dataclass(frozen=True)
class Endpoint:
    """``block.port`` or, with ``index``, the element ``block.port[index]`` (0-based)."""

    block: str
    port: str
    index: int | None = None

    @classmethod
    def parse(cls, text: str) -> Endpoint:
        match = _ENDPOINT.match(text)
        if not match:
            raise ValueError(f"'{text}' is not 'block.port' or 'block.port[i]'")
        block, port, index = match.groups()
        return cls(block, port, None if index is None else int(index))

    @property
    def port_name(self) -> str:
        return f"{self.block}.{self.port}"

    def __str__(self) -> str:
        return self.port_name + ("" if self.index is None else f"[{self.index}]")


@dataclass(frozen=True)
class Connection:
    """``source`` output feeds ``target`` input. ``follows``: a connection the loader derived
    (``Port.follows``), the one it came with; None for a connection the diagram writes."""

    source: Endpoint
    target: Endpoint
    follows: Connection | None = field(default=None, compare=False)


@dataclass(frozen=True)
class StepControl:
    """An error-controlled communication step (``cosim.engines.step_control``): each macro step
    estimated by step doubling on the co-simulation units' coupling signals, kept where the
    estimate is within ``tolerance`` (relative to 1 + |value|), else repeated from the saved
    state with a smaller step, in [``min_step``, ``max_step``] s (default: the output interval
    / 64 (at most max_step), the output interval, ``simulation.step``)."""

    tolerance: float = 1e-6
    min_step: float | None = None
    max_step: float | None = None


@dataclass
class Simulation:
    """Master settings: end time and communication step in s, fixed-step solver name."""

    t_end: float = 10.0
    step: float = 1e-3
    solver: str = "rk4"
    record_every: int = 1  # record every k-th communication point (and the last)
    event_tolerance: float = 1e-10  # s: how close a located state event is to its exact time
    loop_solver: str = "newton"  # algebraic loops: newton, or none (rejected at load time)
    loop_tolerance: float = 1e-10  # relative change of a torn value at which a loop is solved
    loop_max_iterations: int = 20  # Newton iterations before a loop fails
    results_format: str = "csv"  # the results file cosim run writes (simulation.results.format): csv, parquet, mat
    results_plots: bool = False  # cosim run draws the diagram's figures (simulation.results.plots; --plots)
    #: co-simulation units' inputs over a step: 0 held; 1, 2 extrapolated by a polynomial of that
    #: order (``cosim.engines.input_rates``: as input derivatives where the FMU takes them)
    input_extrapolation: int = 0
    #: an error-controlled communication step; ``step`` is then the output interval (None: fixed steps)
    step_control: StepControl | None = None
    #: the start point: ``propagate`` sets the connected inputs of co-simulation units coupled without
    #: feedthrough in their Initialization Mode, as libcosim does (``cosim.engines.start_point``);
    #: ``start_values``: each starts from its inputs' start values
    initialization: str = "propagate"


@dataclass
class BlockDiagram:
    """A checked diagram: its blocks, their connections and the order of evaluation (the
    direct-feedthrough graph's topological order), ready for any engine."""

    name: str
    blocks: dict[str, Block]
    connections: list[Connection]
    simulation: Simulation
    order: list[str]
    record: list[Endpoint]
    #: the evaluations at a point and the algebraic loops (default: each block once, in ``order``)
    schedule: Schedule | None = None
    description: str = ""
    source: str = "<string>"
    sha256: str = ""
    parameters: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)
    block_types: dict[str, str] = field(default_factory=dict)
    #: what engines built for this diagram (generated code), kept with it; never compared
    artefacts: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.schedule is None:
            self.schedule = Schedule(tuple(Evaluation(name) for name in self.order))

    def output_port(self, endpoint: Endpoint) -> Port:
        return next(p for p in self.blocks[endpoint.block].output_ports() if p.name == endpoint.port)

    def close(self) -> None:
        """Release what blocks hold outside Python (FMU instances, extracted FMU files)."""
        for block in self.blocks.values():
            close = getattr(block, "close", None)
            if close is not None:
                close()

    def __enter__(self) -> BlockDiagram:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def block_parameters(self) -> dict[str, dict[str, Any]]:
        """Every block's parameter values (after overrides), as plain JSON-able data."""
        out = {}
        for name, block in self.blocks.items():
            out[name] = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in block.params.items()}
        return out
