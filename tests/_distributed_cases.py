"""Problems a distributed solve is checked on, shared by the in-process ranks of
test_distributed.py and the MPI ranks of test_mpi.py (one kernel structure each, compiled once
for both): the slab solve must be bit-identical to the one-process solve of the same plan."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def _smaller(problem: gbe.Problem, points, horizon: int) -> gbe.Problem:
    grid = dataclasses.replace(problem.grid, points=tuple(points))
    return dataclasses.replace(problem, grid=grid, horizon=horizon)


def dubins() -> gbe.Problem:
    """The bundled Dubins scene (periodic heading, clamped walls, discs), 17 × 12 × 16 nodes."""
    return _smaller(gbe.load_scene(SCENES / "dubins.toml"), (17, 12, 16), 6)


def point_mass_moving() -> gbe.Problem:
    """The bundled point mass among 35 moving spheres, 15 × 9 × 8 nodes (an odd axis 0: uneven slabs)."""
    return _smaller(gbe.load_scene(SCENES / "point_mass_moving.toml"), (15, 9, 8), 5)


def point_mass() -> gbe.Problem:
    """The bundled point mass among 35 static spheres, 15 × 9 × 8 nodes: the stencil's mask, built
    from the axis tables at each window's nodes."""
    return _smaller(gbe.load_scene(SCENES / "point_mass.toml"), (15, 9, 8), 5)


def double_integrator_4d() -> gbe.Problem:
    """Two double integrators (x, y, vx, vy), min time to a box around the origin, 4-D."""
    return gbe.Problem(grid=gbe.Grid([-1, -1, -1, -1], [1, 1, 1, 1], [9, 7, 7, 5]),
                       inputs=gbe.input_grid([-1, -1], [1, 1], [3, 3]), dynamics=dyn.double_integrator(2, dt=0.2),
                       objective=obj.min_time(), horizon=5,
                       target=gbe.Region(boxes=(gbe.Box([-0.3] * 4, [0.3] * 4),)),
                       obstacles=gbe.Region(spheres=(gbe.Sphere([0.5, 0.5], 0.3),)), starts=((-0.8, 0.6, 0.0, 0.0),))


def double_integrator_wrap() -> gbe.Problem:
    """Two double integrators on a periodic axis 0 (a ring track), 5 × 3 inputs: the block passes
    take axis 0's block last, in the minimising pass."""
    return gbe.Problem(grid=gbe.Grid([-1, -1, -1, -1], [1, 1, 1, 1], [10, 6, 7, 5], periodic=[True, False, False, False]),
                       inputs=gbe.input_grid([-1, -1], [1, 1], [5, 3]), dynamics=dyn.double_integrator(2, dt=0.3),
                       objective=obj.additive(step_cost=0.1, state_weight=[0.0, 1.0, 0.5, 0.5]), horizon=4,
                       obstacles=gbe.Region(spheres=(gbe.Sphere([0.6, 0.2], 0.3),)))


def double_integrator_6d() -> gbe.Problem:
    """Three double integrators, 6-D, a quadratic cost (no obstacles)."""
    return gbe.Problem(grid=gbe.Grid([-1] * 6, [1] * 6, [7, 4, 4, 4, 4, 4]),
                       inputs=gbe.input_grid([-1] * 3, [1] * 3, [3, 3, 3]), dynamics=dyn.double_integrator(3, dt=0.3),
                       objective=obj.additive(step_cost=0.1, state_weight=1.0), horizon=3)


def drift_line() -> gbe.Problem:
    """A 1-D drift of up to 2.5 cells a step on 11 nodes: with 2 ranks or more the halo is wider
    than a slab; the layer cache and input runs read axis 0 itself."""
    return gbe.Problem(grid=gbe.Grid([-1], [1], [11]), inputs=gbe.input_grid([-1], [1], [9]),
                       dynamics=dyn.linear(np.array([[1.02]]), np.array([[0.5]])), horizon=5,
                       objective=obj.additive(step_cost=0.1, state_weight=1.0, terminal_weight=2.0, reference=0.2))


