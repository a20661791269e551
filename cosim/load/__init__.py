"""From YAML text to a checked ``cosim.Diagram``: the YAML reader with positions, the JSON
Schema, the loader (blocks, widths, connections, units, order)."""
