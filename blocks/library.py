"""The block registry: the built-in library, plug-ins from the ``cosim.blocks`` entry-point
group, and ``package.module:Class`` references."""

from __future__ import annotations

import importlib
import re
import sys
from pathlib import Path

from blocks.arithmetic import Gain, LinearTransformation, Product, Saturation, Sum
from blocks.base import Block
from blocks.discrete import UnitDelay, ZeroOrderHold
from blocks.linear import Integrator, StateSpace, TransferFunction
from blocks.robot import (
    FlexibleSurface,
    JointPDGravityController,
    JointSineReference,
    ModelBasedForcePositionController,
    NeuralForcePositionController,
    SigmoidForceProfile,
    SigmoidMotionProfile,
    TwoLinkPlanarArm,
)
from blocks.routing import Demux, Mux
from blocks.sources import Constant, Sine, Step

__all__ = ["BUILTIN_BLOCKS", "ENTRY_POINT_GROUP", "UnknownBlockType", "available_blocks", "resolve"]

ENTRY_POINT_GROUP = "cosim.blocks"
_CLASS_PATH = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*$")

BUILTIN_BLOCKS: dict[str, type[Block]] = {
    cls.__name__: cls
    for cls in (
        Constant, Step, Sine, Gain, LinearTransformation, Sum, Product, Saturation, Integrator, TransferFunction,
        StateSpace, ZeroOrderHold, UnitDelay, Mux, Demux,
        TwoLinkPlanarArm, FlexibleSurface, SigmoidMotionProfile, SigmoidForceProfile, NeuralForcePositionController,
        ModelBasedForcePositionController, JointSineReference, JointPDGravityController,
    )
}


class UnknownBlockType(LookupError):
    """A block type that is neither registered nor importable; ``known`` lists the names,
    ``hint`` says what to do where no name is close."""

    def __init__(self, message: str, known: list[str], hint: str = "") -> None:
        super().__init__(message)
        self.known = known
        self.hint = hint


def entry_points(group: str):
    """``importlib.metadata.entry_points(group=group)``."""
    from importlib.metadata import entry_points as installed  # lazy: importlib.metadata costs 40 ms at every start

    return installed(group=group)


def _plugins() -> dict[str, object]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def available_blocks() -> dict[str, type[Block]]:
    """Every registered block type by name: built-in first, then installed plug-ins."""
    found = dict(BUILTIN_BLOCKS)
    for name, ep in _plugins().items():
        if name not in found:
            cls = ep.load()
            if isinstance(cls, type) and issubclass(cls, Block):
                found[name] = cls
    return found


def _import_module(name: str, folder: Path | None):
    """``name`` imported; where it is not installed, from ``folder`` (a diagram's own block
    modules beside it: the folder goes to the end of sys.path, so that it never hides an installed
    package of the same name)."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        top = name.partition(".")[0]
        if folder is None or exc.name != top or not ((folder / top).is_dir() or (folder / f"{top}.py").is_file()):
            raise
    if str(folder) not in sys.path:
        sys.path.append(str(folder))
    importlib.invalidate_caches()
    return importlib.import_module(name)


def resolve(type_name: str, folder: str | Path | None = None) -> type[Block]:
    """The class for a diagram's ``type:``: a registered name or ``package.module:Class``
    (importable, or a module in ``folder``, the diagram's own folder)."""
    if type_name in BUILTIN_BLOCKS:
        return BUILTIN_BLOCKS[type_name]
    if ":" in type_name:
        if not _CLASS_PATH.match(type_name):
            raise UnknownBlockType(f"'{type_name}' is not 'package.module:Class'", [])
        module_name, _, attr = type_name.partition(":")
        where = Path(folder).resolve() if folder is not None else None
        try:
            cls = getattr(_import_module(module_name, where), attr)
        except ModuleNotFoundError as exc:
            looked = f" nor in the diagram's folder {where}" if where is not None else ""
            raise UnknownBlockType(f"cannot import block class '{type_name}': module '{exc.name}' is not "
                                   f"installed{looked}", [],
                                   "install it (pip install -e <its project>), or put its folder on "
                                   "PYTHONPATH") from None
        except Exception as exc:  # the module is third-party code: any failure means "cannot use it"
            raise UnknownBlockType(f"cannot import block class '{type_name}': {exc}", []) from None
        if not (isinstance(cls, type) and issubclass(cls, Block)):
            raise UnknownBlockType(f"'{type_name}' is not a Block subclass", [])
        return cls
    plugins = _plugins()
    if type_name in plugins:
        cls = plugins[type_name].load()
        if isinstance(cls, type) and issubclass(cls, Block):
            return cls
        raise UnknownBlockType(f"entry point '{type_name}' is not a Block subclass", [])
    known = sorted({*BUILTIN_BLOCKS, *plugins})
    raise UnknownBlockType(f"unknown block type '{type_name}'", known)
