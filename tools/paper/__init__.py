"""Reproduction of the numerical results of Jones & Peet, "A Generalization of Bellman's
Equation with Application to Path Planning, Obstacle Avoidance and Invariant Set Estimation".

One module per part of the paper; `tools/reproduce_paper.py` runs them all and writes
`docs/paper/REPORT.md`. The numeric parts need only NumPy and gbe-warp; `figures` needs
matplotlib (the `paper` extra) and is skipped with a message without it."""
