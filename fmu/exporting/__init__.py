"""FMI export: symbolic blocks of a diagram as C (``export``), the model description, the
compile and the archive (``build``), the generic FMI 2.0/3.0 runtime (``c/``)."""
