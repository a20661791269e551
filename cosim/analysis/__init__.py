"""Analysis on top of the engines: linearisation for python-control, metrics of results."""
