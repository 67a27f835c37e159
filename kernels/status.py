"""Trajectory status codes, written by the rollout kernels and read by every layer above."""

RAN_HORIZON, REACHED_TARGET, NO_ADMISSIBLE_INPUT, START_INFEASIBLE = 0, 1, 2, 3

STATUS_NAMES = {RAN_HORIZON: "ran the horizon", REACHED_TARGET: "reached the target",
                NO_ADMISSIBLE_INPUT: "no admissible input", START_INFEASIBLE: "start is infeasible"}

#: Warp indexes arrays and launches with int32: the most nodes (and history entries) of a solve.
MAX_INDEX = 2**31 - 1
