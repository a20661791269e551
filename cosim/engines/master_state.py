"""The interpreted (and hybrid) master's whole state at a communication point, as a
``SimulationState``, and back: its signals and states, every block outside the compiled kernel
(an FMU's serialised state), the event locator and the kernel's modes, rates and event state.
A snapshot to save (``cosim.core.snapshot``) and the rollback of a rejected step
(``cosim.engines.step_control``) are the same thing."""

from __future__ import annotations

from cosim.core.snapshot import SimulationState, StateError, structure_digest

__all__ = ["master_restore", "master_snapshot"]


def master_snapshot(master, k: int) -> SimulationState:
    """The run's state at communication point k (its last), blocks still started."""
    state = SimulationState("interpreted", structure_digest(master.diagram), master.diagram.name, k, master.h,
                            {"S": master.S.copy(), "X": master.X.copy(), "D": master.D.copy()})
    for name, block in master._blocks_outside_kernel():
        master.where[:] = [name, k * master.h]
        saved = block.snapshot()
        if saved is not None:
            state.blocks[name] = saved
    if master.events is not None:
        state.extra["events"] = master.events.state()
    if master.kernel is not None:
        state.engine = "hybrid"
        events = master.kernel.events
        state.arrays.update({"kernel_m": events.m.copy(), "kernel_r": master.kernel.r.copy(),
                             **{f"kernel_{k}": v for k, v in events.state().items()}})
    return state


def master_restore(master, state: SimulationState) -> None:
    """Signals, states, blocks, locator and kernel as ``master_snapshot`` took them (blocks started)."""
    if "X" not in state.arrays or (master.kernel is not None) != ("kernel_m" in state.arrays):
        raise StateError("the state was taken by the compiled loop, not by the master that runs this diagram")
    master.S[:], master.X[:], master.D[:] = state.arrays["S"], state.arrays["X"], state.arrays["D"]
    for name, block in master._blocks_outside_kernel():
        if name in state.blocks:
            master.where[:] = [name, state.time]
            block.restore(state.blocks[name])
    if master.events is not None:
        master.events.restore(state.extra["events"])
    if master.kernel is not None:
        events = master.kernel.events
        events.m[:] = state.arrays["kernel_m"]
        master.kernel.r[:] = state.arrays.get("kernel_r", master.kernel.r)
        events.restore({k[len("kernel_"):]: v for k, v in state.arrays.items() if k.startswith("kernel_events_")})
        master.kernel._located()
