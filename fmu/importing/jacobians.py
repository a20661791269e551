"""An imported FMU's exact local Jacobians: (A, B, C, D) from fmi2GetDirectionalDerivative where
a model-exchange FMI 2.0 FMU with Real ports provides it (``providesDirectionalDerivative``);
elsewhere the analysis takes central differences. Methods of ``FmuBlock`` (``self``)."""

from __future__ import annotations

import numpy as np

from fmu.importing.interface import _REAL_TYPES

__all__ = ["directional_jacobians", "jacobian_method", "provides_jacobian"]


def jacobian_method(self) -> str:
    return "FMU directional derivatives" if self._provides_jacobian() else "central differences"


def provides_jacobian(self) -> bool:
    iface = self.fmu_interface
    me = iface.description.modelExchange
    real = all(p.type in _REAL_TYPES for p in (*iface.inputs, *iface.outputs))
    return (self.kind == "me" and iface.version.startswith("2") and me is not None
            and bool(me.providesDirectionalDerivative) and real)


def directional_jacobians(self, t, x, u):
    """Exact (A, B, C, D) from fmi2GetDirectionalDerivative where the FMU provides it, else None."""
    if self._instance is None or not self._provides_jacobian():
        return None
    iface = self.fmu_interface
    md = iface.description
    unknowns = [d.variable.valueReference for d in md.derivatives]
    unknowns += [vr for p in iface.outputs for vr in p.value_references]
    knowns = [v.valueReference for v in iface.states] + [vr for p in iface.inputs for vr in p.value_references]
    try:
        self._sync(t, x, u)
        columns = []
        for j in range(len(knowns)):
            seed = [0.0] * len(knowns)
            seed[j] = 1.0
            columns.append(self._instance.getDirectionalDerivative(unknowns, knowns, seed))
    except Exception as exc:
        raise self._error("getDirectionalDerivative", t, exc) from exc
    J = np.array(columns, dtype=float).T
    nx = len(iface.states)
    return J[:nx, :nx], J[:nx, nx:], J[nx:, :nx], J[nx:, nx:]
