"""Pins the shape of CasADi's C that the generator's text rewriting relies on.

The generator (derive/c_rewrite.py: ``dense_offsets``, ``hoist_trig``, ``guard_parts``) edits the
C that ``casadi.CodeGenerator(..., {"with_header": False}).dump()`` returns, with regular
expressions over its text, in three passes:

1. dense offsets: the exported wrapper ``CASADI_SYMBOL_EXPORT int <name>(...){ return
   casadi_fK(`` names each function's body; in a body ``static int casadi_fK(`` ... ``\\n}\\n``
   every store ``res[0][k]`` (k-th structural nonzero) becomes ``res[0][<dense index>]``, so a
   sparse output is written straight into a dense, pre-zeroed buffer;
2. trigonometry hoisting: in each body, ``  aK=sin(aJ);`` / ``cos`` of a local last assigned
   ``  aJ=arg[i]? arg[i][j] : 0;`` (an input entry) reads a local computed once, after the
   last ``  casadi_real a...`` declaration line (no libm call, which clobbers every vector
   register, in the middle of the straight-line body);
3. compile parts: each function's section, from its ``/* <name>:(`` comment, goes inside
   ``#if REGDYN_IN_PART(k)``; the preamble's helpers ``casadi_real casadi_sq(`` become
   ``static``, and its ``/* Configuration this file was compiled with */`` block part 1 only.

Should a CasADi release change any of these shapes, the rewriting would silently stop applying
(or, worse, apply wrongly). Each test here runs CasADi's codegen on a tiny function and fails
naming the CasADi version and the pattern that no longer matches.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from regdyn.derive.c_rewrite import compile_parts, dense_offsets, guard_parts, hoist_trig

#: every pattern the rewriting relies on: name -> (regex, flags, what needs it)
PATTERNS: dict[str, tuple[str, int, str]] = {
    "exported wrapper": (
        r"CASADI_SYMBOL_EXPORT int tiny_Y\(.*?\)\{\n  return (casadi_f\d+)\(",
        0,
        "dense_offsets finds the body of each function through it",
    ),
    "body start": (r"^static int casadi_f\d+\(", re.M, "every pass splits the C into bodies"),
    "body end": (r"\n  return 0;\n}\n", 0, "a body ends at the first '\\n}\\n'"),
    "output store": (r"res\[0\]\[(\d+)\]=", 0, "dense_offsets rewrites k to the dense index"),
    "input read": (
        r"^  (a\d+)=arg\[(\d+)\]\? arg\[\2\]\[(\d+)\] : 0;$",
        re.M,
        "hoist_trig recognises a local holding an input entry",
    ),
    "trig of a local": (
        r"^  (a\d+)=(sin|cos)\((a\d+)\);$",
        re.M,
        "hoist_trig finds the sin/cos to hoist",
    ),
    "local declarations": (
        r"^  casadi_real a\d+(, a\d+)*;$",
        re.M,
        "hoist_trig inserts the hoisted locals after the last declaration line",
    ),
    "section comment": (
        r"^/\* tiny_Y:\(",
        re.M,
        "guard_parts puts each function's section inside #if REGDYN_IN_PART(k)",
    ),
    "preamble helper": (
        r"^casadi_real casadi_sq\(",
        re.M,
        "guard_parts makes the preamble's helpers static (two parts, one program)",
    ),
    "configuration block": (
        r"^/\* Configuration this file was compiled with \*/\n",
        re.M,
        "guard_parts keeps the exported configuration functions in part 1 only",
    ),
}


def _tiny() -> dict[str, ca.Function]:
    """A sparse output with sin/cos of input entries and a product (casadi_sq), and a dense
    one: the features the passes act on."""
    q, qd = ca.SX.sym("q", 2), ca.SX.sym("qd", 2)
    y = ca.vertcat(ca.sin(q[0]) * qd[1], 0, ca.cos(q[1]) + qd[0] * ca.sin(q[0]))
    Y = ca.sparsify(ca.horzcat(y, ca.SX.zeros(3, 1), y * q[1] ** 2))
    opts = {"cse": True}
    return {
        "Y": ca.Function("tiny_Y", [q, qd], [Y], ["q", "qd"], ["Y"], opts),
        "g": ca.Function("tiny_g", [q], [ca.cos(q)], ["q"], ["g"], opts),
    }


def _dump(fns: dict[str, ca.Function]) -> str:
    cg = ca.CodeGenerator("tiny.c", {"with_header": False})  # as derive/render.py emits
    for f in fns.values():
        cg.add(f)
    return cg.dump()


def _shape_changed(name: str, regex: str, why: str) -> str:
    return (
        f"CasADi {ca.__version__} changed the shape of its C: pattern {name!r} ({regex}) no "
        f"longer matches; {why}. Update the rewriting in derive/c_rewrite.py (and this test)."
    )


@pytest.fixture(scope="module")
def code() -> str:
    return _dump(_tiny())


@pytest.mark.parametrize("name", list(PATTERNS))
def test_each_pattern_the_rewriting_relies_on_still_matches(code: str, name: str) -> None:
    regex, flags, why = PATTERNS[name]
    assert re.search(regex, code, flags), _shape_changed(name, regex, why)


def test_bodies_are_straight_line_and_call_no_other_function(code: str) -> None:
    """dense_offsets assumes no function calls another (only the wrapper calls casadi_fK)."""
    for chunk in re.split(r"(?=^static int casadi_f\d+\()", code, flags=re.M)[1:]:
        body = chunk[: chunk.index("\n}\n")]
        calls = re.findall(r"casadi_f\d+\(", body)
        assert len(calls) == 1, _shape_changed(
            "one body per function", r"casadi_f\d+\(", "a body calls another function"
        )


def test_the_passes_rewrite_what_they_should(code: str) -> None:
    """Each pass changes the C where the patterns say it should (a pattern that still matches
    but no longer means the same thing shows here)."""
    fns = _tiny()
    dense = dense_offsets(code, fns)
    sp_ = fns["Y"].sparsity_out(0)
    nrow = sp_.size1()
    want = sorted(
        r + c * nrow
        for c in range(sp_.size2())
        for r in sp_.row()[sp_.colind()[c] : sp_.colind()[c + 1]]
    )
    got = sorted(int(k) for k in re.findall(r"res\[0\]\[(\d+)\]=", dense.split("tiny_g:(")[0]))
    assert got == want, _shape_changed("output store", r"res\[0\]\[(\d+)\]", "dense offsets")
    hoisted = hoist_trig(dense)
    assert "regdyn: sin and cos of the inputs first" in hoisted, _shape_changed(
        "trig of a local", PATTERNS["trig of a local"][0], "nothing was hoisted"
    )
    left = re.findall(r"=(?:sin|cos)\(a\d+\);", hoisted)
    assert not left, _shape_changed("input read", PATTERNS["input read"][0], f"left {left}")
    parts = compile_parts(fns)
    guarded = guard_parts(hoisted, fns, parts)
    assert guarded.count("#if REGDYN_IN_PART(") == 3, _shape_changed(
        "section comment", PATTERNS["section comment"][0], "sections not guarded"
    )
    assert re.search(r"^static casadi_real casadi_sq\(", guarded, re.M)


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_the_rewritten_c_computes_what_casadi_computes(code: str, tmp_path: Path) -> None:
    """The three passes together, compiled as both parts into one program, give CasADi's
    numbers at a random point (the dense layout of the sparse output included)."""
    fns = _tiny()
    c = guard_parts(hoist_trig(dense_offsets(code, fns)), fns, compile_parts(fns))
    rng = np.random.default_rng(3)
    q, qd = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
    qs, qds = ", ".join(repr(float(x)) for x in q), ", ".join(repr(float(x)) for x in qd)
    main = f"""
