"""Signals and a failing disk (issue 12, classes 3 and 4): one line, the signal's exit code, no
temporary file, no orphaned viewer server, the previous result file untouched."""

import errno
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import _files, cli

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


@pytest.mark.parametrize("signame, code", [("SIGTERM", 143), ("SIGHUP", 129)])
def test_a_signal_mid_sweep_ends_in_one_line(tmp_path, signame, code):
    out = tmp_path / "out.npz"
    proc = subprocess.Popen([sys.executable, "-m", "gbe_warp", "solve", str(SCENES / "dubins.toml"), "--horizon",
                             "2000", "-o", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(6.0)  # import, compile (or load) and into the sweep
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(getattr(signal, signame))
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == code, err
    assert len(err.strip().splitlines()) == 1 and signame in err, err
    assert not out.exists() and _leftovers(tmp_path) == []


def test_a_stop_during_the_write_leaves_no_temporary_file(tmp_path):
    target = tmp_path / "result.npz"
    target.write_bytes(b"previous")

    def write(f):
        f.write(b"x" * 1000)
        raise cli.Stopped(signal.SIGTERM)

    with pytest.raises(cli.Stopped):
        _files.write_atomic(target, write)
    assert target.read_bytes() == b"previous" and _leftovers(tmp_path) == []


@pytest.mark.parametrize("error", [errno.ENOSPC, errno.ENOENT, errno.EACCES])
def test_a_failing_disk_is_one_line_and_keeps_the_previous_file(tmp_path, capfd, monkeypatch, error):
    out = tmp_path / "out.npz"
    out.write_bytes(b"previous")
    scene = tmp_path / "small.toml"
    scene.write_text((SCENES / "dubins.toml").read_text().replace("points = [60, 60, 60]", "points = [8, 8, 8]"))
    real = np.savez_compressed

    def failing(f, **arrays):
        f.write(b"partial")
        raise OSError(error, os.strerror(error))

    monkeypatch.setattr(np, "savez_compressed", failing)
    code = cli.main(["solve", str(scene), "--horizon", "2", "-o", str(out), "--quiet"])
    err = capfd.readouterr().err
    monkeypatch.setattr(np, "savez_compressed", real)
    assert code == 2 and len(err.strip().splitlines()) == 1 and str(out) in err and os.strerror(error) in err, err
    assert out.read_bytes() == b"previous" and _leftovers(tmp_path) == []


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("signame", ["SIGTERM", "SIGKILL"])
def test_the_viewer_server_never_outlives_the_viewer(tmp_path, signame):
    pytest.importorskip("meshcat")
    problem = gbe.load_scene(SCENES / "double_integrator.toml")
    result = tmp_path / "r.npz"
    gbe.solve(problem.replace(horizon=3)).save(result)
    proc = subprocess.Popen([sys.executable, "-m", "gbe_warp", "view", str(result)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        servers = []
        while time.monotonic() < deadline and not servers:
            time.sleep(0.5)
            servers = _children(proc.pid)
            assert proc.poll() is None, proc.communicate()
        assert servers, "the viewer started no server"
        time.sleep(2.0)
        proc.send_signal(getattr(signal, signame))
        proc.wait(timeout=30)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(Path(f"/proc/{s}").exists() and
                                                  "Z" not in Path(f"/proc/{s}/stat").read_text().split()[2:3]
                                                  for s in servers):
            time.sleep(0.2)
        alive = [s for s in servers if Path(f"/proc/{s}").exists()
                 and Path(f"/proc/{s}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"]
        assert alive == [], f"server processes {alive} outlived the viewer"
        if signame == "SIGTERM":
            err = proc.stderr.read()
            assert proc.returncode == 143 and "SIGTERM" in err and len(err.strip().splitlines()) == 1, err
    finally:
        if proc.poll() is None:
            proc.kill()
        for s in _children(proc.pid):
            os.kill(s, signal.SIGKILL)


def _reader(fifo: Path, got: list) -> threading.Thread:
    def read():
        with open(fifo, "rb") as f:
            got.append(f.read())

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    return thread


def test_a_pipe_or_device_target_is_written_in_place_not_replaced(tmp_path):
    """`-o /dev/null` or a FIFO: renaming a temporary file over it would put a regular file where
    the device node was (it did, for /dev/full). Written in place, it stays what it was."""
    import stat

    fifo = tmp_path / "out.npz"
    os.mkfifo(fifo)
    got = []
    reader = _reader(fifo, got)
    _files.write_atomic(fifo, lambda f: f.write(b"abc" * 100_000))
    reader.join(timeout=30)
    assert got == [b"abc" * 100_000] and stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert _leftovers(tmp_path) == []
    with pytest.raises(IsADirectoryError):
        _files.write_atomic(tmp_path, lambda f: f.write(b"x"))


def test_a_failing_write_into_a_pipe_is_one_line(tmp_path, capfd, monkeypatch):
    import stat

    fifo = tmp_path / "out.npz"
    os.mkfifo(fifo)
    scene = tmp_path / "small.toml"
    scene.write_text((SCENES / "dubins.toml").read_text().replace("points = [60, 60, 60]", "points = [8, 8, 8]"))

    def failing(f, **arrays):
        f.write(b"partial")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    got = []
    reader = _reader(fifo, got)
    monkeypatch.setattr(np, "savez_compressed", failing)
    code = cli.main(["solve", str(scene), "--horizon", "2", "-o", str(fifo), "--quiet"])
    reader.join(timeout=30)
    err = capfd.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and str(fifo) in err and "No space left" in err, err
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and got == [b"partial"]


def test_a_link_stays_a_link_and_a_files_permissions_carry_over(tmp_path):
    real, link = tmp_path / "real.npz", tmp_path / "link.npz"
    real.write_bytes(b"previous")
    real.chmod(0o640)
    link.symlink_to(real)
    _files.write_atomic(link, lambda f: f.write(b"new"))
    assert link.is_symlink() and real.read_bytes() == b"new" and (real.stat().st_mode & 0o777) == 0o640
    assert _leftovers(tmp_path) == []


def test_a_file_this_process_may_not_write_is_refused_not_renamed_over(tmp_path, monkeypatch):
    target = tmp_path / "kept.npz"
    target.write_bytes(b"previous")
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, m: False if Path(p) == target and m == os.W_OK else real_access(p, m))
    with pytest.raises(PermissionError):
        _files.write_atomic(target, lambda f: f.write(b"new"))
    assert target.read_bytes() == b"previous" and _leftovers(tmp_path) == []


def test_a_split_result_refuses_a_pipe_before_any_rank_writes(tmp_path):
    from _thread_comm import run_ranks

    from gbe_warp.results import write_result_parts

    fifo = tmp_path / "out.npz"
    os.mkfifo(fifo)
    problem = gbe.load_scene(SCENES / "dubins.toml", horizon=1)

    def body(comm):
        from gbe_warp.ranks import Ranks

        with pytest.raises(OSError, match="a split result is an index"):
            write_result_parts(fifo, problem, np.zeros(4, dtype=np.float32), (0, 1), Ranks(comm), [], {})
        return True

    assert run_ranks(2, body) == [True, True]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.npz"]
