"""Checkpoint and resume (issue 12): a real solve killed mid-sweep, resumed, gives a result
bit-identical to an uninterrupted solve; a checkpoint of another problem is refused in one line."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import checkpoint, cli

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def _scene(tmp_path) -> Path:
    path = tmp_path / "dubins_small.toml"
    path.write_text((SCENES / "dubins.toml").read_text().replace("points = [60, 60, 60]", "points = [40, 40, 40]"))
    return path


def test_a_killed_solve_resumes_bit_identical(tmp_path):
    scene = _scene(tmp_path)
    folder = tmp_path / "ck"
    folder.mkdir()
    # Long enough that the kill lands mid-sweep however fast the step gets (40³ × 100: ~5 ms a
    # step on 2 cores; 0.2 s after the first checkpoint is ~40 of the 300 steps).
    args = [sys.executable, "-m", "gbe_warp", "solve", str(scene), "--horizon", "300", "--quiet",
            "--checkpoint", str(folder), "--every", "5"]
    proc = subprocess.Popen(args + ["-o", str(tmp_path / "killed.npz")], stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (folder / checkpoint.FILE).exists():
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        time.sleep(0.2)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert (folder / checkpoint.FILE).exists() and not (tmp_path / "killed.npz").exists()
    resumed = subprocess.run(args + ["--resume", "-o", str(tmp_path / "resumed.npz")], capture_output=True,
                             text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    assert not (folder / checkpoint.FILE).exists()  # removed once the sweep finished
    whole = subprocess.run(args[:-4] + ["-o", str(tmp_path / "whole.npz")], capture_output=True, text=True,
                           timeout=600)
    assert whole.returncode == 0, whole.stderr
    a, b = gbe.read_result(tmp_path / "resumed.npz"), gbe.read_result(tmp_path / "whole.npz")
    assert np.array_equal(a["value"], b["value"])
    for ra, rb in zip(a["rollouts"], b["rollouts"]):
        assert np.array_equal(ra["states"], rb["states"]) and ra["status"] == rb["status"]


def _small_dubins() -> gbe.Problem:
    problem = gbe.load_scene(SCENES / "dubins.toml")
    return problem.replace(grid=gbe.Grid(problem.grid.lower, problem.grid.upper, (12, 10, 16), problem.grid.periodic,
                                         problem.grid.clamped), horizon=17)


def _stopped_after_six_steps(problem: gbe.Problem, keep: str, folder: Path, **solve_args) -> None:
    """A solve interrupted after its sixth step, its checkpoint (every 4 steps) left in `folder`."""
    done = []

    def stop_after_six(k):
        done.append(k)
        if len(done) == 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        gbe.solve(problem, keep=keep, checkpoint=folder, every=4, progress=stop_after_six, **solve_args)


@pytest.mark.parametrize("keep", ["values", "policy", "final"])
def test_resume_restores_what_the_solve_keeps(tmp_path, keep):
    problem = _small_dubins()
    full = gbe.solve(problem, keep=keep)
    _stopped_after_six_steps(problem, keep, tmp_path)
    resumed = gbe.solve(problem, keep=keep, checkpoint=tmp_path, every=4, resume=True)
    assert np.array_equal(resumed.value(0), full.value(0))
    if keep == "values":
        assert all(np.array_equal(resumed.value(t), full.value(t)) for t in range(problem.horizon + 1))
    if keep == "policy":
        assert all(np.array_equal(resumed.policy(t), full.policy(t)) for t in range(problem.horizon))


def _resumes_under_another_plan(problem: gbe.Problem, written, resuming, folder: Path) -> gbe.Solution:
    """A checkpoint written under plan `written` (stopped after six steps) resumed under
    `resuming`: from the checkpoint after 4 steps, not from the start, bit for bit a whole solve
    under `resuming`; that whole solve, returned."""
    full = gbe.solve(problem, keep="values", plan=resuming)
    _stopped_after_six_steps(problem, "values", folder, plan=written)
    steps = []
    resumed = gbe.solve(problem, keep="values", plan=resuming, checkpoint=folder, every=4, resume=True,
                        progress=steps.append)
    assert len(steps) == problem.horizon - 4
    assert all(np.array_equal(resumed.value(t), full.value(t)) for t in range(problem.horizon + 1))
    return full


def test_a_solve_resumes_with_or_without_a_packed_level(tmp_path):
    """The memory plan may pack the block passes' last level on one machine and not on another;
    the floats are the same, so a checkpoint of either resumes under the other, bit for bit."""
    import dataclasses

    from test_block_passes import _point_mass

    problem = _point_mass().replace(horizon=9)
    packed = gbe.plan_step(problem, "cpu", interpolation="passes")
    assert packed.pass_packed
    full = _resumes_under_another_plan(problem, packed, dataclasses.replace(packed, pass_packed=False), tmp_path)
    assert np.isfinite(full.value(0)).any()


def test_a_solve_resumes_with_or_without_the_node_flags(tmp_path):
    """A checkpoint written before the hoisted test was made once per solve (or by a plan that
    makes it each step) resumes under the node flags: the same tests, the same floats."""
    import dataclasses

    from test_plans import _dubins

    problem = _dubins()[0].replace(horizon=9)
    flagged = gbe.plan_step(problem, "cpu")
    assert flagged.node_flags
    full = _resumes_under_another_plan(problem, dataclasses.replace(flagged, node_flags=False), flagged, tmp_path)
    assert np.isfinite(full.value(0)).any() and np.ptp(full.value(0)) > 0


def test_a_checkpoint_of_another_problem_is_refused(tmp_path, capfd):
    scene = _scene(tmp_path)
    problem = gbe.load_scene(scene, horizon=12)
    done = []

    def stop_after_four(k):
        done.append(k)
        if len(done) == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        gbe.solve(problem, keep="final", checkpoint=tmp_path, every=3, progress=stop_after_four)
    assert (tmp_path / checkpoint.FILE).exists()
    code = cli.main(["solve", str(scene), "--horizon", "13", "--checkpoint", str(tmp_path), "--resume", "-q",
                     "-o", str(tmp_path / "x.npz")])
    err = capfd.readouterr().err
    assert code == 2 and "--checkpoint" in err and "another problem" in err and len(err.strip().splitlines()) == 1
    code = cli.main(["solve", str(scene), "--resume", "-q", "-o", str(tmp_path / "x.npz")])
    assert code == 2 and "--resume needs --checkpoint" in capfd.readouterr().err


def _tamper(folder: Path, **changes) -> None:
    path = folder / checkpoint.FILE
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    arrays.update(changes)
    np.savez(path, **arrays)


def test_a_tampered_checkpoint_is_refused_not_resumed(tmp_path):
    """NaN in V (no solve writes it) and policy indices past the inputs (a policy rollout reads
    the input an index names: past the inputs' array) are refused in one line."""
    problem = _small_dubins()
    _stopped_after_six_steps(problem, "policy", tmp_path)
    saved = dict(np.load(tmp_path / checkpoint.FILE))
    policy = saved["policy"].copy()
    policy[3] = problem.input_count  # one past the last input, not the 'no input' mark
    _tamper(tmp_path, policy=policy)
    with pytest.raises(gbe.ProblemError, match=f"policy holds input index {problem.input_count}"):
        gbe.solve(problem, keep="policy", checkpoint=tmp_path, every=4, resume=True)
    _tamper(tmp_path, policy=saved["policy"].astype(np.uint32))  # unsigned (the reader's check) but too wide
    with pytest.raises(gbe.ProblemError, match="its policy is uint32"):
        gbe.solve(problem, keep="policy", checkpoint=tmp_path, every=4, resume=True)
    values = saved["values"].copy()
    values[0] = np.nan
    _tamper(tmp_path, policy=saved["policy"], values=values)
    with pytest.raises(gbe.ResultError, match="values holds NaN"):
        gbe.solve(problem, keep="policy", checkpoint=tmp_path, every=4, resume=True)
    _tamper(tmp_path, values=saved["values"])
    resumed = gbe.solve(problem, keep="policy", checkpoint=tmp_path, every=4, resume=True)
    assert np.array_equal(resumed.value(0), gbe.solve(problem, keep="policy").value(0))
