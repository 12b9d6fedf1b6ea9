"""regdyn: regressor dynamics from a robot description to verified code."""

__version__ = "0.1.0"
