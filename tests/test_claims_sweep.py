"""Claims that can fail and the dask sweep engine (issue 12).

- a claim whose control passes the same check is flagged "does not discriminate";
- a seeded sweep gives the same rows serially and on a 2-worker local cluster;
- one failing run is recorded with its traceback while the others finish;
- the realistic plant equals the ideal one with every imperfection off.
"""

from __future__ import annotations

import numpy as np
import pytest

from experiments import case_study as cs
from experiments import puma
from experiments import sweep as sw
from experiments.claims import Check, judge, verdict


def test_judge_flags_a_control_that_passes():
    check = Check("t (s)", "<", 0.3)
    ok = judge("fast", check, 0.2, {"baseline": 0.5})
    assert ok.holds and ok.discriminates and verdict(ok.holds, ok.discriminates) == "yes"
    flagged = judge("fast", check, 0.2, {"baseline": 0.5, "floor": 0.25})
    assert flagged.holds and not flagged.discriminates
    assert verdict(flagged.holds, flagged.discriminates) == "does not discriminate"
    assert "floor: 0.25 (passes)" in flagged.control
    no = judge("fast", check, 0.4, {"floor": 0.25})
    assert verdict(no.holds, no.discriminates) == "no"
    # a diverged run (NaN) fails every check; inf fails "<"
    assert not check.passes(float("nan")) and not check.passes(float("inf"))
    with pytest.raises(ValueError, match="control"):
        judge("fast", check, 0.2, {})
    with pytest.raises(ValueError, match="op"):
        Check("t", "=<", 1.0)


def test_a_model_free_pd_passes_the_one_degree_check():
    """Physics, not bookkeeping: 2 s of 2.4.1's set-up; PD (no model at all) is within 1 deg
    after 1 s like the adaptive law, so the thesis's check cannot tell them apart."""
    ad = puma.summary(puma.run(puma.adaptive(), 6.0, t_final=2.0))
    pd = puma.summary(puma.run(puma.pd(), 6.0, t_final=2.0))
    c = judge(
        "errors within 1 deg after 1 s",
        Check("max |e1|, |e2| for t >= 1 s (deg)", "<", 1.0),
        ad["e12_after1"],
        {"PD": pd["e12_after1"]},
    )
    assert c.holds and not c.discriminates
    assert pd["e12_after1"] > 2 * ad["e12_after1"]  # PD is worse, yet passes


def _grid() -> list[dict]:
    return sw.grid(
        controller=["slotine_li", "craig"],
        omega=[cs.OMEGA],
        lam=[20.0],
        gamma=[1.0],
        q_noise=[1e-4],
    ) + [dict(controller="ct", omega=cs.OMEGA, lam=20.0, gamma=0.0, q_noise=1e-4, load0=0.5)]


def _strip(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in ("wall_s", "cpu_s")} for r in rows]


@pytest.fixture(scope="module")
def cluster():
    """The shared 2-worker local cluster (process workers), closed after the module."""
    yield None
    sw.close_cluster()


def test_seeded_sweep_serial_equals_parallel_and_failures_are_recorded(cluster, tmp_path):
    pts = _grid()
    pts.insert(1, dict(controller="slotine_li", omega=cs.OMEGA, lam=20.0, gamma=-1.0))  # bad
    serial = sw.run_sweep(cs.sweep_task, pts, seed=7, scheduler="serial", progress=False)
    parallel = sw.run_sweep(cs.sweep_task, pts, seed=7, scheduler="local", progress=False)
    assert sw.same_rows(serial, parallel) and len(_strip(serial)) == len(pts)
    assert [r["run"] for r in parallel] == list(range(len(pts)))
    bad = sw.failures(parallel)
    assert len(bad) == 1 and bad[0]["run"] == 1
    assert "Gamma" in bad[0]["error"] and "Traceback" in bad[0]["traceback"]
    good = [r for r in parallel if not r["error"]]
    assert len(good) == len(pts) - 1 and all(np.isfinite(r["t_settle"]) for r in good)
    # the seed matters (noise) and depends on the grid position only
    other = sw.run_sweep(cs.sweep_task, pts[:1], seed=8, scheduler="serial", progress=False)
    assert other[0]["seed"] != serial[0]["seed"] and other[0]["m4_final"] != serial[0]["m4_final"]
    # tidy Parquet: every input, seed, metric, error and version column survives the round trip
    path = sw.write_parquet(parallel, tmp_path / "s.parquet")
    back = sw.read_parquet(path)
    assert len(back) == len(pts)
    for col in ("controller", "lam", "gamma", "seed", "t_settle", "traceback", "v_regdyn"):
        assert col in back[0]
    assert back[1]["t_settle"] is None and back[1]["error"] == parallel[1]["error"]
    assert back[0]["t_settle"] == parallel[0]["t_settle"]


