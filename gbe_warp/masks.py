"""Obstacle, target and keep-in masks over the grid nodes, made by a kernel for one time step
at a time (moving shapes: one call per t; nothing is stored for every t)."""

from __future__ import annotations

import numpy as np
import warp as wp

from . import _warp
from .args import grid_args, region_args
from .kernels.status import MAX_INDEX
from .errors import ProblemError
from .problem import Problem

REGIONS = ("obstacles", "target", "keep_in")


def region_mask(problem: Problem, region: str = "obstacles", t: int = 0, device: str = "auto") -> np.ndarray:
    """Boolean array shaped like the grid: True on nodes strictly inside `region` at time t."""
    from .kernels.step import build_node_mask_kernel

    if region not in REGIONS:
        raise ProblemError("region", f"expected one of {', '.join(REGIONS)}, got {region!r}")
    if problem.grid.size > MAX_INDEX:
        raise ProblemError("states.points", f"the grid has {problem.grid.size} nodes; at most {MAX_INDEX} are supported")
    device = _warp.resolve_device(device)
    n = problem.state_dim
    mask = wp.zeros(problem.grid.size, dtype=wp.uint8, device=device)
    wp.launch(
        build_node_mask_kernel(n, any(s.reads_meshes for s in getattr(problem, region).shapes)),
        dim=problem.grid.size,
        inputs=[mask, int(t), grid_args(problem.grid), region_args(getattr(problem, region), n, device)],
        device=device,
    )
    return mask.numpy().astype(bool).reshape(problem.grid.shape)
