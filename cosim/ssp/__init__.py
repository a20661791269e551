"""SSP (System Structure and Parameterization, Modelica Association): systems of FMUs exchanged
with other tools. ``cosim.ssp.exporting.export_ssp`` writes a diagram as an ``.ssp``;
``cosim.ssp.importing.import_ssp`` writes an ``.ssp`` as a YAML diagram of FMU blocks;
``cosim.load("system.ssp")`` loads one directly. (The package imports neither: the exporter
needs ``fmu.exporting``, which needs ``cosim``.)"""
