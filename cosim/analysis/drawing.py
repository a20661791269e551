"""A picture of a block diagram (``cosim draw``, ``Diagram._repr_svg_``): blocks as boxes titled
with name and type, input ports on the left and output ports on the right, one arrow per
connection, in an automatic layered (Sugiyama) layout left to right, the feedback paths routed
below the blocks; FMU blocks marked; sample times coloured as Simulink colours them.

Layout by grandalf (a pure-Python Sugiyama layout: layering, crossing reduction, positions);
drawing by matplotlib, so SVG (text kept as text, every block, port and connection a named
group) and PNG come from the same geometry.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

from blocks.base import Block
from cosim.analysis.plotting import pyplot
from cosim.core.diagram import BlockDiagram
from cosim.errors import CosimError
from fmu.importing.block import FmuBlock

__all__ = ["draw_diagram", "svg_text"]

ROW = 0.34  # in, between two ports
CHAR = 0.075  # in, width of a character of the labels
GAP_X, GAP_Y = 1.5, 0.55  # in, between layers and between blocks of a layer
LANE = 0.22  # in, between two feedback paths

#: Simulink's sample-time colours: continuous black, discrete rates red, green, blue, ... (fastest
#: first), constant magenta, fixed in minor step grey
CONTINUOUS, CONSTANT, FIXED = "#000000", "#c000c0", "#808080"
DISCRETE = ("#e00000", "#00a000", "#0000e0", "#00a0c0", "#006000", "#a0a000")


@dataclass
class _Box:
    name: str
    block: Block
    w: float
    h: float
    x: float = 0.0  # centre
    y: float = 0.0

    def port(self, side: str, name: str) -> tuple[float, float]:
        ports = self.block.input_ports() if side == "in" else self.block.output_ports()
        k = next(i for i, p in enumerate(ports) if p.name == name)
        top = self.y + self.h / 2 - 0.55
        dy = (self.h - 0.75) / max(1, len(ports) - 1) if len(ports) > 1 else 0.0
        y = top - k * dy if len(ports) > 1 else self.y - 0.1
        return (self.x - self.w / 2 if side == "in" else self.x + self.w / 2), y


def _label(port) -> str:
    return port.name if port.size == 1 else f"{port.name}[{port.size}]"


def _kind(block: Block) -> str:
    return "FMU" if isinstance(block, FmuBlock) else type(block).__name__


def _colours(diagram: BlockDiagram) -> dict[str, tuple[str, str]]:
    """Each block's (colour, legend text) by its sample time."""
    periods = sorted({b.sample_time.period for b in diagram.blocks.values() if b.sample_time.kind == "discrete"})
    out = {}
    for name, block in diagram.blocks.items():
        st = block.sample_time
        if st.kind == "discrete":
            k = periods.index(st.period)
            out[name] = (DISCRETE[k % len(DISCRETE)], f"D{k + 1}: discrete, {st.period:g} s")
        else:
            out[name] = {"continuous": (CONTINUOUS, "continuous"), "constant": (CONSTANT, "constant"),
                         "fixed_in_minor_step": (FIXED, "fixed in minor step")}[st.kind]
    return out


def _boxes(diagram: BlockDiagram) -> dict[str, _Box]:
    boxes = {}
    for name in diagram.order:
        block = diagram.blocks[name]
        inputs, outputs = block.input_ports(), block.output_ports()
        left = max((len(_label(p)) for p in inputs), default=0)
        right = max((len(_label(p)) for p in outputs), default=0)
        title = max(len(name), len(_kind(block)) + 2)
        w = max(1.3, CHAR * max(title + 2, left + right + 3))
        h = max(0.9, 0.75 + ROW * max(len(inputs), len(outputs), 1))
        boxes[name] = _Box(name, block, w, h)
    return boxes


def _feedback(diagram: BlockDiagram) -> set[tuple[str, str]]:
    """Block pairs (a, b) whose connections run against the flow: the back edges of a depth-first
    walk from the sources (blocks without inputs), in diagram order."""
    successors: dict[str, list[str]] = {name: [] for name in diagram.blocks}
    for c in diagram.connections:
        if c.target.block not in successors[c.source.block]:
            successors[c.source.block].append(c.target.block)
    fed = {c.target.block for c in diagram.connections}
    state: dict[str, int] = {}
    back: set[tuple[str, str]] = set()
    roots = [n for n in diagram.order if n not in fed] + list(diagram.order)
    for root in roots:
        if root in state:
            continue
        stack = [(root, iter(successors[root]))]
        state[root] = 1
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                state[node] = 2
                stack.pop()
            elif state.get(child) == 1:
                back.add((node, child))
            elif child not in state:
                state[child] = 1
                stack.append((child, iter(successors[child])))
    return back


