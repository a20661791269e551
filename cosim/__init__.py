"""cosim: fixed-step co-simulation of block diagrams written in YAML.

>>> import cosim
>>> diagram = cosim.load("diagrams/spring_mass.yaml")
>>> result = diagram.simulate(t_end=5.0)
>>> result["plant.y"].shape  # a scalar port: (samples,); a vector port: (samples, size)
(5001,)

Every name below is imported from its module on first use (PEP 562, the table ``_LAZY``):
``import cosim`` costs a few milliseconds, and a script or a command pays for what it uses
(issue #29: loading a diagram needs neither the sweeps nor the FMU exporter).
"""

import importlib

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

#: each public name -> the module that defines it
_LAZY = {
    "CosimError": "cosim.errors", "DiagramError": "cosim.errors",
    "Diagram": "cosim.diagram", "Endpoint": "cosim.diagram", "Simulation": "cosim.diagram",
    "Result": "cosim.core.result", "read_results": "cosim.core.result",
    "load": "cosim.load.loader", "load_text": "cosim.load.loader",
    "run": "cosim.running",
    "sweep": "cosim.sweeps.runner", "SweepResult": "cosim.sweeps.runner", "SweepSpec": "cosim.sweeps.spec",
    "export_fmu": "fmu.exporting.export", "ExportError": "fmu.exporting.export",
    "linearize": "cosim.analysis.linearize", "loop_transfer": "cosim.analysis.linearize",
    "to_control": "cosim.analysis.linearize",
}

# The package cosim.load (its docstring alone) imported now and its name taken back: importing it
# binds it on cosim, where the name is the function's, and a package is imported only once.
importlib.import_module("cosim.load")
del globals()["load"]


def __getattr__(name: str):
    """A public name's value, imported from its module (``_LAZY``) on first use and kept. The
    FMU exporter imports cosim's lower layers, so importing it while ``cosim`` initialises would
    import it half built; python-control and scipy.signal take 2 s to import, the block library
    and the engines 0.3 s, which every script would pay whether it used them or not."""
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'cosim' has no attribute '{name}'")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
