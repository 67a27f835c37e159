"""Property-based fuzzing (issue 12): generated mutations of every bundled scene and of a result
file must end in success or in the one-line error of our own type — never another exception.

CI runs a fixed example budget (about a minute in all); GBE_FUZZ_EXAMPLES=2000 runs a longer one."""

import copy
import io
import math
import os
import zipfile
from pathlib import Path

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import gbe_warp as gbe  # noqa: E402
from gbe_warp.scene import scene_from_dict  # noqa: E402

SCENES = sorted((Path(__file__).resolve().parent.parent / "scenes").glob("*.toml"))
EXAMPLES = int(os.environ.get("GBE_FUZZ_EXAMPLES", "400"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=not os.environ.get("GBE_FUZZ_EXAMPLES"),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

ODD_VALUES = st.one_of(
    st.integers(min_value=-(10**30), max_value=10**30), st.sampled_from([0, -1, 1, 2**31, 2**63, 10**12]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e308, -1e308, 1e39, 1e-320, 0.0, -0.0]),
    st.text(max_size=8), st.sampled_from(["pi", "2*pi", "-pi/0", "1e999", ""]), st.booleans(),
    st.lists(st.floats(allow_nan=True), max_size=4), st.lists(st.integers(-5, 5), min_size=0, max_size=8),
    st.just([]), st.just({}), st.just([[[[1.0]]]]), st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


def _paths(data, prefix=()):
    """Every (path, value) of a parsed scene: table keys and list positions."""
    out = [(prefix, data)]
    if isinstance(data, dict):
        for k, v in data.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _paths(v, prefix + (i,))
    return out


def _mutate(data, path, action, value):
    data = copy.deepcopy(data)
    if not path:
        return value if action == "replace" else data
    parent = data
    for step in path[:-1]:
        parent = parent[step]
    last = path[-1]
    if action == "delete":
        del parent[last]
    elif action == "unknown" and isinstance(parent, dict):
        parent["surprise_key"] = value
    elif action == "wrap":
        parent[last] = [parent[last]]
    else:
        parent[last] = value
    return data


@st.composite
def scene_mutations(draw):
    path = draw(st.sampled_from(SCENES))
    data = tomllib.loads(path.read_text())
    steps = draw(st.integers(1, 3))
    for _ in range(steps):
        where, _ = draw(st.sampled_from(_paths(data)))
        action = draw(st.sampled_from(["replace", "replace", "delete", "unknown", "wrap"]))
        try:
            data = _mutate(data, where, action, draw(ODD_VALUES))
        except (KeyError, IndexError, TypeError):
            pass
    return path, data


@FUZZ
@given(scene_mutations())
def test_mutated_scenes_load_or_fail_in_one_line(case):
    path, data = case
    try:
        problem = scene_from_dict(data, path)
    except gbe.SceneError as exc:
        text = str(exc)
        assert len(text.splitlines()) == 1 and str(path) in text, text
        return
    assert isinstance(problem, gbe.Problem)
    assert all(math.isfinite(v) for v in (*problem.grid.lower, *problem.grid.upper))
    assert 1 <= problem.horizon <= 10**7


def _shapes_and_game() -> "gbe.Problem":
    """A result file with every kind of side data: a mesh (its vertices and faces beside the row),
    a polygon (a variable-width row), a disturbance set and the disturbances each rollout met."""
    trimesh = pytest.importorskip("trimesh")
    ico = trimesh.creation.icosphere(subdivisions=1, radius=0.3)
    eye = np.eye(3)
    return gbe.Problem(grid=gbe.Grid([-1, -1, -1], [1, 1, 1], [7, 7, 7]), inputs=gbe.input_grid([-0.3] * 3, [0.3] * 3,
                                                                                              [3, 3, 3]),
                       dynamics=gbe.dynamics.linear(eye, eye, eye[:, :1]), objective=gbe.objectives.min_time(),
                       horizon=2, target=gbe.Region(boxes=(gbe.Box([0.6] * 3, [1.1] * 3),)),
                       obstacles=gbe.Region(meshes=(gbe.Mesh(ico.vertices, ico.faces),),
                                            polygons=(gbe.Polygon([[-0.9, 0.4], [-0.4, 0.4], [-0.6, 0.9]]),)),
                       disturbance=gbe.Disturbance([[-0.1], [0.1]]), starts=((-0.8, -0.8, -0.8),))


@pytest.fixture(scope="module", params=["double_integrator", "shapes_and_game"])
def result_bytes(tmp_path_factory, request):
    if request.param == "double_integrator":
        problem = gbe.load_scene(SCENES[0].parent / "double_integrator.toml").replace(horizon=3)
    else:
        problem = _shapes_and_game()
    path = tmp_path_factory.mktemp("fuzz") / "r.npz"
    gbe.solve(problem, device="cpu").save(path)
    return path.read_bytes()


def _arrays(data: bytes) -> dict:
    with np.load(io.BytesIO(data)) as f:
        return {k: f[k] for k in f.files}


ARRAY_CHANGES = st.sampled_from(["dtype_str", "dtype_complex", "dtype_int", "dtype_bool", "reshape", "empty",
                                 "drop", "scalar", "huge_value", "nan"])


def _change(arrays, key, change):
    a = arrays[key]
    if change == "drop":
        del arrays[key]
    elif change == "dtype_str":
        arrays[key] = a.astype(str)
    elif change == "dtype_complex":
        arrays[key] = a.astype(np.complex64) if a.dtype.kind != "U" else a
    elif change == "dtype_int":
        arrays[key] = a.astype(np.int64) if a.dtype.kind in "fb" else a
    elif change == "dtype_bool":
        arrays[key] = a.astype(bool) if a.dtype.kind in "fi" else a
    elif change == "reshape":
        arrays[key] = a.reshape(-1)[::-1].copy() if a.ndim else np.asarray([a])
    elif change == "empty":
        arrays[key] = np.zeros((0,) + a.shape[1:], a.dtype) if a.ndim else a
    elif change == "scalar":
        arrays[key] = np.asarray(a.reshape(-1)[0]) if a.size else a
    elif change == "huge_value":
        arrays[key] = np.full(a.shape, 1e39, np.float64) if a.dtype.kind in "fi" else a
    elif change == "nan":
        arrays[key] = np.full(a.shape, np.nan) if a.dtype.kind == "f" else a


@FUZZ
@given(st.data())
def test_mutated_result_files_read_or_fail_in_one_line(tmp_path_factory, result_bytes, data):
    from gbe_warp.viewer import _data

    arrays = _arrays(result_bytes)
    for _ in range(data.draw(st.integers(1, 3))):
        key = data.draw(st.sampled_from(sorted(arrays))) if arrays else None
        if key is not None:
            _change(arrays, key, data.draw(ARRAY_CHANGES))
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    raw = buffer.getvalue()
    cut = data.draw(st.sampled_from(["none", "none", "truncate", "flip"]))
    if cut == "truncate":
        raw = raw[: data.draw(st.integers(0, len(raw)))]
    elif cut == "flip":
        raw = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 8))):
            raw[data.draw(st.integers(0, len(raw) - 1))] ^= data.draw(st.integers(1, 255))
        raw = bytes(raw)
    path = tmp_path_factory.mktemp("r") / "mutated.npz"
    path.write_bytes(raw)
    try:
        _data.load(path)
    except gbe.ResultError as exc:
        text = str(exc)
        assert len(text.splitlines()) == 1 and str(path) in text, text
    except zipfile.BadZipFile as exc:  # pragma: no cover - must never escape
        raise AssertionError(f"BadZipFile escaped: {exc}")
