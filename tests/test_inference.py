"""The claims' statistics (``barc_bench.benchmark.inference``) against textbook values and reference
implementations: rliable's probability of improvement and performance profile, statsmodels' Kaplan-Meier,
log-rank and McNemar tests."""

import numpy as np
import pytest

from barc_bench.benchmark import inference as inf


def test_clopper_pearson_matches_the_exact_binomial_tables():
    lo, hi = inf.clopper_pearson(4, 5)
    assert (round(lo, 4), round(hi, 4)) == (0.2836, 0.9949)
    assert inf.clopper_pearson(0, 5) == (0.0, pytest.approx(1 - 0.025 ** (1 / 5)))  # (1 - hi)^5 = 0.025
    assert inf.clopper_pearson(5, 5) == (pytest.approx(0.025 ** (1 / 5)), 1.0)
    with pytest.raises(ValueError, match="0 <= k <= n"):
        inf.clopper_pearson(6, 5)


def test_fisher_and_its_power_are_exact():
    assert inf.fisher(4, 5, 5, 5) == 1.0
    assert inf.fisher(1, 5, 5, 5) == pytest.approx(1 / 21)  # the hypergeometric tail of the 2x2 table
    # against 5/5, five seeds reject only at 0 or 1 successes: P(k <= 1) at a true rate of 0.5 is 6/32
    assert inf.fisher_power(5, 5, 5, 0.5) == pytest.approx(6 / 32)
    assert inf.fisher_power(30, 5, 5, 0.2) > 0.99


def test_count_verdicts_say_which_of_the_three_and_why():
    assert inf.count_verdict(0, 5, 5, 5).word == "inconsistent"
    four = inf.count_verdict(4, 5, 5, 5)
    assert four.word == "inconclusive" and "power 0.19" in four.test and "p = 1.00" in four.test
    assert inf.count_verdict(1, 5, 5, 5).test.startswith("Fisher p = 0.048")  # never printed as 0.05
    assert inf.count_verdict(30, 30, 5, 5, p_alt=0.2).word == "consistent"


def test_range_verdicts():
    assert inf.range_verdict(0.5, 0.7, 0.2, 0.4, 0.1).word == "inconsistent"
    assert inf.range_verdict(0.15, 0.45, 0.2, 0.4, 0.1).word == "consistent"
    assert inf.range_verdict(0.1, 0.6, 0.2, 0.4, 0.1).word == "inconclusive"


def test_holm_adjusts_in_the_given_order():
    assert inf.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert inf.holm([0.5]) == [0.5]


def test_ordering_power_grows_with_seeds_and_keeps_its_level():
    assert inf.ordering_power(3, 3, 0.9) < inf.ordering_power(5, 5, 0.9) < inf.ordering_power(10, 10, 0.9)
    assert 0.02 < inf.ordering_power(10, 10, 0.5) < 0.08  # no effect: rejects at about the 5 % level
    assert inf.ordering_power(5, 5, 0.9) == inf.ordering_power(5, 5, 0.9)  # a fixed seed: the same every time


def test_probability_of_improvement_and_profiles_match_rliable():
    from rliable import metrics

    rng = np.random.default_rng(0)
    x, y = rng.uniform(size=7).round(1), rng.uniform(size=5).round(1)  # rounded: ties count half
    assert inf.probability_of_improvement(x, y) == pytest.approx(
        metrics.probability_of_improvement(x[:, None], y[:, None])
    )
    taus = np.linspace(0, 1, 11)
    from rliable import library

    ref = library.create_performance_profile({"m": x[:, None]}, taus, reps=1)[0]["m"]
    np.testing.assert_allclose(inf.performance_profile(x, taus), ref)


def test_kaplan_meier_and_log_rank_match_statsmodels():
    from statsmodels.duration.survfunc import SurvfuncRight, survdiff

    a_t, a_e = [9, 30, 16, 11, 8, 30, 12], [1, 0, 1, 1, 1, 0, 1]
    b_t, b_e = [20, 30, 30, 25, 14, 30], [1, 0, 0, 1, 1, 0]
    steps, surv = inf.kaplan_meier(a_t, a_e)
    ref = SurvfuncRight(np.array(a_t, float), np.array(a_e))
    np.testing.assert_allclose(steps[1:], ref.surv_times)
    np.testing.assert_allclose(surv[1:], ref.surv_prob)
    _, p_ref = survdiff(np.array(a_t + b_t, float), np.array(a_e + b_e), np.array([0] * 7 + [1] * 6))
    assert inf.log_rank([a_t, b_t], [a_e, b_e]) == pytest.approx(p_ref)
    assert inf.log_rank([[30, 30], [30, 30]], [[0, 0], [0, 0]]) == 1.0  # nothing solved: nothing to tell


def test_paired_tests_match_statsmodels_and_the_exact_tables():
    from statsmodels.stats.contingency_tables import mcnemar

    for only_a, only_b in [(6, 0), (4, 1), (2, 7), (3, 3)]:
        table = [[2, only_a], [only_b, 5]]  # the concordant cells do not enter the test
        assert inf.mcnemar_exact(only_a, only_b) == pytest.approx(mcnemar(table, exact=True).pvalue)
    assert inf.mcnemar_floor(6) == pytest.approx(1 / 32) and inf.mcnemar_floor(5) == pytest.approx(1 / 16)
    # five differences of one sign: the signed-rank statistic's smallest two-sided p, 2 / 2^5
    assert inf.wilcoxon_signed_rank([0.9, 0.8, 0.7, 0.95, 0.6], [0.1, 0.2, 0.0, 0.3, 0.05]) == pytest.approx(2 / 32)
