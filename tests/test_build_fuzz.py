"""Property-based fuzzing of the two files the runtime reads besides the generated sources
(issue 18): a generated folder's ``manifest.json`` and a cached library's sidecar (with the
library itself).

Whatever the bytes: loading a folder raises :class:`GeneratedCodeError` naming the folder or
the manifest, or returns a robot whose numbers are the generated ones (``verify="strict"``
only for the manifest as generated); the cache check returns a reason or None, and None only
for the library exactly as it was built. Never any other exception. The default suite runs a
bounded number of examples; ``-m slow`` runs many more.
"""

from __future__ import annotations

import copy
import hashlib
import json
import shutil
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from regdyn.runtime import build as build_mod
from regdyn.runtime.loader import load_folder
from regdyn.runtime.manifest import GeneratedCodeError, ModifiedGeneratedCode

ROOT = Path(__file__).resolve().parent.parent
SMALL = "planar2_load"
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
FUZZ_LONG = settings(max_examples=800, deadline=None, suppress_health_check=list(HealthCheck))

VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-3, 10**6),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.text(max_size=8),
    st.lists(st.integers(-2, 9), max_size=4),
    st.dictionaries(st.text(max_size=6), st.integers(-2, 2), max_size=2),
)


class Blob(bytes):
    """Bytes with a short repr (a mutated manifest is 70 kB)."""

    def __repr__(self) -> str:
        return f"<{len(self)} bytes, sha256 {hashlib.sha256(self).hexdigest()[:12]}>"


def _paths(d: Any, prefix: tuple = (), depth: int = 0) -> list[tuple]:
    """Paths to the values of the nested JSON (long lists sampled: the manifest is big)."""
    out = [prefix] if prefix else []
    if depth > 5:
        return out
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else ()
    for k, v in list(items)[:12]:
        out += _paths(v, (*prefix, k), depth + 1)
    return out


@st.composite
def mutated_json(draw, base: Any) -> bytes:
    """`base` with 1-3 values set, deleted or added, as JSON bytes; or raw byte damage."""
    if draw(st.integers(0, 4)) == 0:  # bytes: truncated, a byte changed, garbage
        raw = bytearray(json.dumps(base, indent=1, sort_keys=True).encode())
        how = draw(st.sampled_from(("truncate", "byte", "garbage")))
        at = draw(st.integers(0, len(raw) - 1))
        if how == "truncate":
            return Blob(raw[:at])
        if how == "byte":
            raw[at] = draw(st.integers(0, 255))
            return Blob(raw)
        return Blob(draw(st.binary(max_size=64)))
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        action = draw(st.sampled_from(("set", "delete", "add")))
        if action == "set":
            parent[key] = draw(VALUES)
        elif action == "delete":
            del parent[key]
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(VALUES)
    return Blob(json.dumps(doc, indent=1, sort_keys=True).encode())


def _tau(r) -> np.ndarray:
    q = np.linspace(0.3, 0.7, r.n)
    return r.tau(q, q, q)


# --- manifest.json ----------------------------------------------------------------------------

PRISTINE = json.loads((ROOT / "generated" / SMALL / "manifest.json").read_text())


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    f = tmp_path_factory.mktemp("fuzz") / SMALL
    shutil.copytree(ROOT / "generated" / SMALL, f, ignore=shutil.ignore_patterns("__py*"))
    return f


@pytest.fixture(scope="module")
def expected(folder) -> np.ndarray:
    return _tau(load_folder(folder, "casadi", verify="strict"))


def _check_manifest(folder: Path, expected: np.ndarray, data: bytes, verify: str) -> None:
    (folder / "manifest.json").write_bytes(data)
    try:
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            r = load_folder(folder, "casadi", verify=verify)
    except GeneratedCodeError as exc:
        msg = str(exc)
        assert msg.startswith(str(folder)), msg
        return
    modified = [w for w in seen if issubclass(w.category, ModifiedGeneratedCode)]
    try:
        same = json.loads(data) == PRISTINE
    except ValueError:
        same = False
    if verify == "strict" or same:
        assert same, "strict loaded a manifest that is not the generated one"
        np.testing.assert_array_equal(_tau(r), expected)
    elif verify == "warn":
        assert modified, "a modified manifest loaded without a ModifiedGeneratedCode warning"


