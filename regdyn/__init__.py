"""regdyn: regressor dynamics from a robot description to verified code."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from regdyn.runtime.loader import Robot

from regdyn.model import __version__

__all__ = ["__version__", "load"]


def load(name_or_path: str | os.PathLike[str], **kwargs: Any) -> Robot:
    """A generated robot: a shipped one by name (``generated/<name>/``) or a folder by path.

    ``robot = regdyn.load("puma560")``; ``robot.Y(q, qd, qdd) @ robot.theta == robot.tau(q, qd,
    qdd)``. Keyword arguments (``backend``, ``binding``, ``cache_dir``) go to
    :func:`regdyn.runtime.loader.load_folder`; see that module for the cache and the call paths.

    Raises:
        regdyn.runtime.loader.UnknownRobotError: unknown name (the message lists the robots).
        regdyn.runtime.loader.GeneratedCodeError: missing or corrupt manifest.
    """
    from regdyn.runtime.loader import load as _load  # lazy: `import regdyn` stays light

    return _load(name_or_path, **kwargs)
