"""Obstacle, target and keep-in masks over the grid nodes, made by a kernel for one time step
at a time (moving shapes: one call per t; nothing is stored for every t)."""

from __future__ import annotations

import numpy as np
import warp as wp

from . import _warp
from .errors import ProblemError
from .problem import Problem

REGIONS = ("obstacles", "target", "keep_in")


def region_mask(problem: Problem, region: str = "obstacles", t: int = 0, device: str = "cpu") -> np.ndarray:
    """Boolean array shaped like the grid: True on nodes strictly inside `region` at time t."""
    from .kernels import build_node_mask_kernel
    from .solver import MAX_NODES

    if region not in REGIONS:
        raise ProblemError("region", f"expected one of {', '.join(REGIONS)}, got {region!r}")
    if problem.grid.size > MAX_NODES:
        raise ProblemError("states.points", f"the grid has {problem.grid.size} nodes; at most {MAX_NODES} are supported")
    device = _warp.resolve_device(device)
    n = problem.state_dim
    mask = wp.zeros(problem.grid.size, dtype=wp.uint8, device=device)
    wp.launch(
        build_node_mask_kernel(n),
        dim=problem.grid.size,
        inputs=[mask, int(t), _warp.grid_args(problem.grid), _warp.region_args(getattr(problem, region), n, device)],
        device=device,
    )
    return mask.numpy().astype(bool).reshape(problem.grid.shape)
