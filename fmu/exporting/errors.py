"""The exporter's error (re-exported by ``fmu.exporting.export``)."""

from __future__ import annotations

from cosim.errors import CosimError

__all__ = ["ExportError"]


class ExportError(CosimError):
    """A selection that has no exportable form; names the block and why."""
