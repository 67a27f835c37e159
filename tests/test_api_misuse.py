"""Python API misuse (issue 12, class 6): a gbe_warp error naming the argument, raised where the
mistake is made — not a failure deep inside Warp's code generator or NumPy."""

from pathlib import Path

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj

from _funcs import abs_cost_stage, abs_cost_terminal, damped_pendulum

SCENES = Path(__file__).resolve().parent.parent / "scenes"


@pytest.fixture(scope="module")
def pendulum_problem():
    grid = gbe.Grid(lower=[-np.pi, -2], upper=[np.pi, 2], points=[9, 7], periodic=[True, False])
    return gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [3]),
                       dynamics=dyn.custom(damped_pendulum, 2, 1, params=[0.2]),
                       objective=obj.custom(abs_cost_stage, abs_cost_terminal, params=[0.3]), horizon=3)


@pytest.mark.parametrize("func, words", [
    (lambda x, u, t, p: x, "expected a @wp.func"),
    (abs_cost_stage, "takes 7 arguments"),
    (abs_cost_terminal, "takes 5 arguments"),
])
def test_custom_dynamics_of_the_wrong_kind(func, words):
    with pytest.raises(gbe.ProblemError, match=words) as info:
        dyn.custom(func, 2, 1)
    assert info.value.key == "dynamics.func"


def test_custom_dynamics_of_the_wrong_dimension():
    with pytest.raises(gbe.ProblemError, match="argument 'x'") as info:
        dyn.custom(damped_pendulum, 3, 1)  # a 2-D f for a 3-D state
    assert info.value.key == "dynamics.func"


def test_custom_objective_maps_are_checked(pendulum_problem):
    for stage, terminal, key in ((abs_cost_terminal, abs_cost_terminal, "objective.stage"),
                                 (abs_cost_stage, abs_cost_stage, "objective.terminal"),
                                 (abs_cost_stage, "not a func", "objective.terminal")):
        with pytest.raises(gbe.ProblemError) as info:
            pendulum_problem.replace(objective=obj.custom(stage, terminal))
        assert info.value.key == key


@pytest.mark.parametrize("make, key", [
    (lambda: obj.additive(step_cost=float("nan")).kernel_params(2, 1, 3), "objective.step_cost"),
    (lambda: gbe.load_scene(SCENES / "lqr.toml").replace(horizon=float("nan")), "horizon"),
    (lambda: gbe.load_scene(SCENES / "lqr.toml").replace(horizon=10**30), "horizon"),
    (lambda: gbe.Grid(lower=[0, 0], upper=[1, 1], points=["x", 3]), "states.points"),
])
def test_bad_numbers_are_refused_on_construction(make, key):
    with pytest.raises(gbe.ProblemError) as info:
        make()
    assert info.value.key == key


def test_times_and_starts_are_checked(pendulum_problem):
    solution = gbe.solve(pendulum_problem, keep="values")
    for t in (1.5, "1", True, -1, 4):
        with pytest.raises(gbe.ProblemError, match="whole number"):
            solution.value(t)
    with pytest.raises(gbe.ProblemError, match="whole number"):
        gbe.solve(pendulum_problem, keep="policy").policy(0.5)
    with pytest.raises(gbe.ProblemError, match="not finite"):
        solution.rollout([(float("nan"), 0.0)])
    with pytest.raises(gbe.ProblemError, match="list of numbers"):
        solution.rollout([("a", 0.0)])


def test_more_starts_than_memory_holds_is_one_line_not_an_out_of_memory(pendulum_problem, monkeypatch):
    """3·10⁷ Dubins starts took 17 GB and minutes before this check; a batch that would take more
    than half of what is free is refused before anything is allocated."""
    from gbe_warp import memory

    solution = gbe.solve(pendulum_problem, keep="values")
    starts = np.zeros((1000, 2))
    assert len(solution.rollout(starts)) == 1000
    monkeypatch.setattr(memory, "host_available_bytes", lambda fallback=None: 1 << 20)  # 1 MiB free
    with pytest.raises(gbe.ProblemError, match=r"1,000 starts need about .* GiB on the (host|device) .* in batches"):
        solution.rollout(starts)
    assert len(solution.rollout(starts[:100])) == 100  # 100 fit in half of 1 MiB


def test_a_start_outside_the_grid_is_an_infeasible_start(pendulum_problem):
    solution = gbe.solve(pendulum_problem, keep="values")
    far, inside = solution.rollout([(0.0, 100.0), (0.0, 0.5)])
    assert far.status_text == "start is infeasible" and far.steps == 0
    assert inside.status_text != "start is infeasible"
    by_policy = gbe.solve(pendulum_problem, keep="policy").rollout([(0.0, -100.0)])[0]
    assert by_policy.status_text == "start is infeasible"