#include <stdio.h>
#define REGDYN_IN_PART(k) 1
{c}
int main(void) {{
  const double q[2] = {{{qs}}}, qd[2] = {{{qds}}};
  double Y[9] = {{0}}, g[2];
  const double* arg[2] = {{q, qd}};
  double* res[1] = {{Y}};
  tiny_Y(arg, res, 0, 0, 0);
  res[0] = g;
  tiny_g(arg, res, 0, 0, 0);
  for (int i = 0; i < 9; ++i) printf("%.17g\\n", Y[i]);
  for (int i = 0; i < 2; ++i) printf("%.17g\\n", g[i]);
  return 0;
}}
"""
    src, exe = tmp_path / "tiny.c", tmp_path / "tiny"
    src.write_text(main)
    subprocess.run(["cc", "-O1", "-o", str(exe), str(src), "-lm"], check=True)
    out = np.array(subprocess.run([str(exe)], check=True, capture_output=True, text=True)
                   .stdout.split(), dtype=float)  # fmt: skip
    Y = np.asarray(fns["Y"](q, qd).full()).ravel(order="F")
    g = np.asarray(fns["g"](q).full()).ravel()
    np.testing.assert_allclose(out, np.r_[Y, g], rtol=0, atol=1e-15)


def _graphs() -> dict[str, ca.Function]:
    """Three MX graphs as the adaptive steps are built (derive/control_natural.py ``compose``):
    ``a`` and ``b`` share a law part (called by two: one unit, one part), all three share an
    update (called by more: emitted in each part that calls it); MX's helpers (casadi_copy)
    come with them."""
    x, g = ca.SX.sym("x", 3), ca.SX.sym("g", 3)
    law = ca.Function("tiny_law", [x], [ca.sin(x) * x[0], ca.cos(x)], {"cse": True})
    other = ca.Function("tiny_other", [x], [x * 2, x + 1], {"cse": True})
    upd = ca.Function("tiny_update", [x, g], [x + 0.5 * g * g], {"cse": True})
    out = {}
    for nm, part in (("a", law), ("b", law), ("c", other)):
        X = ca.MX.sym("x", 3)
        tau, grad = part(X)
        out[nm] = ca.Function(f"tiny_{nm}", [X], [tau, upd(X, grad)], ["x"], ["tau", "next"])
    return out


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_shared_bodies_go_into_each_part_that_calls_them(tmp_path: Path) -> None:
    """compile_parts keeps the two callers of one law part together and guard_parts puts a
    body called from both parts in both; the two parts compile separately and link into one
    program that gives CasADi's numbers."""
    fns = _graphs()
    code = hoist_trig(_dump(fns))
    parts = compile_parts(fns)
    assert parts["a"] == parts["b"] != parts["c"]
    guarded = guard_parts(code, fns, parts)
    assert re.search(r"^static void casadi_copy\(", guarded, re.M), _shape_changed(
        "MX helper", r"^void casadi_copy\(", "MX graphs' helpers must become static"
    )
    update = re.search(r"^#if (.*)\n/\* tiny_update:\(", guarded, re.M)
    assert update is not None and update.group(1) == "REGDYN_IN_PART(1) || REGDYN_IN_PART(2)"
    law = re.search(r"^#if (.*)\n/\* tiny_law:\(", guarded, re.M)
    assert law is not None and law.group(1) == f"REGDYN_IN_PART({parts['a']})"
    x = np.random.default_rng(4).uniform(-2, 2, 3)
    xs = ", ".join(repr(float(v)) for v in x)
    calls = "\n".join(
        f"  res[0] = o; res[1] = o + 3; tiny_{k}(arg, res, iw, w, 0);\n"
        '  for (int i = 0; i < 6; ++i) printf("%.17g\\n", o[i]);'
        for k in fns
    )
    main = f"""
#include <stdio.h>
#include "casadi_types.h"
int tiny_a(const double**, double**, long long*, double*, int);
int tiny_b(const double**, double**, long long*, double*, int);
int tiny_c(const double**, double**, long long*, double*, int);
int main(void) {{
  const double x[3] = {{{xs}}};
  double o[6], w[64]; long long iw[8];
  const double* arg[8] = {{x}};
  double* res[8];
{calls}
  return 0;
}}
"""
    pre = "#define REGDYN_IN_PART(k) (REGDYN_PART == (k))\n"
    (tmp_path / "steps.c").write_text(pre + guarded)
    (tmp_path / "main.c").write_text(main.replace('#include "casadi_types.h"\n', ""))
    objs = []
    for k in (1, 2):
        obj = tmp_path / f"p{k}.o"
        cmd = ["cc", "-O1", f"-DREGDYN_PART={k}", "-c", str(tmp_path / "steps.c"), "-o", str(obj)]
        subprocess.run(cmd, check=True)
        objs.append(str(obj))
    exe = tmp_path / "main"
    subprocess.run(["cc", "-o", str(exe), str(tmp_path / "main.c"), *objs, "-lm"], check=True)
    got = np.array(subprocess.run([str(exe)], check=True, capture_output=True, text=True)
                   .stdout.split(), dtype=float)  # fmt: skip
    want = np.concatenate(
        [np.concatenate([np.ravel(v.full()) for v in f(x)]) for f in fns.values()]
    )
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)
