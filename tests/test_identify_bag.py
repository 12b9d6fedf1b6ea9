"""`regdyn identify ROBOT BAG` (issue 19, item 6): sensor_msgs/JointState logs in a rosbag2
(sqlite3 and MCAP) or a ROS 1 bag, written here with ``rosbags`` from a Pinocchio simulation of
the small URDF arm of tests/test_urdf_errors.py (its own model of the URDF: ``rnea`` plus the
``<dynamics>`` damping), identify to the same accuracy as the NPZ of the same samples; messages
carrying a subset of the joints merge by time; jittered stamps are resampled; every class of bad
log is one named error (``regdyn: error: ...``, exit 2), also under fuzzing.
"""

from __future__ import annotations

import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from regdyn.cli import main as cli
from regdyn.derive.generate import generate
from regdyn.identify import FourierTrajectory
from regdyn.identify_bag import MAX_GAP, BagError, read_bag
from regdyn.identify_io import DataError
from regdyn.runtime.loader import load_folder
from regdyn.urdf import spec_from_urdf
from tests.test_urdf_errors import ARM

pytest.importorskip("rosbags")

RATE = 500.0  # Hz
SECONDS = 6.0
CUTOFF = "20"  # Hz
NAMES = ("j1", "j2")
KINDS = ("sqlite3", "mcap", "ros1")


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    """(folder of the generated arm, Pinocchio model of the URDF, exact sampler of the run)."""
    d = tmp_path_factory.mktemp("bagarm")
    urdf = d / "arm.urdf"
    urdf.write_text(ARM)
    text, _ = spec_from_urdf(urdf, "base", "tool")
    (d / "arm.yaml").write_text(text)
    folder = generate(d / "arm.yaml", d / "gen")
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    rng = np.random.default_rng(1)
    traj = FourierTrajectory(
        rng.normal(0, 0.3, (2, 4)), rng.normal(0, 0.3, (2, 4)), np.zeros(2), 2 * np.pi * 0.5
    )

    def sample(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, qd, qdd = traj.sample(t)
        tau = np.array([pin.rnea(model, data, *x) for x in zip(q, qd, qdd)])
        return q, tau + model.damping * qd + model.friction * np.sign(qd)

    return folder, sample


def _msgs(t: np.ndarray, q: np.ndarray, tau: np.ndarray, split: bool = False):
    """(stamp s, names, position, effort) per message; `split`: one message per joint."""
    for k in range(len(t)):
        if split:
            for j, nm in enumerate(NAMES):
                yield t[k], [nm], q[k, [j]], tau[k, [j]]
        else:
            yield t[k], list(NAMES), q[k], tau[k]


def write_bag(
    path: Path, kind: str, msgs, topic: str = "/joint_states", extra=(), base_sec: int = 0
) -> Path:
    """A bag of JointState messages (and `extra` (topic, msgtype, message) ones) with rosbags;
    stamps are `base_sec` plus each message's (s)."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    JS, Header, Time = (
        ts.types[f]
        for f in (
            "sensor_msgs/msg/JointState",
            "std_msgs/msg/Header",
            "builtin_interfaces/msg/Time",
        )
    )
    mt = JS.__msgtype__

    def message(stamp: float, names, pos, eff, vel=()):
        sec = int(stamp // 1)
        tm = Time(sec=base_sec + sec, nanosec=int(round((stamp - sec) * 1e9)))
        hdr = (
            Header(seq=0, stamp=tm, frame_id="")
            if kind == "ros1"
            else Header(stamp=tm, frame_id="")
        )
        return JS(
            header=hdr,
            name=list(names),
            position=np.asarray(pos, dtype=np.float64),
            velocity=np.asarray(vel, dtype=np.float64),
            effort=np.asarray(eff, dtype=np.float64),
        )

    if kind == "ros1":
        from rosbags.rosbag1 import Writer

        path = path.with_suffix(".bag")
        ser = ts.serialize_ros1
        w = Writer(path)
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        ser = ts.serialize_cdr
        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        w = Writer(path, version=8, storage_plugin=plugin)
    with w:
        conn = w.add_connection(topic, mt, typestore=ts)
        others = {}
        for tp, omt, _ in extra:
            others[tp] = w.add_connection(tp, omt, typestore=ts)
        for stamp, names, pos, eff in msgs:
            ns = (base_sec + stamp) * 10**9
            w.write(conn, int(ns), ser(message(stamp, names, pos, eff), mt))
        for tp, omt, msg in extra:
            w.write(others[tp], 1, ser(msg(ts), omt))
    return path


def _estimates(out: str) -> np.ndarray:
    """The OLS column of `regdyn identify`'s table."""
    rows = [ln for ln in out.splitlines()[3:] if ln.strip()]
    return np.array([float(ln[60:].split()[0]) for ln in rows])


def _identify(capsys, folder: Path, data: Path, *extra: str) -> tuple[int, str, str]:
    rc = cli(["identify", str(folder), str(data), "--cutoff", CUTOFF, *extra])
    out, err = capsys.readouterr()
    return rc, out, err


def _npz(path: Path, t, q, tau) -> Path:
    np.savez(path, t=t, q=q, tau=tau)
    return path


@pytest.mark.parametrize("kind", KINDS)
def test_bag_identifies_as_the_npz_of_the_same_samples(arm, kind, tmp_path, capsys):
    folder, sample = arm
    t = np.arange(int(RATE * SECONDS)) / RATE
    q, tau = sample(t)
    # Unix stamps, as a robot logs them; one message per joint: the reader merges them by time
    msgs = _msgs(t, q, tau, split=kind != "sqlite3")
    bag = write_bag(tmp_path / "run", kind, msgs, base_sec=1_700_000_000)
    got = read_bag(bag, NAMES)
    assert np.allclose(got["t"], t, rtol=0, atol=1e-9)  # s from the first stamp
    assert np.allclose(got["q"], q, rtol=0, atol=1e-9) and np.allclose(got["tau"], tau, atol=1e-9)
    rc, out_bag, err = _identify(capsys, folder, bag)
    assert rc == 0, err
    rc, out_npz, err = _identify(capsys, folder, _npz(tmp_path / "run.npz", t, q, tau))
    assert rc == 0, err
    truth = np.asarray(load_folder(folder).theta_base)
    e_bag, e_npz = (np.abs(_estimates(o) - truth).max() for o in (out_bag, out_npz))
    with capsys.disabled():
        print(
            f"\n{kind}: max |error| bag {e_bag:.3g}, npz {e_npz:.3g} (|theta_b| {truth.max():.3g})"
        )
    assert e_npz < 1e-2 * np.abs(truth).max()  # the filter's error, the reference
    assert e_bag <= 1.5 * e_npz + 1e-5, (e_bag, e_npz)


def test_jittered_stamps_are_resampled_to_the_same_accuracy(arm, tmp_path, capsys):
    folder, sample = arm
    rng = np.random.default_rng(2)
    N = int(RATE * SECONDS)
    t = (np.arange(N) + rng.uniform(-0.3, 0.3, N)) / RATE  # +-30 % of a period
    q, tau = sample(t)
    bag = write_bag(tmp_path / "run", "mcap", _msgs(t + 100.0, q, tau))
    got = read_bag(bag, NAMES)
    step = np.diff(got["t"])
    assert np.ptp(step) < 1e-9 and abs(step.mean() * RATE - 1) < 0.05  # a uniform grid
    rc, out_bag, err = _identify(capsys, folder, bag)
    assert rc == 0, err
    tu = np.arange(N) / RATE
    q_u, tau_u = sample(tu)
    rc, out_npz, err = _identify(capsys, folder, _npz(tmp_path / "u.npz", tu, q_u, tau_u))
    truth = np.asarray(load_folder(folder).theta_base)
    e_bag, e_npz = (np.abs(_estimates(o) - truth).max() for o in (out_bag, out_npz))
    # control: the same jittered samples taken as uniform are visibly worse
    rc, out_bad, _ = _identify(capsys, folder, _npz(tmp_path / "j.npz", tu, q, tau))
    e_bad = np.abs(_estimates(out_bad) - truth).max()
    with capsys.disabled():
        print(f"\njitter: max |error| bag {e_bag:.3g}, npz {e_npz:.3g}, as uniform {e_bad:.3g}")
    assert e_bag <= 2 * e_npz + 1e-4 * np.abs(truth).max(), (e_bag, e_npz)
    assert e_bad > 3 * e_bag


def test_extra_log_joints_are_ignored_and_order_follows_the_robot(arm, tmp_path):
    _, sample = arm
    t = np.arange(200) / RATE
    q, tau = sample(t)
    msgs = [
        (s, ["finger", "j2", "j1"], [0.0, b[1], b[0]], [0.0, e[1], e[0]])
        for s, b, e in zip(t, q, tau)
    ]
    got = read_bag(write_bag(tmp_path / "run", "sqlite3", msgs), NAMES)
    assert np.allclose(got["q"], q) and np.allclose(got["tau"], tau)


# ---- bad logs: one named error each ----


def _base(n: int = 200):
    t = 10.0 + np.arange(n) / RATE
    return t, np.zeros((n, 2)) + 0.1, np.ones((n, 2))


def _bad_cases():
    t, q, tau = _base()
    rows = list(_msgs(t, q, tau))

    def edit(k, **kw):
        r = list(rows)
        s, nm, p, e = r[k]
        r[k] = (kw.get("s", s), kw.get("nm", nm), kw.get("p", p), kw.get("e", e))
        return r

    gap = [r for r in rows if not 50 <= rows.index(r) < 50 + int(MAX_GAP) + 2]
    dup = rows[:10] + [(rows[9][0], list(NAMES), [0.5, 0.5], [1.0, 1.0])] + rows[10:]
    return {
        "missing joint": (
            [(s, ["j1", "wrist"], p, e) for s, _, p, e in rows],
            {},
            ["no joint 'j2'", "the robot's joints are j1, j2", "j1, wrist"],
        ),
        "wrong topic": (
            rows,
            {"argv": ["--topic", "/states"]},
            ["topic /states: no such topic", "/joint_states (sensor_msgs/msg/JointState)"],
        ),
        "no effort": (edit(5, e=[]), {}, ["message 6", "no effort"]),
        "positions": (edit(7, p=[0.1]), {}, ["message 8", "2 names but 1 positions"]),
        "nan": (edit(3, p=[np.nan, 0.0]), {}, ["joint 'j1'", "sample 4", "position nan"]),
        "huge effort": (edit(3, e=[0.0, 1e12]), {}, ["joint 'j2'", "effort 1e+12"]),
        "gap": (gap, {}, ["no sample for", "more than 5 periods", "a gap"]),
        "duplicate": (dup, {}, ["two different samples at t ="]),
        "one sample": (rows[:1], {}, ["1 sample: too few"]),
        "no messages": ([], {}, ["topic /joint_states: no messages"]),
    }


BAD = _bad_cases()


@pytest.mark.parametrize("kind", ["mcap", "ros1"])
@pytest.mark.parametrize("case", list(BAD))
def test_bad_log_is_one_named_error(arm, tmp_path, capsys, kind, case):
    folder, _ = arm
    rows, opts, pieces = BAD[case]
    bag = write_bag(tmp_path / "run", kind, rows)
    rc = cli(["identify", str(folder), str(bag), "--cutoff", "5", *opts.get("argv", [])])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and err.count("\n") == 1, (rc, out, err)
    assert err.startswith(f"regdyn: error: {bag.name}: "), err
    for p in pieces:
        assert p in err, (p, err)


def test_topic_choice_and_type(arm, tmp_path, capsys):
    folder, _ = arm
    t, q, tau = _base()

    def string(ts):
        return ts.types["std_msgs/msg/String"](data="hi")

    extra = [("/chatter", "std_msgs/msg/String", string)]
    bag = write_bag(
        tmp_path / "a", "mcap", _msgs(t, q, tau), topic="/arm/joint_states", extra=extra
    )
    assert read_bag(bag, NAMES)["q"].shape == (200, 2)  # the only JointState topic
    with pytest.raises(BagError, match=r"topic /chatter: not a sensor_msgs/JointState topic"):
        read_bag(bag, NAMES, "/chatter")

    def empty_state(ts):
        tm = ts.types["builtin_interfaces/msg/Time"](sec=1, nanosec=0)
        hdr = ts.types["std_msgs/msg/Header"](stamp=tm, frame_id="")
        z = np.zeros(0)
        return ts.types["sensor_msgs/msg/JointState"](
            header=hdr, name=[], position=z, velocity=z, effort=z
        )

    right = [("/right/joint_states", "sensor_msgs/msg/JointState", empty_state)]
    both = write_bag(tmp_path / "b", "sqlite3", _msgs(t, q, tau), "/left/joint_states", right)
    pick = r"JointState topics /left/joint_states, /right/joint_states: choose one with --topic"
    with pytest.raises(BagError, match=pick):
        read_bag(both, NAMES)
    rc = cli(["identify", str(folder), str(tmp_path / "x.npz"), "--topic", "/j"])
    assert rc == 2 and "--topic: x.npz is not a ROS log" in capsys.readouterr().err


def test_paths_and_robots_without_names(arm, tmp_path, capsys):
    t, q, tau = _base()
    bag = write_bag(tmp_path / "run", "mcap", _msgs(t, q, tau))
    mcap = next(bag.glob("*.mcap"))
    assert read_bag(mcap, NAMES)["q"].shape == (200, 2)  # a storage file stands for its folder
    lone = tmp_path / "lone"
    lone.mkdir()
    shutil.copy(mcap, lone / "run.mcap")
    for p, piece in [
        (lone / "run.mcap", "without metadata.yaml beside it"),
        (lone, "a folder without metadata.yaml"),
        (tmp_path / "none.bag", "no such file or folder"),
    ]:
        with pytest.raises(BagError, match=re.escape(piece)):
            read_bag(p, NAMES)
    # a DH robot names no joints: nothing to map onto
    rc = cli(["identify", "planar3", str(bag), "--cutoff", "5"])
    err = capsys.readouterr().err
    assert rc == 2 and "the robot has no joint names" in err and "joint_name" in err, err
    with pytest.raises(BagError, match=r"joint\(s\) 2 have no name to find in the log"):
        read_bag(bag, ("j1", None))


# ---- fuzz: damaged bags are a named error or a correct read, never another exception ----


@pytest.fixture(scope="module")
def small_bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzzbags")
    t, q, tau = _base(30)
    return {k: write_bag(d / k, k, _msgs(t, q, tau)) for k in KINDS}


def _files(bag: Path) -> list[Path]:
    return [bag] if bag.is_file() else sorted(bag.iterdir())


_FUZZ = dict(
    kind=st.sampled_from(KINDS),
    which=st.integers(0, 3),
    edits=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 255)), max_size=4),
    cut=st.one_of(st.none(), st.floats(0, 1)),
)
_FIXTURE = [HealthCheck.function_scoped_fixture]


