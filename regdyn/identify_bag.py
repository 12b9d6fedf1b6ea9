"""Identification data from ROS logs: ``sensor_msgs/JointState`` in a rosbag2 (sqlite3 or MCAP)
or a ROS 1 bag, read with the ``rosbags`` library (pure Python, no ROS installation; bag formats
are never parsed here).

What :func:`read_bag` does, in order, the first problem raised as a :class:`BagError` (a
:class:`regdyn.identify_io.DataError`) naming the bag, topic, joint or message:

- opens the bag: a ROS 1 ``.bag`` file, or a rosbag2 folder (``metadata.yaml`` and its
  ``.db3``/``.mcap`` files; a ``.db3``/``.mcap`` file stands for the folder it lies in);
- picks the topic: ``--topic``, else ``/joint_states``, else the only JointState topic;
- maps names: every joint of the robot (``robot.joint_names``, the URDF's) must be in the log;
  joints the log has and the robot does not (a gripper's) are ignored;
- takes per message the header stamp (the bag's receive time when the driver leaves stamps
  zero), ``position`` (rad, or m for a prismatic joint) and ``effort`` (N m, or N: ROS's SI
  units, REP 103), per joint as its own series, so messages that carry a subset of the joints
  merge by time; ``velocity`` is not used (qd, qdd come from q by ``--cutoff``);
- resamples onto a uniform grid: period = the largest of the joints' median sample periods
  (no joint is sampled faster than it was logged), from the latest first sample to the earliest
  last one (no extrapolation), q and tau of each joint linearly interpolated; a gap longer than
  :data:`MAX_GAP` periods in any joint is refused (interpolating across it would invent data);
- then the checks of :func:`regdyn.identify_io.read_data` (finite values, ``|x| <= MAX_ABS``,
  the time and the filter's needs).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from regdyn.identify_io import MAX_ABS, MAX_ABS_T, DataError, _check_time

__all__ = ["BagError", "MAX_GAP", "DEFAULT_TOPIC", "is_bag", "read_bag"]

#: the longest gap between two samples of a joint, in grid periods, that is interpolated across
MAX_GAP = 5.0
DEFAULT_TOPIC = "/joint_states"
_JOINT_STATE = "sensor_msgs/msg/JointState"
_ROS2_FILES = (".db3", ".mcap")


class BagError(DataError):
    """A ROS bag that cannot be used; the message names the bag and the cause."""


def is_bag(path: str | Path) -> bool:
    """Whether `path` is meant as a ROS log: a ``.bag``/``.db3``/``.mcap`` file or a folder."""
    p = Path(path)
    suffix = p.suffix.lower()
    # a folder named like a table (`x.npz/`) is a mistaken table, named as such by read_data
    return suffix in (".bag", *_ROS2_FILES) or (p.is_dir() and suffix not in (".npz", ".csv"))


def _bag_path(p: Path) -> Path:
    if p.is_dir():
        if not (p / "metadata.yaml").is_file():
            raise BagError(f"{p.name}: a folder without metadata.yaml: not a rosbag2 folder")
        return p
    if not p.exists():
        raise BagError(f"{p.name}: no such file or folder")
    if p.suffix.lower() in _ROS2_FILES:  # rosbag2 storage files are read through their folder
        if not (p.parent / "metadata.yaml").is_file():
            raise BagError(
                f"{p.name}: a rosbag2 storage file without metadata.yaml beside it: give the "
                "bag's folder (ros2 bag reindex writes a missing metadata.yaml)"
            )
        return p.parent
    return p


def _one_line(exc: BaseException) -> str:
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text[:200]


def read_bag(
    path: str | Path,
    joint_names: tuple[str | None, ...] | None,
    topic: str | None = None,
    cutoff_hz: float | None = None,
    order: int = 4,
) -> dict[str, np.ndarray]:
    """{t (N,), q, tau (N, n)} of a robot with `joint_names` from a ROS bag's JointState topic.

    Args:
        path: a ROS 1 ``.bag``, a rosbag2 folder, or a ``.db3``/``.mcap`` file in one.
        joint_names: the robot's joint names in joint order (``robot.joint_names``).
        topic: the JointState topic (default ``/joint_states``, else the only one).
        cutoff_hz, order: the low-pass filter the derivatives will use (checked as
            :func:`regdyn.identify_io.read_data` does).

    Raises:
        BagError: ``<bag>: <topic/joint/message>: <cause>`` for the first problem found.
    """
    p = Path(path)
    name = p.name or str(p)
    if joint_names is None:
        raise BagError(
            f"{name}: the robot has no joint names to map the log's onto (a URDF spec has them; "
            "a DH spec gives joint_name per link)"
        )
    unnamed = [str(k + 1) for k, j in enumerate(joint_names) if j is None]
    if unnamed:
        raise BagError(
            f"{name}: the robot's joint(s) {', '.join(unnamed)} have no name to find in the log "
            "(give joint_name on those links of its spec)"
        )
    want = [str(j) for j in joint_names]
    bag = _bag_path(p)
    series = _read_series(name, bag, want, topic)
    t, q, tau = _resample(name, want, series)
    _check_time(name, t, None, cutoff_hz, order, False)
    return {"t": t, "q": q, "tau": tau}


def _read_series(
    name: str, bag: Path, want: list[str], topic: str | None
) -> dict[str, list[tuple[int, float, float]]]:
    """Per robot joint the (t, q, tau) samples of the topic, in the bag's order."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    index = {j: k for k, j in enumerate(want)}
    series: dict[str, list[tuple[int, float, float]]] = {j: [] for j in want}
    seen: set[str] = set()
    count = 0
    where = "bag"
    # a damaged bag raises any of rosbags', sqlite3's, the MCAP and zstd/lz4 readers', struct's
    # or yaml's errors: all mean the same to the user, and every one is named with its cause
    try:
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            states = {c.topic for c in reader.connections if c.msgtype == _JOINT_STATE}
            if topic is None:
                if DEFAULT_TOPIC in states or not states:
                    topic = DEFAULT_TOPIC
                elif len(states) == 1:
                    topic = next(iter(states))
                else:
                    raise BagError(
                        f"{name}: JointState topics {', '.join(sorted(states))}: choose one "
                        "with --topic"
                    )
            conns = [c for c in reader.connections if c.topic == topic]
            if not conns or topic not in states:
                listing = (
                    ", ".join(sorted(f"{c.topic} ({c.msgtype})" for c in reader.connections))
                    or "none"
                )
                what = "not a sensor_msgs/JointState topic" if conns else "no such topic"
                raise BagError(f"{name}: topic {topic}: {what} (topics: {listing})")
            where = f"topic {topic}"
            conns = [c for c in conns if c.msgtype == _JOINT_STATE]
            for conn, stamp_ns, raw in reader.messages(connections=conns):
                where = f"topic {topic}, message {count + 1}"
                msg: Any = reader.deserialize(raw, conn.msgtype)
                count += 1
                st = msg.header.stamp
                # integer ns: a Unix time in float s keeps only ~0.2 us, 1e-4 of a 2 ms period
                t = int(st.sec) * 10**9 + int(st.nanosec)
                if t == 0:  # an unstamped driver: the time the recorder got it
                    t = int(stamp_ns)
                names = list(msg.name)
                pos = np.asarray(msg.position, dtype=np.float64)
                eff = np.asarray(msg.effort, dtype=np.float64)
                if len(pos) != len(names):
                    raise BagError(f"{name}: {where}: {len(names)} names but {len(pos)} positions")
                if len(eff) != len(names):
                    why = (
                        "no effort (the log has no torques)"
                        if not len(eff)
                        else (f"{len(eff)} efforts")
                    )
                    raise BagError(f"{name}: {where}: {len(names)} names but {why}")
                for k, j in enumerate(names):
                    seen.add(j)
                    if j in index:
                        series[j].append((t, float(pos[k]), float(eff[k])))  # ns, rad, N m
    except DataError:
        raise
    except Exception as exc:  # noqa: BLE001 (see above)
        raise BagError(f"{name}: {where}: cannot read the bag ({_one_line(exc)})") from None
    if count == 0:
        raise BagError(f"{name}: topic {topic}: no messages")
    missing = [j for j in want if not series[j]]
    if missing:
        raise BagError(
            f"{name}: topic {topic}: no joint {', '.join(map(repr, missing))} in the log; the "
            f"robot's joints are {', '.join(want)}, the log's "
            f"{', '.join(sorted(seen)) or 'none'}"
        )
    return series


