"""tools/reproduce_paper.py: the paper's numbers against brute force, and the report in quick mode."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

TOOLS = Path(__file__).resolve().parents[1] / "tools"
sys.path.insert(0, str(TOOLS))

from paper import invariant_set, lemma, sqrt_problem  # noqa: E402


# ---------------------------------------------------------------- §5 sqrt problem

@pytest.mark.parametrize("T", [1, 2, 3, 5, 8, 11])
def test_sqrt_methods_equal_brute_force(T, device):
    brute = sqrt_problem.brute_force(T)
    assert brute.value == pytest.approx(sqrt_problem.cost(brute.inputs), abs=1e-15)
    ref = sqrt_problem.gbe_numpy(T)
    aug = sqrt_problem.augmentation(T)
    engine = sqrt_problem.gbe_warp_solve(T, device)
    assert ref.value == pytest.approx(brute.value, abs=1e-12)
    assert aug.value == pytest.approx(brute.value, abs=1e-12)
    assert engine.value == pytest.approx(brute.value, rel=2e-6)  # float32
    assert ref.inputs == aug.inputs == engine.inputs == brute.inputs
    assert len(engine.inputs) == T


@pytest.mark.parametrize("T", [1, 4, 7, 12, 16])
def test_sqrt_rollout_is_feasible_and_not_better_than_optimum(T):
    brute = sqrt_problem.brute_force(T)
    naive = sqrt_problem.rollout_naive(T)
    cached = sqrt_problem.rollout_cached(T)
    assert naive.inputs == cached.inputs
    assert naive.value == pytest.approx(sqrt_problem.cost(naive.inputs), abs=1e-15)
    assert naive.value >= brute.value - 1e-12
    # The rollout improves on its base policy (cost improvement).
    assert naive.value <= sqrt_problem.base_policy_cost(T) + 1e-12


def test_sqrt_brute_force_finds_a_planted_optimum():
    """Brute force and augmentation are independent of the 'all 0.5' answer: a different cost
    would be found (sanity of the enumeration order and the bit decoding)."""
    T = 6
    codes = np.arange(2**T)
    costs = [sqrt_problem.cost([1.0 if (c >> (T - 1 - t)) & 1 else 0.5 for t in range(T)]) for c in codes]
    assert min(costs) == pytest.approx(sqrt_problem.brute_force(T).value, abs=1e-15)
    assert sqrt_problem.augmentation(T).value == pytest.approx(min(costs), abs=1e-15)
    assert max(costs) > min(costs)


def test_growth_fit():
    T = np.array([10, 100, 1000, 10000])
    assert sqrt_problem.growth(T, 3e-6 * T)["slope"] == pytest.approx(1.0)
    assert sqrt_problem.growth(T, 1e-9 * T**2.0)["slope"] == pytest.approx(2.0)
    n = np.arange(5, 15)
    assert sqrt_problem.growth(n, 1e-6 * 2.0**n)["base"] == pytest.approx(2.0)
    assert sqrt_problem.log_horizons(1000) == [8, 10, 30, 100, 300, 1000]


# ---------------------------------------------------------------- §7.1 invariant set

def test_switched_dynamics_match_the_paper():
    x = np.array([[-0.5, 0.5], [1.5, 0.2]])  # first: outside the disc |x − (1, 0)| < 1, second: inside
    y = invariant_set.switched(x, np.array(0.1))
    assert y[0] == pytest.approx([-0.5, 0.6 * -0.5 - 0.1 * 0.5])
    assert y[1] == pytest.approx([0.2, 0.2 * 1.5 - 0.2 * 0.2 + 0.2**2])
    assert invariant_set.g(np.array([-0.25, 0.25]), 0) == pytest.approx(-1.5)
    assert invariant_set.g(np.array([0.75, 1.25]), 4) == pytest.approx(-1.5)


@pytest.mark.parametrize("points", [5, 9, 17])
def test_invariant_set_against_brute_force(points, device):
    us = invariant_set.inputs(3)
    sol = invariant_set.solve(points, 3, device)
    value = sol.value(0).astype(np.float64).reshape(-1)
    brute = invariant_set.brute_force_value(sol.problem.grid.nodes(), us)
    engine_in, brute_in = value < 0, brute < 0
    # Interpolation may flip nodes right at the boundary; here (and in the report) none flips.
    assert np.sum(engine_in != brute_in) <= max(1, 0.02 * value.size)
    assert np.array_equal(np.isinf(value), np.isinf(brute))
    if points == 5:
        assert not engine_in.any()  # the paper's 5×5 grid has no node inside the set


def test_invariant_set_trajectories_stay_in_A(device):
    sol = invariant_set.solve(17, 3, device)
    value = sol.value(0).astype(np.float64).reshape(-1)
    nodes = sol.problem.grid.nodes()
    starts = nodes[value < 0][:3]
    assert len(starts) == 3
    for start, tr in zip(starts, sol.rollout(starts)):
        assert tr.steps == invariant_set.HORIZON
        check = invariant_set.check_trajectory(invariant_set.exact_trajectory(start, tr.inputs))
        assert check["in_A"] and check["in_X"]


def test_brute_force_value_is_min_over_sequences():
    start = np.array([[0.55, 0.8]])
    us = invariant_set.inputs(3)
    best = math.inf
    import itertools

    for seq in itertools.product(us, repeat=4):
        x, worst, ok = start[0], invariant_set.g(start[0], 0), True
        for t, u in enumerate(seq):
            x = invariant_set.switched(x, np.asarray(u))
            ok &= bool(np.all(np.abs(x) <= 1))
            worst = max(worst, invariant_set.g(x, t + 1))
        if ok:
            best = min(best, worst)
    assert invariant_set.brute_force_value(start, us)[0] == pytest.approx(best, abs=1e-12)


# ---------------------------------------------------------------- §4 Lemma

def test_lemma_counterexample(device):
    r = lemma.run(device=device, log=lambda _: None)
    assert (r["sequences"], r["feasible"]) == (27, 8)
    assert r["unique"] and r["optimum"]["inputs"] == (1.0, -1.0, 1.0) and r["optimum"]["cost"] == -1.5
    assert r["tail"]["violated"] and r["tail"]["best"] == 0.0 and r["tail"]["optimum_tail_cost"] == 0.5
    assert r["forced_warp"]["inputs"] == r["forced_numpy"]["inputs"] == (1.0, -1.0, 0.0)
    assert r["forced_warp"]["value"] == pytest.approx(r["forced_enumerated_min"]) == -1.0
    assert r["forced_true_cost"] > r["optimum"]["cost"]
    assert r["augmented_warp"]["inputs"] == (1.0, -1.0, 1.0)
    assert r["augmented_warp"]["value"] == pytest.approx(-1.5)


# ---------------------------------------------------------------- the report

def test_report_quick(tmp_path):
    import reproduce_paper

    assert reproduce_paper.main(["--quick", "--out", str(tmp_path), "--no-figures",
                                 "--only", "sqrt", "invariant_set", "lemma"]) == 0
    text = (tmp_path / "REPORT.md").read_text(encoding="utf-8")
    for heading in ("## Summary", "## 1. Section 5", "## 4. Section 7.1", "## 5. Section 4",
                    "Which costs the GBE can and cannot solve"):
        assert heading in text
    data = json.loads((tmp_path / "results.json").read_text(encoding="utf-8"))
    assert data["meta"]["quick"] is True
    assert {"sqrt", "invariant_set", "lemma"} <= set(data["results"])


def test_report_quick_all_parts_with_figures(tmp_path):
    pytest.importorskip("matplotlib")
    import reproduce_paper

    assert reproduce_paper.main(["--quick", "--out", str(tmp_path), "--only", "dubins", "point_mass", "lemma"]) == 0
    text = (tmp_path / "REPORT.md").read_text(encoding="utf-8")
    assert "## 2. Section 6.2" in text and "## 3. Section 6.3" in text
    for name in ("dubins.png", "point_mass.png", "lemma.png", "point_mass_moving.png"):
        assert (tmp_path / name).stat().st_size > 1000