def _fuzz_one(small_bags, tmp_path, kind, which, edits, cut) -> None:
    src = small_bags[kind]
    dst = Path(tempfile.mkdtemp(dir=tmp_path)) / "run"
    if src.is_file():
        dst = dst.with_suffix(".bag")
        shutil.copy(src, dst)
    else:
        shutil.copytree(src, dst)
    f = _files(dst)[which % len(_files(dst))]
    raw = bytearray(f.read_bytes())
    for pos, byte in edits:
        if raw:
            raw[int(pos * len(raw))] = byte
    if cut is not None:
        raw = raw[: int(cut * len(raw))]
    f.write_bytes(bytes(raw))
    try:
        got = read_bag(dst, NAMES)
    except DataError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(dst.name), exc
    else:
        assert got["q"].shape[1] == 2 and np.isfinite(got["q"]).all()


@settings(max_examples=25, deadline=None, suppress_health_check=_FIXTURE)
@given(**_FUZZ)
def test_fuzzed_bag_is_named_error_or_read(small_bags, tmp_path, kind, which, edits, cut):
    _fuzz_one(small_bags, tmp_path, kind, which, edits, cut)


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=_FIXTURE)
@given(**_FUZZ)
def test_fuzzed_bag_is_named_error_or_read_long(small_bags, tmp_path, kind, which, edits, cut):
    _fuzz_one(small_bags, tmp_path, kind, which, edits, cut)


