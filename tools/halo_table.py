"""The halo of a distributed solve for each benchmark workload (issue 18, item 4), and what
exchanging it costs next to the step by the communication model of docs/distributed.md.

The halo is measured with the solve's own kernel (kernels/halo.py) on sample layers of axis 0
(the first, the middle and the last: the moves of these workloads do not depend on x₀, so a
layer reads as far as any); the step times are the measured one-card figures of BENCHMARKS.md;
bandwidths and latencies are the links' (stated below), so the exchange column is a model.

    python3 tools/halo_table.py [--workloads dubins,point_mass,...] [--format md|json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import WORKLOADS  # noqa: E402

import gbe_warp as gbe  # noqa: E402
from gbe_warp.distributed import layer_reach  # noqa: E402
from gbe_warp.slabs import window_of  # noqa: E402

#: One-card step times (seconds) measured on an H100 (BENCHMARKS.md runs 3–5): sweep / T.
STEP_S = {"dubins": 4.64e-3 / 50, "point_mass": 6.29e-3 / 60, "point_mass_moving": 13.6e-3 / 60,
          "dubins_large": 55.3e-3 / 50, "double_integrator_6d": 45.3 / 10}
#: (bytes per second, latency in seconds) of the links a halo crosses, per direction.
LINKS = {"NVLink 4 (H100 SXM, GPU to GPU)": (300e9, 10e-6),
         "InfiniBand NDR 400 Gb/s + PCIe 5 staging": (1 / (1 / 50e9 + 2 / 25e9), 15e-6),
         "host staging, one node (PCIe 5, two copies)": (25e9 / 2, 20e-6)}


def halo(problem: gbe.Problem) -> tuple[int, int]:
    """(behind, ahead) layers: the widest reach over the sample layers, its margin included."""
    grid, plan = problem.grid, gbe.plan_step(problem, "cpu")
    points = grid.points[0]
    reaches = [step for j in sorted({0, points // 2, points - 1})
               for step in layer_reach(problem, "cpu", plan, window_of(grid, j, j + 1, 0, 0))]
    return max(r[0] for r in reaches), max(r[1] for r in reaches)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workloads", default=",".join(WORKLOADS))
    parser.add_argument("--ranks", default="2,4,8")
    parser.add_argument("--format", choices=("md", "json"), default="md")
    args = parser.parse_args(argv)
    ranks = [int(r) for r in args.ranks.split(",")]
    rows = []
    for name in args.workloads.split(","):
        problem = WORKLOADS[name].problem(False, None)
        behind, ahead = halo(problem)
        layer_bytes = 4 * problem.grid.size // problem.grid.points[0]
        halo_bytes = (behind + ahead) * layer_bytes  # an interior rank's, received per step (and sent)
        row = {"workload": name, "points": problem.grid.points, "layer_bytes": layer_bytes, "halo": [behind, ahead],
               "halo_bytes": halo_bytes, "step_s": STEP_S.get(name), "exchange_over_step": {}}
        for link, (bandwidth, latency) in LINKS.items():
            exchange = latency + halo_bytes / bandwidth
            row["exchange_over_step"][link] = {r: exchange / (row["step_s"] / r) for r in ranks} if row["step_s"] else {}
        rows.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)
    if args.format == "json":
        print(json.dumps(rows, indent=1))
        return 0
    head = "| workload | grid | halo (layers behind + ahead) | halo per rank per step | one-card step | " + \
        " | ".join(f"exchange / step, {link}, R = {','.join(map(str, ranks))}" for link in LINKS) + " |"
    print(head)
    print("|" + "---|" * (5 + len(LINKS)))
    for row in rows:
        cells = [row["workload"], "×".join(map(str, row["points"])), f"{row['halo'][0]} + {row['halo'][1]}",
                 gbe.errors.format_bytes(row["halo_bytes"]), f"{row['step_s'] * 1e3:.3g} ms"]
        for link in LINKS:
            ratios = row["exchange_over_step"][link]
            cells.append(" / ".join(f"{100 * ratios[r]:.2g} %" for r in ranks))
        print("| " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
