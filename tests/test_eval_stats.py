"""Statistical checks of bootstrap intervals and paired tests (gesturegen.evaluation.stats)."""

from __future__ import annotations

import numpy as np
import pytest

from gesturegen.evaluation import stats as S


def test_bootstrap_interval_covers_the_mean_and_shrinks_with_n():
    rng = np.random.default_rng(0)
    small = rng.normal(2.0, 1.0, 20)
    large = rng.normal(2.0, 1.0, 500)
    ci_s = S.bootstrap_ci(small, seed=1)
    ci_l = S.bootstrap_ci(large, seed=1)
    for ci, v in ((ci_s, small), (ci_l, large)):
        assert ci["mean"] == pytest.approx(v.mean())
        assert ci["lo"] < ci["mean"] < ci["hi"]
    assert (ci_l["hi"] - ci_l["lo"]) < 0.5 * (ci_s["hi"] - ci_s["lo"])
    # width ≈ 2 · 1.96 · σ/√n for a normal sample
    assert ci_l["hi"] - ci_l["lo"] == pytest.approx(2 * 1.96 * large.std() / np.sqrt(500), rel=0.15)


def test_bootstrap_coverage_is_near_nominal():
    # over many samples of a known distribution, the 95 % interval covers the true mean ~95 % of the time
    rng = np.random.default_rng(2)
    hits = 0
    trials = 200
    for k in range(trials):
        ci = S.bootstrap_ci(rng.exponential(1.0, 60), n_boot=500, seed=k)
        hits += ci["lo"] <= 1.0 <= ci["hi"]
    assert 0.88 <= hits / trials <= 0.99


def test_bootstrap_is_seeded_and_drops_nan():
    v = np.array([1.0, 2.0, np.nan, 4.0, 8.0])
    a, b = S.bootstrap_ci(v, seed=3), S.bootstrap_ci(v, seed=3)
    assert a == b and a["n"] == 4 and a["mean"] == pytest.approx(3.75)
    one = S.bootstrap_ci([5.0])
    assert one["mean"] == 5.0 and np.isnan(one["lo"])
    assert S.bootstrap_ci([])["n"] == 0


def test_bootstrap_of_set_statistic():
    rng = np.random.default_rng(4)
    x = rng.normal(0.0, 1.0, 200)
    ci = S.bootstrap_ci_of(lambda idx: float(np.median(x[idx])), x.size, seed=0)
    assert ci["lo"] < ci["mean"] < ci["hi"]
    assert ci["mean"] == pytest.approx(np.median(x))


def test_paired_tests_detect_a_shift_and_not_noise():
    rng = np.random.default_rng(5)
    base = rng.normal(0.0, 1.0, 40)
    shifted = base + 0.5 + rng.normal(0.0, 0.2, 40)
    res = S.paired_tests(shifted, base)
    assert res["n"] == 40
    assert res["p_t"] < 1e-6 and res["p_wilcoxon"] < 1e-6
    assert res["mean_diff"] == pytest.approx(np.mean(shifted - base))
    assert res["cohen_dz"] == pytest.approx(np.mean(shifted - base) / np.std(shifted - base, ddof=1))
    # no true difference: p-values roughly uniform, rarely below 0.05
    small_p = sum(S.paired_tests(rng.normal(size=30), rng.normal(size=30))["p_t"] < 0.05 for _ in range(200))
    assert small_p < 25


def test_paired_tests_edge_cases():
    same = np.array([1.0, 2.0, 3.0])
    res = S.paired_tests(same, same)
    assert res["p_t"] == 1.0 and res["p_wilcoxon"] == 1.0 and res["cohen_dz"] == 0.0
    res = S.paired_tests([1.0, np.nan, 3.0, 4.0], [0.0, 1.0, np.nan, 2.5])
    assert res["n"] == 2
    with pytest.raises(ValueError, match="equal lengths"):
        S.paired_tests([1.0, 2.0], [1.0])
