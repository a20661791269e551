"""Parameter sweeps and Monte Carlo studies on Dask: sweep files (``spec``), the runner."""