@FUZZ
@given(data=mutated_json(PRISTINE), verify=st.sampled_from(("strict", "warn", "off")))
def test_mutated_manifest_is_a_named_error_or_a_warned_robot(folder, expected, data, verify):
    _check_manifest(folder, expected, data, verify)


@pytest.mark.slow
@FUZZ_LONG
@given(data=mutated_json(PRISTINE), verify=st.sampled_from(("strict", "warn", "off")))
def test_mutated_manifest_long(folder, expected, data, verify):
    _check_manifest(folder, expected, data, verify)


# --- the build cache's sidecar and library ----------------------------------------------------


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Any]:
    cache = tmp_path_factory.mktemp("cache")
    # built in another process: this one must not map a library the test rewrites in place
    # (that would be a SIGBUS here, which is what the check prevents for regdyn's own loads)
    load = "import sys; from regdyn.runtime.loader import load_folder as f; f(sys.argv[1], 'c', "
    folder = ROOT / "generated" / SMALL
    cmd = [sys.executable, "-c", load + "cache_dir=sys.argv[2])", str(folder), str(cache)]
    subprocess.run(cmd, check=True, timeout=600)
    (lib,) = (p for p in cache.rglob("*.so") if not p.name.startswith("."))
    side = Path(str(lib) + ".json")
    info = json.loads(side.read_text())
    return {"lib": lib, "side": side, "info": info, "bytes": lib.read_bytes()}


@st.composite
def damage(draw) -> tuple[bytes | None, tuple[str, int, int] | None]:
    """(new sidecar bytes or None, library damage (how, where, value) or None)."""
    side = draw(st.one_of(st.none(), mutated_json(_INFO_SHAPE)))
    lib = draw(
        st.one_of(
            st.none(),
            st.tuples(
                st.sampled_from(("truncate", "byte", "empty")),
                st.floats(0, 1),
                st.integers(1, 255),
            ),
        )
    )
    return side, lib


# the shape of a sidecar (the real one's values are patched in per example)
_INFO_SHAPE = {
    "abi": "ABI",
    "ext": True,
    "native": True,
    "sha256": "SHA",
    "size": 1,
    "sources": {"h": "H", "pyext": "X"},
}


def _fill(data: bytes, info: dict) -> bytes:
    """The mutated shape with the real sidecar's values where the mutation kept them."""
    text = data.decode("utf-8", "replace")
    for k in ("abi", "sha256"):
        text = text.replace(json.dumps(_INFO_SHAPE[k]), json.dumps(info[k]))
    text = text.replace('"size": 1', f'"size": {info["size"]}')
    text = text.replace('"h": "H"', f'"h": {json.dumps(info["sources"]["h"])}')
    text = text.replace('"pyext": "X"', f'"pyext": {json.dumps(info["sources"]["pyext"])}')
    return text.encode()


def _check_cache(built: dict, side_data: bytes | None, lib_damage: tuple | None) -> None:
    lib, side, info, good = built["lib"], built["side"], built["info"], built["bytes"]
    lib.write_bytes(good)
    side.write_text(json.dumps(info, sort_keys=True) + "\n")
    if side_data is not None:
        side.write_bytes(_fill(side_data, info))
    if lib_damage is not None:
        how, where, value = lib_damage
        data = bytearray(good)
        at = min(int(where * len(data)), len(data) - 1)
        if how == "truncate":
            data = data[:at]
        elif how == "byte":
            data[at] ^= value
        else:
            data = bytearray()
        lib.write_bytes(bytes(data))
    build_mod._VERIFIED.clear()  # per process; the file was rewritten in this same tick
    problem = build_mod.verify_library(lib, info["sources"], info["abi"])
    assert problem is None or (isinstance(problem, str) and problem), problem
    if problem is None:
        assert lib.read_bytes() == good, "a library that is not the one built passed"
    build_mod._VERIFIED.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        found = build_mod._cached(lib.parent, info["sources"], info["abi"], want_ext=True)
    if found is not None:
        assert found[0] == lib and lib.read_bytes() == good


@FUZZ
@given(damage())
def test_damaged_sidecar_or_library_is_never_trusted(built, case):
    _check_cache(built, *case)


@pytest.mark.slow
@FUZZ_LONG
@given(damage())
def test_damaged_sidecar_or_library_long(built, case):
    _check_cache(built, *case)
