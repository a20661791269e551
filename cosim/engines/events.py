"""Located events for the interpreted engine: inside a communication step, a sign change of a
block's event indicator (``Block.event_indicators``, a model-exchange FMU's) is located in time
by re-stepping from the step's start (Illinois' regula falsi on the sub-step length, to
``Simulation.event_tolerance``), the state is advanced to just after the crossing, the block's
``on_event`` updates it, and integration goes on to the communication point; time events
(``Block.next_event_time``) are stepped onto exactly. The communication grid stays t_k = k h.

Sub-steps use the plan's Runge-Kutta stages with the step they need; stage outputs, held values
and derivatives are the master's own (``Master.substep``). A zero indicator just after an event
takes the sign it moves to (the ball on the ground, just bounced). Events that accumulate (two of
one block closer than ``ZENO`` times the tolerance, or more than ``MAX_EVENTS`` in one
communication step: Zeno-like behaviour) stop the run, naming the block and the time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from blocks.base import Block, ModelError

__all__ = ["MAX_EVENTS", "ZENO", "EventLocator"]

MAX_EVENTS = 1000  # in one communication step
ZENO = 100  # two events of one block closer than ZENO x the time tolerance: they accumulate


@dataclass
class EventLocator:
    """Event location over the master's continuous state. ``blocks``: (name, block, its stage
    state view, its state view in X, inputs, gathers) of the continuous blocks that can have
    events. The block and time being evaluated go to ``master.where`` (for a stop's message)."""

    master: object
    blocks: list[tuple[str, Block, np.ndarray, np.ndarray, tuple, tuple]]
    tolerance: float
    events: list[tuple[float, str, str]] = field(default_factory=list)  # (t, block, what)

    def indicators(self, t: float) -> list[np.ndarray | None]:
        """Every block's indicators at t (the stage outputs at t already evaluated)."""
        out, where = [], self.master.where
        for name, block, x, _, inputs, gathers in self.blocks:
            where[:] = [name, t]
            self.master.gather(gathers)
            z = block.event_indicators(t, x, inputs)
            out.append(None if z is None else np.array(z, dtype=float))
        return out

    def _state_at(self, start: np.ndarray, t0: float, t: float, fresh: bool = False) -> list[np.ndarray | None]:
        """X from ``start`` at t0 advanced to t (one sub-step); the indicators there. ``fresh``:
        the stage outputs at t0 are those of ``start`` still (no sub-step has run since)."""
        self.master.X[:] = start
        if t > t0:
            self.master.substep(t0, t - t0, outputs_ready=fresh)
        self.master.stage_outputs(t)
        return self.indicators(t)

    @staticmethod
    def _crossings(before: list, after: list) -> list[tuple[int, int]]:
        found = []
        for b, (z0, z1) in enumerate(zip(before, after)):
            if z0 is None or z1 is None:
                continue
            found += [(b, int(i)) for i in np.flatnonzero((z0 > 0) != (z1 > 0)) if z0[i] != 0.0]
        return found

    def _leaving(self, start: np.ndarray, t0: float, t_next: float, z0: list) -> list:
        """The indicators an event left at exactly zero (the ball on the ground, just bounced)
        take the sign they move to, a tolerance later: a flight up and down again within the
        rest of the step then shows as a crossing."""
        if not any(z is not None and np.any(z == 0.0) for z in z0):
            return z0
        later = self._state_at(start, t0, min(t_next, t0 + 10 * self.tolerance))
        return [z if z is None or w is None else np.where(z == 0.0, w, z) for z, w in zip(z0, later)]

    def _locate(self, start: np.ndarray, t0: float, t1: float, z0: list, z1: list,
                crossings: list[tuple[int, int]]) -> float:
        """The earliest crossing time in (t0, t1], bracketed to ``tolerance`` (the right end:
        the indicator has changed sign there); ``z1``: the indicators at t1."""
        earliest = t1
        for b, i in crossings:
            lo, hi, g_lo, g_hi, side = t0, earliest, z0[b][i], None, 0
            z_hi = z1[b] if hi == t1 else self._state_at(start, t0, hi)[b]
            if z_hi is None or (z_hi[i] > 0) == (g_lo > 0):
                continue  # it crosses after the earliest one found
            g_hi = z_hi[i]
            for _ in range(200):
                if hi - lo <= self.tolerance:
                    break
                t = hi - g_hi * (hi - lo) / (g_hi - g_lo) if g_hi != g_lo else 0.5 * (lo + hi)
                if not lo < t < hi:
                    t = 0.5 * (lo + hi)
                g = self._state_at(start, t0, t)[b][i]
                if (g > 0) == (g_lo > 0):
                    lo, g_lo = t, g
                    g_hi = g_hi / 2 if side == -1 else g_hi  # Illinois: the stale end halved
                    side = -1
                else:
                    hi, g_hi = t, g
                    g_lo = g_lo / 2 if side == 1 else g_lo
                    side = 1
            earliest = hi
        return earliest

    def advance(self, t: float, t_next: float) -> None:
        """X from t to the communication point t_next, every event on the way located and handled."""
        master, X = self.master, self.master.X
        start, t0, count = X.copy(), t, 0
        z0 = self.indicators(t0)
        fresh = True  # the outputs at t were evaluated by the step's first phase
        while True:
            z1 = self._state_at(start, t0, t_next, fresh)
            fresh = False
            time_event, timed = min(((block.next_event_time(), name) for name, block, *_ in self.blocks),
                                    default=(math.inf, ""))
            crossings = self._crossings(z0, z1)
            if not crossings and not t0 < time_event <= t_next:
                return
            t_event = self._locate(start, t0, t_next, z0, z1, crossings) if crossings else t_next
            if t0 < time_event <= t_event:
                t_event = time_event
            self._state_at(start, t0, t_event)
            for name, block, _, x, inputs, gathers in self.blocks:
                master.where[:] = [name, t_event]
                master.gather(gathers)
                new = block.on_event(t_event, x, inputs)
                if new is not None:
                    x[:] = new
            if t_event == time_event:
                who, what = timed, "time event"
            else:
                who, what = self.blocks[crossings[0][0]][0], ", ".join(f"indicator {i}" for _, i in crossings)
            previous = next((e for e in reversed(self.events) if e[1] == who), None)
            self.events.append((t_event, who, what))
            count += 1
            if count > MAX_EVENTS or (previous is not None and t_event - previous[0] < ZENO * self.tolerance):
                raise ModelError(f"events accumulate (Zeno-like): {what} of block '{who}' at t = {t_event:.12g} s, "
                                 f"{t_event - previous[0] if previous else 0:.3g} s after the one before "
                                 f"({count} events since t = {t:.6g} s)")
            if t_event >= t_next:
                return
            master.stage_outputs(t_event)
            start, t0 = X.copy(), t_event
            z0 = self._leaving(start, t0, t_next, self.indicators(t0))