def drift_short() -> gbe.Problem:
    """The drift on 5 nodes: on 2 ranks (slabs of 3 and 2 layers) a halo of 3 layers is wider
    than the second slab."""
    return dataclasses.replace(drift_line(), grid=gbe.Grid([-1], [1], [5]))


def ring() -> gbe.Problem:
    """A periodic axis 0 (its windows wrap round) with a moving disc on it, axis 1 bounded."""
    return gbe.Problem(grid=gbe.Grid([0, -1], [1, 1], [12, 9], periodic=[True, False]),
                       inputs=gbe.input_grid([-1], [1], [7]),
                       dynamics=dyn.linear(np.array([[1.0, 0.3], [0.0, 0.9]]), np.array([[0.1], [0.3]])),
                       objective=obj.additive(step_cost=0.2, state_weight=[0.5, 1.0]), horizon=5,
                       obstacles=gbe.Region(spheres=(gbe.Sphere([0.3], 0.12, velocity=[0.05]),)))


def air3d() -> gbe.Problem:
    """The bundled Air3D pursuit-evasion game (a worst-case disturbance), 13 × 11 × 10 nodes."""
    return _smaller(gbe.load_scene(SCENES / "air3d.toml"), (13, 11, 10), 4)


def pendulum_converge() -> gbe.Problem:
    """The bundled pendulum, iterated to its fixed point: θ (periodic) is axis 0, 24 × 17 nodes."""
    return _smaller(gbe.load_scene(SCENES / "pendulum.toml"), (24, 17), 1)


def drift_discounted() -> gbe.Problem:
    """The drift with a discounted additive cost, iterated until ‖ΔV‖∞ <= tol."""
    return drift_line().replace(objective=obj.additive(step_cost=0.1, state_weight=1.0, discount=0.9),
                                convergence=gbe.Convergence(tol=1e-5, max_steps=400))


def drift_varying() -> gbe.Problem:
    """x + u·(1 + 0.3 t) on 41 nodes (tests/_funcs.py): the step at t reads 5 to 11 cells away, so
    each step's exchange sends fewer layers than the window (sized for the widest step) holds."""
    from _funcs import drifting_integrator

    return gbe.Problem(grid=gbe.Grid([-1], [1], [41]), inputs=gbe.input_grid([-0.2], [0.2], [5]),
                       dynamics=dyn.custom(drifting_integrator, 1, 1, params=[0.3], separable_axes=(0,)),
                       objective=obj.additive(state_weight=1.0, input_weight=0.5), horizon=6,
                       obstacles=gbe.Region(spheres=(gbe.Sphere([0.3], 0.1),)), starts=((-0.7,), (0.9,)))


CASES = {"dubins": dubins, "point_mass": point_mass, "point_mass_moving": point_mass_moving, "double_integrator_4d": double_integrator_4d,
         "double_integrator_wrap": double_integrator_wrap,
         "double_integrator_6d": double_integrator_6d, "drift_line": drift_line, "drift_short": drift_short,
         "ring": ring, "air3d": air3d, "pendulum_converge": pendulum_converge,
         "drift_discounted": drift_discounted, "drift_varying": drift_varying}


def same_solution(one: gbe.Solution, many: gbe.Solution) -> list[str]:
    """What differs between two solutions of one problem (nothing: []), bit for bit."""
    problem, diffs = one.problem, []
    if (one.keeps_values, one.keeps_policy) != (many.keeps_values, many.keeps_policy):
        diffs.append(f"kept {one.memory} vs {many.memory}")
    if one.converged != many.converged or one.problem.horizon != many.problem.horizon:
        diffs.append(f"converged {one.converged} vs {many.converged}")
    for name in ("values", "policy_indices"):
        a, b = getattr(one, name).numpy(), getattr(many, name).numpy()
        if a.shape != b.shape or not np.array_equal(a, b):
            diffs.append(name)
    if problem.starts and (one.keeps_values or one.keeps_policy):  # a rollout needs one or the other
        for k, (p, q) in enumerate(zip(one.rollout(problem.starts), many.rollout(problem.starts))):
            if not (np.array_equal(p.states, q.states) and np.array_equal(p.input_indices, q.input_indices)):
                diffs.append(f"rollout {k}")
    return diffs
