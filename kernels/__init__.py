"""Hand-written Warp kernels of gbe-warp (installed as `gbe_warp.kernels`).

Kernels are built by factories keyed on structure (dimensions, the problem's `wp.func`s,
flags), never on numbers, so a new scene with new numbers reuses a compiled kernel.
This package never imports the CLI, scene or viewer layers."""

from .types import Regions, grid_struct, index_type, input_type, state_type
from .sweep import (
    build_axis_table_kernel,
    build_feasible_mask_kernel,
    build_input_runs_kernel,
    build_node_mask_kernel,
    build_split_step_kernels,
    build_step_kernel,
    build_terminal_kernel,
)
from .rollout import build_policy_rollout_kernel, build_rollout_kernel

__all__ = [
    "Regions",
    "grid_struct",
    "index_type",
    "input_type",
    "state_type",
    "build_step_kernel",
    "build_axis_table_kernel",
    "build_feasible_mask_kernel",
    "build_input_runs_kernel",
    "build_split_step_kernels",
    "build_terminal_kernel",
    "build_node_mask_kernel",
    "build_rollout_kernel",
    "build_policy_rollout_kernel",
]