# ---- a vendor arm: the UR5 of example-robot-data, whole chain (base_link -> tool0) ----


@pytest.mark.parametrize(
    "kind, offset",
    [  # ~8 s each (the 6-DOF derivation): one in the default run
        ("mcap", 1e-4),
        pytest.param("mcap", 0.0, marks=pytest.mark.slow),
        pytest.param("sqlite3", 0.0, marks=pytest.mark.slow),
    ],
)
def test_ur5_bag_identifies_as_the_npz(tmp_path, capsys, kind, offset):
    from tests.test_urdf import UR5, Reference

    text, spec = spec_from_urdf(UR5, "base_link", "tool0", "ur5")
    (tmp_path / "ur5.yaml").write_text(text)
    folder = generate(tmp_path / "ur5.yaml", tmp_path / "gen")
    robot = load_folder(folder)
    names = robot.joint_names
    assert names is not None and len(names) == 6
    ref = Reference(UR5, "base_link", "tool0")
    m, d = ref.model, ref.data
    rng = np.random.default_rng(3)
    traj = FourierTrajectory(
        rng.normal(0, 0.3, (6, 4)), rng.normal(0, 0.3, (6, 4)), np.zeros(6), 2 * np.pi * 0.5
    )
    t = np.arange(int(RATE * SECONDS)) / RATE

    def sample(ts):
        q, qd, qdd = traj.sample(ts)
        return q, np.array([pin.rnea(m, d, *x) for x in zip(q, qd, qdd)]) + ref.friction(qd)

    # two messages per sample (shoulder, wrist), as some drivers publish; the wrist's `offset`
    # s later (then its joints are sampled then, and the shoulder's are interpolated)
    q, tau = sample(t)
    qw, tauw = sample(t + offset)
    msgs = []
    for k in range(len(t)):
        msgs.append((t[k], list(names[:3]), q[k, :3], tau[k, :3]))
        msgs.append((t[k] + offset, list(names[3:]), qw[k, 3:], tauw[k, 3:]))
    bag = write_bag(tmp_path / "run", kind, msgs, base_sec=1_700_000_000)
    rc, out_bag, err = _identify(capsys, folder, bag)
    assert rc == 0, err
    # the NPZ of exact samples at the bag's grid (the latest first stamp: the wrist's)
    tg = read_bag(bag, names)["t"]
    rc, out_npz, err = _identify(capsys, folder, _npz(tmp_path / "run.npz", tg, *sample(tg)))
    assert rc == 0, err
    truth = np.asarray(robot.theta_base)
    e_bag, e_npz = (np.abs(_estimates(o) - truth).max() for o in (out_bag, out_npz))
    with capsys.disabled():
        print(f"\nur5 {kind} {offset}: max |error| bag {e_bag:.3g}, npz {e_npz:.3g} (|theta_b| "
              f"{np.abs(truth).max():.3g})")  # fmt: skip
    assert e_bag <= 1.5 * e_npz + 1e-6 * np.abs(truth).max(), (e_bag, e_npz)


