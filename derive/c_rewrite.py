"""Phase 4's C post-processing: CasADi's generated C, rewritten as text before it goes into
the dynamics and control C files (:func:`regdyn.derive.render.render`).

- :func:`emitted_functions`: the functions with their structural zeros dropped, so the C
  stores only nonzeros; :func:`dense_offsets` writes those at their dense offsets.
- :func:`hoist_trig`: ``sin``/``cos`` of an input entry computed once, at the top of a body.
- :func:`compile_parts` / :func:`guard_parts`: the file split into two parts compiled at once.

These are regular expressions over the text of ``casadi.CodeGenerator.dump()`` (checked with
CasADi 3.8), so they rely on its shape:

- an exported wrapper ``CASADI_SYMBOL_EXPORT int <name>(...){`` whose next line is
  ``  return casadi_fK(`` (one body per function; no body calls another);
- each body starting a line with ``static int casadi_fK(`` and ending at its first line ``}``;
- sparse output stores ``res[0][k]`` (k: the nonzero's index, compressed column order);
- one statement per line: ``  aK=<expr>;``, an input read ``  aK=arg[i]? arg[i][j] : 0;``,
  trigonometry ``  aK=sin(aJ);`` / ``cos``, the work variables declared on lines starting
  ``  casadi_real a``;
- each function's section starting a line with its comment ``/* <name>:(``; before the first,
  helpers defined at a line start as ``casadi_real casadi_<helper>(`` and the block after
  ``/* Configuration this file was compiled with */`` up to the next ``static`` line.

If that shape changes, a missing wrapper or an unknown section raises
:class:`~regdyn.derive.errors.GenerateError` naming it, and a body without its closing line or
(with trigonometry to hoist) its declarations fails generation. Any other pattern that no
longer matches is skipped silently: for the trigonometry that only costs speed, unguarded
sections define their functions in both parts (the loader's link fails), and unrewritten
``res[0][k]`` stores would put nonzeros at the wrong offsets, which only a test of CasADi's
output shape catches.
"""

from __future__ import annotations

import re

import casadi as ca

from .errors import GenerateError

__all__ = [
    "emitted_functions",
    "dense_offsets",
    "hoist_trig",
    "HOIST_MAX_STATEMENTS",
    "compile_parts",
    "guard_parts",
    "instructions",
    "bodies",
]


def emitted_functions(fns: dict[str, ca.Function]) -> dict[str, ca.Function]:
    """Phase 2a: the functions as emitted in C: outputs with their structural zeros dropped
    (``ca.sparsify``: the constant-zero entries), so the C computes and stores only the
    nonzeros (:func:`dense_offsets` writes them at their dense positions). The dense `fns`
    stay what the CasADi fallback, the fused steps and the manifest's shapes use."""
    out = {}
    for name, f in fns.items():
        ins = [f.sx_in(i) for i in range(f.n_in())]
        y = ca.sparsify(f.call(ins)[0])
        if y.nnz() == y.numel():
            out[name] = f
            continue
        out[name] = ca.Function(f.name(), ins, [y], f.name_in(), [f.name_out(0)], {"cse": True})
    return out


def dense_offsets(code: str, fns: dict[str, ca.Function]) -> str:
    """CasADi's C for `fns` with every sparse output store ``res[0][k]`` (k-th nonzero,
    compressed column order) rewritten to the entry's dense column-major index, so a
    function writes its nonzeros straight into a dense, pre-zeroed buffer. Each function body
    ``casadi_fK`` is found through its exported wrapper; no function calls another."""
    bodies: dict[str, list[int]] = {}
    for f in fns.values():
        sp_ = f.sparsity_out(0)
        if sp_.nnz() == sp_.numel():
            continue
        m = re.search(
            rf"CASADI_SYMBOL_EXPORT int {re.escape(f.name())}\(.*?\)\{{\n"
            r"  return (casadi_f\d+)\(",
            code,
        )
        if m is None:
            raise GenerateError(f"{f.name()}: no exported wrapper in CasADi's C")
        rows, colind = sp_.row(), sp_.colind()
        nrow = sp_.size1()
        dense = [
            rows[k] + c * nrow for c in range(sp_.size2()) for k in range(colind[c], colind[c + 1])
        ]
        bodies[m.group(1)] = dense
    out = []
    for chunk in re.split(r"(?=^static int casadi_f\d+\()", code, flags=re.M):
        head = re.match(r"static int (casadi_f\d+)\(", chunk)
        if head is None or head.group(1) not in bodies:
            out.append(chunk)
            continue
        dense = bodies[head.group(1)]
        end = chunk.index("\n}\n") + 3  # the body; what follows (other code) is kept as is
        body = re.sub(
            r"res\[0\]\[(\d+)\]", lambda m, at=dense: f"res[0][{at[int(m.group(1))]}]", chunk[:end]
        )
        out.append(body + chunk[end:])
    return "".join(out)


