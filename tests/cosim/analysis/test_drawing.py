"""`cosim draw`: every block (name and type), every port and one arrow per connection in the
SVG, FMU blocks marked, sample times coloured with a legend; the same picture in Jupyter."""

from __future__ import annotations

import re

import pytest

import cosim
from cosim.analysis.drawing import svg_text
from cosim.cli import main
from tests.conftest import DIAGRAMS


def texts(svg: str) -> list[str]:
    return [re.sub(r"\s+", " ", t).strip() for t in re.findall(r"<text[^>]*>(.*?)</text>", svg, re.S)]


def label(port) -> str:
    return port.name if port.size == 1 else f"{port.name}[{port.size}]"


def check_picture(diagram, svg: str) -> None:
    shown = texts(svg)
    for name, block in diagram.blocks.items():
        assert name in shown
        assert f'id="block-{name}"' in svg
        for side, ports in (("in", block.input_ports()), ("out", block.output_ports())):
            for port in ports:
                assert f'id="port-{name}-{side}-{port.name}"' in svg
                assert label(port) in shown
    lines = re.findall(r'id="connection-(\d+)-line"', svg)
    assert sorted(map(int, lines)) == list(range(len(diagram.connections)))
    assert len(re.findall(r'id="connection-\d+-head"', svg)) == len(diagram.connections)


@pytest.mark.parametrize("name", ["gierlak2019.yaml", "sampled_pi_motor.yaml", "spring_mass_integrators.yaml"])
def test_every_block_port_and_connection_is_drawn(name):
    diagram = cosim.load(DIAGRAMS / name)
    svg = svg_text(diagram)
    check_picture(diagram, svg)
    assert svg == diagram._repr_svg_()  # Jupyter shows the same picture, and it is reproducible


def test_sample_times_are_coloured_with_a_legend_and_element_indices_labelled():
    svg = svg_text(cosim.load(DIAGRAMS / "sampled_pi_motor.yaml"))
    shown = texts(svg)
    assert {"D1: discrete, 0.01 s", "continuous", "fixed in minor step"} <= set(shown)
    assert "#e00000" in svg  # Simulink's red for the fastest discrete rate
    indexed = svg_text(cosim.load(DIAGRAMS / "spring_mass.yaml"))
    assert "[0]" in texts(indexed)  # plant.y[0] -> scale.u


def test_an_fmu_block_is_marked(tmp_path):
    plant = tmp_path / "gierlak2019_plant.fmu"
    assert main(["export-fmu", str(DIAGRAMS / "gierlak2019.yaml"), "--blocks", "arm,surface", "-o", str(plant)]) == 0
    with cosim.load(DIAGRAMS / "gierlak2019_fmu_plant.yaml", [f"plant.path={plant}"]) as diagram:
        svg = svg_text(diagram)
        check_picture(diagram, svg)
    assert "FMU (ME)" in texts(svg)


def test_cosim_draw_writes_svg_and_png(tmp_path, capsys):
    assert main(["draw", str(DIAGRAMS / "spring_mass.yaml"), "-o", str(tmp_path / "d.svg")]) == 0
    assert (tmp_path / "d.svg").read_text().startswith("<?xml")
    assert main(["draw", str(DIAGRAMS / "spring_mass.yaml"), "-o", str(tmp_path / "d.png"), "--set", "k=10"]) == 0
    assert (tmp_path / "d.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["draw", str(DIAGRAMS / "spring_mass.yaml"), "-o", str(tmp_path / "d.gif")]) == 2
    assert "writes .svg, .png or .pdf" in capsys.readouterr().err
