"""The block registry: the built-in library, plug-ins from the ``cosim.blocks`` entry-point
group, and ``package.module:Class`` references."""

from __future__ import annotations

import importlib
import re
from importlib.metadata import entry_points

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
    """A block type that is neither registered nor importable; ``known`` lists the names."""

    def __init__(self, message: str, known: list[str]) -> None:
        super().__init__(message)
        self.known = known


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


def resolve(type_name: str) -> type[Block]:
    """The class for a diagram's ``type:``: a registered name or ``package.module:Class``."""
    if type_name in BUILTIN_BLOCKS:
        return BUILTIN_BLOCKS[type_name]
    if ":" in type_name:
        if not _CLASS_PATH.match(type_name):
            raise UnknownBlockType(f"'{type_name}' is not 'package.module:Class'", [])
        module_name, _, attr = type_name.partition(":")
        try:
            cls = getattr(importlib.import_module(module_name), attr)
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
