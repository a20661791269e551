"""The feedthrough the library's blocks declare (so that loading and checking a diagram needs
no sympy, issue #29) is the one their equations give, in every structure their choices make."""

from __future__ import annotations

import itertools

import pytest

from blocks.library import BUILTIN_BLOCKS
from blocks.symbolic import EquationsError, SymbolicBlock, derived_feedthrough, equations_of

DECLARING = sorted(name for name, cls in BUILTIN_BLOCKS.items()
                   if cls.declared_feedthrough is not SymbolicBlock.declared_feedthrough)
#: numbers that change a block's structure (not only a symbol's value)
STRUCTURAL_NUMBERS = {name: {"friction_width": (0.0, 0.01)} for name in ("FlexibleSurface", "TwoLinkPlanarArm")}
#: more choices than a full product is worth building: one at a time
ONE_AT_A_TIME = {"NeuralForcePositionController", "ModelBasedForcePositionController"}


def _variants(name: str):
    cls = BUILTIN_BLOCKS[name]
    axes = {p.name: p.choices for p in cls.parameters if p.kind == "choice"}
    axes |= {p.name: (False, True) for p in cls.parameters if p.kind == "boolean"}
    axes |= STRUCTURAL_NUMBERS.get(name, {})
    if name in ONE_AT_A_TIME:
        yield {}
        for key, values in axes.items():
            for value in values:
                yield {key: value}
        return
    for values in itertools.product(*axes.values()):
        yield dict(zip(axes, values))


def test_the_paper_blocks_declare_theirs():
    assert {"TwoLinkPlanarArm", "FlexibleSurface", "SigmoidMotionProfile", "SigmoidForceProfile",
            "NeuralForcePositionController", "Gain"} <= set(DECLARING)


@pytest.mark.parametrize("name", DECLARING)
def test_declared_feedthrough_is_the_derived_one(name):
    cls = BUILTIN_BLOCKS[name]
    for params in _variants(name):
        for kind in sorted(cls.sample_times):
            block = cls(name="b", sample_time=0.01 if kind == "discrete" else kind, **params)
            if block.inherits_width:
                block.width = 3
            declared = block.declared_feedthrough()
            assert declared == derived_feedthrough(block, block.equations()), (params, kind)


def test_a_wrong_declaration_is_an_error_when_the_equations_are_built():
    class Wrong(BUILTIN_BLOCKS["Gain"]):
        def declared_feedthrough(self):
            return {"y": ()}

    block = Wrong(name="g")
    block.width = 1
    with pytest.raises(EquationsError, match="declared_feedthrough"):
        equations_of(block)
