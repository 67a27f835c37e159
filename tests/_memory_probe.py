"""Run in a fresh interpreter by tests/test_memory_plan.py: solve one problem on the CPU and print
the memory plan and the measured growth of the process's peak resident memory."""

import json
import resource
import sys

import numpy as np

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize()


def reset_peak() -> None:
    """Linux: writing 5 to clear_refs resets the peak resident size (VmHWM), so that the
    warm-up's compilation (in-process on the CPU backend) does not count."""
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


def peak_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def problem(points, inputs, static):
    n = len(points)
    obstacles = gbe.Region(spheres=(gbe.Sphere([0.3] * n, 0.2, None if static else [0.01] * n),))
    return gbe.Problem(grid=gbe.Grid([-1.0] * n, [1.0] * n, points), inputs=gbe.input_grid([-0.1], [0.1], [inputs])
                       if n == 1 else np.eye(n)[:inputs] * 0.05, dynamics=dyn.linear(np.eye(n) * 0.99, np.eye(n)[:, :1] if n == 1 else np.eye(n)),
                       objective=obj.additive(state_weight=1.0), horizon=2, obstacles=obstacles)


points, inputs, static, keep = json.loads(sys.argv[1])
big = problem(points, inputs, static)
gbe.solve(problem([8] * len(points), inputs, static), keep=keep)  # compile and load the same kernels
reset_peak()
before = rss_bytes()
solution = gbe.solve(big, keep=keep)
value = solution.value(0)
peak = peak_bytes()
print(json.dumps({"plan_bytes": solution.memory.device_bytes, "measured_bytes": peak - before,
                  "step_plan": solution.plan.describe(), "finite": int(np.isfinite(value).sum())}))
