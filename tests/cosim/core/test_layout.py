"""The signal vector every engine shares: output ports in evaluation order, inputs as slots."""

from __future__ import annotations

import cosim
from cosim.core.layout import signal_layout

TEXT = """
diagram: layout
blocks:
  mux: {type: Mux, params: {sizes: [2, 1]}}
  a: {type: Constant, params: {value: [1.0, 2.0]}}
  b: {type: Sine}
  pick: {type: Gain, params: {k: 2.0}}
  split: {type: Demux, params: {sizes: [1, 2]}}
connections:
  - [a.y, mux.u1]
  - [b.y, mux.u2]
  - [mux.y, split.u]
  - ["split.y2[1]", pick.u]
record: [split.y2, pick.y]
"""


def test_outputs_are_laid_out_in_evaluation_order_and_inputs_point_at_their_sources():
    diagram = cosim.load_text(TEXT)
    layout = signal_layout(diagram)
    assert diagram.order == ["a", "b", "mux", "split", "pick"]
    assert layout.signals == {("a", "y"): (0, 2), ("b", "y"): (2, 1), ("mux", "y"): (3, 3), ("split", "y1"): (6, 1),
                              ("split", "y2"): (7, 2), ("pick", "y"): (9, 1)}
    assert layout.size == 10
    assert layout.slots[("mux", "u1")] == [0, 1] and layout.slots[("mux", "u2")] == [2]
    assert layout.slots[("split", "u")] == [3, 4, 5]
    assert layout.slots[("pick", "u")] == [8]  # one element: split.y2[1]


def test_recorded_signals_name_their_columns():
    diagram = cosim.load_text(TEXT)
    columns, infos = signal_layout(diagram).recorded(diagram)
    assert columns == [7, 8, 9]
    assert list(infos) == ["split.y2", "pick.y"] and infos["pick.y"].columns == slice(2, 3)


def test_an_unconnected_input_with_a_default_has_no_slot():
    diagram = cosim.load_text("diagram: d\nblocks:\n  probe: {type: 'tests.cosim.plugin_blocks:PositionProbe'}\n")
    assert signal_layout(diagram).slots[("probe", "x")] == [None]
