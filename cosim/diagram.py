"""A built diagram: blocks, connections, simulation settings. What the loader returns and the
master runs; knows nothing about files beyond where it came from."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from blocks.base import Block, Port

if TYPE_CHECKING:
    from cosim.batch import BatchResult
    from cosim.result import Result

__all__ = ["ENGINES", "Connection", "Diagram", "Endpoint", "Simulation", "generated_engine", "has_c_compiler"]

ENGINES = ("auto", "compiled", "python", "interpreted")


def has_c_compiler() -> bool:
    """Whether gcc is on PATH (the compiled and hybrid engines need it)."""
    import shutil

    return shutil.which("gcc") is not None


def generated_engine(engine: str) -> str:
    """Which generated code runs a diagram both can run when ``engine`` (auto, compiled or
    python) is asked for: python when asked, or for auto without gcc; else compiled."""
    return "python" if engine == "python" or (engine == "auto" and not has_c_compiler()) else "compiled"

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
    source: Endpoint
    target: Endpoint


@dataclass
class Simulation:
    """Master settings: end time and communication step in s, fixed-step solver name."""

    t_end: float = 10.0
    step: float = 1e-3
    solver: str = "rk4"
    record_every: int = 1  # record every k-th communication point (and the last)


@dataclass
class Diagram:
    """A checked diagram, ready to simulate."""

    name: str
    blocks: dict[str, Block]
    connections: list[Connection]
    simulation: Simulation
    order: list[str]
    record: list[Endpoint]
    description: str = ""
    source: str = "<string>"
    sha256: str = ""
    parameters: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)
    block_types: dict[str, str] = field(default_factory=dict)
    _models: dict = field(default_factory=dict, repr=False, compare=False)  # generated code, by engine

    def output_port(self, endpoint: Endpoint) -> Port:
        return next(p for p in self.blocks[endpoint.block].output_ports() if p.name == endpoint.port)

    def simulate(
        self,
        t_end: float | None = None,
        step: float | None = None,
        solver: str | None = None,
        progress: bool = False,
        engine: str = "auto",
        batch: Mapping[str, Iterable[Any]] | None = None,
    ) -> Result | BatchResult:
        """Run the fixed-step master from t = 0 to ``t_end`` (s) with communication step
        ``step`` (s); defaults from the diagram's ``simulation:`` section.

        ``engine`` (every engine gives the same numbers, bit for bit, where it can run):

        * ``compiled``: one generated C loop (needs gcc; every block a continuous block with
          ``equations()``);
        * ``python``: the same loop generated as Python (no compiler); diagrams it cannot run
          go to the interpreted master;
        * ``interpreted``: the Python master calling each block's ``outputs``/``derivatives``
          (any block: FMUs, plain Python blocks);
        * ``auto``: compiled, else (co-simulation FMUs and sampled blocks beside compiled
          continuous blocks) hybrid, else python, else interpreted.

        ``result.info["engine"]`` says which ran, ``result.info["python_because"]`` why not
        the compiled engine. ``batch={"controller.seed": range(256)}`` runs that many variants
        (several keys are zipped) side by side and returns a ``cosim.batch.BatchResult``."""
        from cosim.compiled import compiled_blocks, why_not_compiled, why_not_hybrid
        from cosim.master import Master

        sim = Simulation(
            t_end=self.simulation.t_end if t_end is None else t_end,
            step=self.simulation.step if step is None else step,
            solver=self.simulation.solver if solver is None else solver,
            record_every=self.simulation.record_every,
        )
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
        if batch is not None:
            from cosim.batch import run_batch

            return run_batch(self, batch, sim, engine=engine)
        same_solver = sim.solver == self.simulation.solver
        reason = why_not_compiled(self) if same_solver else "another solver than the diagram's"
        if engine in ("compiled", "auto", "python") and reason is None:
            chosen = generated_engine(engine)
            result = self.generated_model(chosen).run(sim)
            if chosen == "python":
                result.info["python_because"] = "engine=python" if engine == "python" else "no C compiler (gcc)"
            return result
        if engine == "compiled":
            raise ValueError(f"the compiled engine cannot run diagram '{self.name}': {reason}")
        if engine == "auto" and same_solver and why_not_hybrid(self) is None and has_c_compiler():
            from cosim.compiled import run_with_slaves

            model = self.generated_model("hybrid")
            result = run_with_slaves(model, self, sim)
            stepped_by = "compiled loop"
            if result is None:
                result, stepped_by = Master(self, sim, kernel=model).run(progress=progress), "Python master"
            result.info.update(engine="hybrid", python_because=reason, compiled_blocks=sorted(compiled_blocks(self)),
                               external_blocks_stepped_by=stepped_by)
            return result
        result = Master(self, sim).run(progress=progress)
        result.info.update(engine="interpreted", python_because=reason or f"engine={engine}")
        return result

    def generated_model(self, engine: str):
        """The generated code of this diagram for ``engine`` (compiled, python or hybrid), built
        (or loaded from the disk cache) once."""
        if engine not in self._models:
            from cosim.compiled import CompiledModel
            from cosim.generated import PythonModel

            self._models[engine] = PythonModel(self) if engine == "python" else \
                CompiledModel(self, hybrid=engine == "hybrid")
        return self._models[engine]

    def to_control(self, inputs: list[str] | None = None, at=None):
        """The continuous part as a python-control NonlinearIOSystem (see cosim.linearize)."""
        from cosim.linearize import to_control

        return to_control(self, inputs=inputs, at=at)

    def close(self) -> None:
        """Release what blocks hold outside Python (FMU instances, extracted FMU files)."""
        for block in self.blocks.values():
            close = getattr(block, "close", None)
            if close is not None:
                close()

    def __enter__(self) -> Diagram:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def block_parameters(self) -> dict[str, dict[str, Any]]:
        """Every block's parameter values (after overrides), as plain JSON-able data."""
        out = {}
        for name, block in self.blocks.items():
            out[name] = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in block.params.items()}
        return out
