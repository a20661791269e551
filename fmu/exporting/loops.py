"""Algebraic loops inside an exported selection: torn where the engines tear them
(``cosim.core.schedule``), solved in the FMU by the same Newton iteration (``cosim.engines.loops``).

Each torn connection's input element becomes an FMU variable of its own (``loop.<block>.<port>``,
local), the unknown of the loop; what its source computes from it is the value it must equal.
``model_outputs`` solves the torn values first (``solve_tears`` in ``c/runtime_common.c``: from
the values the last call left, |g - x| <= tolerance (1 + |x|), the Newton matrix I - dg/dx exact
from the links' chain rule), so every other function of the model reads consistent values. The
exact Jacobian (directional derivatives) holds the implicit part: dy/dk = dy/dk|x + dy/dx dx/dk
with dx/dk = (I - dg/dx)^-1 dg/dk (``tear_jacobian``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from cosim.core.diagram import BlockDiagram, Connection
from cosim.core.schedule import ScheduleError, schedule
from cosim.errors import CosimError

if TYPE_CHECKING:  # annotations only
    import sympy as sp

__all__ = ["Tear", "loop_defines", "torn_inputs"]


@dataclass
class Tear:
    """One torn input element: its unknown (the link's placeholder), the output element it must
    equal (block, port, element) and the FMU variable that holds it."""

    unknown: sp.Symbol
    source: tuple[str, str, int]
    name: str


def torn_inputs(diagram: BlockDiagram, names: list[str], feeds: dict[tuple[str, str], Connection]
                ) -> tuple[set[tuple[str, str]], list[str]]:
    """The inputs (block, port) of the selection at which its loops are torn, and each loop's cycle."""
    blocks = {n: diagram.blocks[n] for n in diagram.order if n in names}
    try:
        plan = schedule(blocks, list(feeds.values()))
    except ScheduleError as error:
        raise CosimError(f"the selection: {error}") from None
    torn = {(c.target.block, c.target.port) for loop in plan.loops for c in loop.tears}
    return torn, [loop.cycle for loop in plan.loops]


def loop_defines(n_tears: int, vrs: list[int], cycles: list[str], tolerance: float, max_iterations: int) -> str:
    """The C the runtime's ``solve_tears`` reads (before the runtime is included)."""
    text = "; ".join(cycles).replace("\\", "").replace('"', "'")
    return "\n".join([f"#define CR_NT {n_tears}", f"#define CR_TEAR_VRS {{{', '.join(map(str, vrs)) or '0'}}}",
                      f"#define CR_LOOP_MAX_N {max(1, n_tears)}", f"#define LOOP_TOLERANCE {tolerance!r}",
                      f"#define LOOP_MAX_ITERATIONS {int(max_iterations)}", f'#define LOOP_TEXT "{text}"'])