def _layout(diagram: BlockDiagram, boxes: dict[str, _Box], back: set[tuple[str, str]]) -> None:
    """Centres of the boxes, left to right (grandalf lays out top to bottom: axes swapped)."""
    from grandalf.graphs import Edge, Graph, Vertex  # lazy: grandalf only where a diagram is drawn
    from grandalf.layouts import SugiyamaLayout  # lazy: grandalf only where a diagram is drawn

    class View:
        def __init__(self, box: _Box) -> None:
            self.w, self.h, self.xy = box.h, box.w, (0.0, 0.0)

    vertices = {name: Vertex(name) for name in boxes}
    for name, v in vertices.items():
        v.view = View(boxes[name])
    pairs = {(c.source.block, c.target.block) for c in diagram.connections if c.source.block != c.target.block}
    edges = {pair: Edge(vertices[pair[0]], vertices[pair[1]]) for pair in sorted(pairs)}
    graph = Graph(list(vertices.values()), list(edges.values()))
    offset = 0.0
    for component in graph.C:
        layout = SugiyamaLayout(component)
        layout.xspace, layout.yspace = GAP_Y, GAP_X  # grandalf's x is our y (its layers run downwards)
        members = [v.data for v in component.sV]
        fed = {b for a, b in pairs if a in members and (a, b) not in back}
        roots = [vertices[n] for n in diagram.order if n in members and n not in fed] or [vertices[members[0]]]
        layout.init_all(roots=roots, inverted_edges=[e for pair, e in edges.items() if pair in back
                                                     and pair[0] in members])
        layout.draw(3)
        ys = [v.view.xy[0] for v in component.sV]
        for v in component.sV:
            box = boxes[v.data]
            box.x, box.y = v.view.xy[1], -(v.view.xy[0] - min(ys)) - offset
        offset += max(ys) - min(ys) + 2 * GAP_Y + max(boxes[v.data].h for v in component.sV)


def _routes(diagram: BlockDiagram, boxes: dict[str, _Box], back: set[tuple[str, str]],
            bottom: float) -> list[list[tuple[float, float]]]:
    """The polyline of each connection: out of the source's right side, into the target's left
    side, with vertical legs spread so that they do not overlap; a feedback path goes round
    below the blocks, each at its own lane."""
    routes, lanes, leaving, entering = [], 0, {}, {}
    for c in diagram.connections:
        source, target = boxes[c.source.block], boxes[c.target.block]
        x0, y0 = source.port("out", c.source.port)
        x1, y1 = target.port("in", c.target.port)
        going = leaving.setdefault(source.name, {})
        out_leg = going.setdefault(c.source.port, len(going))  # one leg per output port
        into = entering[target.name] = entering.get(target.name, -1) + 1
        if (source.name, target.name) in back or x1 <= x0 + 0.3:
            lane = bottom - LANE * lanes
            lanes += 1
            a, b = x0 + 0.15 + 0.08 * out_leg, x1 - 0.15 - 0.08 * into
            routes.append([(x0, y0), (a, y0), (a, lane), (b, lane), (b, y1), (x1, y1)])
        else:
            middle = max(x0 + 0.15, x1 - 0.2 - 0.09 * into)
            routes.append([(x0, y0), (middle, y0), (middle, y1), (x1, y1)])
    return routes


