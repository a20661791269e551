"""FMI import: safe archive extraction, the model description as ports, ``FmuBlock``, the
slave handle a compiled loop calls, and the step-map linearisation of a co-simulation FMU."""
