"""The handle a compiled loop steps an FMI 2.0 co-simulation instance through: its component,
the addresses of fmi2SetReal/fmi2GetReal/fmi2DoStep in the loaded binary, the value references
of its Real inputs and outputs in port order, and its timing. ``FmuBlock.fmi2_slave()`` makes
one; the generated C declares the same struct (``Slave``)."""

from __future__ import annotations

import ctypes

__all__ = ["Fmi2Slave"]


class Fmi2Slave(ctypes.Structure):
    """``every``: communication points between two steps; ``interval``: the step size in s."""

    _fields_ = [("component", ctypes.c_void_p), ("set_real", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("do_step", ctypes.c_void_p), ("in_vr", ctypes.POINTER(ctypes.c_uint)),
                ("out_vr", ctypes.POINTER(ctypes.c_uint)), ("every", ctypes.c_long), ("interval", ctypes.c_double)]
