"""The `gbe-warp` command line: exit codes, one-line errors, solving the bundled scenes, result files."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import gbe_warp
from gbe_warp import cli

sys.path.insert(0, str(Path(__file__).parent / "data"))
from scene_cases import BAD_SCENES, BASE  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SCENES = REPO / "scenes"


def run_cli(args, capfd):
    code = cli.main([str(a) for a in args])
    out, err = capfd.readouterr()
    return code, out, err


def assert_one_line_error(code, err, *words):
    assert code == 2, err
    lines = err.strip("\n").splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("gbe-warp: error: ")
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], lines[0]


def written(folder: Path, scene: Path | None = None) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p != scene)


# ---- bad input: exit 2, one line, no file -----------------------------------------------------------


@pytest.mark.parametrize("case", BAD_SCENES, ids=[c[0] for c in BAD_SCENES])
def test_bad_scene_is_one_line_and_exit_2(tmp_path, capfd, monkeypatch, case):
    _, text, key, words = case
    scene = tmp_path / "bad.toml"
    scene.write_text(text)
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(["solve", scene, "-o", tmp_path / "out.npz"], capfd)
    assert_one_line_error(code, err, str(scene), words)
    if key:
        assert f": {key}: " in err
    assert written(tmp_path, scene) == [], "a failed run must leave no file behind"


@pytest.mark.parametrize(
    "args, words",
    [
        (["solve", "no_such_scene"], ["no such file", "bundled:"]),
        (["solve", "{tmp}/missing/scene.toml"], ["no such file"]),
        (["solve", "{scene}", "--horizon", "0"], ["--horizon", "at least 1"]),
        (["solve", "{scene}", "--horizon", "ten"], ["--horizon", "whole number"]),
        (["solve", "{scene}", "--frobnicate"], ["unrecognized arguments: --frobnicate"]),
        (["solve"], ["SCENE"]),
        (["solv", "{scene}"], ["invalid choice"]),
        (["solve", "{scene}", "-o", "{tmp}/missing/out.npz"], ["does not exist"]),
        (["solve", "{scene}", "-o", "{tmp}"], ["is a folder"]),
        (["solve", "{scene}", "--device", "gpu"], ["--device", "expected 'auto', 'cpu', 'cuda' or 'cuda:N'"]),
        (["solve", "{scene}", "--device", "cuda:x"], ["--device"]),
    ],
)
def test_usage_errors_are_one_line(tmp_path, capfd, args, words):
    scene = tmp_path / "tiny.toml"
    scene.write_text(BASE)
    args = [a.format(tmp=tmp_path, scene=scene) for a in args]
    code, out, err = run_cli(args, capfd)
    assert_one_line_error(code, err, *words)
    assert written(tmp_path, scene) == []


def test_cuda_without_a_gpu_is_one_line(tmp_path, capfd):
    import warp as wp

    if wp.is_cuda_available():
        pytest.skip("this machine has CUDA")
    scene = tmp_path / "tiny.toml"
    scene.write_text(BASE)
    code, out, err = run_cli(["solve", scene, "--device", "cuda", "-o", tmp_path / "o.npz"], capfd)
    assert_one_line_error(code, err, "--device", "no CUDA device")
    assert written(tmp_path, scene) == []


def test_grid_too_large_is_one_line(tmp_path, capfd):
    scene = tmp_path / "huge.toml"
    scene.write_text(BASE.replace("points = [9, 9]", "points = [50000, 50000]"))
    code, out, err = run_cli(["solve", scene, "-o", tmp_path / "o.npz"], capfd)
    assert_one_line_error(code, err, str(scene), "states.points", "nodes")
    assert written(tmp_path, scene) == []


def test_memory_budget_is_one_line(tmp_path, capfd, monkeypatch):
    import gbe_warp.solver

    monkeypatch.setattr(gbe_warp.solver, "available_bytes", lambda device: 64 * 1024)
    scene = tmp_path / "tiny.toml"
    scene.write_text(BASE)
    code, out, err = run_cli(["solve", scene, "-o", tmp_path / "o.npz"], capfd)
    assert_one_line_error(code, err, "needs", "available", "cpu")
    assert written(tmp_path, scene) == []


def test_interrupt_leaves_no_file(tmp_path, capfd, monkeypatch):
    import gbe_warp.solver

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(gbe_warp.solver, "solve", interrupted)
    scene = tmp_path / "tiny.toml"
    scene.write_text(BASE)
    code, out, err = run_cli(["solve", scene, "-o", tmp_path / "o.npz"], capfd)
    assert code == 130 and "interrupted" in err
    assert written(tmp_path, scene) == []


def test_internal_error_is_exit_1_with_traceback(tmp_path, capfd, monkeypatch):
    import gbe_warp.solver

    def broken(*args, **kwargs):
        raise RuntimeError("kaboom")

    monkeypatch.setattr(gbe_warp.solver, "solve", broken)
    scene = tmp_path / "tiny.toml"
    scene.write_text(BASE)
    code, out, err = run_cli(["solve", scene, "-o", tmp_path / "o.npz"], capfd)
    assert code == 1
    assert "Traceback" in err and "internal error" in err and "kaboom" in err
    assert written(tmp_path, scene) == []


def test_bad_scene_in_a_real_process(tmp_path):
    """End to end: no Warp banner or native warning gets mixed into the one line."""
    scene = tmp_path / "bad.toml"
    scene.write_text(BASE.replace("radius = 0.3", "radius = -0.3"))
    proc = subprocess.run([sys.executable, "-m", "gbe_warp", "solve", str(scene), "-o", str(tmp_path / "o.npz")],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert "obstacles.spheres[0].radius" in proc.stderr
    assert written(tmp_path, scene) == []


# ---- solving -------------------------------------------------------------------------------------


def check_result(path: Path, problem, scene: Path):
    """The result file, read with numpy alone (GUIDE §4)."""
    with np.load(path, allow_pickle=False) as data:
        files = set(data.files)
        for key in ("value", "lower", "upper", "points", "periodic", "meta"):
            assert key in files, key
        value = data["value"]
        assert value.dtype == np.float32 and value.shape == problem.grid.points
        assert tuple(data["points"]) == problem.grid.points
        np.testing.assert_allclose(data["lower"], problem.grid.lower)
        np.testing.assert_allclose(data["upper"], problem.grid.upper)
        assert tuple(data["periodic"]) == problem.grid.periodic
        meta = json.loads(str(data["meta"]))
        assert meta["scene"] == str(scene)
        if problem.convergence is None:
            assert meta["horizon"] == problem.horizon
        else:  # the steps the iteration took, at most max_steps
            converged = meta["converged"]
            assert meta["horizon"] == converged["steps"] <= problem.convergence.max_steps
            assert converged["changed"] == 0 and converged["max_steps"] == problem.convergence.max_steps
        assert meta["version"] == gbe_warp.__version__
        rollouts = []
        for i in range(len(problem.starts)):
            states, inputs = data[f"rollout_{i}_states"], data[f"rollout_{i}_inputs"]
            assert states.shape[1] == problem.state_dim and inputs.shape == (states.shape[0] - 1, problem.input_dim)
            np.testing.assert_allclose(states[0], problem.grid.wrap(np.asarray(problem.starts[i])), atol=1e-6)
            rollouts.append((states, int(data[f"rollout_{i}_status"])))
        assert f"rollout_{len(problem.starts)}_states" not in files
    return value, rollouts


def test_solve_to_the_fixed_point_from_the_command_line(tmp_path, capfd):
    """`--horizon converge` iterates a scene with a whole-number horizon to V's fixed point: the
    steps it took in the result's meta, V the finite-horizon solve's wherever that one arrives
    (T = 60, past every arrival), +inf where it does not; a typo is one line."""
    scene = tmp_path / "tiny.toml"
    scene.write_text(BASE)
    out = tmp_path / "converged.npz"
    code, stdout, err = run_cli(["solve", scene, "--horizon", "converge", "-o", out], capfd)
    assert code == 0, err
    problem = gbe_warp.load_scene(scene, horizon="converge")
    assert problem.convergence is not None and gbe_warp.load_scene(scene).convergence is None
    value, _ = check_result(out, problem, scene)
    long = gbe_warp.solve(gbe_warp.load_scene(scene, horizon=60), device="cpu", keep="final").value(0)
    arrives = long < 60
    assert arrives.any() and np.isinf(value).any()
    np.testing.assert_array_equal(np.isfinite(value), arrives)
    np.testing.assert_array_equal(value[arrives], long[arrives])
    assert_one_line_error(*run_cli(["solve", scene, "--horizon", "converged", "-o", out], capfd)[::2], "--horizon",
                          "converge")
    with pytest.raises(gbe_warp.SceneError, match='horizon \\(override\\): expected a whole number of steps or "converge"'):
        gbe_warp.load_scene(scene, horizon="converged")


def test_solve_writes_result_and_summary(tmp_path, capfd):
    scene = tmp_path / "tiny.toml"
    scene.write_text(BASE)
    out = tmp_path / "result.npz"
    code, stdout, err = run_cli(["solve", scene, "-o", out], capfd)
    assert code == 0, err
    assert err == ""
    assert written(tmp_path, scene) == ["result.npz"]
    value, rollouts = check_result(out, gbe_warp.load_scene(scene), scene)
    assert value.min() == 0 and value.max() == 5
    assert rollouts[0][1] == 1
    for words in ("grid     9x9 = 81 nodes", "inputs   9 (2-D)", "device   cpu", "V(.,0)", "rollout 0",
                  "reached the target in", f"wrote    {out}"):
        assert words in stdout, stdout


def test_default_output_is_scene_stem_in_cwd(tmp_path, capfd, monkeypatch):
    scene = tmp_path / "scenes" / "my_problem.toml"
    scene.parent.mkdir()
    scene.write_text(BASE)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    code, out, err = run_cli(["solve", scene, "--quiet"], capfd)
    assert code == 0, err
    assert out == "" and err == ""
    assert written(work) == ["my_problem.npz"]


def test_bundled_scene_by_name(tmp_path, capfd, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(["solve", "invariant_set"], capfd)
    assert code == 0, err
    assert written(tmp_path) == ["invariant_set.npz"]
    assert "inside the keep-in sets" in out


def test_progress_bar_on_a_terminal(tmp_path, capsys, monkeypatch):
    scene = tmp_path / "tiny.toml"
    scene.write_text(BASE)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    code = cli.main(["solve", str(scene), "-o", str(tmp_path / "o.npz")])
    assert code == 0
    assert "solving tiny" in capsys.readouterr().err


def test_view_flag_calls_the_viewer(tmp_path, capfd, monkeypatch):
    import types

    seen = []
    fake = types.ModuleType("gbe_warp.viewer")
    fake.view = lambda path: seen.append(path)
    monkeypatch.setitem(sys.modules, "gbe_warp.viewer", fake)
    monkeypatch.setattr(gbe_warp, "viewer", fake, raising=False)
    scene = tmp_path / "tiny.toml"
    scene.write_text(BASE)
    code, out, err = run_cli(["solve", scene, "-o", tmp_path / "o.npz", "--view", "-q"], capfd)
    assert code == 0, err
    assert seen == [str(tmp_path / "o.npz")]


COARSE = {
    # name: (replacements making a CI-sized copy, horizon, must every start reach the target?)
    "dubins": ({"points = [60, 60, 60]": "points = [30, 30, 30]", "points = [100]": "points = [21]"}, 50, True),
    "point_mass": ({"points = [40, 40, 40]": "points = [20, 20, 20]"}, 40, True),
    "point_mass_moving": ({"points = [40, 40, 40]": "points = [20, 20, 20]"}, 40, True),
    "planar_double_integrator": ({"points = [21, 21, 21, 21]": "points = [11, 11, 11, 11]"}, 40, False),
}


@pytest.mark.parametrize("name", sorted(p.stem for p in SCENES.glob("*.toml")))
def test_bundled_scene_solves_through_the_cli(name, tmp_path, capfd):
    """Each bundled file as it stands (one step for the big ones), then a coarse copy over its horizon."""
    scene = SCENES / f"{name}.toml"
    problem = gbe_warp.load_scene(scene)
    big = problem.grid.size * problem.input_count > 2_000_000
    out = tmp_path / f"{name}.npz"
    args = ["solve", scene, "-o", out] + (["--horizon", "1"] if big else [])
    code, stdout, err = run_cli(args, capfd)
    assert code == 0, err
    check_result(out, problem.with_horizon(1) if big else problem, scene)
    if problem.objective.kind == "min_time" and not big:
        assert stdout.count("reached the target in") == len(problem.starts), stdout

    if name in COARSE:
        replacements, horizon, all_reach = COARSE[name]
        text = scene.read_text()
        for old, new in replacements.items():
            assert old in text
            text = text.replace(old, new)
        coarse = tmp_path / f"{name}_coarse.toml"
        coarse.write_text(text)
        out = tmp_path / f"{name}_coarse.npz"
        code, stdout, err = run_cli(["solve", coarse, "-o", out, "--horizon", horizon], capfd)
        assert code == 0, err
        _, rollouts = check_result(out, gbe_warp.load_scene(coarse, horizon=horizon), coarse)
        if all_reach:
            assert [status for _, status in rollouts] == [1] * len(rollouts), stdout


def test_result_round_trips_through_read_result(tmp_path, capfd):
    scene = tmp_path / "tiny.toml"
    scene.write_text(BASE)
    out = tmp_path / "r.npz"
    assert run_cli(["solve", scene, "-o", out, "-q"], capfd)[0] == 0
    result = gbe_warp.read_result(out)
    assert result["meta"]["scene"] == str(scene)
    assert len(result["rollouts"]) == 1 and result["rollouts"][0]["status"] == 1


# ---- other commands -------------------------------------------------------------------------------


def test_scenes_lists_bundled_scenes(capfd):
    code, out, err = run_cli(["scenes"], capfd)
    assert code == 0 and err == ""
    for path in SCENES.glob("*.toml"):
        line = next(line for line in out.splitlines() if line.strip().startswith(path.stem + " "))
        assert len(line.strip()) > len(path.stem) + 5, "each scene has a one-line description"
    assert "gbe-warp solve" in out


def test_version_and_help(capfd):
    code, out, err = run_cli(["--version"], capfd)
    assert code == 0 and out.strip() == f"gbe-warp {gbe_warp.__version__}"
    code, out, err = run_cli(["--help"], capfd)
    assert code == 0
    for words in ("solve", "scenes", "view", "bench", "examples:", "gbe-warp solve dubins"):
        assert words in out
    code, out, err = run_cli(["solve", "--help"], capfd)
    assert code == 0 and "--horizon" in out and "--device" in out and "examples:" in out


def test_no_command_prints_short_usage_on_stderr(capfd):
    code, out, err = run_cli([], capfd)
    assert code == 2 and out == "" and err.startswith("usage: gbe-warp") and "choose a command" in err
    assert len(err.strip().splitlines()) <= 3


def test_optional_command_missing(capfd, monkeypatch):
    monkeypatch.setitem(sys.modules, "gbe_warp.viewer", None)  # as if the viewer were not installed
    for args in (["view", "x.npz"], ["view", "--help"]):
        code, out, err = run_cli(args, capfd)
        assert code == 1
        assert len(err.strip().splitlines()) == 1 and "not available" in err and "gbe_warp.viewer" in err


def test_bench_dispatch(capfd, monkeypatch, tmp_path):
    """`gbe-warp bench` is a thin entry point to the checkout's tools/bench.py."""
    script = tmp_path / "tools" / "bench.py"
    script.parent.mkdir()
    script.write_text("def add_arguments(p):\n    p.add_argument('--format', default='text')\n\n"
                      "def run(args):\n    return 0 if args.format == 'json' else 3\n")
    monkeypatch.setattr(cli, "REPO_ROOT", tmp_path)
    assert run_cli(["bench", "--format", "json"], capfd)[0] == 0
    assert run_cli(["bench"], capfd)[0] == 3
    script.write_text("")
    code, out, err = run_cli(["bench"], capfd)
    assert code == 1 and "add_arguments" in err and len(err.strip().splitlines()) == 1
    script.unlink()
    code, out, err = run_cli(["bench"], capfd)
    assert code == 2 and "source checkout" in err and len(err.strip().splitlines()) == 1


