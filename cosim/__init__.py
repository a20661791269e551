"""cosim: fixed-step co-simulation of block diagrams written in YAML.

>>> import cosim
>>> diagram = cosim.load("diagrams/spring_mass.yaml")
>>> result = diagram.simulate(t_end=5.0)
>>> result["plant.y"].shape  # a scalar port: (samples,); a vector port: (samples, size)
(5001,)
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
    "ExportError",
    "Endpoint",
    "Result",
    "Simulation",
    "SweepResult",
    "SweepSpec",
    "__version__",
    "export_fmu",
    "linearize",
    "load",
    "loop_transfer",
    "load_text",
    "read_results",
    "run",
    "sweep",
    "to_control",
]


def __getattr__(name: str):
    """``cosim.export_fmu`` and ``cosim.ExportError``, imported on first use: fmu.exporting imports
    cosim's lower layers, so importing it here, while ``cosim`` initialises, would import it half built."""
    if name in ("export_fmu", "ExportError"):
        from fmu.exporting import export  # lazy: see the docstring (a cycle through cosim's __init__)

        return getattr(export, name)
    raise AttributeError(f"module 'cosim' has no attribute '{name}'")

