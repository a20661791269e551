"""Evaluation order from the direct-feedthrough graph, and algebraic-loop detection."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["AlgebraicLoop", "FeedthroughEdge", "evaluation_order"]


@dataclass(frozen=True)
class FeedthroughEdge:
    """``source.output`` feeds ``target.input``, and some output of ``target`` depends on it."""

    source: str
    output: str
    target: str
    input: str
    index: int  # the connection's position in the diagram, for error messages


class AlgebraicLoop(Exception):
    """A cycle of direct feedthrough; ``edges`` in order around the cycle."""

    def __init__(self, edges: list[FeedthroughEdge]) -> None:
        self.edges = edges
        hops = [f"{e.source}.{e.output} -> {e.target}.{e.input}" for e in edges]
        super().__init__(" -> ".join(hops) + f" -> {edges[0].source}.{edges[0].output}")


def evaluation_order(blocks: list[str], edges: list[FeedthroughEdge]) -> list[str]:
    """Blocks ordered so that each comes after every block it depends on directly.

    Ties keep the diagram's order, so the order is reproducible. Raises AlgebraicLoop."""
    incoming = {b: 0 for b in blocks}
    outgoing: dict[str, list[FeedthroughEdge]] = {b: [] for b in blocks}
    for e in edges:
        incoming[e.target] += 1
        outgoing[e.source].append(e)
    rank = {b: i for i, b in enumerate(blocks)}
    ready = sorted((b for b in blocks if incoming[b] == 0), key=rank.__getitem__)
    order: list[str] = []
    while ready:
        block = ready.pop(0)
        order.append(block)
        for e in outgoing[block]:
            incoming[e.target] -= 1
            if incoming[e.target] == 0:
                ready.append(e.target)
                ready.sort(key=rank.__getitem__)
    if len(order) < len(blocks):
        raise AlgebraicLoop(_find_cycle([b for b in blocks if incoming[b] > 0], outgoing))
    return order


def _find_cycle(left: list[str], outgoing: dict[str, list[FeedthroughEdge]]) -> list[FeedthroughEdge]:
    remaining = set(left)
    for start in left:
        path: list[FeedthroughEdge] = []
        on_path = {start: 0}
        node = start
        visited: set[str] = set()
        while True:
            nxt = next((e for e in outgoing[node] if e.target in remaining and e.target not in visited), None)
            if nxt is None:
                if not path:
                    break
                visited.add(node)
                del on_path[node]
                node = path.pop().source
                continue
            if nxt.target in on_path:
                cycle = path[on_path[nxt.target]:] + [nxt]
                return cycle
            path.append(nxt)
            on_path[nxt.target] = len(path)
            node = nxt.target
    raise AssertionError("no cycle among blocks left unordered")
