"""When each block is evaluated at a point, and the algebraic loops among them.

A diagram whose direct-feedthrough graph of blocks has no cycle is evaluated block by block in
its topological order (``graph.evaluation_order``). Otherwise the graph is looked at port by
port: an output port depends on the outputs that feed the inputs it depends on. A block whose
outputs are needed at different places of that order is evaluated more than once (the arm for
its end point before the surface, again for its free acceleration after the controller), except
a sampled block: it samples once per hit, so each of its outputs waits for every input any of
them reads (a sampled FMU would otherwise compute its outputs again from later inputs). Each
strongly connected set of ports is an algebraic loop:

* a loop through a sampled (discrete) block is broken there: at its hits the block reads the
  loop as its previous outputs left it, then its new outputs act on the rest of the loop, which
  is evaluated again (sample, compute, hold: a digital controller's A/D conversion comes before
  its D/A output; ``Loop.sampled``);
* any other loop is torn: the values of a few of its signals (``Loop.tears``, the fewest
  scalars, preferring inputs of switching blocks, whose dependence on them is often zero in the
  modes they are in) are the unknowns of Newton's method, solved at every point where the
  loop's blocks are evaluated (engines: ``cosim.engines.loops``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

from blocks.base import Block
from cosim.core.graph import AlgebraicLoop, FeedthroughEdge, evaluation_order

#: a ``cosim.core.diagram.Connection`` (that module holds a Schedule: not imported here)
Connection = Any

__all__ = ["Evaluation", "Loop", "Schedule", "ScheduleError", "schedule"]

Port = tuple[str, str]  # (block, output port)


class ScheduleError(ValueError):
    """A loop the engines cannot evaluate (loops inside loops, loop solving switched off)."""

    def __init__(self, message: str, connection: int) -> None:
        super().__init__(message)
        self.connection = connection  # a connection of the loop, for the error's position


@dataclass(frozen=True)
class Evaluation:
    """One evaluation of ``block`` at a point. ``after``: it re-evaluates a sampled loop with the
    new outputs of that sampled block, and is due only where that block is."""

    block: str
    after: str | None = None


@dataclass(frozen=True)
class Loop:
    """An algebraic loop: its ``blocks`` (in the order of their first evaluation in it), a text
    naming the cycle, and how it is evaluated: ``sampled`` (the sampled blocks it is broken at)
    or Newton over the ``tears`` (connections whose source values are the unknowns) and the
    evaluations ``span`` = (first, stop) of the schedule."""

    index: int
    blocks: tuple[str, ...]
    cycle: str
    tears: tuple[Connection, ...] = ()
    span: tuple[int, int] = (0, 0)
    sampled: tuple[str, ...] = ()

    @property
    def solved(self) -> bool:
        """Solved by Newton's method (not broken at a sampled block)."""
        return not self.sampled

    def describe(self) -> str:
        """One line for ``cosim check`` and run.json."""
        if self.sampled:
            return (f"loop {self.cycle}: broken at the sampled block{'s' * (len(self.sampled) > 1)} "
                    f"{', '.join(self.sampled)} (it reads the loop before its new output acts)")
        return f"loop {self.cycle}: Newton on {', '.join(f'{c.source} -> {c.target}' for c in self.tears)}"


@dataclass(frozen=True)
class Schedule:
    """The evaluations at a point, in order, and the loops among them (none: each block once,
    in ``order``)."""

    evaluations: tuple[Evaluation, ...]
    loops: tuple[Loop, ...] = field(default_factory=tuple)

    @property
    def order(self) -> list[str]:
        """Each block once, in the order of its first evaluation."""
        return list(dict.fromkeys(e.block for e in self.evaluations))


def _edges(blocks: dict[str, Block], connections: list[Connection]) -> list[FeedthroughEdge]:
    direct = {name: {i for deps in b.feedthrough().values() for i in deps} for name, b in blocks.items()}
    return [FeedthroughEdge(c.source.block, c.source.port, c.target.block, c.target.port, i)
            for i, c in enumerate(connections)
            if c.target.port in direct[c.target.block] and blocks[c.target.block].sample_time.kind != "constant"]


