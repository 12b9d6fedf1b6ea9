"""The pages read from the code's tables and docstrings: the generated C API (function and step
tables of regdyn.model) and the thesis map (equation -> implementation)."""

from __future__ import annotations

import re
from typing import Any

from .common import _fmt


def _head(*columns: str) -> list[str]:
    """A markdown table's header row and rule."""
    return ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


def _shape(shape: tuple[Any, Any]) -> str:
    rows, cols = shape
    return f"({rows},)" if cols == 1 else f"({rows} x {cols})"


def c_api_markdown() -> str:
    """The generated C API from the function table and the step table (regdyn.model)."""
    from regdyn.model.functions import FUNCTIONS, INPUTS
    from regdyn.model.steps import STEP_ARGS, STEPS

    lines = [
        "# Generated C API",
        "",
        "Generated when the site is built from the function table `regdyn/model/functions.py`",
        "and the step table `regdyn/model/steps.py`, the tables the derivation, the manifest, the",
        "templates and the loader read. `<robot>` is the spec's name (`ROBOT` its upper case);",
        "sizes: `n` joints, `r` parameters (thesis layout (2.97)), `r_base` base parameters,",
        "`r_k` / `r_u` known / unknown entries. Matrices are column-major. Every function returns",
        "0 on success. The header of each robot (`<robot>_dynamics.h`, `<robot>_control.h`)",
        "carries the same text with the sizes resolved.",
        "",
        "## Dynamics and kinematics (`<robot>_dynamics.h`)",
        "",
        "Constants: `ROBOT_N`, `ROBOT_N_THETA`, `ROBOT_N_BASE` and the spec's parameters",
        "`ROBOT_THETA[ROBOT_N_THETA]`. Each function `fn` below comes in five forms:",
        "",
        "- `<robot>_fn_eval(inputs..., out)`: one sample;",
        "- `<robot>_fn_eval_nz(inputs..., out)`: the same into a pre-zeroed buffer (structural "
        "zeros not written);",
        "- `<robot>_fn_batch(N, inputs..., out)`: N samples stored one after another;",
        "- `<robot>_fn_strided(N, in, in_stride, ..., out)`: a stride of 0 reuses one input (e.g. "
        "one theta) for every sample;",
        "- `<robot>_fn_scatter(N, in, in_stride, ..., out, out_stride, offsets)`: each output "
        "entry written at its own offset.",
        "",
        *_head("function", "C (one sample)", "output", "unit", "what", "optional"),
    ]
    for f in FUNCTIONS:
        args = ", ".join(f"const double* {i}" for i in f.inputs)
        sig = f"<robot>_{f.name}_eval({args}, double* {f.output}_out)"
        opt = "emitted only when not empty" if f.optional else ""
        lines.append(
            f"| `{f.name}` | `{sig}` | `{f.output}` {_shape(f.shape)} | {_fmt(f.unit)} | "
            f"{_fmt(f.doc)} | {opt} |"
        )
    lines += ["", "Inputs:", "", *_head("input", "size", "meaning")]
    lines += [f"| `{i.name}` | {i.size} | {_fmt(i.doc)} |" for i in INPUTS.values()]
    lines += [
        "",
        "## Fused control steps (`<robot>_control.h`)",
        "",
        "One function per law, `int <robot>_step_<name>(inputs..., outputs...)`; the task-space",
        "steps (chapter 3) are emitted for robots with n <= 6 (`m` = n task rows). See",
        "[Controllers in C/C++](../howto/fused-steps.md).",
        "",
        *_head("step", "Python law", "what", "inputs (C order)", "outputs"),
    ]
    for st in STEPS:
        ins = ", ".join(f"`{a}`" for a in st.inputs)
        outs = ", ".join(f"`{o[0]}` {_shape(o[1])}" for o in st.outputs)
        lines.append(f"| `{st.name}` | `{st.law}` | {_fmt(st.doc)} | {ins} | {outs} |")
    used = {a for st in STEPS for a in st.inputs}
    lines += ["", "Step arguments:", "", *_head("argument", "shape", "meaning")]
    lines += [
        f"| `{a.name}` | {_shape(a.shape)} | {_fmt(a.doc)} |"
        for a in STEP_ARGS.values()
        if a.name in used
    ]
    outputs = {o[0]: o for st in STEPS for o in st.outputs}
    lines += ["", "Step outputs:", "", *_head("output", "shape", "meaning")]
    lines += [f"| `{n}` | {_shape(o[1])} | {_fmt(o[2])} |" for n, o in outputs.items()]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- thesis map

_EQ = re.compile(r"\(([1-4AB]\.\d+)\)")
THESIS_MODULES = (
    "regdyn.runtime.control.joint",
    "regdyn.runtime.control.adaptive",
    "regdyn.runtime.control.target",
    "regdyn.runtime.control.impedance",
    "regdyn.runtime.control.task",
    "regdyn.runtime.control.load_problem",
    "regdyn.runtime.control.load_distribution",
    "regdyn.runtime.control.coordination",
    "regdyn.runtime.recursive",
    "regdyn.model.parameters",
    "regdyn.derive.kinematics",  # the derivation (needs the derive extra, as make docs does)
    "regdyn.derive.regressor",
    "regdyn.derive.base",
)


def _equation_key(eq: str) -> tuple[str, int]:
    chapter, number = eq.split(".")
    return chapter, int(number)  # chapters 1-4, then appendices A, B


def thesis_map_markdown() -> str:
    """Equation number -> generated function, fused step or Python object, from their docs."""
    import importlib
    import inspect

    from regdyn.model.functions import FUNCTIONS
    from regdyn.model.steps import STEPS

    where: dict[str, list[str]] = {}

    def note(text: str | None, what: str) -> None:
        for eq in _EQ.findall((text or "").split("\n\n")[0]):
            where.setdefault(eq, [])
            if what not in where[eq]:
                where[eq].append(what)

    for f in FUNCTIONS:
        note(f.doc, f"generated `{f.name}`")
    for st in STEPS:
        note(st.doc.split(":")[0], f"fused step `{st.name}`")
    for name in THESIS_MODULES:
        mod = importlib.import_module(name)
        for attr, obj in sorted(vars(mod).items()):
            if attr.startswith("_") or getattr(obj, "__module__", None) != name:
                continue
            if inspect.isclass(obj) or inspect.isfunction(obj):
                note(inspect.getdoc(obj), f"`{name}.{attr}`")
    lines = [
        "# Thesis map",
        "",
        "Where each equation of the thesis is implemented. Generated when the site is built",
        "from the function and step tables and from the first paragraph of the docstrings of the",
        "control, simulation and parameter modules (the house style: a maths function's",
        "docstring names its equation), so an equation the code stops citing leaves the page.",
        "A range such as (1.32)-(1.36) is listed at its two ends.",
        "",
        *_head("equation", "where"),
    ]
    for eq in sorted(where, key=_equation_key):
        lines.append(f"| ({eq}) | {', '.join(where[eq])} |")
    return "\n".join(lines) + "\n"
