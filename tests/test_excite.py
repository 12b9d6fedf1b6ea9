"""`regdyn excite` (issue 19, item 5): the optimized excitation trajectory written as a CSV a
controller replays (t, q, qd, qdd at --rate) plus its Fourier coefficients as JSON; the limits
hold at every written sample; bad options are one named error with nothing written; the
optimizer runs with one BLAS thread.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from threadpoolctl import threadpool_info

import regdyn
from regdyn.cli import main as cli
from regdyn.derive.generate import generate
from regdyn.identify import FourierTrajectory, joint_limits, optimize_excitation
from regdyn.runtime.loader import load_folder
from regdyn.urdf import spec_from_urdf
from tests.test_urdf_errors import ARM

FAST = ["--period", "2", "--rate", "100", "--harmonics", "3"]


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    d = tmp_path_factory.mktemp("excitearm")
    (d / "arm.urdf").write_text(ARM)
    text, _ = spec_from_urdf(d / "arm.urdf", "base", "tool")
    (d / "arm.yaml").write_text(text)
    return generate(d / "arm.yaml", d / "gen")


def _read_csv(path):
    lines = path.read_text().splitlines()
    return lines[0].split(","), np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])


def test_trajectory_respects_limits_and_matches_its_coefficients(arm, tmp_path, capsys):
    out = tmp_path / "traj.csv"
    rc = cli(["excite", str(arm), "-o", str(out), *FAST, "--duration", "3", "--seed", "1"])
    stdout, err = capsys.readouterr()
    assert rc == 0, err
    cols, table = _read_csv(out)
    assert cols == ["t", "q1", "q2", "qd1", "qd2", "qdd1", "qdd2"]
    assert table.shape == (300, 7) and np.allclose(np.diff(table[:, 0]), 0.01)
    t, q, qd, qdd = table[:, 0], table[:, 1:3], table[:, 3:5], table[:, 5:7]
    robot = load_folder(arm)
    q0, q_range, qd_max = joint_limits(robot)  # the command's default margin 0.1
    for x, lim in ((q - q0, q_range), (qd, qd_max), (qdd, np.full(2, 5.0))):
        assert (np.abs(x) <= lim * (1 + 1e-12)).all()
    assert np.abs(qd).max(0).max() > 0.1  # it moves
    c = json.loads(out.with_suffix(".json").read_text())
    traj = FourierTrajectory(np.array(c["a"]), np.array(c["b"]), np.array(c["q0"]), c["wf"])
    assert np.allclose(np.column_stack(traj.sample(t)), table[:, 1:], rtol=0, atol=1e-12)
    # periodic with the stated period; the CSV holds the whole duration
    assert np.allclose(traj.sample(t[:100] + c["period"])[0], q[:100], atol=1e-12)
    # the printed conditioning is that of the written trajectory, one period at the rate
    grid = t[:200]
    W = robot.Y_base(*traj.sample(grid)).reshape(len(grid) * 2, -1)
    cond = float(np.linalg.cond(W))
    assert c["condition_number"] == pytest.approx(cond, rel=1e-9)
    assert f"cond(Y_base) {cond:.4g}" in stdout
    # optimized: better than the optimizer's random start (control)
    _, start = optimize_excitation(robot.Y_base, q0, q_range, qd_max, np.full(2, 5.0),
                                   harmonics=3, wf=np.pi, seed=1, maxiter=0)  # fmt: skip
    assert cond < start
    assert c["joint_names"] == ["j1", "j2"]


def test_same_seed_same_bytes(tmp_path, capsys):
    outs = []
    for k in range(2):
        out = tmp_path / f"t{k}.csv"
        args = ["excite", "planar3", "-o", str(out), *FAST, "--range", "1", "--velocity", "2"]
        assert cli(args) == 0
        outs.append(out.read_bytes())
    capsys.readouterr()
    assert outs[0] == outs[1]


@pytest.mark.parametrize(
    "argv, piece",
    [
        (["--rate", "0"], "--rate: expected a positive number, got 0"),
        (["--period", "nan"], "--period: expected a positive number"),
        (["--acceleration", "-1"], "--acceleration: expected a positive number"),
        (["--duration", "inf"], "--duration: expected a positive number"),
        (["--harmonics", "0"], "--harmonics: expected 1..50"),
        (["--margin", "1"], "--margin: expected a fraction"),
        (["--rate", "5"], "the highest harmonic would alias"),
        (["--duration", "1e9"], "samples (2 to 1e7)"),
        ([], "no position limits for joint(s) 1, 2, 3 in its spec: give --range"),
        (["--range", "1"], "no velocity limits for joint(s) 1, 2, 3"),
    ],
)
def test_bad_option_is_one_named_error_and_nothing_written(tmp_path, capsys, argv, piece):
    out = tmp_path / "traj.csv"
    rc = cli(["excite", "planar3", "-o", str(out), *FAST, *argv])
    stdout, err = capsys.readouterr()
    assert rc == 2 and stdout == "" and err.count("\n") == 1 and err.startswith("regdyn: error:")
    assert piece in err, err
    assert list(tmp_path.iterdir()) == []


def test_bad_destination_is_named_before_the_work(tmp_path, capsys):
    robot = regdyn.load("planar3")
    base = ["excite", "planar3", *FAST, "--range", "1", "--velocity", "2"]
    for dest, piece in [
        (tmp_path / "nofolder" / "t.csv", "no such folder"),
        (tmp_path, "is a folder"),
        (robot.folder / "t.csv", "an input of this command"),
        (tmp_path / "t.json", "give the CSV a .csv name"),
    ]:
        assert cli([*base, "-o", str(dest)]) == 2
        assert piece in capsys.readouterr().err


def test_optimizer_runs_with_one_blas_thread():
    r = regdyn.load("planar3")
    threads = []

    def Y_base(q, qd, qdd):
        threads.append(max((i["num_threads"] for i in threadpool_info()
                            if i["user_api"] == "blas"), default=1))  # fmt: skip
        return r.Y_base(q, qd, qdd)

    optimize_excitation(Y_base, np.zeros(3), np.ones(3), np.full(3, 2.0), np.full(3, 5.0),
                        harmonics=2, samples=40, maxiter=2)  # fmt: skip
    assert threads and set(threads) == {1}