def _malloc_env() -> dict[str, str | None]:
    import os

    from experiments.sweep_cluster import KEEP_FREED

    return {k: os.environ.get(k) for k in KEEP_FREED}


def test_the_local_workers_keep_freed_memory(cluster):
    """Every worker process started with KEEP_FREED in its environment (glibc reads it at the
    start), not dask's MALLOC_TRIM_THRESHOLD_=65536."""
    from experiments import sweep_cluster as sc

    client = sc._client("local")
    envs = client.run(_malloc_env)
    assert len(envs) == 2
    want = {k: str(v) for k, v in sc.KEEP_FREED.items()}
    assert all(env == want for env in envs.values()), envs


def test_auto_schedule_keeps_small_sweeps_here_and_hands_big_ones_over(cluster, monkeypatch):
    from experiments import sweep_cluster as sc

    assert not sc.worth_a_cluster([], 100, cores=2)
    assert not sc.worth_a_cluster([0.2], 100, cores=2)  # one timed run, within the warm-up
    assert sc.worth_a_cluster([3.0], 8, cores=2)  # one long run is enough: 22 s left
    assert not sc.worth_a_cluster([3.0], 1, cores=2)  # one run left: nothing to share
    assert not sc.worth_a_cluster([0.5, 0.01, 0.01], 100, cores=2)  # 1 s left < the start
    assert sc.worth_a_cluster([0.5, 0.2, 0.2], 100, cores=2)  # 20 s left
    assert not sc.worth_a_cluster([0.5, 0.2, 0.2], 100, cores=1)
    pts = _grid() * 2  # two timed here (the first is within the warm-up), four handed over
    serial = sw.run_sweep(cs.sweep_task, pts, seed=7, scheduler="serial", progress=False)
    sw.close_cluster()
    small = sw.run_sweep(cs.sweep_task, pts, seed=7, progress=False)
    assert not sc.cluster_running() and sw.same_rows(serial, small)
    monkeypatch.setattr(sc, "START_COST_S", 0.0)  # every projection now pays for the cluster
    handed = sw.run_sweep(cs.sweep_task, pts, seed=7, progress=False)
    assert sc.cluster_running() and sw.same_rows(serial, handed)
    assert [r["run"] for r in handed] == list(range(len(pts)))


def test_a_cluster_runs_chunks_journals_them_and_resumes_only_the_missing_runs(cluster, tmp_path):
    from experiments import sweep_cluster as sc

    pts = sw.grid(controller=["slotine_li", "craig"], omega=[cs.OMEGA],
                  lam=[float(x) for x in np.linspace(10, 40, 12)], gamma=[1.0])  # fmt: skip
    seeds = [sw.run_seed(5, i) for i in range(len(pts))]
    assert sc.warm_workers(cs.sweep_task, pts[0]) == 2
    batches: list[list[dict]] = []
    items = [(i, p, s) for i, (p, s) in enumerate(zip(pts, seeds))]
    sc.run_chunks(sc._client("local"), sw._chunk, cs.sweep_task, items, None, batches.append)
    sizes = [len(b) for b in batches]
    assert sizes[0] == 1 and max(sizes) > 1 and sum(sizes) == len(pts)  # timed, then chunks
    assert all([r["run"] for r in b] == list(range(b[0]["run"], b[0]["run"] + len(b)))
               for b in batches)  # fmt: skip
    serial = sw.run_sweep(cs.sweep_task, pts, seed=5, scheduler="serial", progress=False)
    by_run = sorted((r for b in batches for r in b), key=lambda r: r["run"])
    assert sw.same_rows(serial, by_run)
    # an earlier sweep that kept every third row: resumed on the cluster, only the rest run
    dest = tmp_path / "s.parquet"
    header = {"label": "sweep", "seed": 5, "runs": len(pts), "destination": str(dest)}
    j = sw._Journal(sw.journal_path(dest), header)
    j.write(*serial[::3])
    j.close()
    rows = sw.run_sweep(cs.sweep_task, pts, seed=5, scheduler="local", progress=False,
                        path=dest, resume=True)  # fmt: skip
    assert sw.same_rows(rows, serial) and sw.same_rows(sw.read_parquet(dest), serial)
    assert [r["run"] for r in rows] == list(range(len(pts))) and not sw.journal_path(dest).exists()
    kept = [r["wall_s"] for r in rows[::3]]
    assert kept == [r["wall_s"] for r in serial[::3]]  # taken from the journal, not run again


