"""What every layer shares: the diagram as data, the signal layout, the evaluation order,
results, units, the Runge-Kutta tableaus. Imports only ``blocks`` and ``cosim.errors``."""
