"""cosim: fixed-step co-simulation of block diagrams written in YAML.

>>> import cosim
>>> diagram = cosim.load("diagrams/spring_mass.yaml")
>>> result = diagram.simulate(t_end=5.0)
>>> result["plant.y"].shape
"""

from cosim.diagram import Diagram, Endpoint, Simulation
from cosim.errors import CosimError, DiagramError
from cosim.linearize import linearize, loop_transfer, to_control
from cosim.loader import load, load_text
from cosim.result import Result, read_results
from cosim.run import run
from cosim.sweep_spec import SweepSpec
from cosim.sweeps import SweepResult, sweep

__version__ = "0.1.0"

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
