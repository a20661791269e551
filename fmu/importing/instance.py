"""An FMU's instance through fmpy, its log messages routed to the block that owns it."""

from __future__ import annotations

import os
from ctypes import byref
from typing import Any

from fmu.importing.logs import FmuLog, fmu_logging_on, route

__all__ = ["new_instance"]


def new_instance(interface: Any, folder: str, identifier: str, instance_name: str, kind: str,
                 log: FmuLog) -> tuple[Any, Any]:
    """The instantiated fmpy FMU (FMI 2.0 or 3.0, ``kind`` cs or me) of the FMU extracted in
    ``folder``, and the FMI 2.0 callbacks to keep alive while it lives (None for 3.0). The
    working directory is as it was after, also where loading the binary fails (fmpy enters the
    binary's folder to load it and stays there when the load raises)."""
    from fmpy import fmi2, fmi3  # lazy: fmpy only where an FMU is read or instantiated
    from fmpy.logging import addLoggerProxy  # lazy: fmpy only where an FMU is read or instantiated
    cwd = os.getcwd()
    try:
        md = interface.description
        args = dict(guid=md.guid, unzipDirectory=folder, modelIdentifier=identifier, instanceName=instance_name)
        logging_on = fmu_logging_on()
        if interface.version.startswith("2"):
            fmu = (fmi2.FMU2Slave if kind == "cs" else fmi2.FMU2Model)(**args)
            callbacks = fmi2.fmi2CallbackFunctions()
            callbacks.logger = fmi2.fmi2CallbackLoggerTYPE(
                lambda env, inst, status, category, message: route(inst, log).write(status, category, message))
            callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
            callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
            try:
                addLoggerProxy(byref(callbacks))
            except Exception:  # without the proxy, messages arrive unformatted
                pass
            fmu.instantiate(visible=False, callbacks=callbacks, loggingOn=logging_on)
            return fmu, callbacks
        fmu = (fmi3.FMU3Slave if kind == "cs" else fmi3.FMU3Model)(**args)
        fmu.instantiate(visible=False, loggingOn=logging_on,
                        logMessage=lambda env, status, category, message: log.write(status, category, message))
        return fmu, None
    finally:
        os.chdir(cwd)