def test_reproduce_dispatch(capfd, monkeypatch, tmp_path):
    script = tmp_path / "tools" / "reproduce_paper.py"
    script.parent.mkdir()
    script.write_text("def main(argv):\n    print('reproduce', argv)\n    return 0\n")
    monkeypatch.setattr(cli, "REPO_ROOT", tmp_path)
    code, out, err = run_cli(["reproduce", "--figure", "3"], capfd)
    assert code == 0 and "reproduce ['--figure', '3']" in out
    script.unlink()
    code, out, err = run_cli(["reproduce"], capfd)
    assert code == 1 and "not available" in err and len(err.strip().splitlines()) == 1


def test_python_dash_m_and_version_in_a_real_process():
    proc = subprocess.run([sys.executable, "-m", "gbe_warp", "--version"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0 and re.fullmatch(r"gbe-warp \S+\n", proc.stdout)


def test_view_without_the_viewer_extra_names_the_install_command(capfd, monkeypatch, tmp_path):
    """meshcat and trimesh are the `viewer` extra: without them `view` says how to install them."""
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "meshcat" else real(name, *a))
    code, out, err = run_cli(["view", str(tmp_path / "missing.npz"), "--html", str(tmp_path / "x.html")], capfd)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "meshcat" in err and "gbe-warp[viewer]" in err


def test_a_game_scene_solves_from_the_command_line(tmp_path, capfd):
    """river_crossing (reach-avoid against the worst current), cut to T = 3: the summary counts
    the V <= 0 nodes, the result file keeps D and each rollout's disturbances, random rollouts
    follow --seed."""
    out = tmp_path / "rc.npz"
    code, stdout, err = run_cli(["solve", SCENES / "river_crossing.toml", "--device", "cpu", "--horizon", "3",
                                 "--disturbance", "random", "--seed", "5", "-o", out], capfd)
    assert code == 0, err
    assert "worst-case game over 1-D disturbances" in stdout and "nodes with V <= 0" in stdout
    result = gbe_warp.read_result(out)
    assert result["disturbances"].shape == (5, 1) and result["meta"]["disturbance_mode"] == "worst"
    met = result["rollout_0_disturbances"]
    assert met.shape == (3, 1) and np.all(np.isin(met, result["disturbances"]))
    code, stdout2, err = run_cli(["solve", SCENES / "river_crossing.toml", "--device", "cpu", "--horizon", "3",
                                  "--disturbance", "random", "--seed", "5", "-o", tmp_path / "again.npz"], capfd)
    assert code == 0 and np.array_equal(gbe_warp.read_result(tmp_path / "again.npz")["rollout_0_disturbances"], met)


def test_a_pipe_as_the_output_gets_the_result_and_view_refuses_it_up_front(tmp_path, capsys):
    """`-o` naming a FIFO (or /dev/null): the result streams into it, the FIFO stays one; with
    --view, which reads the file back, the command refuses before solving."""
    import os
    import stat
    import threading

    fifo = tmp_path / "out.npz"
    os.mkfifo(fifo)
    scene = tmp_path / "small.toml"
    scene.write_text((SCENES / "dubins.toml").read_text().replace("points = [60, 60, 60]", "points = [8, 8, 8]"))
    assert cli.main(["solve", str(scene), "--horizon", "2", "-o", str(fifo), "--view"]) == 2
    assert "--view reads the result back" in capsys.readouterr().err
    got = []

    def read():
        with open(fifo, "rb") as f:
            got.append(f.read())

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert cli.main(["solve", str(scene), "--horizon", "2", "-o", str(fifo), "--quiet"]) == 0
    reader.join(timeout=30)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and len(got) == 1
    (tmp_path / "copy.npz").write_bytes(got[0])
    result = gbe_warp.read_result(tmp_path / "copy.npz")
    assert result["value"].shape == (8, 8, 8) and np.isfinite(result["value"]).any()


def test_absurd_thread_counts_are_one_line_before_any_thread_starts(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out.npz"
    assert cli.main(["solve", "dubins", "--device", "cpu", "--threads", "20000", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gbe-warp: error: --threads: 20000 threads asked for; at most") and err.count("\n") == 1
    monkeypatch.setenv("GBE_THREADS", "0")
    assert cli.main(["solve", "dubins", "--device", "cpu", "-o", str(out)]) == 2
    assert capsys.readouterr().err.startswith("gbe-warp: error: $GBE_THREADS: must be a whole number")
    assert not out.exists()


def test_reproduce_refuses_an_out_that_cannot_be_a_folder_before_solving(tmp_path, capsys):
    taken = tmp_path / "a-file"
    taken.write_text("x")
    assert cli.main(["reproduce", "--quick", "--out", str(taken)]) == 2
    err = capsys.readouterr().err
    assert f"--out {taken}: cannot be a folder to write in" in err and err.count("\n") == 1
    assert taken.read_text() == "x"


def test_bench_refuses_an_output_folder_that_does_not_exist_before_benchmarking(tmp_path, capsys):
    out = tmp_path / "missing" / "table.md"
    assert cli.main(["bench", "--smoke", "--allow-missing", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and err.count("\n") == 1 and not out.parent.exists()


# ---- Warp's start in a thread (warp_start.WarpStart) -----------------------------------------------


def test_importing_the_package_and_asking_for_help_import_neither_warp_nor_numpy():
    """`import gbe_warp` is lazy (PEP 562): the command line then starts Warp in a thread while the
    rest imports, and `--help` answers without Warp's half-second import."""
    code = ("import sys, gbe_warp; before = {m for m in ('warp', 'numpy') if m in sys.modules}; "
            "from gbe_warp import cli; assert cli.main(['--help']) == 0; "
            "print(sorted(before), sorted(m for m in ('warp', 'numpy') if m in sys.modules)); "
            "gbe_warp.Box, gbe_warp.solve; print('warp' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-2:] == ["[] []", "True"], proc.stdout


def test_warp_starts_in_a_thread_while_the_scene_loads(tmp_path, capfd, monkeypatch):
    import threading
    import time as clock

    import gbe_warp.scene

    events = []
    import gbe_warp.warp_start as warp_start

    real_init, real_load = warp_start.init_warp, gbe_warp.scene.load_scene

    def slow_init():
        events.append(("init begins", threading.current_thread() is threading.main_thread()))
        clock.sleep(0.5)
        real_init()
        events.append(("init ends", None))

    def load(*args, **kwargs):
        events.append(("scene loads", threading.current_thread() is threading.main_thread()))
        return real_load(*args, **kwargs)

    monkeypatch.setattr(warp_start, "init_warp", slow_init)
    monkeypatch.setattr(gbe_warp.scene, "load_scene", load)
    scene = tmp_path / "tiny.toml"
    scene.write_text(BASE)
    code, out, err = run_cli(["solve", scene, "-o", tmp_path / "o.npz", "--device", "cpu"], capfd)
    assert code == 0, err
    assert events == [("init begins", False), ("scene loads", True), ("init ends", None)], events
    assert written(tmp_path, scene) == ["o.npz"]


def test_an_error_in_warps_start_is_the_solves_and_a_scene_error_comes_first(tmp_path, capfd, monkeypatch):
    import gbe_warp.warp_start as warp_start

    def broken():
        raise RuntimeError("no driver today")

    monkeypatch.setattr(warp_start, "init_warp", broken)
    scene = tmp_path / "tiny.toml"
    scene.write_text(BASE)
    code, out, err = run_cli(["solve", scene, "-o", tmp_path / "o.npz"], capfd)
    assert code == 1 and "Traceback" in err and "no driver today" in err, err
    bad = tmp_path / "bad.toml"
    bad.write_text(BASE.replace("radius = 0.3", "radius = -0.3"))
    code, out, err = run_cli(["solve", bad, "-o", tmp_path / "o.npz"], capfd)
    assert_one_line_error(code, err, "obstacles.spheres[0].radius")
    assert not (tmp_path / "o.npz").exists()
