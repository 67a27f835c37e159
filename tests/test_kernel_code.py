"""The block passes' CUDA code, read without a GPU (tools/kernel_report.py: Warp's NVRTC compiles the
kernels a CUDA plan launches for sm_90): the pass kernels keep nothing in local memory, and neither
they nor the minimising pass divide by a run-time integer — the two things that bound them on a GPU
(BENCHMARKS.md runs 9–12: the grid's vectors indexed at run time, copied into every thread's local
memory; six to ten ~22-instruction divisions a node). A control kernel with both shows that the
report sees them."""

import importlib.util
import tempfile
from pathlib import Path

import pytest
import warp as wp

import gbe_warp as gbe

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("kernel_report", ROOT / "tools" / "kernel_report.py")
report = importlib.util.module_from_spec(spec)
spec.loader.exec_module(report)
from benchmarks.workloads import WORKLOADS  # noqa: E402  (kernel_report put tools/ on the path)


def _report(module) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        try:
            return report.module_report(module, Path(tmp))
        except RuntimeError as exc:  # a Warp build without NVRTC
            if "nvrtc" in str(exc).lower() or "cuda" in str(exc).lower():
                pytest.skip(f"no CUDA compiler in this Warp: {exc}")
            raise


@wp.kernel
def _control(values: wp.array(dtype=wp.float32), axes: wp.array(dtype=wp.int32), divisor: int,
             out: wp.array(dtype=wp.float32)):
    i = wp.tid()
    v = wp.vec4(values[0], values[1], values[2], values[3])
    out[i] = v[axes[i]] + float(i / divisor)  # a vector indexed at run time; an int32 division


def test_the_report_sees_local_memory_and_divisions():
    control = _report(_control.module)
    assert control["local"] > 0 and control["frame_bytes"] > 0 and control["signed_divisions"] > 0
    assert control["instructions"] > 10 and 1 <= control["registers"] <= 255


@pytest.mark.parametrize("workload, overrides", [("double_integrator_6d", {"pass_levels": False}),
                                                 ("point_mass", {}), ("point_mass_moving", {})])
def test_the_passes_cuda_code_has_no_local_memory_and_no_division(workload, overrides):
    problem = WORKLOADS[workload].problem(smoke=True)
    plan = gbe.plan_step(problem, "cuda:0", graph=False, **overrides)
    assert plan.interpolation.value == "passes"  # the point masses' CUDA default since runs 13 and 15
    found = {name: _report(module) for name, module in report.launched_kernels(problem, plan).items()
             if "gbe_block" in name}
    passes = {k: v for k, v in found.items() if "gbe_block_pass" in k or "gbe_block_pack" in k}
    minimising = {k: v for k, v in found.items() if "gbe_block_minimise" in k or "gbe_block_partial" in k}
    assert passes and minimising, sorted(found)
    for name, c in passes.items():
        assert c["instructions"] > 100 and c["local"] == 0 and c["frame_bytes"] == 0, (name, c)
        assert c["signed_divisions"] == 0 and c["divisions"] <= 1, (name, c)  # Warp's: a 2-D launch's index
    for name, c in minimising.items():
        assert c["instructions"] > 300 and c["signed_divisions"] == 0, (name, c)
