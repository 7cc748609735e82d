"""swarm_clean.analysis.spread: the one rule every experiment uses for "beyond the seed-to-seed spread"."""

import numpy as np
import pytest
from scipy import stats

from swarm_clean.analysis import spread


def test_a_difference_is_beyond_the_spread_only_where_welchs_test_says_so():
    base = spread.summary([20.0, 21.0, 22.0])  # std 1, s.e. of a difference to 3 such seeds sqrt(2/3)
    near, far = spread.summary([21.0, 22.0, 23.0]), spread.summary([23.0, 24.0, 25.0])
    assert spread.difference(near, base)["two_se"] == pytest.approx(2 * np.sqrt(2 / 3))
    assert spread.difference(near, base)["beyond_spread"] is False  # t = 1.2, p = 0.29
    assert spread.difference(far, base)["beyond_spread"] is True  # t = 3.7, p = 0.02
    assert spread.difference(base, far)["delta"] == pytest.approx(-3.0)
    # past twice the standard error is not enough with 3 seeds a side: t = 2.4 on 4 degrees of freedom
    edge = spread.summary([22.0, 23.0, 24.0])
    found = spread.difference(base, edge)
    assert abs(found["delta"]) > found["two_se"] and found["beyond_spread"] is False
    # no variation on either side: any difference is beyond it, none is not
    assert spread.difference(spread.summary([1.0, 1.0]), spread.summary([0.0, 0.0]))["beyond_spread"] is True
    assert spread.difference(spread.summary([1.0, 1.0]), spread.summary([1.0, 1.0]))["beyond_spread"] is False


def test_welch_p_is_scipys_welch_test():
    a, b = [20.0, 21.0, 22.5], [26.0, 27.0, 29.0, 30.0]
    found = spread.difference(spread.summary(a), spread.summary(b))
    assert found["welch_p"] == pytest.approx(stats.ttest_ind(a, b, equal_var=False).pvalue)


def test_a_side_without_variance_uses_the_other_sides_degrees_of_freedom():
    varied, constant = [20.0, 21.0, 23.0, 24.0], [25.0, 25.0, 25.0]
    found = spread.difference(spread.summary(varied), spread.summary(constant))
    assert found["welch_p"] == pytest.approx(stats.ttest_1samp(varied, 25.0).pvalue)  # 3 degrees of freedom


def test_float_rounding_is_no_difference_between_constant_sides():
    found = spread.difference(spread.summary([0.1 + 0.2] * 3), spread.summary([0.3] * 3))
    assert found["welch_p"] == 1.0 and found["beyond_spread"] is False


def test_a_value_that_is_not_a_number_is_refused():
    with pytest.raises(ValueError, match="not a finite number"):
        spread.summary([1.0, float("nan")])


def test_p_values_print_with_three_decimals_or_as_a_bound():
    assert (spread.format_p(0.0523), spread.format_p(0.0004), spread.format_p(None)) == ("0.052", "< 0.001", "–")


def test_one_value_is_not_judged_unless_it_is_a_yardstick():
    seeds, single = spread.summary([20.0, 21.0, 22.0]), spread.summary([40.0])
    unjudged = spread.difference(single, seeds)
    assert unjudged["beyond_spread"] is None and unjudged["welch_p"] is None
    assert spread.VERDICT[unjudged["beyond_spread"]] == "n/a (one seed)"
    # a deterministic planner's one value against a learner's seeds: a one-sample test
    judged = spread.difference(seeds, single, yardstick=True)
    assert judged["beyond_spread"] is True
    assert judged["welch_p"] == pytest.approx(stats.ttest_1samp([20.0, 21.0, 22.0], 40.0).pvalue)
    assert spread.difference(single, seeds, yardstick=True)["welch_p"] == judged["welch_p"]  # either order
    assert spread.difference(single, spread.summary([30.0]), yardstick=True)["beyond_spread"] is None


def test_population_spreads_are_converted_to_ddof_1():
    values = [3.0, 5.0, 10.0, 2.0]
    converted = spread.from_population(np.mean(values), np.std(values), len(values))
    assert converted["std"] == pytest.approx(spread.summary(values)["std"])
    assert spread.from_population(4.0, 0.0, 1) == {"mean": 4.0, "std": 0.0, "n": 1}


def test_an_empty_list_is_refused():
    with pytest.raises(ValueError, match="at least one value"):
        spread.summary([])