def _figure(diagram: BlockDiagram):
    plt = pyplot()
    boxes = _boxes(diagram)
    back = _feedback(diagram)
    _layout(diagram, boxes, back)
    colours = _colours(diagram)
    xs = [b.x - b.w / 2 for b in boxes.values()] + [b.x + b.w / 2 for b in boxes.values()]
    ys = [b.y - b.h / 2 for b in boxes.values()] + [b.y + b.h / 2 for b in boxes.values()]
    bottom = min(ys) - 0.35
    routes = _routes(diagram, boxes, back, bottom)
    lowest = min([bottom, *(y for route in routes for _, y in route)])
    width, height = max(xs) - min(xs) + 1.6, max(ys) - lowest + 1.5
    fig = plt.figure(figsize=(width, height))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(min(xs) - 0.8, max(xs) + 0.8)
    ax.set_ylim(lowest - 0.9, max(ys) + 0.6)
    ax.set_aspect("equal")
    ax.axis("off")
    for k, (c, points) in enumerate(zip(diagram.connections, routes)):
        colour = colours[c.source.block][0]
        xs_, ys_ = zip(*points)
        group = f"connection-{k}"
        ax.plot(xs_, ys_, color=colour, lw=1.0, gid=f"{group}-line", solid_joinstyle="miter")
        tip_x, tip_y = points[-1]  # every path enters its input port from the left
        ax.add_patch(plt.Polygon([(tip_x, tip_y), (tip_x - 0.11, tip_y + 0.045), (tip_x - 0.11, tip_y - 0.045)],
                                 closed=True, color=colour, gid=f"{group}-head"))
        labels = [f"[{c.source.index}]" if c.source.index is not None else "",
                  f"[{c.target.index}]" if c.target.index is not None else ""]
        if labels[0]:
            ax.text(points[0][0] + 0.05, points[0][1] + 0.05, labels[0], fontsize=7, color=colour,
                    gid=f"{group}-from-index")
        if labels[1]:
            ax.text(points[-1][0] - 0.05, points[-1][1] + 0.05, labels[1], fontsize=7, color=colour, ha="right",
                    gid=f"{group}-to-index")
    for name, box in boxes.items():
        colour, _ = colours[name]
        fmu = _kind(box.block) == "FMU"
        ax.add_patch(plt.Rectangle((box.x - box.w / 2, box.y - box.h / 2), box.w, box.h, facecolor="#f4f7fb"
                                   if not fmu else "#fff4e0", edgecolor=colour, lw=2.2 if fmu else 1.4,
                                   gid=f"block-{name}"))
        ax.text(box.x, box.y + box.h / 2 - 0.18, name, ha="center", va="center", fontsize=9, weight="bold",
                gid=f"block-{name}-name")
        kind = f"FMU ({box.block.kind.upper()})" if fmu else _kind(box.block)
        ax.text(box.x, box.y + box.h / 2 - 0.38, kind, ha="center", va="center", fontsize=7.5, style="italic",
                color="#404040", gid=f"block-{name}-type")
        for side, ports in (("in", box.block.input_ports()), ("out", box.block.output_ports())):
            for port in ports:
                px, py = box.port(side, port.name)
                ax.text(px + (0.06 if side == "in" else -0.06), py, _label(port), fontsize=7,
                        ha="left" if side == "in" else "right", va="center", gid=f"port-{name}-{side}-{port.name}")
    legend = sorted(set(colours.values()), key=lambda item: item[1])
    for i, (colour, text) in enumerate(legend):
        y = lowest - 0.45
        ax.plot([min(xs) + 1.6 * i, min(xs) + 1.6 * i + 0.3], [y, y], color=colour, lw=2.5, gid=f"legend-{i}")
        ax.text(min(xs) + 1.6 * i + 0.38, y, text, fontsize=7, va="center", gid=f"legend-{i}-text")
    ax.text(min(xs) - 0.7, max(ys) + 0.4, f"{diagram.name}", fontsize=10, weight="bold", gid="title")
    return fig


def svg_text(diagram: BlockDiagram) -> str:
    """The picture as SVG text (text kept as text)."""
    plt = pyplot()
    fig = _figure(diagram)
    out = io.StringIO()
    with plt.rc_context({"svg.fonttype": "none", "svg.hashsalt": "cosim"}):
        fig.savefig(out, format="svg", metadata={"Date": None})  # the same diagram, the same file
    plt.close(fig)
    return out.getvalue()


def draw_diagram(diagram: BlockDiagram, path: str | Path) -> Path:
    """Write the picture to ``path`` (.svg, .png or .pdf)."""
    path = Path(path)
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in ("svg", "png", "pdf"):
        raise CosimError(f"{path}: cosim draw writes .svg, .png or .pdf")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == "svg":
        path.write_text(svg_text(diagram))
        return path
    plt = pyplot()
    fig = _figure(diagram)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path
