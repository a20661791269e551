"""The block library: the block contract (``Block``, ``Port``, ``Parameter``, ``State``,
``SampleTime``) and the generic blocks. Robot and contact models live in ``blocks.robot``."""

from blocks.base import Block, ModelError, Params, Port, SampleTime, SampleTimeError, State
from blocks.library import BUILTIN_BLOCKS, available_blocks, resolve
from blocks.parameters import REQUIRED, Parameter, ParameterError

__all__ = [
    "BUILTIN_BLOCKS",
    "REQUIRED",
    "Block",
    "ModelError",
    "Parameter",
    "ParameterError",
    "Params",
    "Port",
    "SampleTime",
    "SampleTimeError",
    "State",
    "available_blocks",
    "resolve",
]
