"""The generator's error and warning, shared by all its phases (:mod:`regdyn.derive.generate`).

Relies on nothing: the phase modules import it, so it must import none of them.
"""

from __future__ import annotations

__all__ = ["GenerateError", "ReplacedFolderWarning"]


class GenerateError(RuntimeError):
    """Generation failed; the output folder was left as it was."""


class ReplacedFolderWarning(UserWarning):
    """`generate` replaces a folder that was generated from another spec file."""
