"""FMU log messages, each to the block whose instance logged it, and the debug-logging switch.

fmpy's FMI 2.0 logger proxy (which formats the variadic message) keeps one Python logger for all
instances in a process: the last one registered. Messages are therefore routed by the instance
name the FMU passes with each message; a block keeps its last lines for its error messages."""

from __future__ import annotations

import collections
import logging
import weakref

__all__ = ["FmuLog", "fmu_logging_on", "route", "set_fmu_logging", "status_text"]

log = logging.getLogger("cosim.fmu")
_LOG_ON = {"value": False}
_STATUS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]
_BY_INSTANCE: weakref.WeakValueDictionary[str, FmuLog] = weakref.WeakValueDictionary()


def set_fmu_logging(on: bool) -> None:
    """Ask every FMU started from now on for debug logging (``cosim --fmu-log``)."""
    _LOG_ON["value"] = on


def fmu_logging_on() -> bool:
    return _LOG_ON["value"]


def status_text(status: int) -> str:
    """An FMI status code as the standard names it (OK, WARNING, ... ERROR)."""
    return _STATUS[status] if 0 <= status < len(_STATUS) else str(status)


def _text(value: bytes | str) -> str:
    return value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)


class FmuLog:
    """One instance's log: its last ``keep`` lines, also sent to the ``cosim.fmu`` logger."""

    def __init__(self, instance_name: str, keep: int = 20) -> None:
        self.instance_name = instance_name
        self.lines: collections.deque[str] = collections.deque(maxlen=keep)

    def activate(self) -> None:
        """A new run of the instance: no lines yet, and its messages come here (the instance of
        that name started last, should two diagrams in one process share block names)."""
        self.lines.clear()
        _BY_INSTANCE[self.instance_name] = self

    def write(self, status: int, category: bytes | str, message: bytes | str) -> None:
        line = f"[{status_text(status)}] {self.instance_name}: {_text(message)}"
        self.lines.append(line)
        log.log(logging.ERROR if status >= 3 else logging.WARNING if status in (1, 2) else logging.INFO, line)


def route(instance_name: bytes | str, fallback: FmuLog) -> FmuLog:
    """The log of the instance that sent a message (``fallback`` if it is not known)."""
    return _BY_INSTANCE.get(_text(instance_name), fallback)
