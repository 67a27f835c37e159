"""Absurd but parseable scenes (issue 12, class 5): refused in one line with the key, exit 2 —
never +inf everywhere with exit 0, an overflow warning, a MemoryError or a RecursionError."""

import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from gbe_warp import cli

DUBINS = (Path(__file__).resolve().parent.parent / "scenes" / "dubins.toml").read_text()


def _scene(tmp_path, old: str, new: str) -> Path:
    assert old in DUBINS
    path = tmp_path / "absurd.toml"
    path.write_text(DUBINS.replace(old, new, 1))
    return path


CASES = {
    "bounds past float64 sanity": ("lower = [-1.0, -1.0, 0.0]", "lower = [-1e308, -1.0, 0.0]", "states.lower"),
    "bounds past float32": ("upper = [1.0, 1.0, \"2*pi\"]", "upper = [1e39, 1.0, \"2*pi\"]", "states.upper"),
    "spacing below float32": ("upper = [1.0, 1.0, \"2*pi\"]", "upper = [-0.99999999, 1.0, \"2*pi\"]", "states.points"),
    "horizon 10**12": ("horizon = 50", "horizon = 1000000000000", "horizon"),
    "horizon past int64": ("horizon = 50", "horizon = 99999999999999999999", "horizon"),
    "a billion random spheres": ("count = 15", "count = 1000000000", "count"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_absurd_values_are_one_line(tmp_path, capfd, case):
    old, new, key = CASES[case]
    path = _scene(tmp_path, old, new)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no NumPy overflow warning either
        code = cli.main(["solve", str(path), "-o", str(tmp_path / "out.npz")])
    err = capfd.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "absurd.toml" in err and key in err, err
    assert not (tmp_path / "out.npz").exists()


def test_a_huge_radius_is_one_line(tmp_path, capfd):
    path = tmp_path / "absurd.toml"
    path.write_text(DUBINS + "\n[[obstacles.spheres]]\ncenter = [0.0, 0.0]\nradius = 1e39\n")
    code = cli.main(["solve", str(path)])
    err = capfd.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "radius" in err, err


def test_deep_nesting_is_one_line_in_a_real_process(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("horizon = " + "[" * 100000 + "]" * 100000 + "\n")
    proc = subprocess.run([sys.executable, "-m", "gbe_warp", "solve", str(path)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr[-500:]
    assert len(proc.stderr.strip().splitlines()) == 1 and "deep.toml" in proc.stderr


def test_a_huge_file_or_a_pipe_is_one_line_before_it_is_read(tmp_path):
    """A pipe's open waits for a writer (a hang); a 200-MB file would be parsed whole."""
    import os

    import gbe_warp as gbe

    huge = tmp_path / "huge.toml"
    with open(huge, "wb") as f:
        f.truncate(200 << 20)  # sparse: never read
    with pytest.raises(gbe.SceneError, match="is 200 MiB; a scene file is at most 64 MiB"):
        gbe.load_scene(huge)
    pipe = tmp_path / "scene.toml"
    os.mkfifo(pipe)
    with pytest.raises(gbe.SceneError, match="is not a file"):
        gbe.load_scene(pipe)
