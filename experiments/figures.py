"""``python -m experiments.figures``: run the experiments, write the figures and the table.

Writes ``figures/fig<c>_<k>_<what>.png`` (the thesis figure number in the file name and title),
prints the thesis-claim vs measured table, and writes ``experiments/README_section.md`` with the
table and the chosen values: the same numbers on every run (no timings; those are `make
bench`'s, in bench/results.json).

Options: ``--only case_study,payload,...,load_sharing`` (the keys of ``RUNNERS``) runs a subset;
``--out DIR`` writes the PNGs elsewhere, ``--section FILE`` the table (``make bench`` times a
whole run into a temporary folder with both: ``bench/figures_bench.py``); ``--jobs N`` runs the
experiments in N processes (default: one per core; 1 runs them here, one after the other). The
table and the section are assembled in ``RUNNERS`` order whatever the schedule, and every run
is seeded by its experiment, so the text is the same for any N.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))

from . import (  # noqa: E402
    case_study,
    ch3_fidelity_puma,
    ch4_fidelity,
    composite,
    coordination,
    impedance,
    load_sharing,
    natural,
    pr2_dual,
    puma,
    puma_contact,
)
from .ch2_figures import (  # noqa: E402
    DEG,
    STYLES,
    case_study_figures,
    dynamics_figures,
    heatmap,
    payload_figures,
    sampling_figures,
    sensitivity_figures,
)
from .claims import verdict  # noqa: E402
from .common import FIGURES, ROOT, out_folder  # noqa: E402
from .impedance_figures import (  # noqa: E402
    coordination_figures,
    impedance_figures,
    load_sharing_figures,
    puma_contact_figures,
)
from .results import Experiment  # noqa: E402
from .sweep_cluster import keep_freed_memory  # noqa: E402

__all__ = [
    "main",
    "RUNNERS",
    "table_markdown",
    "print_table",
    "splice_readme",
    # the chapter 2 figures (experiments/ch2_figures.py), re-exported
    "DEG",
    "STYLES",
    "heatmap",
    "case_study_figures",
    "sensitivity_figures",
    "payload_figures",
    "dynamics_figures",
    "sampling_figures",
]

README_SECTION = ROOT / "experiments" / "README_section.md"
README = ROOT / "README.md"


# ---------------------------------------------------------------------------------------------
# table and README section


def _mark(h: bool | None, thesis: str = "", discriminates: bool = True) -> str:
    return verdict(h, discriminates, thesis)


def _control_cell(c) -> str:
    """The control column: the judged controls, else where an older row names its control."""
    if c.control:
        return c.control
    if c.holds is None:
        return "-"
    return "in 'measured' (not yet a judged check)" if "control" in c.measured else "none yet"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def table_markdown(exps: list[Experiment]) -> str:
    lines = []
    prev: dict[str, str] = {}
    for ex in exps:
        lines.append(f"### Section {ex.section}\n")
        lines.append(
            "| thesis claim | check (fixed before the run) | measured | control (must be "
            "rejected) | verdict |"
        )
        lines.append("|---|---|---|---|---|")
        for c in ex.claims:
            lines.append(
                f"| {_cell(c.thesis)} | {_cell(c.check or '-')} | {_cell(c.measured)} | "
                f"{_cell(_control_cell(c))} | "
                f"{_mark(c.holds, c.thesis, c.discriminates)} |"
            )
        lines.append("")
        shared = [k for k, v in ex.chosen.items() if prev.get(k) == v]
        own = {k: v for k, v in ex.chosen.items() if k not in shared}
        lines.append(
            "Chosen where the thesis is silent"
            + (f" (and as above: {', '.join(shared)})" if shared else "")
            + ":\n"
        )
        for k, v in own.items():
            lines.append(f"- {k}: {v}")
        lines.append("")
        if ex.notes:
            lines.append("Notes:\n")
            lines += [f"- {n}" for n in ex.notes]
            lines.append("")
        prev = ex.chosen
    return "\n".join(lines)


def print_table(exps: list[Experiment]) -> None:
    for ex in exps:
        print(f"\n== Section {ex.section}")
        for c in ex.claims:
            print(f"  [{_mark(c.holds, c.thesis, c.discriminates):>5}] thesis: {c.thesis}")
            if c.check:
                print(f"        check: {c.check}")
            print(f"        measured: {c.measured}")
            if c.control:
                print(f"        control: {c.control}")
        for n in ex.notes:
            print(f"  note: {n}")


RUNNERS: dict[str, tuple[Callable[[], Experiment], Callable]] = {
    "case_study": (
        case_study.experiment,
        lambda ex, out, w: (case_study_figures(ex, out, w), sensitivity_figures(ex, out, w)),
    ),
    "payload": (puma.payload_experiment, payload_figures),
    "dynamics": (puma.dynamics_experiment, dynamics_figures),
    "sampling": (puma.sampling_experiment, sampling_figures),
    "impedance": (impedance.experiment, impedance_figures),
    "puma_contact": (puma_contact.experiment, puma_contact_figures),
    "ch3_sensitivity": (ch3_fidelity_puma.experiment, ch3_fidelity_puma.figures),
    "load_sharing": (load_sharing.experiment, load_sharing_figures),
    "coordination": (coordination.experiment, coordination_figures),
    "ch4_sensitivity": (ch4_fidelity.experiment, ch4_fidelity.figures),
    "pr2_dual": (pr2_dual.experiment, pr2_dual.figures),
    "composite": (composite.experiment, composite.figures),
    "natural": (natural.experiment, natural.figures),
}


#: experiments that share work, each group run in one process of the pool, in this order: the
#: three PUMA 560 experiments read one sweep (experiments.puma_sweep.results); Chapter 4's
#: sweeps hold the chosen bound scale and grasp stiffness, whose experiments are then not run
#: again (experiments.common.remembered_experiment)
UNITS = (
    ("ch4_sensitivity", "load_sharing", "coordination"),
    ("payload", "dynamics", "sampling"),
)

#: the units' order in the pool, longest first (CPU measured on the 2-core machine, issue 24:
#: ch4 + load sharing + coordination ~40 s, ch3 ~10 s, the PUMA trio ~11 s, pr2_dual ~10 s,
#: composite ~10 s, ...), so that the last one to start is a short one; only the schedule
#: depends on it, not the output
LONGEST_FIRST = (
    "ch4_sensitivity", "load_sharing", "coordination", "payload", "dynamics", "sampling",
    "pr2_dual", "ch3_sensitivity", "composite", "impedance", "case_study", "natural",
    "puma_contact",
)  # fmt: skip


def _run(name: str, out: Path) -> tuple[Experiment, list[Path], int, float]:
    """Run experiment `name` and draw its figures into `out`; the experiment without its runs
    (the table needs the claims, chosen values and notes only), the figures written, and the
    process and CPU seconds that ran it."""
    run, draw = RUNNERS[name]
    t0, c0 = time.perf_counter(), time.process_time()
    ex = run()
    written: list[Path] = []
    draw(ex, out, written)
    cpu = time.process_time() - c0
    print(f"{name}: {time.perf_counter() - t0:.1f} s ({cpu:.1f} s CPU)", flush=True)
    return dataclasses.replace(ex, runs={}, extra={}), written, os.getpid(), cpu


def _run_unit(names: tuple[str, ...], out: Path) -> list[tuple[Experiment, list[Path], int, float]]:
    return [_run(name, out) for name in names]


def _worker_init() -> None:
    """A pool process: its sweeps run in it (the pool already holds every core; a local
    cluster per process would only compete for them), with one BLAS thread each."""
    from threadpoolctl import threadpool_limits

    os.environ.setdefault("REGDYN_SCHEDULER", "serial")
    threadpool_limits(1, user_api="blas")


def units(names: list[str]) -> list[tuple[str, ...]]:
    """`names` grouped into the pool's units (:data:`UNITS`, each in its own order; a name
    in no group is a unit alone), longest first (:data:`LONGEST_FIRST`)."""
    out: list[tuple[str, ...]] = []
    for group in UNITS:
        picked = tuple(k for k in group if k in names)
        if picked:
            out.append(picked)
    grouped = {k for u in out for k in u}
    out += [(k,) for k in names if k not in grouped]
    rank = {k: i for i, k in enumerate(LONGEST_FIRST)}
    return sorted(out, key=lambda u: min(rank.get(k, len(rank)) for k in u))


def _run_all(
    names: list[str], out: Path, jobs: int
) -> list[tuple[Experiment, list[Path], int, float]]:
    """Every experiment of `names` (results in that order) in `jobs` processes."""
    if jobs <= 1 or len(names) <= 1:
        return [_run(name, out) for name in names]
    todo = units(names)
    # fork: the pool's processes start with this one's imports (matplotlib, the experiments)
    with ProcessPoolExecutor(
        min(jobs, len(todo)), mp_context=get_context("fork"), initializer=_worker_init
    ) as pool:
        futures = [pool.submit(_run_unit, u, out) for u in todo]
        done = {r_name: r for u, f in zip(todo, futures) for r_name, r in zip(u, f.result())}
        return [done[name] for name in names]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=",".join(RUNNERS), help="comma-separated experiments")
    ap.add_argument("--out", default=str(FIGURES), help="folder for the PNGs")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="processes")
    ap.add_argument("--section", default=str(README_SECTION),
                    help="where the table goes (with every experiment run)")  # fmt: skip
    args = ap.parse_args(argv)
    names = args.only.split(",")
    unknown = [k for k in names if k not in RUNNERS]
    if unknown:
        ap.error(f"--only: unknown experiment {unknown[0]!r} (one of {', '.join(RUNNERS)})")
    if args.jobs < 1:
        ap.error(f"--jobs: expected a number of processes >= 1, got {args.jobs}")
    section = Path(args.section)
    if section.is_dir() or not section.parent.is_dir():  # said now, not after a minute's runs
        ap.error(f"--section: {section}: expected a file in an existing folder")
    out = out_folder(ap, Path(args.out))
    keep_freed_memory()  # hundreds of runs one after another (the pool forked below too)
    exps: list[Experiment] = []
    written: list[Path] = []
    cpu: dict[int, float] = {}
    for ex, paths, pid, seconds in _run_all(names, out, args.jobs):
        exps.append(ex)
        written += paths
        cpu[pid] = cpu.get(pid, 0.0) + seconds
    # the critical path: the busiest process's CPU (a timing, printed only)
    print("CPU per process (s): " + ", ".join(f"{v:.1f}" for v in sorted(cpu.values())))
    print_table(exps)
    text = [
        "## Reproduced experiments (thesis chapters 2, 3 and 4)\n",
        "Generated by `make figures` (`python -m experiments.figures`); the figures are in "
        "`figures/`, named after the thesis figure. Plant: Pinocchio forward dynamics of the spec "
        "with the true parameters (`runtime/sim/`); controllers: `runtime/control/` "
        "on the model of `experiments.common.model_for`.\n",
        "Each judged row is a check that can fail (`experiments/claims.py`): a metric and a "
        "threshold written in the experiment's code before the run, the subject's value, and "
        "one or more control runs (the same law with its estimate frozen at the wrong guess, "
        "PD, computed torque with the wrong or the true parameters, another rate) that the "
        "same check must reject. Verdicts: **yes** (subject passes, every control rejected), "
        "**no** (subject fails), **does not discriminate** (subject passes but so does a "
        "control: the check cannot tell them apart). Rows in parentheses are not thesis "
        "claims (reported, not judged). The experiments run in a pool "
        "of processes, one per core (`--jobs`), their sweeps through `experiments/sweep.py` "
        "in the process that runs the experiment (`--jobs 1`: in this process while a sweep "
        "is small, else a local `dask.distributed` cluster; `REGDYN_SCHEDULER=tcp://"
        "host:8786` for a remote one, `serial` for this process); every run's inputs, seed, "
        "metrics and versions are written to `build/sweeps/*.parquet`. Rows marked "
        "*(realistic plant)* run on `runtime/sim/realistic.py` with the values listed under "
        "2.4.1.\n",
        table_markdown(exps),
    ]
    # measured timings are `make bench`'s (bench/results.json), not this tracked file's
    text.append("Figures: " + ", ".join(f"`{p.name}`" for p in written) + "\n")
    if args.only == ",".join(RUNNERS):
        # the docs page "Reproduced experiments" is generated from this file (docs/hooks.py);
        # the README no longer carries the section (issue 21)
        section.write_text("\n".join(text))
        print(f"\nwrote {len(written)} figures to {out} and {section}")


def splice_readme(section: str) -> None:
    """Replace README.md's "## Reproduced experiments" section (up to the next "## " heading)
    with `section`, so the README's verdicts are the ones just measured."""
    lines = README.read_text().splitlines(keepends=True)
    start = next(i for i, ln in enumerate(lines) if ln.startswith("## Reproduced experiments"))
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    body = section.rstrip("\n").splitlines(keepends=True)
    body[0] = "## Reproduced experiments (thesis chapters 2, 3 and 4, `make figures`)\n"
    README.write_text("".join(lines[:start] + body + ["\n\n"] + lines[end:]))


if __name__ == "__main__":
    main()
