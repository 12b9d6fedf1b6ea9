"""``python -m experiments.figures``: run the experiments, write the figures and the table.

Writes ``figures/fig<c>_<k>_<what>.png`` (the thesis figure number in the file name and title),
prints the thesis-claim vs measured table, and writes ``experiments/README_section.md`` with the
table and the chosen values: the same numbers on every run (no timings; those are `make
bench`'s, in bench/results.json).

Options: ``--only case_study,payload,...,load_sharing`` (the keys of ``RUNNERS``) runs a subset;
``--out DIR`` writes the PNGs elsewhere.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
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
from .common import FIGURES, ROOT  # noqa: E402
from .impedance_figures import (  # noqa: E402
    coordination_figures,
    impedance_figures,
    load_sharing_figures,
    puma_contact_figures,
)
from .results import Experiment  # noqa: E402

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


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=",".join(RUNNERS), help="comma-separated experiments")
    ap.add_argument("--out", default=str(FIGURES), help="folder for the PNGs")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    exps: list[Experiment] = []
    written: list[Path] = []
    for name in args.only.split(","):
        run, draw = RUNNERS[name]
        t0 = time.perf_counter()
        ex = run()
        draw(ex, out, written)
        exps.append(ex)
        print(f"{name}: {time.perf_counter() - t0:.1f} s")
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
        "claims (reported, not judged). Runs go through "
        "`experiments/sweep.py` (in this process while a sweep is small, else a local "
        "`dask.distributed` cluster; `REGDYN_SCHEDULER=tcp://"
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
        README_SECTION.write_text("\n".join(text))
        print(f"\nwrote {len(written)} figures to {out} and {README_SECTION}")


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
