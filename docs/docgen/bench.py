"""The Performance page: the tables of bench/results.json and bench/derive.json, as `make bench`
last wrote them."""

from __future__ import annotations

import json
from typing import Any

from .common import ROOT, _dict, _fmt

BENCH = ROOT / "bench"


def _flatten(d: Any, prefix: str = "") -> list[tuple[str, Any]]:
    if isinstance(d, dict):
        rows: list[tuple[str, Any]] = []
        for k, v in d.items():
            rows += _flatten(v, f"{prefix} / {k}" if prefix else str(k))
        return rows
    return [(prefix, d)]


def _table(rows: list[tuple[str, Any]], head: tuple[str, str] = ("quantity", "value")) -> list[str]:
    out = [f"| {head[0]} | {head[1]} |", "|---|---|"]
    out += [f"| {_fmt(k)} | {_fmt(v)} |" for k, v in rows]
    return out


def _targets(d: Any, where: str = "") -> list[tuple[str, Any]]:
    """Every ``targets`` entry anywhere in the results, with its place."""
    rows: list[tuple[str, Any]] = []
    if isinstance(d, dict):
        for k, v in d.items():
            here = f"{where} / {k}" if where else str(k)
            if k == "targets" and isinstance(v, dict):
                rows += [(f"{where}: {name}" if where else name, t) for name, t in v.items()]
            else:
                rows += _targets(v, here)
    return rows


def _target_cell(t: Any) -> str:
    if isinstance(t, dict) and {"target", "value", "met"} <= t.keys():
        met = "met" if t["met"] else "not met"
        return f"{_fmt(t['value'])} (target {_fmt(t['target'])}: {met})"
    if isinstance(t, list) and len(t) == 2 and isinstance(t[1], bool):
        return f"{_fmt(t[0])} ({'met' if t[1] else 'not met'})"
    return _fmt(t)


# (label, regdyn's entry, Pinocchio's entry) of a robot's results: per-call times in seconds
_HEADLINE = (
    ("`Y`: C loop vs C++ `computeJointTorqueRegressor`", ("c", "Y_s"), ("pin_cpp", "regressor_s")),
    ("`Y`: into a pre-zeroed buffer (`Y_eval_nz`)", ("c", "Y_nz_s"), ("pin_cpp", "regressor_s")),
    ("`Y`: from Python, both", ("python", "Y_s"), ("python", "pin_regressor_s")),
    ("`tau`: C loop vs C++ `rnea`", ("c", "tau_s"), ("pin_cpp", "rnea_s")),
    ("`tau`: from Python, both", ("python", "tau_s"), ("python", "pin_rnea_s")),
)


def _get(d: Any, path: tuple[str, str]) -> float | None:
    v = _dict(_dict(d).get(path[0])).get(path[1])
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def headline_rows(robot: Any) -> list[str]:
    """Per-call times of one robot against Pinocchio's, measured in the same run."""
    rows = []
    for label, ours, theirs in _HEADLINE:
        a, b = _get(robot, ours), _get(robot, theirs)
        if a is None or b is None or b == 0:
            continue
        rows.append(f"| {label} | {a * 1e6:.3f} us | {b * 1e6:.3f} us | {a / b:.3f}x |")
    return rows


def performance_markdown(results: dict[str, Any], derive: dict[str, Any] | None) -> str:
    """The Performance page from ``make bench``'s JSON: targets first, then every number."""
    lines = [
        "# Performance",
        "",
        "Generated when the site is built from `bench/results.json` and `bench/derive.json`, the",
        "files `make bench` writes; no number on this page is typed by hand. Timings are medians",
        "on the machine named below and noisy: only ratios measured in the same run count.",
        "`make bench` re-measures (see `bench/*.py` for what each entry is). The first tables",
        "are computed from the entries below them; every entry follows.",
        "",
    ]
    if isinstance(results.get("what"), str):
        lines += [f"What: {_fmt(results['what'])}.", ""]
    for robot, data in _dict(results.get("robots")).items():
        rows = headline_rows(data)
        if rows:
            lines += [f"## {_fmt(robot)}: regdyn against Pinocchio, per call", ""]
            lines += ["| what | regdyn | Pinocchio | ratio |", "|---|---|---|---|", *rows, ""]
    if "machine" in results:
        lines += ["## Machine", ""] + _table(_flatten(results["machine"])) + [""]
    # the top-level "targets" only restate the thresholds that the sections report as met or not
    restated = _dict(results.get("targets"))
    targets = [(k, t) for k, t in _targets(results) if not (isinstance(t, str) and k in restated)]
    if targets:
        lines += ["## Targets", ""]
        lines += [
            "| where: target | measured |",
            "|---|---|",
            *(f"| {_fmt(k)} | {_target_cell(t)} |" for k, t in targets),
            "",
        ]
    for key, value in results.items():
        if key in ("machine", "what", "targets") or not isinstance(value, dict):
            continue
        lines += [f"## {_fmt(key)}", ""]
        if key == "robots":
            for robot, data in value.items():
                lines += [f"### {_fmt(robot)}", ""] + _table(_flatten(data)) + [""]
        else:
            lines += _table(_flatten(value)) + [""]
    notes = [(k, v) for k, v in results.items() if isinstance(v, str) and k != "what" and v]
    for k, v in notes:
        lines += [f"Note ({_fmt(k)}): {_fmt(v)}", ""]
    if derive:
        lines += ["## Derivation (`bench/derive.json`)", ""]
        lines += ["| robot | function | emitted | closed form: ops, s | recursive: ops, s |"]
        lines += ["|---|---|---|---|---|"]
        robots = _dict(derive.get("robots"))
        for robot, data in robots.items():
            for fn, f in _dict(_dict(data).get("functions")).items():
                f = _dict(f)
                cells = []
                for form in ("closed", "recursive"):
                    x = _dict(f.get(form))
                    cells.append(f"{_fmt(x.get('ops', '-'))}, {_fmt(x.get('time_s', '-'))}")
                emitted = _fmt(f.get("emitted", "-"))
                lines.append(f"| {_fmt(robot)} | `{_fmt(fn)}` | {emitted} | {' | '.join(cells)} |")
        lines.append("")
        for robot, data in robots.items():
            rest = {k: v for k, v in _dict(data).items() if k != "functions"}
            lines += [f"### {_fmt(robot)}", ""] + _table(_flatten(rest)) + [""]
    return "\n".join(lines)


def read_bench() -> tuple[dict[str, Any], dict[str, Any] | None]:
    results = json.loads((BENCH / "results.json").read_text())
    derive_path = BENCH / "derive.json"
    derive = json.loads(derive_path.read_text()) if derive_path.exists() else None
    return results, derive
