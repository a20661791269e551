"""An imported FMU's part of a whole-simulation snapshot (``cosim.core.snapshot``): its FMU state,
got, serialised and freed (FMI 2.0 fmi2GetFMUstate / fmi2SerializeFMUstate, FMI 3.0 the same
by fmi3 names; fmpy names both alike), and the block's bookkeeping beside it. Restored into a
freshly started instance, in this process or another, the FMU goes on bit for bit."""

from __future__ import annotations

import base64
import math

import numpy as np

from blocks.base import Block, ModelError

__all__ = ["can_serialize", "fmu_restore", "fmu_snapshot"]


def can_serialize(block: Block) -> bool:
    """Whether the FMU block's interface in use can serialise its state (a snapshot, a rollback)."""
    md = block.fmu_interface.description
    side = md.modelExchange if block.kind == "me" else md.coSimulation
    return bool(side is not None and side.canSerializeFMUstate)


def fmu_snapshot(block: Block) -> dict:
    """The started block's FMU state (base64) and what the block keeps beside it (JSON values)."""
    if not can_serialize(block):
        raise ModelError(f"FMU {block.fmu_interface.path.name} cannot serialise its state "
                         "(canSerializeFMUstate is false): no snapshot of this diagram")
    fmu = block._instance
    state = fmu.getFMUState()
    try:
        data = bytes(fmu.serializeFMUState(state))
    finally:
        fmu.freeFMUState(state)
    model = getattr(block, "_model", None)  # a compiled loop keeps the time event in its handle
    next_event = block._next_event if model is None else model.next_event
    saved = {"fmu_state": base64.b64encode(data).decode(), "stepped": block._stepped,
             "next_event": None if math.isinf(next_event) else next_event}
    if block.kind == "me":
        saved["indicators"] = block._indicators.tolist()
        saved["discrete_inputs"] = [None if held is None else list(held) for held in block._held_discrete]
    return saved


def fmu_restore(block: Block, saved: dict) -> None:
    """Take back ``fmu_snapshot`` into the started block."""
    fmu = block._instance
    state = fmu.deserializeFMUState(base64.b64decode(saved["fmu_state"]))
    try:
        fmu.setFMUState(state)
    finally:
        fmu.freeFMUState(state)
    block._stepped = bool(saved["stepped"])
    block._next_event = math.inf if saved["next_event"] is None else float(saved["next_event"])
    if getattr(block, "_model", None) is not None:
        block._model.next_event = block._next_event
    if block.kind == "me":
        block._indicators = np.array(saved["indicators"], dtype=float)
        block._held_discrete = [None if held is None else tuple(held)
                                for held in saved.get("discrete_inputs", block._held_discrete)]
