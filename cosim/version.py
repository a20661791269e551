"""The package version (run.json and exported FMUs record it)."""

__version__ = "0.1.0"
