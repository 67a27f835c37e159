#!/usr/bin/env python3
"""The mesh scene's sweep next to the same scene with analytic shapes (issue 15's bench): the
bundled warehouse (scenes/warehouse.stl: 360 faces, tested by the mesh BVH's winding number)
against its parts as 6 boxes and 3 discs (the pillars: 2-coordinate spheres, full height), the
same grid, inputs and horizon. Median sweep of `--repeats` solves after a warm-up, and how many
nodes' V(·, 0) differ (the pillars are 24-gons in the mesh, circles as discs).

    PYTHONPATH=/tmp/site:$PWD python3 tools/bench_meshes.py --device cuda:0 [--points 81,65,25]

Imports only numpy, warp and gbe_warp (no trimesh: the mesh is read with numpy from the STL)."""

import argparse
import json
import statistics
import struct
from pathlib import Path

import numpy as np

import gbe_warp as gbe

SCENES = Path(__file__).resolve().parent.parent / "scenes"
#: The warehouse's parts (scenes/warehouse.toml), as analytic shapes.
BOXES = [([4.8, -0.5, -0.5], [5.2, 3.5, 3.5]), ([4.8, 4.5, -0.5], [5.2, 8.5, 3.5]), ([4.8, 3.5, 2.2], [5.2, 4.5, 3.5]),
         ([1, 1.5, -0.5], [4, 2.0, 2.5]), ([1, 5.5, -0.5], [4, 6.0, 2.5]), ([1.5, 3.6, -0.5], [3.5, 4.4, 1.2])]
DISCS = [([7.0, 2.2], 0.35), ([7.0, 5.8], 0.35), ([8.2, 4.0], 0.3)]


def read_binary_stl(path: Path) -> tuple[np.ndarray, np.ndarray]:
    data = path.read_bytes()
    count = struct.unpack_from("<I", data, 80)[0]
    record = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    tri = np.frombuffer(data, dtype=record, count=count, offset=84)
    vertices = tri["v"].reshape(-1, 3).astype(np.float64)
    return vertices, np.arange(len(vertices)).reshape(-1, 3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--points", default="81,65,25")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    scene = gbe.load_scene(SCENES / "warehouse.toml") if _has_trimesh() else None
    vertices, faces = read_binary_stl(SCENES / "warehouse.stl")
    mesh = gbe.Mesh(vertices, faces)
    base = scene or _warehouse_without_trimesh(mesh)
    points = [int(p) for p in args.points.split(",")]
    g = base.grid
    grid = gbe.Grid(g.lower, g.upper, points, g.periodic, g.clamped)
    analytic = gbe.Region(boxes=tuple(gbe.Box(lo, hi) for lo, hi in BOXES),
                          spheres=tuple(gbe.Sphere(c, r) for c, r in DISCS))
    results = {}
    for label, obstacles in (("mesh", gbe.Region(meshes=(mesh,))), ("boxes and discs", analytic)):
        problem = base.replace(grid=grid, obstacles=obstacles)
        gbe.solve(problem.with_horizon(1), device=args.device, keep="final")
        sweeps = []
        for _ in range(args.repeats):
            solution = gbe.solve(problem, device=args.device, keep="final")
            sweeps.append(solution.timings["sweep_s"])
        results[label] = solution.value(0)
        print(json.dumps({"workload": f"warehouse {'x'.join(map(str, points))}", "obstacles": label,
                          "horizon": problem.horizon, "inputs": problem.input_count, "device": solution.device,
                          "sweep_s": round(statistics.median(sweeps), 4), "plan": solution.plan.describe()}), flush=True)
    differ = int(np.count_nonzero(results["mesh"] != results["boxes and discs"]))
    print(json.dumps({"nodes_differing": differ, "nodes": grid.size}))


def _has_trimesh() -> bool:
    try:
        import trimesh  # noqa: F401
    except ImportError:
        return False
    return True


def _warehouse_without_trimesh(mesh) -> gbe.Problem:
    """The scene's problem built by hand where trimesh (its mesh loader) is not installed."""
    import tomllib

    data = tomllib.loads((SCENES / "warehouse.toml").read_text())
    data["obstacles"] = {}
    from gbe_warp.scene import scene_from_dict

    problem = scene_from_dict(data, SCENES / "warehouse.toml")
    return problem.replace(obstacles=gbe.Region(meshes=(mesh,)))


if __name__ == "__main__":
    main()
