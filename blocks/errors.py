"""The base of every error a user's input causes (``cosim.CosimError``).

It lives below every package that raises it (blocks, FMU import, the engines, the loader), so
that importing an FMU module on its own does not run ``cosim``'s package initialisation."""

from __future__ import annotations

__all__ = ["CosimError"]


class CosimError(Exception):
    """An error caused by the user's input (a diagram, an override, an FMU), not by a bug; the
    CLI reports it in one or two lines with exit code 2."""
