"""Numeric runtime (numpy, CasADi, Pinocchio). Never imports SymPy or jinja2."""
