"""The evaluation order: every block after the blocks it reads directly, ties in diagram order,
and a cycle of direct feedthrough named hop by hop."""

from __future__ import annotations

import itertools

import pytest

from cosim.core.graph import AlgebraicLoop, FeedthroughEdge, evaluation_order


def edge(source: str, target: str, index: int = 0) -> FeedthroughEdge:
    return FeedthroughEdge(source, "y", target, "u", index)


def test_each_block_comes_after_the_blocks_feeding_it_directly():
    edges = [edge("sensor", "controller"), edge("reference", "controller"), edge("controller", "plant_input")]
    order = evaluation_order(["plant_input", "controller", "sensor", "reference"], edges)
    assert order.index("sensor") < order.index("controller") < order.index("plant_input")
    assert order.index("reference") < order.index("controller")


def test_ties_keep_the_diagram_order_whatever_the_edge_order():
    blocks = ["d", "c", "b", "a"]
    edges = [edge("d", "a"), edge("c", "a"), edge("b", "a")]
    for permutation in itertools.permutations(edges):
        assert evaluation_order(blocks, list(permutation)) == ["d", "c", "b", "a"]
    assert evaluation_order(blocks, []) == blocks


def test_an_algebraic_loop_is_named_around_the_cycle():
    edges = [edge("source", "error", 0), edge("error", "gain", 1), edge("gain", "error", 2)]
    with pytest.raises(AlgebraicLoop) as caught:
        evaluation_order(["source", "error", "gain"], edges)
    assert str(caught.value) == "error.y -> gain.u -> gain.y -> error.u -> error.y"
    assert [e.index for e in caught.value.edges] == [1, 2]


def test_a_loop_beside_an_acyclic_branch_is_found():
    edges = [edge("a", "b"), edge("b", "c"), edge("c", "d"), edge("d", "c"), edge("a", "e")]
    with pytest.raises(AlgebraicLoop, match=r"^c\.y -> d\.u -> d\.y -> c\.u -> c\.y$"):
        evaluation_order(["a", "b", "c", "d", "e"], edges)
