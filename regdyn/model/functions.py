"""The table of generated functions: the one list of what `make generate` emits per robot.

Each entry names the function, its inputs (in C argument order), its output and shape, the
output's unit, the thesis equation and how derive/ builds it. derive/ builds one CasADi function
per entry (:data:`regdyn.derive.functions.PROGRAMS` / ``COMPOSED`` hold the derivations), the
manifest carries the entries with their sizes resolved and their docstrings rendered
(:func:`docstring`), the templates render from the manifest, and the runtime loader and the
controllers' model protocol read the manifest. Adding a function is one entry here plus its
derivation.

Sizes are written as symbols and resolved per robot (:func:`resolve`): ``n`` joints, ``r``
parameters (thesis layout (2.97)), ``r_base`` base parameters, ``r_k`` / ``r_u`` known / unknown
entries (2.37)-(2.40), ``2n`` the SPR filter states of Algorithm 3.1. The fused control steps
have their own table, :mod:`regdyn.model.steps`.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping
from dataclasses import dataclass, replace

__all__ = [
    "Input",
    "Function",
    "INPUTS",
    "FUNCTIONS",
    "NAMES",
    "by_name",
    "resolve",
    "docstring",
    "in_world_frame",
    "with_coulomb_offset",
]


@dataclass(frozen=True)
class Input:
    """An input vector: its size symbol and what it holds (with units)."""

    name: str
    size: str
    doc: str


INPUTS: dict[str, Input] = {
    i.name: i
    for i in (
        Input("q", "n", "joint positions, rad (m for prismatic joints)"),
        Input("qd", "n", "joint velocities, rad/s (m/s)"),
        Input("qdd", "n", "joint accelerations, rad/s^2 (m/s^2)"),
        Input("qd_r", "n", "reference velocities, rad/s (m/s)"),
        Input("qdd_r", "n", "reference accelerations, rad/s^2 (m/s^2)"),
        Input("tau", "n", "joint torques, N m (N for prismatic joints)"),
        Input(
            "theta", "r", "parameters in the thesis layout (2.97), order `theta_names`, SI units"
        ),
    )
}


@dataclass(frozen=True)
class Function:
    """One generated function.

    Attributes:
        name: Python and manifest name; the C functions are ``<robot>_<name>_eval`` etc.
        inputs: input names (keys of :data:`INPUTS`), in argument order.
        output: the output's name; shape: (rows, cols) as size symbols or integers.
        unit: the output's unit; doc: one line, naming the thesis equation where there is one.
        method: how derive/ builds it: ``closed`` / ``recursive`` (the emitted one of the two
            derivations), ``kinematics``, or ``composed`` (from other functions' expressions).
        optional: emitted only when its size is not zero (``Y_u`` without unknowns).
    """

    name: str
    inputs: tuple[str, ...]
    output: str
    shape: tuple[str | int, str | int]
    unit: str
    doc: str
    method: str
    optional: bool = False

    @property
    def vector(self) -> bool:
        return self.shape[1] == 1


_Y_UNIT = "entries in the units that make Y theta a torque (N m / N)"
_FRICTION = "Fv qd + Fc sign(qd)"

FUNCTIONS: tuple[Function, ...] = (
    Function(
        "Y", ("q", "qd", "qdd"), "Y", ("n", "r"), _Y_UNIT,
        "regressor (2.21), (2.106): Y theta = tau", "closed",
    ),
    Function(
        "Y_sl", ("q", "qd", "qd_r", "qdd_r"), "Y_sl", ("n", "r"), _Y_UNIT,
        "Slotine-Li regressor (1.33): Y_sl theta = H qdd_r + C(q, qd) qd_r + g"
        f" + {_FRICTION} (friction at the measured qd)",
        "closed",
    ),
    Function(
        "W", ("q", "qd"), "W", ("n", "r"), "entries that make W theta a momentum (kg m^2/s)",
        "momentum regressor (2.51): W theta = H qd", "closed",
    ),
    Function(
        "Y_beta", ("q", "qd"), "Y_beta", ("n", "r"), _Y_UNIT,
        f"momentum-rate regressor (2.68) without W_dot: Y_beta theta = g - C^T qd + {_FRICTION},"
        " so tau = d/dt(W theta) + Y_beta theta (no qdd)",
        "closed",
    ),
    Function(
        "Y_base", ("q", "qd", "qdd"), "Y_base", ("n", "r_base"), _Y_UNIT,
        "base regressor: Y_base theta_base = tau", "composed",
    ),
    Function(
        "Y_k", ("q", "qd", "qdd"), "Y_k", ("n", "r_k"), _Y_UNIT,
        "columns of Y for the known parameters (2.39)", "composed",
    ),
    Function(
        "Y_u", ("q", "qd", "qdd"), "Y_u", ("n", "r_u"), _Y_UNIT,
        "columns of Y for the unknown parameters (2.40)", "composed", optional=True,
    ),
    Function(
        "H", ("q", "theta"), "H", ("n", "n"), "kg m^2 (kg for prismatic joints)",
        "mass matrix (2.14)", "recursive",
    ),
    Function(
        "C", ("q", "qd", "theta"), "C", ("n", "n"), "N m s (N s for prismatic joints)",
        "Coriolis matrix, Christoffel form (2.20) (Hdot - 2C skew)", "recursive",
    ),
    Function("g", ("q", "theta"), "g", ("n", 1), "N m (N)", "gravity torque (2.20)", "recursive"),
    Function(
        "tau", ("q", "qd", "qdd", "theta"), "tau", ("n", 1), "N m (N)",
        f"inverse dynamics (2.20): H qdd + C qd + g + {_FRICTION}", "recursive",
    ),
    Function(
        "qdd", ("q", "qd", "tau", "theta"), "qdd", ("n", 1), "rad/s^2 (m/s^2)",
        f"forward dynamics: solves H qdd = tau - C qd - g - ({_FRICTION})", "composed",
    ),
    Function(
        "fk", ("q",), "T", (4, 4), "rotation and position (m) of the tool frame, base frame",
        "pose of the tool frame in the base frame (4x4 homogeneous)", "kinematics",
    ),
    Function(
        "J", ("q",), "J", (6, "n"), "rows [v (m/s); w (rad/s)] per unit joint velocity",
        "Jacobian [v; w] of the tool frame's origin, base axes", "kinematics",
    ),
    Function(
        "Jdot", ("q", "qd"), "Jdot", (6, "n"), "rows [m/s^2; rad/s^2] per unit joint velocity",
        "time derivative of J along qd (xdd = J qdd + Jdot qd, (3.2)), base axes", "kinematics",
    ),
    Function(
        "Jdot_qd", ("q", "qd"), "Jdot_qd", (6, 1), "[linear (m/s^2); angular (rad/s^2)]",
        "Jdot qd (classical acceleration of the tool frame's origin at qdd = 0), base axes",
        "kinematics",
    ),
)  # fmt: skip

NAMES: tuple[str, ...] = tuple(f.name for f in FUNCTIONS)


def by_name(name: str) -> Function:
    for f in FUNCTIONS:
        if f.name == name:
            return f
    raise KeyError(f"no generated function {name!r} (known: {', '.join(NAMES)})")


def resolve(size: str | int, sizes: Mapping[str, int]) -> int:
    """A size symbol (``n``, ``r``, ...) or integer -> the robot's integer."""
    return size if isinstance(size, int) else int(sizes[size])


def in_world_frame(f: Function) -> Function:
    """`f` as documented for a spec with a ``base``: the kinematics are then in the world
    frame (the base composed in), which the table's "base frame" / "base axes" stand for only
    when the spec has none (so the table's text, and every generated folder without a base,
    stay as they are)."""

    def world(text: str) -> str:
        return text.replace("base frame", "world frame").replace("base axes", "world axes")

    return replace(f, unit=world(f.unit), doc=world(f.doc))


_FRICTION_OFFSET = "Fv qd + Fc sign(qd) + Fo [qd != 0]"


def with_coulomb_offset(f: Function) -> Function:
    """`f` as documented for a spec with asymmetric Coulomb friction: its joints' torque has the
    offset ``Fo_j`` that acts while joint j moves (regdyn.model.parameters.offset_joints); the
    table's text, and every folder without offsets, stay as they are."""
    return replace(f, doc=f.doc.replace(_FRICTION, _FRICTION_OFFSET))


def docstring(f: Function, sizes: Mapping[str, int], robot: str, c_file: str) -> str:
    """The docstring of generated function `f` of `robot`: arguments with shapes and units,
    return shape and unit, errors, C names. The generated module and the loader both use it."""
    lines = [f"{f.doc[0].upper()}{f.doc[1:].rstrip('.')} ({robot}).", "", "Args:"]
    for nm in f.inputs:
        inp = INPUTS[nm]
        size = resolve(inp.size, sizes)
        extra = "; default None: the spec's `theta`" if nm == "theta" else ""
        lines.append(
            f"    {nm}: {inp.doc}, shape ({size},) or (N, {size}) [{inp.size} = {size}]{extra}."
        )
    rows, cols = (resolve(s, sizes) for s in f.shape)
    shape = f"({rows},)" if cols == 1 else f"({rows}, {cols})"
    bshape = f"(N, {rows})" if cols == 1 else f"(N, {rows}, {cols})"
    lines += [
        "",
        "Returns:",
        f"    {f.output}: a fresh array of shape {shape}, or {bshape} for batched inputs "
        f"(or `out`, a caller's float64 array of that shape, e.g. a np.memmap, any strides "
        f">= 0 whose entries do not overlap, sharing no memory with an input, written in "
        f"place); {f.unit}.",
        "",
        "Raises:",
        "    ValueError: an input has the wrong shape, is boolean or is not finite, or `out` is "
        "read-only, byte-swapped or self-overlapping (the message names it).",
        "    TypeError: a masked array (numpy.ma; its mask would be ignored), or an `out` that "
        "is not a float64 array.",
        "",
        f"C: {robot}_{f.name}_eval / _batch / _strided / _scatter in {c_file}.",
    ]
    out = []
    for line in lines:  # wrapped for help(): continuation lines indented under their entry
        indent = " " * (len(line) - len(line.lstrip()))
        more = indent + ("    " if line.strip() else "")
        out += textwrap.wrap(line, 92, subsequent_indent=more, break_on_hyphens=False) or [""]
    return "\n".join(out)
