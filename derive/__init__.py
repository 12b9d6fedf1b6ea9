"""Symbolic derivation (SymPy). Submodules are imported explicitly; this package imports nothing."""
