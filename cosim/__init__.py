"""cosim: fixed-step co-simulation of block diagrams written in YAML.

>>> import cosim
>>> diagram = cosim.load("diagrams/spring_mass.yaml")
>>> result = diagram.simulate(t_end=5.0)
>>> result["plant.y"].shape  # a scalar port: (samples,); a vector port: (samples, size)
(5001,)
"""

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


_LAZY = {"export_fmu": "fmu.exporting.export", "ExportError": "fmu.exporting.export",
         "linearize": "cosim.analysis.linearize", "loop_transfer": "cosim.analysis.linearize",
         "to_control": "cosim.analysis.linearize"}


def __getattr__(name: str):
    """``cosim.export_fmu``, ``cosim.ExportError`` and the python-control bridge, imported on
    first use: fmu.exporting imports cosim's lower layers, so importing it here, while ``cosim``
    initialises, would import it half built; python-control and scipy.signal take 2 s to import,
    which every ``cosim`` command and script would pay whether it linearises or not."""
    if name in _LAZY:
        import importlib  # lazy: see the docstring (a cycle through cosim's __init__; start-up time)

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'cosim' has no attribute '{name}'")
