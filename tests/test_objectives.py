"""kernels/objectives.py: the (stage, terminal, empty) `wp.func`s of every built-in objective
kind, run by a small kernel (tests/_unit_kernels.py) on arrays of (x, u, w, t, z, in_target,
levels = (g, l, a)) with the parameters of real `Objective`s (`Objective.kernel_params`), against float64
NumPy formulas written from gbe_warp/objectives.py's table:

    additive           φ_t = ℓ(x,u) + z                 φ_T = ℓ_T(x)
    max                φ_t = max(g_t(x), z)             φ_T = g_T(x)
    reach              φ_t = min(l(x), z)               φ_T = l(x)
    avoid              φ_t = max(a(x), z)               φ_T = a(x)
    reach_avoid        φ_t = max(a, min(l, z))          φ_T = max(l, a)
    min_time           φ_t = t if x ∈ S else z          φ_T = T
    stopped_additive   φ_t = ℓ(x,u) + (1 − p(x)) z      φ_T = ℓ_T(x) p_T
    expectation        φ_t = e^{ℓ(1+w)} z               φ_T = e^{ℓ_T(1+w)}   (the game averages over w)
    sqrt               φ_t = sqrt(Σx + Σu + z)          φ_T = sqrt(Σx)     (clamped at 0)

with ℓ(x,u) = step + Σ q_i (x_i − r_i)² + Σ ρ_j u_j², ℓ_T(x) = Σ qf_i (x_i − r_i)², p(x) the stop
probability in / outside the target; where Γ(x, t) is empty V is +inf (no value), for min_time t
on the target and 2^30 steps elsewhere (a dead end, reported as the cap T: Objective.reported). And each φ_t is non-decreasing in z, as the GBE
requires."""

import numpy as np
import pytest
import warp as wp

from gbe_warp import objectives as obj
from gbe_warp.kernels.objectives import objective_funcs
from gbe_warp.kernels.types import input_type, state_type

import _unit_kernels as uk

HORIZON = 17


def quadratic(rng, n: int, m: int) -> dict:
    """ℓ's numbers, all different, so that a slot read from the wrong place shows."""
    return dict(step_cost=float(rng.uniform(0.1, 1.0)), state_weight=rng.uniform(0.1, 1.0, n).tolist(),
                input_weight=rng.uniform(0.1, 1.0, m).tolist(), terminal_weight=rng.uniform(0.1, 2.0, n).tolist(),
                reference=rng.uniform(-0.5, 0.5, n).tolist())


def make_objective(kind: str, n: int, m: int) -> obj.Objective:
    rng = np.random.default_rng([n, m, obj.KINDS.index(kind)])
    if kind == "additive":
        return obj.additive(discount=0.9, **quadratic(rng, n, m))
    if kind == "max":
        return obj.max_invariant()
    if kind == "min_time":
        return obj.min_time()
    if kind == "stopped_additive":
        return obj.stopped_additive(stop_in_target=0.7, stop_elsewhere=0.15, terminal_probability=0.4,
                                    **quadratic(rng, n, m))
    if kind == "expectation":
        return obj.expectation([-0.5, 0.1, 0.6], [0.2, 0.5, 0.3], **quadratic(rng, n, m))
    if kind == "sqrt":
        return obj.sqrt()
    if kind in ("reach", "avoid", "reach_avoid"):
        return getattr(obj, kind)()
    raise KeyError(kind)


def _vector(value, size: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, np.float64), (size,))


def reference(objective: obj.Objective, x, u, w, t, z, in_target, levels):
    """float64 (stage, terminal, empty) per sample, from the table above and the options."""
    kind, o = objective.kind, objective.options
    n, m = x.shape[1], u.shape[1]
    x, u, w, z, levels = (a.astype(np.float64) for a in (x, u, w, z, levels))
    keep_in, l, a = levels.T
    target = in_target != 0
    inf = np.full(len(z), np.inf)
    if kind in ("additive", "stopped_additive", "expectation"):
        r = _vector(o["reference"], n)
        ell = o["step_cost"] + ((x - r) ** 2) @ _vector(o["state_weight"], n) + (u**2) @ _vector(o["input_weight"], m)
        ell_T = ((x - r) ** 2) @ _vector(o["terminal_weight"], n)
    if kind == "additive":
        return ell + o.get("discount", 1.0) * z, ell_T, inf
    if kind == "max":
        return np.maximum(keep_in, z), keep_in, inf
    if kind == "min_time":
        return np.where(target, t, z), np.full(len(z), float(HORIZON)), np.where(target, t, 2.0**30)
    if kind == "stopped_additive":
        p = np.where(target, o["stop_in_target"], o["stop_elsewhere"])
        return ell + (1.0 - p) * z, ell_T * o["terminal_probability"], inf
    if kind == "expectation":
        return np.exp(ell * (1.0 + w)) * z, np.exp(ell_T * (1.0 + w)), inf
    if kind == "reach":
        return np.minimum(l, z), l, inf
    if kind == "avoid":
        return np.maximum(a, z), a, inf
    if kind == "reach_avoid":
        return np.maximum(a, np.minimum(l, z)), np.maximum(l, a), inf
    if kind == "sqrt":
        return (np.sqrt(np.maximum(x.sum(axis=1) + u.sum(axis=1) + z, 0.0)), np.sqrt(np.maximum(x.sum(axis=1), 0.0)),
                inf)
    raise KeyError(kind)


