"""The memory plan tells the truth (issue 12, class 2): for a table of shapes, the growth of a
fresh process's peak resident memory during a CPU solve lies between the plan and 1/1.25 of it.
Before the axis tables were counted, the 1-D grid planned 71 MB and used 570 MB."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

PROBE = Path(__file__).with_name("_memory_probe.py")
#: Allocator and page granularity: what the probe's own Python objects may add to the arrays.
NOISE = 4 << 20


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="reads /proc (Linux)")
@pytest.mark.parametrize("points, inputs, static, keep", [
    ([5_000_000], 5, True, "final"),      # 1-D: the axis tables dominate (n · K · points · 20 B)
    ([2000, 2000], 2, True, "final"),     # the feasibility mask
    ([2000, 2000], 2, False, "values"),   # the cull, and V kept for every t
])
def test_measured_peak_is_within_the_plan(points, inputs, static, keep):
    proc = subprocess.run([sys.executable, str(PROBE), json.dumps([points, inputs, static, keep])],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    row = json.loads(proc.stdout.strip().splitlines()[-1])
    planned, measured = row["plan_bytes"], row["measured_bytes"]
    assert measured <= planned + NOISE, row
    assert planned <= 1.25 * measured, row


def test_a_refused_allocation_is_a_memory_budget_error(monkeypatch):
    """Where the device refuses what the plan thought would fit (another process took it), the
    solve ends in a MemoryBudgetError with the plan's figure, not Warp's RuntimeError."""
    import warp as wp

    import gbe_warp as gbe
    from gbe_warp import solver

    problem = gbe.load_scene(Path(__file__).resolve().parent.parent / "scenes" / "lqr.toml").replace(horizon=2)
    real = wp.empty

    def refuse(*args, **kwargs):
        raise RuntimeError("Failed to allocate 123 bytes on device 'cpu'")

    monkeypatch.setattr(solver.wp, "empty", refuse)
    with pytest.raises(gbe.MemoryBudgetError, match="allocation"):
        gbe.solve(problem)
    monkeypatch.setattr(solver.wp, "empty", real)
    assert gbe.solve(problem).value(0).shape == problem.grid.shape
