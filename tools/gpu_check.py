"""CPU vs GPU agreement and first timings on the paper's workloads (run on the GPU machine).

    PYTHONPATH=$PWD python3 tools/gpu_check.py --device cuda:0 [--skip-cpu] [--repeats 5]

Prints one JSON line per workload: sizes, CPU and GPU sweep times, pairs per second, and the
agreement of V(·,0) between the two devices."""

import argparse
import json
import statistics
import sys
import time

import numpy as np

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj


def random_spheres(count, seed, radius, lower, upper, velocity=0.0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        c = rng.uniform(lower, upper)
        v = rng.uniform(-velocity, velocity, len(c)) if velocity else None
        out.append(gbe.Sphere(center=c, radius=float(rng.uniform(*radius)), velocity=v))
    return tuple(out)


def dubins(points=60, inputs=100, horizon=50):
    grid = gbe.Grid([-1, -1, 0], [1, 1, 2 * np.pi], [points] * 3, periodic=[False, False, True])
    return gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [inputs]), dynamics=dyn.dubins(0.1, 1 / 6),
                       objective=obj.min_time(), horizon=horizon,
                       obstacles=gbe.Region(spheres=random_spheres(15, 3, (0.05, 0.15), [-0.8, -0.8], [0.8, 0.8])),
                       target=gbe.Region(boxes=(gbe.Box([0.5, -1], [1, -0.5]),)), name=f"dubins-{points}")


def point_mass(points=40, horizon=60, moving=False):
    grid = gbe.Grid([-1] * 3, [1] * 3, [points] * 3)
    spheres = random_spheres(35, 5, (0.05, 0.15), [-0.9] * 3, [0.9] * 3, velocity=0.01 if moving else 0.0)
    return gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.05] * 3, [0.05] * 3, [5] * 3), dynamics=dyn.integrator(3),
                       objective=obj.min_time(), horizon=horizon, obstacles=gbe.Region(spheres=spheres),
                       target=gbe.Region(boxes=(gbe.Box([0.5, -1, -1], [1, -0.5, -0.5]),)),
                       name="point-mass-moving" if moving else "point-mass")


def double_integrator_6d(points=32, horizon=10):
    dt = 0.25
    I3 = np.eye(3)
    A = np.block([[I3, dt * I3], [np.zeros((3, 3)), I3]])
    B = np.vstack([0.5 * dt * dt * I3, dt * I3])
    grid = gbe.Grid([-1, -1, -1, -1, -1, -1], [1, 1, 1, 1, 1, 1], [points] * 6)
    return gbe.Problem(grid=grid, inputs=gbe.input_grid([-1] * 3, [1] * 3, [3] * 3), dynamics=dyn.linear(A, B),
                       objective=obj.min_time(), horizon=horizon,
                       target=gbe.Region(boxes=(gbe.Box([-0.2] * 3, [0.2] * 3),)), name="double-integrator-6d")


def time_sweeps(problem, device, repeats, keep="final"):
    gbe.solve(problem, device=device, keep=keep)
    runs = [gbe.solve(problem, device=device, keep=keep) for _ in range(repeats)]
    return statistics.median(s.timings["sweep_s"] for s in runs), runs[-1]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skip-cpu", action="store_true")
    ap.add_argument("--only", default="")
    ap.add_argument("--ablation", action="store_true", help="also time the kernel without hoisting/culling")
    args = ap.parse_args(argv)
    cases = {
        "dubins": (dubins, True), "point_mass": (point_mass, True),
        "point_mass_moving": (lambda: point_mass(moving=True), True),
        "dubins_128": (lambda: dubins(points=128), False), "double_integrator_6d": (double_integrator_6d, False),
    }
    for name, (make, compare) in cases.items():
        if args.only and name not in args.only.split(","):
            continue
        problem = make()
        pairs = problem.grid.size * problem.input_count * problem.horizon
        wall = time.perf_counter()
        gpu_s, gpu = time_sweeps(problem, args.device, args.repeats)
        row = {"workload": name, "nodes": problem.grid.size, "inputs": problem.input_count, "T": problem.horizon,
               "gpu_sweep_s": gpu_s, "gpu_step_ms": 1e3 * gpu_s / problem.horizon, "gpu_pairs_per_s": pairs / gpu_s,
               "gpu_device_bytes": gpu.plan.device_bytes, "wall_s": time.perf_counter() - wall}
        if args.ablation and compare:
            import gbe_warp.solver as solver

            original = solver.kernel_flags
            solver.kernel_flags = lambda p: {"free_axes": 0, "hoist_obstacles": False, "cull_obstacles": False}
            try:
                plain_s, _ = time_sweeps(problem, args.device, args.repeats)
            finally:
                solver.kernel_flags = original
            row.update(plain_sweep_s=plain_s, plain_pairs_per_s=pairs / plain_s)
        if compare and not args.skip_cpu:
            cpu = gbe.solve(problem, device="cpu", keep="final")
            a, b = gpu.value(0).astype(np.float64), cpu.value(0).astype(np.float64)
            fin = np.isfinite(a) & np.isfinite(b)
            row.update(cpu_sweep_s=cpu.timings["sweep_s"], cpu_pairs_per_s=pairs / cpu.timings["sweep_s"],
                       max_abs_diff=float(np.max(np.abs(a[fin] - b[fin]))) if fin.any() else 0.0,
                       differing_nodes=int(np.sum(a != b)), infeasible_mismatch=int(np.sum(np.isinf(a) != np.isinf(b))),
                       speedup_vs_warp_cpu=cpu.timings["sweep_s"] / gpu_s)
            if name != "point_mass_moving" and problem.objective.kind == "min_time":
                with_values = gbe.solve(problem, device=args.device)
                row["rollouts"] = [t.steps for t in with_values.rollout(problem.grid.nodes()[[0]]) ]
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