#: float32 against float64: exact for max and min_time (a choice, no arithmetic), else relative.
TOLERANCE = {"additive": 1e-5, "max": 0.0, "min_time": 0.0, "stopped_additive": 1e-5, "expectation": 3e-5,
             "sqrt": 1e-5, "reach": 0.0, "avoid": 0.0, "reach_avoid": 0.0}


def samples(rng, n: int, m: int, count: int):
    x = rng.uniform(-1.5, 1.5, (count, n)).astype(np.float32)
    u = rng.uniform(-1.0, 1.0, (count, m)).astype(np.float32)
    t = rng.integers(0, HORIZON, count).astype(np.int32)
    z = rng.uniform(-3.0, 3.0, count).astype(np.float32)
    in_target = rng.integers(0, 2, count).astype(np.int32)
    levels = rng.standard_normal((count, 3)).astype(np.float32)
    w = rng.choice(np.float32([-0.5, 0.1, 0.6]), count)
    return x, u, w, t, z, in_target, levels


def run(device, objective, n, m, x, u, w, t, z, in_target, levels) -> np.ndarray:
    """(stage, terminal, empty) per sample, shape (count, 3); terminal evaluated at t = HORIZON."""
    kernel = uk.objective_kernels()[(n, m)]
    params = objective.kernel_params(n, m, HORIZON)
    (values,) = uk.launch(kernel, device, [obj.KINDS.index(objective.kind), (params, wp.float32), HORIZON,
                                           (x, state_type(n)), (u, input_type(m)), (w, wp.float32), (t, wp.int32),
                                           (z, wp.float32), (in_target, wp.int32), (levels, wp.vec3)],
                          [(wp.vec3, len(z))])
    return values


@pytest.mark.parametrize("n, m", uk.OBJECTIVE_DIMS)
@pytest.mark.parametrize("kind", obj.KINDS)
def test_maps_match_the_formulas(device, kind, n, m):
    objective = make_objective(kind, n, m)
    rng = np.random.default_rng([n, m, 7])
    data = samples(rng, n, m, 256)
    got = run(device, objective, n, m, *data)
    want = reference(objective, *data)
    tol = TOLERANCE[kind]
    for name, column, expected in zip(("stage", "terminal", "empty"), got.T, want):
        if tol == 0.0 or name == "empty":
            np.testing.assert_array_equal(column, expected, err_msg=name)
        else:
            np.testing.assert_allclose(column, expected, rtol=tol, atol=tol, err_msg=name)


@pytest.mark.parametrize("n, m", uk.OBJECTIVE_DIMS)
def test_every_stage_map_is_non_decreasing_in_z(device, n, m):
    """For random (x, u, t, in_target, g), φ_t(x, u, z) over sorted z in [-5, 5]: no step down,
    and a step up somewhere (z is read)."""
    rng = np.random.default_rng([n, m, 8])
    contexts, steps = 32, 41
    x, u, w, t, _, in_target, levels = (np.repeat(a, steps, axis=0) for a in samples(rng, n, m, contexts))
    z = np.tile(np.sort(np.concatenate([[-5.0, 0.0, 5.0], rng.uniform(-5, 5, steps - 3)])), contexts).astype(np.float32)
    for kind in obj.KINDS:
        stage = run(device, make_objective(kind, n, m), n, m, x, u, w, t, z, in_target, levels)[:, 0]
        step = np.diff(stage.reshape(contexts, steps).astype(np.float64), axis=1)
        assert np.all(step >= 0.0), kind
        assert np.any(step > 0.0), kind


@pytest.mark.parametrize("kind", obj.KINDS)
def test_parameter_layout_sizes(kind):
    """The kernel reads params = [step, q(n), ρ(m), qf(n), r(n), extra...]: the Objective writes
    as many numbers as the funcs' layout has slots (kernels/objectives.py docstring)."""
    n, m = 3, 2
    params = make_objective(kind, n, m).kernel_params(n, m, HORIZON)
    quadratic_slots = 1 + 3 * n + m
    expected = {"additive": quadratic_slots + 1, "stopped_additive": quadratic_slots + 3,
                "expectation": quadratic_slots, "min_time": 1, "max": 1, "sqrt": 1, "reach": 1, "avoid": 1,
                "reach_avoid": 1}[kind]
    assert params.dtype == np.float32 and params.shape == (expected,)


def test_objective_funcs_are_cached_and_reject_unknown_kinds():
    assert objective_funcs("additive", 2, 1) is objective_funcs("additive", 2, 1)
    assert obj.additive().funcs(2, 1) is objective_funcs("additive", 2, 1, 0) is objective_funcs("additive", 2, 1, 1)
    with pytest.raises(KeyError):
        objective_funcs("no_such_kind", 2, 1)