_TRIG = re.compile(r"  (a\d+)=(sin|cos)\((a\d+)\);")
# above this many statements a body is left as CasADi wrote it: measured (same-run A/B, random
# chains, ``Y``) ~20 % faster at 6-10 joints (1,700-5,200 statements), +-5 % at 12-14
# (7,400-9,600), ~10 % slower at 16 (12,600: code past the L1i, where gcc's code without the
# calls was larger and slower)
HOIST_MAX_STATEMENTS = 10_000
_ASSIGN = re.compile(r"  (a\d+)=(.*);")
_READ = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")


def hoist_trig(code: str) -> str:
    """CasADi's C with every ``sin``/``cos`` of an input entry (a joint angle, read as
    ``aK=arg[i]? arg[i][j] : 0``) computed once at the top of its function body, before any
    other statement, and read from a local there. A libm call clobbers every vector register
    (all are caller-saved): where CasADi places the calls, in the middle of the straight-line
    body, the values live across each were spilled and reloaded (PUMA 560 ``Y``: ~20 % of
    its time in a tight C loop). Together at the top, gcc also pairs each sin with its cos
    into one ``sincos`` call. Values are unchanged (the same libm calls; a null input reads
    as zeros: sin 0, cos 1). Trigonometry of any other expression stays where it is, and so
    does a body longer than :data:`HOIST_MAX_STATEMENTS`."""
    out = []
    for chunk in re.split(r"(?=^static int casadi_f\d+\()", code, flags=re.M):
        if not chunk.startswith("static int casadi_f"):
            out.append(chunk)
            continue
        end = chunk.index("\n}\n")
        lines = chunk[:end].split("\n")
        if len(lines) > HOIST_MAX_STATEMENTS:
            out.append(chunk)
            continue
        last: dict[str, str] = {}  # variable -> the expression last assigned (straight-line)
        used: dict[tuple[int, int], set[str]] = {}  # (arg, entry) -> {"sin", "cos"}
        for k, ln in enumerate(lines):
            trig = _TRIG.fullmatch(ln)
            read = _READ.fullmatch(last.get(trig.group(3), "")) if trig else None
            if trig and read:
                at = (int(read.group(1)), int(read.group(2)))
                used.setdefault(at, set()).add(trig.group(2))
                lines[k] = f"  {trig.group(1)}={trig.group(2)}_{at[0]}_{at[1]};"
            a = _ASSIGN.fullmatch(lines[k])
            if a:
                last[a.group(1)] = a.group(2)
        if not used:
            out.append(chunk)
            continue
        top = max(k for k, ln in enumerate(lines) if ln.startswith("  casadi_real a")) + 1
        names = [f"{fn}_{i}_{j}" for (i, j), fns in sorted(used.items()) for fn in sorted(fns)]
        hoisted = ["  /* regdyn: sin and cos of the inputs first (no libm call in the body) */"]
        hoisted.append(f"  casadi_real {', '.join(names)};")
        for i in sorted({i for i, _ in used}):
            ats = [(j, fn) for (a, j), fns in sorted(used.items()) if a == i for fn in sorted(fns)]
            some = [f"{fn}_{i}_{j}={fn}(arg[{i}][{j}]);" for j, fn in ats]
            none = [f"{fn}_{i}_{j}={'1' if fn == 'cos' else '0'};" for j, fn in ats]
            hoisted.append(f"  if (arg[{i}]) {{")
            hoisted += [f"    {s}" for s in some]
            hoisted.append("  } else {")
            hoisted += [f"    {s}" for s in none]
            hoisted.append("  }")
        out.append("\n".join(lines[:top] + hoisted + lines[top:]) + chunk[end:])
    return "".join(out)


def bodies(f: ca.Function) -> dict[str, int]:
    """The C bodies `f` needs, name -> instructions: its own and, for an MX graph (an adaptive
    step: its law's part and an update function, :mod:`regdyn.derive.control_natural`), those
    of every function it calls."""
    out = {f.name(): int(f.n_instructions())}
    if f.is_a("MXFunction"):
        for k in range(f.n_instructions()):
            x = f.instruction_MX(k)
            if x.is_call():
                out.update(bodies(x.which_function()))
    return out


