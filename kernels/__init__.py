"""Hand-written Warp kernels of gbe-warp (installed as `gbe_warp.kernels`).

One module, one job: `plan` (the StepPlan the factories are keyed on), `step` (the GBE step,
terminal and mask kernels), `input_search` (the minimisation, assembled from `moves`,
`obstacle_tests`, `interpolation` and the objective's `stage`), `tables` (what is tabulated
ahead of a step), `rollout`, `regions` (the registered shapes in one table), `geometry` (grid
nodes), `objectives` and `dynamics` (built-in `wp.func`s), `types`/`scene` (structs).

Kernels are built by factories keyed on structure (dimensions, the problem's `wp.func`s, the
plan), never on numbers, so a new scene with new numbers reuses a compiled kernel. This package
imports nothing from the layers above it but the shape registry (gbe_warp/shapes); import its
modules directly (this file imports none, so that importing one kernel module stays cheap)."""