# ---- fuzz: well-formed bags of arbitrary JointState content ----

_VALUES = st.one_of(
    st.floats(-2.0, 2.0),
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e12, 0.0]),
)
_MSG = st.tuples(
    st.one_of(st.floats(0.0, 2.0), st.sampled_from([0.0, 1.0])),  # stamp s (0: unstamped)
    st.lists(st.sampled_from(["j1", "j2", "finger", "J1", "j1 "]), max_size=3),
    st.lists(_VALUES, max_size=4),
    st.lists(_VALUES, max_size=4),
)
_CONTENT = dict(
    kind=st.sampled_from(KINDS),
    msgs=st.lists(_MSG, max_size=40),
    topic=st.sampled_from([None, "/joint_states", "/other"]),
)


def _content_one(tmp_path, kind, msgs, topic) -> None:
    d = Path(tempfile.mkdtemp(dir=tmp_path)) / "run"  # hypothesis repeats examples
    bag = write_bag(d, kind, [(1.0 + s, nm, p, e) for s, nm, p, e in msgs])
    try:
        got = read_bag(bag, NAMES, topic)
    except DataError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(bag.name), exc
    else:
        assert got["q"].shape == got["tau"].shape == (len(got["t"]), 2)
        assert np.isfinite(got["q"]).all() and (np.diff(got["t"]) > 0).all()


@settings(max_examples=25, deadline=None, suppress_health_check=_FIXTURE)
@given(**_CONTENT)
def test_arbitrary_joint_states_are_named_error_or_read(tmp_path, kind, msgs, topic):
    _content_one(tmp_path, kind, msgs, topic)


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=_FIXTURE)
@given(**_CONTENT)
def test_arbitrary_joint_states_are_named_error_or_read_long(tmp_path, kind, msgs, topic):
    _content_one(tmp_path, kind, msgs, topic)
