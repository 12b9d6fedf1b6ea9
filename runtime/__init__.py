"""Numeric runtime (numpy, CasADi, Pinocchio). Never imports SymPy or jinja2."""

import regdyn as _regdyn

if getattr(_regdyn, "__file__", None) is None:
    # Python found a folder named regdyn (a clone of the repository, whose root has no
    # __init__.py) before the installed package: `regdyn.load` does not exist then, and
    # regdyn.runtime would mix the clone's files with the installed ones.
    raise ImportError(
        "regdyn was imported as a namespace package from "
        f"{', '.join(map(str, _regdyn.__path__))}: a folder named 'regdyn' (a clone of the "
        "repository?) in the working folder or on sys.path hides the installed package. Run "
        "Python from another folder, or rename the clone (e.g. regdyn-src). See the README, "
        "Troubleshooting."
    )