def _resample(
    name: str, want: list[str], series: dict[str, list[tuple[int, float, float]]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, q, tau) on the uniform grid (see the module docstring); t in s from the first
    stamp of the log."""
    first = min(x[0] for j in want for x in series[j])
    per: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    periods = []
    for j in want:
        s = np.array([(1e-9 * (x[0] - first), x[1], x[2]) for x in series[j]], dtype=float)
        limit = np.array([MAX_ABS_T, MAX_ABS, MAX_ABS])  # s; rad or m; N m or N
        bad = ~np.isfinite(s) | (np.abs(np.nan_to_num(s)) > limit)
        if bad.any():
            row, col = (int(v) for v in np.argwhere(bad)[0])
            what = ("stamp", "position", "effort")[col]
            raise BagError(
                f"{name}: joint {j!r}: sample {row + 1}: {what} {float(s[row, col]):g} is not "
                f"finite or above {limit[col]:g} (units s, rad, m, N m, N expected)"
            )
        s = s[np.argsort(s[:, 0], kind="stable")]  # a recorder may store out of order
        same = np.diff(s[:, 0]) == 0
        if same.any():
            k = int(np.flatnonzero(same)[0])
            if not (s[k] == s[k + 1]).all():
                raise BagError(f"{name}: joint {j!r}: two different samples at t = {s[k, 0]:.9g} s")
            s = s[np.concatenate([[True], ~same])]  # one message recorded twice
        if len(s) < 2:
            raise BagError(f"{name}: joint {j!r}: {len(s)} sample: too few to fit anything")
        per.append((s[:, 0], s[:, 1], s[:, 2]))
        periods.append(float(np.median(np.diff(s[:, 0]))))
    dt = max(periods)
    t0 = max(ts[0] for ts, _, _ in per)
    t1 = min(ts[-1] for ts, _, _ in per)
    if not t1 > t0:
        raise BagError(f"{name}: the joints' samples do not overlap in time")
    for j, (ts, _, _) in zip(want, per, strict=True):
        inside = (ts >= t0 - dt) & (ts <= t1 + dt)
        steps = np.diff(ts[inside])
        if steps.size and steps.max() > MAX_GAP * dt:
            k = int(np.argmax(steps))
            raise BagError(
                f"{name}: joint {j!r}: no sample for {steps[k]:g} s after t = "
                f"{ts[inside][k]:.9g} s, more than {MAX_GAP:g} periods of {dt:g} s: a gap in "
                "the log (cut the bag around it)"
            )
    # the last grid point may pass t1 by 1 % of a period (stamp rounding; interp holds there)
    N = int(math.floor((t1 - t0) / dt + 0.01)) + 1
    t = t0 + dt * np.arange(N)
    q = np.column_stack([np.interp(t, ts, qs) for ts, qs, _ in per])
    tau = np.column_stack([np.interp(t, ts, es) for ts, _, es in per])
    return t, q, tau