def test_heatmap_table_marks_missing_and_failed_cells():
    rows = [
        {"lam": 1.0, "gamma": 1.0, "t": 0.5, "error": ""},
        {"lam": 2.0, "gamma": 1.0, "t": 0.7, "error": "ValueError: x"},
        {"lam": 1.0, "gamma": 3.0, "t": 0.2, "error": ""},
    ]
    xs, ys, z = sw.table(rows, "gamma", "lam", "t")
    assert xs == [1.0, 3.0] and ys == [1.0, 2.0]
    assert z[0, 0] == 0.5 and z[0, 1] == 0.2 and np.isnan(z[1, 0]) and np.isnan(z[1, 1])


def test_realistic_plant_off_equals_ideal_and_each_option_acts():
    from regdyn.runtime.sim import Imperfections, PinocchioPlant, RealisticPlant

    spec = puma.with_payload_mass(puma.spec_for(puma.ROBOT), 6.0)
    ideal, off = PinocchioPlant(spec), RealisticPlant(spec, Imperfections())
    q0, qd0 = puma.TRAJECTORY(0.0)[0], np.full(6, 0.3)
    tau = np.array([10.0, 80.0, 20.0, 1.0, 1.0, 0.5])
    for p in (ideal, off):
        p.reset(q0, qd0)
        for _ in range(20):
            p.step(tau, 1e-3)
    assert np.allclose(ideal.q, off.q, atol=1e-12) and np.allclose(ideal.qd, off.qd, atol=1e-12)
    full = RealisticPlant(spec, puma.REALISTIC)
    res = 2 * np.pi / puma.REALISTIC.encoder_counts
    q_read = full.read_encoders(q0 + 0.3 * res)
    assert np.allclose(q_read / res, np.round(q_read / res), rtol=0, atol=1e-6)
    assert (np.abs(q_read - q0) <= res).all()
    # friction per direction: the plant's differs from the model's averaged Coulomb
    f_pos, f_neg = full.coulomb(np.full(6, 1.0)), full.coulomb(np.full(6, -1.0))
    assert not np.allclose(f_pos, -f_neg)
    # amplifier lag: a step of the command reaches the plant as 1 - exp(-t / T)
    lag = RealisticPlant(spec, Imperfections(amp_time_constant=1e-3))
    lag.reset(q0, np.zeros(6))
    lag.step(tau, 1e-3)
    assert np.allclose(lag.tau_applied, tau * (1 - np.exp(-1.0)))


def test_readme_splice_replaces_only_its_section(tmp_path, monkeypatch):
    from experiments import figures

    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n## A\n\na\n\n## Reproduced experiments (old)\n\nold\n\n## B\n\nb\n")
    monkeypatch.setattr(figures, "README", readme)
    figures.splice_readme("## Reproduced experiments (thesis)\n\nnew | table\n")
    text = readme.read_text()
    assert "old" not in text and "new | table" in text
    assert text.index("## A") < text.index("new | table") < text.index("## B\n\nb")
    assert text.count("## Reproduced experiments") == 1


def test_figures_units_group_shared_work_longest_first():
    """The pool's units: the PUMA trio and Chapter 4's sweeps with the experiments their grids
    contain, each group in its own order; every name once; longest first."""
    from experiments import figures

    names = list(figures.RUNNERS)
    todo = figures.units(names)
    assert sorted(k for u in todo for k in u) == sorted(names)
    assert ("ch4_sensitivity", "load_sharing", "coordination") in todo
    assert ("payload", "dynamics", "sampling") in todo
    assert todo[0][0] == "ch4_sensitivity"
    assert figures.units(["sampling", "natural", "dynamics"]) == [("dynamics", "sampling"),
                                                                 ("natural",)]  # fmt: skip


