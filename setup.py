"""The pipeline folders are installed under one namespace: regdyn.derive, regdyn.runtime, ...

`packages.find` cannot add a prefix, hence this mapping (see ../shared/STYLE.md). The runtime's
subpackages, the template folders and the generated robots (each a Python package of its own)
are listed too, so that setuptools does not treat them as stray data folders.
"""

from pathlib import Path

from setuptools import setup

HERE = Path(__file__).resolve().parent
FOLDERS = ("derive", "runtime", "templates", "generated")  # installed as regdyn.<folder>


def _subpackages(folder: str) -> list[str]:
    return sorted(
        f"regdyn.{folder}.{p.name}"
        for p in (HERE / folder).iterdir()
        if p.is_dir() and not p.name.startswith((".", "_"))
    )


setup(
    packages=["regdyn", "regdyn.model"]
    + [f"regdyn.{k}" for k in FOLDERS]
    + _subpackages("runtime")
    + _subpackages("templates")
    + _subpackages("generated"),
    package_dir={"regdyn": "regdyn", **{f"regdyn.{k}": k for k in FOLDERS}},
    package_data={
        "regdyn.templates": ["**/*.jinja"],
        "regdyn.generated": ["**/*"],
        "regdyn.runtime.sim": ["*.c"],  # multi_c.c, compiled on first use
    },
)
