"""Result files as a hostile user makes them: every one ends in one ResultError line naming the
file and the key, before any large allocation (issue 12, class 1)."""

import io
import json
import tracemalloc
import zipfile

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import cli


def _valid_arrays(n=2, points=(5, 4)):
    return {"value": np.zeros(points, np.float32), "lower": np.zeros(n), "upper": np.ones(n),
            "points": np.asarray(points, np.int64), "periodic": np.zeros(n, bool), "horizon": np.asarray(3),
            "inputs": np.zeros((3, 1)), "meta": np.asarray(json.dumps({"name": "x", "horizon": 3})),
            "rollout_0_states": np.zeros((3, n)), "rollout_0_inputs": np.zeros((2, 1)),
            "rollout_0_status": np.asarray(1)}


def _write(path, arrays, raw: dict | None = None):
    """An npz of `arrays`, plus members written byte for byte (`raw`: name -> bytes)."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for key, value in arrays.items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.asanyarray(value), allow_pickle=True)
            z.writestr(f"{key}.npy", buffer.getvalue())
        for key, data in (raw or {}).items():
            z.writestr(f"{key}.npy", data)
    return path


def _header_only(shape, dtype="<f4") -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(buffer, {"descr": dtype, "fortran_order": False, "shape": shape})
    return buffer.getvalue() + b"\0" * 64


def _one_line_error(path, **kwargs) -> str:
    with pytest.raises(gbe.ResultError) as info:
        gbe.read_result(path, **kwargs)
    text = str(info.value)
    assert len(text.splitlines()) == 1 and str(path) in text, text
    return text


def test_a_valid_file_reads(tmp_path):
    result = gbe.read_result(_write(tmp_path / "ok.npz", _valid_arrays()))
    assert result["value"].shape == (5, 4) and result["meta"]["name"] == "x" and len(result["rollouts"]) == 1


def test_a_declared_size_larger_than_the_archive_is_refused_before_reading(tmp_path):
    """The report's 3.9 MB file declaring a 1000³ grid: its header alone is read."""
    arrays = _valid_arrays(3, (1000, 1000, 1000))
    del arrays["value"]
    path = _write(tmp_path / "big.npz", arrays, {"value": _header_only((1000, 1000, 1000))})
    tracemalloc.start()
    text = _one_line_error(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert "value" in text and "declares 4,000,000,000 bytes" in text
    assert peak < 16 << 20


def test_a_compressed_bomb_is_refused_by_the_budget(tmp_path):
    """64 MB of zeros deflate to a small file: refused by the byte budget before decompressing."""
    arrays = _valid_arrays(2, (4096, 4096))
    path = _write(tmp_path / "bomb.npz", arrays)
    assert path.stat().st_size < 1 << 20
    tracemalloc.start()
    text = _one_line_error(path, budget_bytes=8 << 20)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert "declare" in text and peak < 16 << 20
    gbe.read_result(path, budget_bytes=128 << 20)  # within a budget it reads


@pytest.mark.parametrize("key, value, words", [
    ("value", np.array([["a"] * 4] * 5), "value: dtype"),
    ("value", np.zeros((5, 4), np.complex64), "value: dtype"),
    ("value", np.array([[object()] * 4] * 5, dtype=object), "value: dtype"),
    ("points", np.array([5.0, 4.0]), "points: dtype"),
    ("periodic", np.zeros(2, np.int64), "periodic: dtype"),
    ("meta", np.asarray(3.0), "meta: dtype"),
    ("value", np.zeros((4, 5), np.float32), "value has shape"),
    ("lower", np.zeros(3), "lower has shape"),
    ("points", np.asarray([[5, 4]]), "points must list"),
    ("points", np.asarray([1, 4]), "at least 2"),
    ("upper", np.asarray([1.0, np.nan]), "finite"),
    ("meta", np.asarray("[1, 2]"), "JSON object"),
    ("meta", np.asarray("{not json"), "not valid JSON"),
    ("meta", np.asarray("[" * 100000 + "]" * 100000), "nests deeper"),
    ("rollout_0_states", np.zeros((3, 5)), "rollout_0_states has shape"),
    ("rollout_0_inputs", np.zeros((7, 1)), "rollout_0_inputs has shape"),
    ("rollout_0_status", np.zeros(2, np.int64), "rollout_0_status"),
    ("obstacle_spheres", np.array(["x"]), "obstacle_spheres: dtype"),
])
def test_wrong_dtypes_and_shapes_are_one_line(tmp_path, key, value, words):
    arrays = _valid_arrays()
    arrays[key] = value
    assert words in _one_line_error(_write(tmp_path / "bad.npz", arrays))


@pytest.mark.parametrize("cut", ["empty", "half", "garbage"])
def test_truncated_or_foreign_files_are_one_line(tmp_path, cut):
    good = _write(tmp_path / "ok.npz", _valid_arrays()).read_bytes()
    data = {"empty": b"", "half": good[: len(good) // 2], "garbage": b"PK\x03\x04" + b"\xff" * 200}[cut]
    path = tmp_path / "cut.npz"
    path.write_bytes(data)
    _one_line_error(path)


def test_missing_key_is_one_line(tmp_path):
    arrays = _valid_arrays()
    del arrays["points"]
    assert "missing key 'points'" in _one_line_error(_write(tmp_path / "bad.npz", arrays))


def test_the_viewer_refuses_a_crafted_file_with_exit_2(tmp_path, capfd):
    arrays = _valid_arrays(3, (1000, 1000, 1000))
    del arrays["value"]
    path = _write(tmp_path / "big.npz", arrays, {"value": _header_only((1000, 1000, 1000))})
    code = cli.main(["view", str(path), "--html", str(tmp_path / "out.html")])
    err = capfd.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "big.npz" in err
    assert not (tmp_path / "out.html").exists()


def test_the_viewer_refuses_grids_it_cannot_draw(tmp_path, monkeypatch):
    from gbe_warp.viewer import _data

    monkeypatch.setattr(_data, "MAX_VIEW_NODES", 10)
    with pytest.raises(gbe.ResultError, match="more than the viewer draws"):
        _data.load(_write(tmp_path / "ok.npz", _valid_arrays()))


def test_a_pipe_device_or_folder_is_one_line_not_a_wait(tmp_path):
    """zipfile's open of a FIFO waits for a writer forever, and /dev/zero never ends."""
    import os

    pipe = tmp_path / "r.npz"
    os.mkfifo(pipe)
    for path, words in ((pipe, "is a device or a pipe"), (tmp_path, "is a folder")):
        with pytest.raises(gbe.ResultError, match=words):
            gbe.read_result(path)
