"""Connections a diagram does not write: an input declared to follow another (``Port.follows``)
is fed with it, from the same block (the surface's ``ddc_free`` and ``mobility`` come with the
arm whose ``dc`` it reads, as the variables of one Modelica connector travel together)."""

from __future__ import annotations

from blocks.base import Block
from cosim.core.diagram import Connection, Endpoint
from cosim.errors import DiagramError
from cosim.load.yaml_source import Locations

__all__ = ["derived_connections"]


def derived_connections(blocks: dict[str, Block], connections: list[Connection], where,
                        locations: Locations) -> list[Connection]:
    """The connections ``Port.follows`` derives: an unconnected input that follows another is fed
    by the same-named output of the block feeding that other one (the arm's ``ddc_free`` with its
    ``dc``). ``where`` gives a document path's ``file:line:column``; the derived connections
    answer for errors at their leader's position. Errors name the input, the port it follows and
    what is missing."""
    fed = {(c.target.block, c.target.port): c for c in connections}
    derived = []
    for name, block in blocks.items():
        for port in block.input_ports():
            if port.follows is None or (name, port.name) in fed:
                continue
            leader = fed.get((name, port.follows))
            if leader is None:
                if port.default is not None:
                    continue
                raise DiagramError(where(("blocks", name), key=True),
                                   f"input {name}.{port.name} of block '{name}' is not connected and follows "
                                   f"{name}.{port.follows}, which is not connected either",
                                   f"connect {name}.{port.follows}, or connect {name}.{port.name} itself")
            index = next(i for i, c in enumerate(connections) if c is leader)
            source = blocks[leader.source.block]
            if leader.source.index is not None or leader.target.index is not None or \
                    port.name not in [p.name for p in source.output_ports()]:
                kind = type(source).__name__
                raise DiagramError(where(("connections", index)),
                                   f"input {name}.{port.name} follows {name}.{port.follows}, fed by "
                                   f"{leader.source}, but block '{leader.source.block}' ({kind}) has no whole "
                                   f"output '{port.name}' to feed it",
                                   f"connect {name}.{port.name} yourself (or see block {type(block).__name__})")
            derived.append(Connection(Endpoint(leader.source.block, port.name), Endpoint(name, port.name),
                                      follows=leader))
            locations.values[("connections", len(connections) + len(derived) - 1)] = \
                locations.values[("connections", index)]
    return derived