def test_device_auto_is_the_first_gpu_else_the_cpu():
    """The default device: the README's snippets run as written on a machine without a GPU."""
    import warp as wp

    from gbe_warp import _warp

    expected = str(wp.get_cuda_device()) if wp.is_cuda_available() else "cpu"
    assert _warp.resolve_device("auto") == expected
    with pytest.raises(gbe.ProblemError) as err:
        _warp.resolve_device("gpu")
    assert err.value.key == "device" and "'auto'" in str(err.value)
    if not wp.is_cuda_available():
        with pytest.raises(gbe.ProblemError) as err:
            _warp.resolve_device("cuda")
        assert "--" not in str(err.value)  # an API error names no CLI flag


@pytest.mark.parametrize("kwargs, key", [
    ({"memory_budget": -1}, "memory_budget"),
    ({"memory_budget": "8GB"}, "memory_budget"),
    ({"memory_budget": True}, "memory_budget"),
    ({"progress": 5}, "progress"),
    ({"resume": 1}, "resume"),
    ({"until_converged": "yes"}, "until_converged"),
])
def test_solve_arguments_of_the_wrong_kind_are_one_line(pendulum_problem, kwargs, key):
    with pytest.raises(gbe.ProblemError) as info:
        gbe.solve(pendulum_problem, **kwargs)
    assert info.value.key == key


def test_a_numpy_budget_is_a_budget(pendulum_problem):
    solution = gbe.solve(pendulum_problem, memory_budget=np.int64(1 << 30))
    assert solution.memory.keep_values


def test_paths_and_device_names_of_the_wrong_kind_are_one_line(pendulum_problem, tmp_path):
    with pytest.raises(gbe.ProblemError, match="scene file's path") as info:
        gbe.load_scene(None)
    assert info.value.key == "path"
    solution = gbe.solve(pendulum_problem, keep="final")
    with pytest.raises(gbe.ProblemError, match="result file's path") as info:
        solution.save(123)
    assert info.value.key == "path" and list(tmp_path.iterdir()) == []
    for name in ("tpu", "cuda:x", "gpu0"):
        with pytest.raises(gbe.ProblemError, match="expected 'auto', 'cpu', 'cuda' or 'cuda:N'") as info:
            gbe.plan_step(pendulum_problem, name)
        assert info.value.key == "device"
    assert gbe.plan_step(pendulum_problem, "cuda:1") is not None  # a CUDA plan is planned without a GPU too


@pytest.mark.parametrize("field", ["periodic", "clamped"])
def test_per_axis_flags_must_be_true_or_false(field):
    make = lambda flags: gbe.Grid(lower=[0, 0], upper=[1, 1], points=[3, 3], **{field: flags})
    assert getattr(make([1, np.bool_(False)]), field) == (True, False)
    for bad in (["yes", "no"], [2, 0], [None, False]):
        with pytest.raises(gbe.ProblemError, match="must be true or false") as info:
            make(bad)
        assert info.value.key.startswith("states.periodic[" if field == "periodic" else "states.clamp[")


def test_a_result_file_takes_as_many_rollouts_as_it_can_read_back(pendulum_problem, tmp_path):
    """20,000 saved rollouts made a file read_result refused (60,020 arrays over its 10,000): the
    writer now holds to what the reader takes."""
    from gbe_warp.results import MAX_ROLLOUTS

    solution = gbe.solve(pendulum_problem, keep="values")
    rng = np.random.default_rng(1)
    many = solution.rollout(np.column_stack([rng.uniform(-3, 3, 3500), rng.uniform(-1.9, 1.9, 3500)]))
    solution.save(tmp_path / "many.npz", many)
    assert len(gbe.read_result(tmp_path / "many.npz")["rollouts"]) == 3500  # 10,500 arrays: refused before
    with pytest.raises(gbe.ProblemError, match=f"{MAX_ROLLOUTS + 1:,} rollouts; a result file holds at most") as info:
        solution.save(tmp_path / "too_many.npz", many[:1] * (MAX_ROLLOUTS + 1))
    assert info.value.key == "trajectories" and not (tmp_path / "too_many.npz").exists()


def test_more_listed_starts_than_a_result_file_holds_are_refused_up_front(pendulum_problem):
    from gbe_warp.problem import MAX_STARTS
    from gbe_warp.results import MAX_ROLLOUTS

    assert MAX_STARTS <= MAX_ROLLOUTS
    assert len(pendulum_problem.replace(starts=[(0.0, 0.0)] * MAX_STARTS).starts) == MAX_STARTS
    with pytest.raises(gbe.ProblemError, match="10,001 starts; at most 10,000") as info:
        pendulum_problem.replace(starts=[(0.0, 0.0)] * (MAX_STARTS + 1))
    assert info.value.key == "rollouts"
