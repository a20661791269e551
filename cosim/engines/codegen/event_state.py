"""What the C runtime's event locator keeps across calls (``CrEvents`` of
``runtime/cosim_runtime.h``), on the Python side: the struct as ctypes sees it, its arrays as
numpy arrays (the modes, the log, each unit's last switch and close count, the indicators and
held signals where the last step ended, the loops' statistics), grown on request, snapshotted,
and read back as ``Result.info`` and stop messages worded as the interpreted engine words them."""

from __future__ import annotations

import ctypes

import numpy as np

from cosim.engines.constants import CAUSES, FAILURES, MAX_ITERATIONS

__all__ = ["EventState", "cause_text", "log_width"]

SCALARS = ("tolerance", "events", "rows", "capacity", "ends_set", "fail_unit", "fail_t", "fail_previous", "fail_count",
           "fail_cause", "fail_since", "resume", "fail_loop", "fail_residual")
ARRAYS = ("log", "last", "close", "z_end", "held_end", "loop_stats", "gap")


class CrEvents(ctypes.Structure):
    """``CrEvents`` of cosim_runtime.h, field for field."""

    _fields_ = [(name, ctypes.c_double) for name in SCALARS] + [(name, ctypes.POINTER(ctypes.c_double))
                                                                for name in ARRAYS]


def log_width(n_modes: list[int]) -> int:
    """Doubles per row of the event log: t, event unit, cause, the unit's modes before and after
    (room for the most modes one unit has)."""
    return 3 + 2 * max(n_modes or [1])


def cause_text(cause: int) -> str:
    """What a logged cause code means, worded as ``EventLocator`` words it: one of ``CAUSES``,
    else a bit mask of the unit's crossing indicators."""
    return CAUSES.get(cause) or ", ".join(f"indicator {i}" for i in range(53) if cause >> i & 1)


class EventState:
    """The locator's state for one run, laid out from a model's manifest."""

    ROWS = 1024

    def __init__(self, manifest: dict, m: np.ndarray, tolerance: float, max_iterations: int = 20,
                 loop_tolerance: float = 1e-10) -> None:
        blocks = manifest.get("event_blocks", [])
        self.names, self.n_modes = [b["name"] for b in blocks], [b["n_modes"] for b in blocks]
        self.loops = [loop for loop in manifest.get("loops", []) if not loop["stage"]]  # (the stages' share its slot)
        self.max_iterations, self.loop_tolerance = max_iterations, loop_tolerance
        n_units, n_loops = len(blocks), 1 + max([loop["index"] for loop in self.loops] or [0])
        self.m, self.width = m, log_width(self.n_modes)
        self.arrays = {"log": np.zeros(self.ROWS * self.width), "last": np.full(max(1, n_units), np.nan),
                       "close": np.zeros(max(1, n_units)), "z_end": np.zeros(max(1, manifest.get("n_z", 0))),
                       "held_end": np.zeros(max(1, len(manifest.get("held_signals", [])))),
                       "loop_stats": np.zeros(3 * n_loops), "gap": np.full(max(1, n_units), np.nan)}
        self.struct = CrEvents(tolerance=tolerance, capacity=self.ROWS)
        self._bind()

    def _bind(self) -> None:
        for name in ARRAYS:
            setattr(self.struct, name, self.arrays[name].ctypes.data_as(ctypes.POINTER(ctypes.c_double)))

    @property
    def loop_settings(self) -> tuple[float, int]:
        """The loop solver's tolerance and iteration limit, as the C functions take them."""
        return self.loop_tolerance, self.max_iterations

    @property
    def pointer(self):
        """What the C functions take."""
        return ctypes.byref(self.struct)

    def grow(self) -> None:
        """Twice the room in the log (the run stopped with FAILURES["log_full"])."""
        rows = int(self.struct.capacity)
        self.arrays["log"] = np.concatenate([self.arrays["log"], np.zeros(rows * self.width)])
        self.struct.capacity = 2 * rows
        self._bind()

    def state(self) -> dict[str, np.ndarray]:
        """Everything as arrays (a snapshot)."""
        return {"events_scalars": np.array([getattr(self.struct, name) for name in SCALARS]),
                **{f"events_{name}": array.copy() for name, array in self.arrays.items()}}

    def restore(self, saved: dict[str, np.ndarray]) -> None:
        for name, value in zip(SCALARS, saved["events_scalars"]):
            setattr(self.struct, name, float(value))
        gaps = np.full(self.arrays["gap"].size, np.nan)  # (a state saved before the gaps were kept)
        self.arrays = {name: saved.get(f"events_{name}", gaps).copy() for name in ARRAYS}
        self._bind()

    def rows(self) -> list[tuple]:
        """The log as the interpreted engine's ``EventLocator.log``: (t, block, cause, before, after)."""
        out = []
        half = (self.width - 3) // 2
        count = int(min(self.struct.rows, self.struct.capacity))
        for row in self.arrays["log"][:count * self.width].reshape(-1, self.width):
            b = int(row[1])
            n = self.n_modes[b]
            out.append((float(row[0]), self.names[b], cause_text(int(row[2])), tuple(row[3:3 + n].tolist()),
                        tuple(row[3 + half:3 + half + n].tolist())))
        return out

    def info(self) -> dict:
        """The located events and the loops as ``Result.info`` has them (none without)."""
        info = {}
        if self.names:
            info.update(events=int(self.struct.events), event_log=self.rows())
        if self.loops:
            stats = self.arrays["loop_stats"]
            info["loops"] = [{"loop": loop["text"], "solves": int(stats[3 * loop["index"]]),
                              "newton_iterations": int(stats[3 * loop["index"] + 1]),
                              "most_iterations": int(stats[3 * loop["index"] + 2]),
                              "tears": loop["tears"]} for loop in self.loops]
        return info

    def failure(self, code: int) -> tuple[str, float, str]:
        """(block, t, text) of a runtime failure, worded as the interpreted engine words it."""
        s = self.struct
        if code == FAILURES["unsettled"]:
            t, (_, who, _, before, after) = s.fail_t, self.rows()[-1]
            return who, t, (f"the modes do not settle at t = {t:.12g} s after {MAX_ITERATIONS} event iterations "
                            f"(block '{who}' switches {before} -> {after})")
        if code in (FAILURES["loop"], FAILURES["loop_singular"]):
            loop = next(lp for lp in self.loops if lp["index"] == int(s.fail_loop))
            if code == FAILURES["loop"]:
                text = (f"algebraic loop {loop['text']} does not converge at t = {s.fail_t:.12g} s: residual "
                        f"{s.fail_residual:.3g} after {self.max_iterations} Newton iterations")
            else:
                text = (f"algebraic loop {loop['text']} has no unique solution at t = {s.fail_t:.12g} s (its Newton "
                        f"matrix is singular; residual {s.fail_residual:.3g})")
            return loop["block"], s.fail_t, text
        who, t, previous = self.names[int(s.fail_unit)], s.fail_t, s.fail_previous
        gap = t - previous if not np.isnan(previous) else 0
        return who, t, (f"events accumulate (Zeno-like): {cause_text(int(s.fail_cause))} of block '{who}' at "
                        f"t = {t:.12g} s, {gap:.3g} s after the one before ({int(s.fail_count)} events since "
                        f"t = {s.fail_since:.6g} s)")