def test_figures_pool_gives_the_serial_table_and_figures(tmp_path, capsys):
    """make figures' process pool: the same table rows and figure names, in RUNNERS order, as
    one process running the experiments one after the other; the experiments that share work
    run in one process; an unknown name is refused."""
    from experiments import figures

    names = ["sampling", "puma_contact", "dynamics"]
    for d in ("serial", "pool"):
        (tmp_path / d).mkdir()
    serial = figures._run_all(names, tmp_path / "serial", 1)
    pooled = figures._run_all(names, tmp_path / "pool", 2)
    assert [r[0].name for r in pooled] == [r[0].name for r in serial]
    assert figures.table_markdown([r[0] for r in pooled]) == figures.table_markdown(
        [r[0] for r in serial]
    )
    assert [p.name for r in pooled for p in r[1]] == [p.name for r in serial for p in r[1]]
    assert all(p.is_file() for r in pooled for p in r[1])
    pid = {r[0].name: r[2] for r in pooled}
    assert pid["dynamics"] == pid["sampling"] != pid["puma_contact"]  # one sweep, one process
    with pytest.raises(SystemExit):
        figures.main(["--only", "dynamics,nope", "--out", str(tmp_path)])
    assert "--only: unknown experiment 'nope'" in capsys.readouterr().err
    for bad in (tmp_path, tmp_path / "missing" / "section.md"):  # refused before any run
        with pytest.raises(SystemExit):
            figures.main(["--section", str(bad), "--out", str(tmp_path)])
        assert f"--section: {bad}: expected a file in an existing folder" in capsys.readouterr().err
    a_file = tmp_path / "a_file.png"
    a_file.write_bytes(b"keep")
    from experiments import identification

    for bad in (a_file, tmp_path / "missing" / "figures"):
        for main in (lambda a: figures.main(["--only", "dynamics", *a]), identification.main):
            with pytest.raises(SystemExit):
                main(["--out", str(bad)])
            assert f"--out: {bad}: expected a folder" in capsys.readouterr().err
    assert a_file.read_bytes() == b"keep" and not (tmp_path / "missing").exists()
    for jobs in ("0", "-3"):
        with pytest.raises(SystemExit):
            figures.main(["--only", "dynamics", "--jobs", jobs, "--out", str(tmp_path)])
        assert f"--jobs: expected a number of processes >= 1, got {jobs}" in (
            capsys.readouterr().err
        )


def test_remembered_experiment_runs_once_per_setting_and_hands_out_copies():
    """A sweep's point at the chosen setting and the experiment's own row are one computation:
    defaults filled in (no argument, 1 and 1.0 are one key); each caller gets its own
    containers, so appending to one copy's claims leaves the next caller's as computed."""
    from experiments.common import remembered_experiment
    from experiments.results import Claim, Experiment

    calls = []

    @remembered_experiment
    def exp(scale: float = 1.0) -> Experiment:
        calls.append(scale)
        return Experiment("x", "s", claims=[Claim(f"at {scale}", "m")], extra={"s": scale})

    a = exp()
    a.claims.append(Claim("added by a caller", "m"))
    a.extra["s"] = -1
    b, c = exp(scale=1.0), exp(1)
    assert calls == [1.0]
    assert [x.thesis for x in b.claims] == ["at 1.0"] and b.extra == {"s": 1.0}
    assert b.claims is not c.claims and b.extra is not c.extra
    assert exp(0.5).claims[0].thesis == "at 0.5" and calls == [1.0, 0.5]


def test_remember_computes_once_keeps_read_only_copies_and_drops_the_oldest():
    from experiments.common import remember

    memo: dict = {}
    calls = []

    def compute(k):
        calls.append(k)
        return (np.full(3, float(k)), [k, k])

    a = remember(memo, 1, lambda: compute(1), size=2)
    assert remember(memo, 1, lambda: compute(1), size=2) is a and calls == [1]
    assert not a[0].flags.writeable and a[1].dtype == float
    with pytest.raises(ValueError):
        a[0][0] = 5.0  # a caller cannot change what the next one gets
    remember(memo, 2, lambda: compute(2), size=2)
    remember(memo, 3, lambda: compute(3), size=2)
    assert list(memo) == [2, 3]  # the oldest dropped