def schedule(blocks: dict[str, Block], connections: list[Connection], solve_loops: bool = True) -> Schedule:
    """The schedule of a diagram (see the module docstring). Raises AlgebraicLoop where the
    diagram has a loop and ``solve_loops`` is false, ScheduleError for a loop inside a loop."""
    edges = _edges(blocks, connections)
    try:
        return Schedule(tuple(Evaluation(b) for b in evaluation_order(list(blocks), edges)))
    except AlgebraicLoop:
        if not solve_loops:
            raise
    return _PortSchedule(blocks, connections).build()


class _PortSchedule:
    """The port-level schedule of a diagram whose block graph has cycles."""

    def __init__(self, blocks: dict[str, Block], connections: list[Connection]) -> None:
        self.blocks, self.connections = blocks, connections
        self.rank = {name: i for i, name in enumerate(blocks)}
        self.ports: list[Port] = [(b, p.name) for b, block in blocks.items() for p in block.output_ports()]
        self.width = {(b, p.name): p.size for b, block in blocks.items() for p in block.output_ports()}
        # port -> [(source port, connection index)] it depends on directly
        self.deps: dict[Port, list[tuple[Port, int]]] = {p: [] for p in self.ports}
        for i, c in enumerate(connections):
            target = blocks[c.target.block]
            if target.sample_time.kind == "constant":
                continue
            feeds = target.feedthrough()
            if target.sample_time.kind == "discrete":  # one evaluation per hit: every output after all it samples
                sampled = {i for inputs in feeds.values() for i in inputs}
                feeds = {output: sampled for output in feeds}
            for output, inputs in feeds.items():
                if c.target.port in inputs:
                    self.deps[(c.target.block, output)].append(((c.source.block, c.source.port), i))
        self.evaluations: list[Evaluation] = []
        self.last: dict[str, int] = {}  # block -> position of its last evaluation
        self.final: dict[Port, int] = {}  # port -> the evaluation after which its value is final
        self.loops: list[Loop] = []

    # -- the order of the strongly connected sets ------------------------------------------------
    def _components(self, nodes: list[Port], deps: dict[Port, list[Port]]) -> list[list[Port]]:
        """Tarjan's strongly connected components of ``nodes`` (edges dep -> node), each in
        ``nodes`` order, the components in a topological order preferring diagram order."""
        index: dict[Port, int] = {}
        low: dict[Port, int] = {}
        stack: list[Port] = []
        on: set[Port] = set()
        found: list[list[Port]] = []
        users: dict[Port, list[Port]] = {n: [] for n in nodes}
        for n in nodes:
            for d in deps[n]:
                users[d].append(n)

        def visit(root: Port) -> None:  # iterative Tarjan (no recursion limit on large diagrams)
            work = [(root, iter(users[root]))]
            index[root] = low[root] = len(index)
            stack.append(root)
            on.add(root)
            while work:
                node, children = work[-1]
                child = next(children, None)
                if child is not None:
                    if child not in index:
                        index[child] = low[child] = len(index)
                        stack.append(child)
                        on.add(child)
                        work.append((child, iter(users[child])))
                    elif child in on:
                        low[node] = min(low[node], index[child])
                    continue
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    members = []
                    while True:
                        member = stack.pop()
                        on.discard(member)
                        members.append(member)
                        if member == node:
                            break
                    found.append(members)

        for n in nodes:
            if n not in index:
                visit(n)
        position = {n: i for i, n in enumerate(nodes)}
        of = {n: k for k, members in enumerate(found) for n in members}
        incoming = {k: {of[d] for n in members for d in deps[n] if of[d] != k} for k, members in enumerate(found)}
        key = {k: min(position[n] for n in members) for k, members in enumerate(found)}
        done: list[int] = []
        ready = sorted((k for k in incoming if not incoming[k]), key=key.__getitem__)
        waiting = {k: set(v) for k, v in incoming.items()}
        while ready:
            k = ready.pop(0)
            done.append(k)
            for j, v in waiting.items():
                if k in v:
                    v.discard(k)
                    if not v and j not in done and j not in ready:
                        ready.append(j)
                        ready.sort(key=key.__getitem__)
        return [sorted(found[k], key=position.__getitem__) for k in done]

    # -- evaluations ------------------------------------------------------------------------------
    def _append(self, block: str, after: str | None = None) -> int:
        self.evaluations.append(Evaluation(block, after))
        self.last[block] = len(self.evaluations) - 1
        return self.last[block]

    def _place(self, port: Port, ignore: set[int] = frozenset(), fresh_after: int = -1) -> None:
        """Make ``port`` final: its block's last evaluation if that comes after its dependencies
        (those over connections in ``ignore`` are guesses) and after ``fresh_after``, else a new one."""
        block = port[0]
        needed = max([self.final[d] for d, c in self.deps[port] if c not in ignore] + [fresh_after])
        at = self.last.get(block, -1)
        self.final[port] = at if at > needed else self._append(block)

    def _order_inside(self, members: list[Port], torn: set[int]) -> list[Port]:
        """``members`` in a topological order of their dependencies without the ``torn``
        connections; None where a cycle is left."""
        inside = set(members)
        deps = {n: [d for d, c in self.deps[n] if d in inside and c not in torn] for n in members}
        components = self._components(members, deps)
        if any(len(c) > 1 or any(d == c[0] for d in deps[c[0]]) for c in components):
            return None
        return [c[0] for c in components]

    def _cycle_text(self, members: list[Port]) -> tuple[str, int]:
        """The loop as ``a.y -> b.u -> b.y -> ...`` (one cycle through its first port), and one of its connections."""
        inside = set(members)
        start = members[0]
        path, seen, node = [], {start}, start
        while True:
            source, c = next((d, c) for d, c in self.deps[node] if d in inside and (d == start or d not in seen))
            path.append((source, c, node))
            if source == start:
                break
            seen.add(source)
            node = source
        hops = [f"{self.connections[c].source} -> {self.connections[c].target}" for _, c, _ in reversed(path)]
        return " -> ".join(hops), path[0][1]

    def _tears(self, members: list[Port]) -> tuple[set[int], list[Port]]:
        """The fewest scalars whose connections, torn, leave ``members`` without a cycle: candidate
        connections into switching blocks first, then by width and position."""
        inside = set(members)
        candidates = sorted({c for n in members for d, c in self.deps[n] if d in inside},
                            key=lambda c: (not self._preferred(c), self._signal_width(c),
                                           not self._switches(self.connections[c].target.block), c))
        best = None
        for size in range(1, len(candidates) + 1):
            for combination in itertools.combinations(candidates, size):
                cost = sum(self._signal_width(c) for c in combination)
                if best is not None and cost >= best[0]:
                    continue
                order = self._order_inside(members, set(combination))
                if order is not None:
                    best = (cost, set(combination), order)
            if best is not None:
                break
        return best[1], best[2]

    def _preferred(self, c: int) -> bool:
        target = self.connections[c].target
        return next(p for p in self.blocks[target.block].input_ports() if p.name == target.port).tear

    def _switches(self, block: str) -> bool:
        b = self.blocks[block]
        return b.has_state_events() or bool(getattr(b, "n_event_indicators", 0))

    def _signal_width(self, c: int) -> int:
        end = self.connections[c].source
        return 1 if end.index is not None else self.width[(end.block, end.port)]

    def build(self) -> Schedule:
        deps = {n: [d for d, _ in self.deps[n]] for n in self.ports}
        for members in self._components(self.ports, deps):
            looped = len(members) > 1 or any(d == members[0] for d in deps[members[0]])
            if not looped:
                self._place(members[0])
                continue
            text, connection = self._cycle_text(members)
            sampled = sorted({b for b, _ in members if self.blocks[b].sample_time.kind == "discrete"},
                             key=self.rank.__getitem__)
            first = len(self.evaluations)
            if sampled:
                torn = {c for n in members for d, c in self.deps[n] if d[0] in sampled}
                order = self._order_inside(members, torn)
                if order is None:
                    raise ScheduleError(f"algebraic loop {text} has a loop inside it (not broken at the sampled "
                                        f"block{'s' * (len(sampled) > 1)} {', '.join(sampled)})", connection)
                for port in order:  # the sampled blocks' ports come last: nothing inside reads them now
                    self._place(port, torn, first - 1)
                pass_one = [e.block for e in self.evaluations[first:] if e.block not in sampled]
                for block in dict.fromkeys(pass_one):  # the rest of the loop again, with the new outputs
                    for s in sampled:
                        if self._reads(block, s, members):
                            self._append(block, after=s)
                            break
                self.loops.append(Loop(len(self.loops), tuple(dict.fromkeys(b for b, _ in members)), text,
                                       sampled=tuple(sampled)))
                continue
            torn, order = self._tears(members)
            for port in order:
                self._place(port, torn, first - 1)
            loop_blocks = tuple(dict.fromkeys(e.block for e in self.evaluations[first:]))
            self.loops.append(Loop(len(self.loops), loop_blocks, text,
                                   tuple(self.connections[c] for c in sorted(torn)), (first, len(self.evaluations))))
        self._place_sinks()
        return self._pruned()

    def _reads(self, block: str, sampled: str, members: list[Port]) -> bool:
        """Whether an output of ``block`` in the loop depends, inside it, on ``sampled``'s outputs."""
        inside = set(members)
        todo = [p for p in members if p[0] == block]
        seen = set(todo)
        while todo:
            for d, _ in self.deps[todo.pop()]:
                if d[0] == sampled:
                    return True
                if d in inside and d not in seen and d[0] != block:
                    seen.add(d)
                    todo.append(d)
        return False

    def _place_sinks(self) -> None:
        """Blocks without outputs: once, at the end (nothing reads them)."""
        for name in self.blocks:
            if name not in self.last:
                self._append(name)

    def _pruned(self) -> Schedule:
        """Without the evaluations that a later one of the same block makes redundant: nothing
        in between depends directly on the block's outputs, and neither is inside a loop's
        iterated span or a sampled loop's second pass. Repeated until none goes."""
        reads: dict[str, set[str]] = {}  # block -> the blocks whose outputs its outputs depend on directly
        for c in self.connections:
            target = self.blocks[c.target.block]
            if any(c.target.port in inputs for inputs in target.feedthrough().values()):
                reads.setdefault(c.target.block, set()).add(c.source.block)
        positions = list(range(len(self.evaluations)))
        spans = [loop.span for loop in self.loops if loop.solved]
        evaluations = self.evaluations
        changed = True
        while changed:
            changed = False
            for k, e in enumerate(positions):
                ev = evaluations[e]
                if ev.after is not None or any(a <= e < b for a, b in spans):
                    continue
                later = next((j for j in positions[k + 1:] if evaluations[j].block == ev.block
                              and evaluations[j].after is None), None)
                if later is None or any(ev.block in reads.get(evaluations[j].block, ())
                                        for j in positions[k + 1:] if j < later):
                    continue
                positions.pop(k)
                changed = True
                break
        where = {old: new for new, old in enumerate(positions)}
        loops = []
        for loop in self.loops:
            if loop.solved:
                a, b = loop.span
                loop = Loop(loop.index, loop.blocks, loop.cycle, loop.tears, (where[a], where[b - 1] + 1))
            loops.append(loop)
        return Schedule(tuple(evaluations[e] for e in positions), tuple(loops))
