"""Errors that the CLI reports in one or two lines with exit code 2."""

from __future__ import annotations

from blocks.errors import CosimError

__all__ = ["CosimError", "DiagramError"]


class DiagramError(CosimError):
    """A diagram that cannot be built. ``where`` is ``file:line:column`` (or the ``--set``
    argument) and ``hint`` an optional second line (closest names, expected form)."""

    def __init__(self, where: str, message: str, hint: str = "") -> None:
        self.where = where
        self.message = message
        self.hint = hint
        super().__init__(str(self))

    def __str__(self) -> str:
        text = f"{self.where}: error: {self.message}"
        return f"{text}\n  {self.hint}" if self.hint else text