def instructions(f: ca.Function) -> int:
    """Instructions of `f` with those of the functions it calls (:func:`bodies`)."""
    return sum(bodies(f).values())


def compile_parts(emitted: dict[str, ca.Function]) -> dict[str, int]:
    """Function name -> part 1 or 2: the C is compiled as two objects at once
    (``-DREGDYN_PART=1`` / ``=2``, by the loader) so both cores share gcc's work on its
    straight-line code. A body that two functions call (an adaptive law's part, called by its
    Euclidean and natural steps) binds them into one unit; one that more call (a geometry's
    update function) is compiled in each part that calls it (:func:`guard_parts`). Units
    largest first (deterministic), each into the part whose instructions, with the bodies
    it needs that the part does not hold yet, are fewer."""
    need = {k: bodies(f) for k, f in emitted.items()}
    users: dict[str, list[str]] = {}
    for k in sorted(need):
        for b in need[k]:
            users.setdefault(b, []).append(k)
    unit = {k: k for k in need}
    for us in users.values():
        if len(us) == 2:
            a, b = sorted(unit[u] for u in us)
            unit = {k: a if v == b else v for k, v in unit.items()}
    units: dict[str, list[str]] = {}
    for k in sorted(need):
        units.setdefault(unit[k], []).append(k)
    uneed = {u: {b: v for k in ks for b, v in need[k].items()} for u, ks in units.items()}
    size = {u: sum(b.values()) for u, b in uneed.items()}
    held: dict[int, set[str]] = {1: set(), 2: set()}
    load = {1: 0, 2: 0}
    parts: dict[str, int] = {}
    for u in sorted(units, key=lambda u: (-size[u], u)):
        add = {p: sum(v for b, v in uneed[u].items() if b not in held[p]) for p in (1, 2)}
        best = min((1, 2), key=lambda p: (load[p] + add[p], p))
        parts.update({name: best for name in units[u]})
        held[best].update(uneed[u])
        load[best] += add[best]
    return parts


def _guard(parts: set[int]) -> str:
    return " || ".join(f"REGDYN_IN_PART({k})" for k in sorted(parts))


def guard_parts(code: str, emitted: dict[str, ca.Function], parts: dict[str, int]) -> str:
    """CasADi's C with each function's section (from its ``/* <name>:(`` comment to the next)
    inside ``#if REGDYN_IN_PART(k)``; the shared preamble (helpers, sparsity patterns) stays
    in both parts. A section of a function that others call (an MX graph's dependency, emitted
    before its first caller as a ``static`` body) goes into every part that calls it."""
    by_c = {f.name(): parts[k] for k, f in emitted.items()}
    chunks = re.split(r"(?=^/\* \w+:\()", code, flags=re.M)
    pre = chunks[0]
    # the preamble's external definitions would be defined twice by two parts: its helpers
    # (casadi_sq, an MX graph's casadi_copy, ...) become static, its exported configuration
    # functions part 1 only
    pre = re.sub(r"^((?:casadi_real|casadi_int|void) casadi_\w+\()", r"static \1", pre, flags=re.M)
    head = "/* Configuration this file was compiled with */\n"
    if head in pre:
        i = pre.index(head)
        j = pre.find("\nstatic ", i)
        j = len(pre) if j < 0 else j + 1
        pre = pre[:i] + f"#if REGDYN_IN_PART(1)\n{pre[i:j]}#endif\n" + pre[j:]
    body = [re.search(r"^static int (casadi_f\d+)\(", c, re.M) for c in chunks[1:]]
    syms = [m.group(1) if m else "" for m in body]
    calls = [set(re.findall(r"\b(casadi_f\d+)\(", c)) - {s} for c, s in zip(chunks[1:], syms)]
    where: list[set[int]] = [set() for _ in syms]
    for i in reversed(range(len(syms))):  # a dependency precedes its callers
        name = re.match(r"/\* (\w+):\(", chunks[i + 1])
        if name is not None and name.group(1) in by_c:
            where[i] = {by_c[name.group(1)]}
        else:
            where[i] = {p for j in range(i + 1, len(syms)) if syms[i] in calls[j] for p in where[j]}
        if not where[i] or not syms[i]:
            raise GenerateError(f"unexpected section in CasADi's C: {chunks[i + 1][:60]!r}")
    out = [pre]
    for chunk, w in zip(chunks[1:], where):
        out.append(f"#if {_guard(w)}\n{chunk}#endif\n")
    return "".join(out)
