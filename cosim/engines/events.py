"""Located events, the reference (the interpreted and the Python engine run it): inside a
communication step, a sign change of a block's event indicator (``Block.event_indicators``: a
switching symbolic block's, a model-exchange FMU's) is located in time by re-stepping from the
step's start (Illinois' regula falsi on the sub-step length, to
``Simulation.event_tolerance``), the state is advanced to just after the crossing, the block's
``on_event`` updates it, and integration goes on to the communication point; time events
(``Block.next_event_time``) are stepped onto exactly. The communication grid stays t_k = k h.

Sub-steps use the plan's Runge-Kutta stages with the step they need; stage outputs, held values
and derivatives are the master's own (``Master.substep``). At an event every block's
``on_event`` runs, the stage outputs are re-evaluated, and while a block's modes changed this is
repeated (event iteration, at most ``MAX_ITERATIONS`` times); modes under which an algebraic loop
has no unique solution are not taken (the block keeps its last). The modes of symbolic blocks are
settled the same way once at t = 0 (``initialize``). A zero indicator just after an event takes
the sign it moves to (the ball on the ground, just bounced); where a block with modes has one
that leaves zero (a joint released from sticking, the end point starting to slide), its modes
follow a step of ``LEAVE`` tolerances later (where it is zero still there: the time it leaves zero,
bisected to the tolerance).
Where a held signal changed at a communication
point (a sampled controller's new torque, a co-simulation FMU's outputs, a step source), every
block's modes are decided anew from the new inputs by event iteration before integration goes
on, as Modelica does with pre() values: an event there where a mode changed ("input jump").
Events that accumulate (ten switching events of one block in a row, each closer
than ``ZENO`` times the tolerance, or than ``ZENO_WIDE`` times it and nearer than the one before
it, as a bouncing ball's; or more than ``MAX_EVENTS`` in one communication step: Zeno-like
behaviour) stop the run, naming the block and the time.

The C runtime (``cosim/engines/runtime/cosim_runtime.c``: the compiled engine's and every
exported FMU's) performs the same operations in the same order, with the same constants
(``cosim.engines.constants``); the Python engine runs this class over its generated functions
(``codegen.python_events``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from blocks.base import Block, ModelError
from cosim.engines.constants import (
    ILLINOIS_ITERATIONS,
    LEAVE,
    MAX_EVENTS,
    MAX_ITERATIONS,
    ZENO,
    ZENO_EVENTS,
    ZENO_WIDE,
)
from cosim.engines.loops import LoopSingular

__all__ = ["LEAVE", "MAX_EVENTS", "MAX_ITERATIONS", "ZENO", "ZENO_EVENTS", "EventLocator"]


@dataclass
class EventLocator:
    """Event location over a stepper's continuous state X. ``blocks``: (name, block, its stage
    state view, its state view in X, inputs, gathers) of the continuous blocks that can have
    events. The stepper (the interpreted ``Master``, or the Python engine's generated model)
    gives ``X``, ``substep``, ``stage_outputs``, ``gather`` and ``where`` (the block and time
    being evaluated, for a stop's message)."""

    master: object
    blocks: list[tuple[str, Block, np.ndarray, np.ndarray, tuple, tuple]]
    tolerance: float
    #: the signals held between communication points (outputs of sampled blocks, co-simulation
    #: FMUs, sources fixed in minor steps): where one changed at t_k, every mode is decided anew
    held: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    times: list[float] = field(default_factory=list)  # of the events
    #: per block whose modes an event changed: (t, block, cause, modes before, modes after)
    log: list[tuple[float, str, str, tuple, tuple]] = field(default_factory=list)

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
            # a value that is not finite is no crossing: the step's end reports the divergence
            found += [(b, int(i)) for i in np.flatnonzero((z0 > 0) != (z1 > 0)) if z0[i] != 0.0 and np.isfinite(z1[i])]
        return found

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
            for _ in range(ILLINOIS_ITERATIONS):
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

    def handle(self, t: float, who: str, cause: str, only_modes: bool = False) -> None:
        """The event at t caused by block ``who`` (X at t, the stage outputs evaluated there):
        every block's ``on_event`` (``only_modes``: the blocks with modes), the stage outputs
        again, and again while modes changed (event iteration). Logged: a row for ``who`` and one
        for each block whose modes changed."""
        master = self.master
        blocks = [b for b in self.blocks if b[1].modes.size] if only_modes else self.blocks
        first, trigger = len(self.log), cause
        seen = [[block.modes.copy()] for _, block, *_ in blocks]  # each block's modes in this event
        # blocks that keep their modes inside (FMUs): what they changed shows in the signals, which
        # the others must see at this event too (the arm FMU's stick resets dc; the surface FMU's
        # friction mode follows): iterate while the signals change
        opaque = any(not b.modes.size for _, b, *_ in blocks)
        signals = master.S.copy() if opaque else None
        for _ in range(MAX_ITERATIONS):
            changed = False
            for (name, block, _, x, inputs, gathers), history in zip(blocks, seen):
                master.where[:] = [name, t]
                master.gather(gathers)
                old, before = history[-1], x.copy()
                new = block.on_event(t, x, inputs)
                if block.modes_changed and any(np.array_equal(block.modes, m) for m in history):
                    # back to modes it had at this event (stick constraints that hold the same
                    # motion twice: which one holds it is undetermined): it keeps its last ones
                    block.modes[:] = old
                    x[:] = before
                    continue
                if new is not None:  # its states reset (a joint left at rest): evaluated again
                    x[:] = new
                if (new is not None and block.modes.size) or block.modes_changed:
                    # the next block decides from what these new modes give (Gauss-Seidel): two blocks
                    # whose modes depend on each other (a joint and the end point both at rest) never
                    # each decide from the other's old modes
                    try:
                        master.stage_outputs(t)
                    except LoopSingular:
                        if not block.modes_changed:
                            raise
                        # modes under which an algebraic loop has no unique solution are not taken: the
                        # constraint force they need is not determined (a stuck end point's holding
                        # force where a controller cancels lam); the block keeps its last ones
                        block.modes[:] = old
                        x[:] = before
                        master.stage_outputs(t)
                        continue
                if new is not None:
                    changed = True
                if block.modes_changed:
                    changed = True
                    history.append(block.modes.copy())
                    self.log.append((t, name, cause, tuple(old.tolist()), tuple(block.modes.tolist())))
                changed = changed or block.event_pending
            if not changed and not opaque:  # nothing switched: the stage outputs are those already evaluated
                break
            master.stage_outputs(t)
            if opaque:
                changed = changed or not np.array_equal(master.S, signals, equal_nan=True)
                signals[:] = master.S
            if not changed:
                break
            cause = "iteration"
        else:
            master.where[:] = [self.log[-1][1], t]
            raise ModelError(f"the modes do not settle at t = {t:.12g} s after {MAX_ITERATIONS} event iterations "
                             f"(block '{self.log[-1][1]}' switches {self.log[-1][3]} -> {self.log[-1][4]})")
        if who and not any(row[1] == who for row in self.log[first:]):
            modes = tuple(next(b for n, b, *_ in self.blocks if n == who).modes.tolist())
            self.log.insert(first, (t, who, trigger, modes, modes))

    def initialize(self, t: float) -> bool:
        """The modes settled at the start (the stage outputs at t evaluated); whether any changed."""
        logged = len(self.log)
        self.handle(t, "", "start", only_modes=True)
        self._z_end = self.indicators(t)
        self._held_end = np.take(self.master.S, self.held)
        if len(self.log) > logged:
            self.times.append(t)
            return True
        return False

    def advance(self, t: float, t_next: float) -> None:
        """X from t to the communication point t_next, every event on the way located and handled.
        A math error on the way (sin of an overflowed angle) means the solution has left the
        finite numbers: X becomes not finite, and the run stops as diverged at t_next (where C,
        which raises no such error, finds it too)."""
        try:
            end = self._advance(t, t_next)
        except (ValueError, OverflowError, ZeroDivisionError):
            self.master.X[:] = [math.nan] * len(self.master.X)
            self._z_end = None
            return
        self._z_end = end if end is not None else self.indicators(t_next)
        self._held_end = np.take(self.master.S, self.held)

    def _event(self, t_event: float, who: str, what: str, count: int, since: float, only_modes: bool = False) -> int:
        """The event at t_event caused by block ``who`` ("": by an indicator leaving zero; then
        it is an event only where a mode changed, the first block that switched is its cause,
        and only MAX_EVENTS bounds it), X there, its stage outputs evaluated; counted: events
        that accumulate stop the run. The count of this communication step."""
        logged, left = len(self.log), not who
        self.handle(t_event, who, what, only_modes)
        rows = self.log[logged:]
        if left:
            if not rows:
                return count
            who = rows[0][1]
        previous, gap = self._last.get(who), self._gap.get(who)
        self.times.append(t_event)
        count += 1
        # an event that switched nothing (a velocity left a hair off zero, crossing back) cannot chatter
        switched = any(row[3] != row[4] or not row[3] for row in rows)
        if switched:
            self._last[who] = t_event
            if previous is not None:
                self._gap[who] = t_event - previous
        # leaving zero follows the event that left it there (a velocity reversing through exactly 0), and a
        # time event is where the block asked for it (an FMU looking where an indicator left at zero goes):
        # only counted. Close: within ZENO tolerances, or within ZENO_WIDE and nearer than the gap before
        # (the events of a bouncing ball, each gap a fraction of the last)
        dt = None if previous is None else t_event - previous
        close = dt is not None and (dt < ZENO * self.tolerance
                                    or (dt < ZENO_WIDE * self.tolerance and gap is not None and dt < gap))
        if switched and what != "time event":  # consecutive close switches of this block
            if not left:
                self._close[who] = self._close.get(who, 0) + 1 if close else 0
            elif not close:  # (leaving zero, an input jump: not counted, but one far from the last ends a row)
                self._close[who] = 0
        if count > MAX_EVENTS or self._close.get(who, 0) >= ZENO_EVENTS:
            self.master.where[:] = [who, t_event]
            raise ModelError(f"events accumulate (Zeno-like): {what} of block '{who}' at t = {t_event:.12g} s, "
                             f"{t_event - previous if previous is not None else 0:.3g} s after the one before "
                             f"({count} events since t = {since:.6g} s)")
        return count

    def _what(self, crossings: list[tuple[int, int]]) -> tuple[str, str]:
        """The block of the first crossing, and its crossing indicators."""
        first = crossings[0][0]
        return self.blocks[first][0], ", ".join(f"indicator {i}" for b, i in crossings if b == first)

    def _advance(self, t: float, t_next: float) -> list | None:
        """``advance``; the indicators at t_next where the last sub-step computed them, else None."""
        X = self.master.X
        start, t0, count = X.copy(), t, 0
        z0 = self.indicators(t0)
        fresh = True  # the outputs at t were evaluated by the step's first phase
        jumped = self._held_end is not None and (
            not np.array_equal(np.take(self.master.S, self.held), self._held_end)
            or bool(self._crossings(self._z_end, z0)))
        if jumped:  # held inputs (a sampled controller's torque) changed at t: every mode decided anew
            logged = len(self.log)
            count = self._event(t0, "", "input jump", count, t)
            if len(self.log) > logged or not np.array_equal(X, start):  # (else x and the indicators are as they were)
                start = X.copy()
                z0 = self.indicators(t0)
        while True:
            t_leave = t0  # where the zero indicators were looked at last
            if any(z is not None and np.any(z == 0.0) for z in z0):  # the sign it takes, LEAVE tolerances on
                t_leave = min(t_next, t0 + LEAVE * self.tolerance)
                later = self._state_at(start, t0, t_leave, fresh)
                fresh = False
                if self._leaving(z0, later):
                    count = self._event(t_leave, "", "leaves zero", count, t, only_modes=True)  # modes follow
                    if t_leave >= t_next:
                        return None
                    start, t0 = X.copy(), t_leave
                    z0 = self.indicators(t0)
                    continue
                z0 = [z if z is None or w is None else np.where(z == 0.0, w, z) for z, w in zip(z0, later)]
            z1 = self._state_at(start, t0, t_next, fresh)
            fresh = False
            time_event, timed = min(((block.next_event_time(), name) for name, block, *_ in self.blocks),
                                    default=(math.inf, ""))
            crossings = self._crossings(z0, z1)
            if not crossings and not t0 < time_event <= t_next:
                if self._leaving(z0, z1):
                    # zero still where it was looked at, not at the step's end: where it leaves zero, to the
                    # tolerance (a rest ending by rounding, F_n = Ke (c_n - height) at a standstill), whatever h is
                    t_event = self._leaves_zero(start, t0, t_leave, t_next, z0)
                    count = self._event(t_event, "", "leaves zero", count, t, only_modes=True)
                    if t_event >= t_next:
                        return None
                    start, t0 = X.copy(), t_event
                    z0 = self.indicators(t0)
                    continue
                return z1  # the indicators where the step ends
            t_event = self._locate(start, t0, t_next, z0, z1, crossings) if crossings else t_next
            if t0 < time_event <= t_event:
                t_event = time_event
            self._state_at(start, t0, t_event)
            who, what = (timed, "time event") if t_event == time_event else self._what(crossings)
            count = self._event(t_event, who, what, count, t)
            if t_event >= t_next:
                return None
            start, t0 = X.copy(), t_event
            z0 = self.indicators(t0)

    def _leaving(self, z0: list, z1: list) -> bool:
        """Whether an indicator of a block with modes that is zero in ``z0`` is not in ``z1``."""
        return any(block.modes.size and np.any((z == 0.0) & (w != 0.0))
                   for (_, block, *_), z, w in zip(self.blocks, z0, z1) if z is not None)

    def _leaves_zero(self, start: np.ndarray, t0: float, lo: float, hi: float, z0: list) -> float:
        """The first time after ``lo`` (zero there still) at which an indicator zero at t0 is not, by
        bisection to the tolerance (hi: not zero); X is left there."""
        while hi - lo > self.tolerance:
            mid = lo + 0.5 * (hi - lo)
            if self._leaving(z0, self._state_at(start, t0, mid)):
                hi = mid
            else:
                lo = mid
        self._state_at(start, t0, hi)
        return hi

    def state(self) -> dict:
        """What the locator keeps between communication points (a snapshot, JSON values)."""
        return {"times": list(self.times), "log": [[t, b, c, list(m0), list(m1)] for t, b, c, m0, m1 in self.log],
                "last": dict(self._last), "close": dict(self._close), "gap": dict(self._gap),
                "z_end": None if self._z_end is None else [None if z is None else z.tolist() for z in self._z_end],
                "held_end": None if self._held_end is None else self._held_end.tolist()}

    def restore(self, saved: dict) -> None:
        """Take back ``state()``: the run goes on as if it had not stopped."""
        self.times[:] = saved["times"]
        self.log[:] = [(t, b, c, tuple(m0), tuple(m1)) for t, b, c, m0, m1 in saved["log"]]
        self._last, self._close, self._gap = dict(saved["last"]), dict(saved["close"]), dict(saved.get("gap", {}))
        z_end = saved["z_end"]
        self._z_end = None if z_end is None else [None if z is None else np.array(z, dtype=float) for z in z_end]
        held = saved.get("held_end")
        self._held_end = None if held is None else np.array(held, dtype=float)

    def __post_init__(self) -> None:
        self._last: dict[str, float] = {}  # each block's last event time
        self._close: dict[str, int] = {}  # each block's close switching events in a row (``_event``)
        self._gap: dict[str, float] = {}  # the time between each block's last two switching events
        self._z_end: list | None = None  # the indicators where the last step ended
        self._held_end: np.ndarray | None = None  # the held signals where the last step ended
