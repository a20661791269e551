"""cosim: fixed-step co-simulation of block diagrams written in YAML.

>>> import cosim
>>> diagram = cosim.load("diagrams/spring_mass.yaml")
>>> result = diagram.simulate(t_end=5.0)
>>> result["plant.y"].shape
"""

from cosim.analysis.linearize import linearize, loop_transfer, to_control
from cosim.core.result import Result, read_results
from cosim.diagram import Diagram, Endpoint, Simulation
from cosim.errors import CosimError, DiagramError
from cosim.load.loader import load, load_text
from cosim.run import run
from cosim.sweeps.runner import SweepResult, sweep
from cosim.sweeps.spec import SweepSpec
from cosim.version import __version__

__all__ = [
    "CosimError",
    "Diagram",
    "DiagramError",
    "Endpoint",
    "Result",
    "Simulation",
    "SweepResult",
    "SweepSpec",
    "__version__",
    "linearize",
    "load",
    "loop_transfer",
    "load_text",
    "read_results",
    "run",
    "sweep",
    "to_control",
]
