"""The printed table of :mod:`bench.gen_bench` (times in us, ratios against Pinocchio measured in
the same run)."""

from __future__ import annotations


def _us(x) -> str:
    return "-" if x is None else f"{x * 1e6:.3f} us"


def _x(x) -> str:
    return "-" if x is None else f"{x:.3f}x"


def table(results: dict) -> str:
    """The printed table: one row per measurement, ratios against Pinocchio from this run."""
    head = ("robot", "measurement", "regdyn", "Pinocchio", "ratio", "target")
    rows: list[tuple[str, ...]] = []
    for name, r in results["robots"].items():
        c, py, b, ra, tg = r["c"], r["python"], r["batch"], r["ratios"], r["targets"]
        pc = r.get("pin_cpp", {})

        def target(key: str, tg=tg) -> str:
            met = tg[key]["met"]
            verdict = "met" if met else "NOT met" if met is False else "n/a"
            return f"{tg[key]['target']}: {verdict}"

        rows += [
            (
                name,
                "(a) Y, C loop / C++",
                _us(c["Y_s"]),
                _us(pc.get("regressor_s")),
                _x(ra["c_Y_vs_pin_cpp"]),
                target("c_Y_vs_pin_cpp"),
            ),
            (
                name,
                "    Y_eval_nz, pre-zeroed buffer, C loop / C++",
                _us(c["Y_nz_s"]),
                _us(pc.get("regressor_s")),
                _x(ra["c_Y_nz_vs_pin_cpp"]),
                target("c_Y_nz_vs_pin_cpp"),
            ),
            (
                name,
                "    tau, C loop / C++ rnea",
                _us(c["tau_s"]),
                _us(pc.get("rnea_s")),
                _x(ra["c_tau_vs_pin_cpp_rnea"]),
                "",
            ),
            (
                name,
                "(b) Y, Python",
                _us(py["Y_s"]),
                _us(py["pin_regressor_s"]),
                _x(ra["py_Y_vs_pin_py"]),
                target("py_Y_vs_pin_py"),
            ),
            (
                name,
                "    tau, Python / rnea",
                _us(py["tau_s"]),
                _us(py["pin_rnea_s"]),
                _x(ra["py_tau_vs_pin_py_rnea"]),
                "",
            ),
            (
                name,
                f"(c) batched Y, per sample (N={b['N']})",
                _us(b["Y_per_sample_s"]),
                _us(b["pin_loop_per_sample_s"]),
                _x(ra["batch_Y_speedup_vs_pin_loop"]) + " faster",
                target("batch_Y_speedup_vs_pin_loop"),
            ),
            (
                name,
                "    bound: C-loop arithmetic | output write",
                f"{_us(c['Y_s'])} | {_us(b['write_floor_per_sample_s'])}",
                "",
                f"{_x(ra['batch_Y_speedup_bound_arithmetic'])} | "
                f"{_x(ra['batch_Y_speedup_bound_output_write'])}",
                "",
            ),
            (
                name,
                f"    batched Y_base ({b['Y_base_columns']} columns) / Y loop",
                _us(b["Y_base_per_sample_s"]),
                _us(b["pin_loop_per_sample_s"]),
                _x(ra["batch_Y_base_speedup_vs_pin_loop"]) + " faster",
                "",
            ),
            (
                name,
                "    batched tau / rnea loop",
                _us(b["tau_per_sample_s"]),
                _us(b["rnea_loop_per_sample_s"]),
                _x(ra["batch_tau_speedup_vs_rnea_loop"]) + " faster",
                "",
            ),
            (
                name,
                "(d) Y_sl, C loop | Python",
                f"{_us(c['Y_sl_s'])} | {_us(py['Y_sl_s'])}",
                "",
                "",
                "",
            ),
            (
                name,
                "(e) generate | compile",
                f"{r['generate_s']:.1f} s | {r['compile_s']:.1f} s",
                "",
                "",
                "",
            ),
            (
                name,
                "(f) ops Y | Y_sl | tau | H | qdd",
                " | ".join(str(r["ops"][f]["casadi"]) for f in ("Y", "Y_sl", "tau", "H", "qdd")),
                "",
                "",
                "",
            ),
        ]
    widths = [max(len(row[i]) for row in [head, *rows]) for i in range(len(head))]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    lines = [fmt.format(*head), fmt.format(*("-" * w for w in widths))]
    lines += [fmt.format(*row) for row in rows]
    if results.get("pin_cpp_note"):
        lines.append(f"note: {results['pin_cpp_note']}")
    return "\n".join(lines)
