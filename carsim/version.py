"""The version of carsim (one place; the package, reports and sweep keys read it)."""

__version__ = "0.1.0"
