"""The pipeline folders are installed under one namespace: regdyn.derive, regdyn.runtime, ...

`packages.find` cannot add a prefix, hence this mapping (see ../shared/STYLE.md).
"""

from setuptools import setup

setup(
    packages=[
        "regdyn",
        "regdyn.derive",
        "regdyn.runtime",
        "regdyn.templates",
        "regdyn.generated",
    ],
    package_dir={
        "regdyn": "regdyn",
        "regdyn.derive": "derive",
        "regdyn.runtime": "runtime",
        "regdyn.templates": "templates",
        "regdyn.generated": "generated",
    },
    package_data={"regdyn.templates": ["**/*.jinja"], "regdyn.generated": ["**/*"]},
)
