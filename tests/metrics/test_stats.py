"""Statistics: mean ± std, bootstrap CIs, paired bootstrap, accumulators."""

from __future__ import annotations

import statistics

import numpy as np
import pytest

from vheval.errors import MetricInputError
from vheval.metrics import (
    MeanAccumulator,
    PairedAccumulator,
    bootstrap_ci,
    mean_std,
    paired_bootstrap,
)

VALUES = [0.31, 0.42, 0.28, 0.55, 0.47, 0.39, 0.5]


def test_mean_std_matches_stdlib() -> None:
    got = mean_std(VALUES)
    assert got.ddof == 1 and got.n == 7
    assert got.mean == pytest.approx(statistics.fmean(VALUES), abs=1e-15)
    assert got.std == pytest.approx(statistics.stdev(VALUES), abs=1e-15)
    assert mean_std(VALUES, ddof=0).std == pytest.approx(statistics.pstdev(VALUES), abs=1e-15)


def test_mean_std_of_one_value_has_no_sample_std() -> None:
    assert mean_std([0.5]).std is None
    assert mean_std([0.5], ddof=0).std == 0.0


@pytest.mark.parametrize("bad", [[], [1.0, float("nan")], [[1.0, 2.0]]])
def test_bad_values(bad: list[float]) -> None:
    with pytest.raises(MetricInputError):
        mean_std(bad)


def _reference_bootstrap_means(x: np.ndarray, seed: int, n_resamples: int) -> np.ndarray:
    """The definition, one resample at a time."""
    rng = np.random.default_rng(seed)
    return np.array([x[rng.integers(0, x.size, size=x.size)].mean() for _ in range(n_resamples)])


def test_bootstrap_ci_is_the_percentile_bootstrap() -> None:
    x = np.array(VALUES)
    got = bootstrap_ci(x, seed=7, n_resamples=2000)
    boots = _reference_bootstrap_means(x, 7, 2000)
    assert got.low == pytest.approx(np.quantile(boots, 0.025), abs=1e-12)
    assert got.high == pytest.approx(np.quantile(boots, 0.975), abs=1e-12)
    assert got.estimate == pytest.approx(x.mean(), abs=1e-15)
    assert got.low < got.estimate < got.high


def test_bootstrap_is_reproducible_and_seeded() -> None:
    a = bootstrap_ci(VALUES, seed=1, n_resamples=500)
    assert a == bootstrap_ci(VALUES, seed=1, n_resamples=500)
    assert a == bootstrap_ci(VALUES, seed=np.random.default_rng(1), n_resamples=500)
    assert a != bootstrap_ci(VALUES, seed=2, n_resamples=500)
    with pytest.raises(MetricInputError, match="seed"):
        bootstrap_ci(VALUES, seed="1", n_resamples=10)  # type: ignore[arg-type]


def test_bootstrap_width_matches_normal_theory() -> None:
    x = np.random.default_rng(0).normal(0.5, 0.1, size=400)
    got = bootstrap_ci(x, seed=3, n_resamples=4000)
    expected = 2 * 1.959964 * x.std(ddof=1) / np.sqrt(x.size)
    assert (got.high - got.low) == pytest.approx(expected, rel=0.1)


def test_bootstrap_custom_statistic() -> None:
    got = bootstrap_ci(VALUES, seed=0, n_resamples=200, statistic=lambda a: float(np.median(a)))
    assert got.estimate == pytest.approx(float(np.median(VALUES)))
    assert got.low <= got.estimate <= got.high


def test_paired_bootstrap_reference() -> None:
    a = np.array(VALUES)
    b = a - np.array([0.05, -0.02, 0.04, 0.03, 0.06, -0.01, 0.02])
    got = paired_bootstrap(a, b, seed=11, n_resamples=3000)
    boots = _reference_bootstrap_means(a - b, 11, 3000)
    d = float(np.mean(a - b))
    assert got.delta == pytest.approx(d, abs=1e-15)
    assert got.low == pytest.approx(np.quantile(boots, 0.025), abs=1e-12)
    assert got.p_value == pytest.approx(
        (1 + np.count_nonzero(np.abs(boots - d) >= abs(d))) / 3001, abs=1e-15)


def test_paired_bootstrap_extremes() -> None:
    same = paired_bootstrap(VALUES, VALUES, seed=0, n_resamples=999)
    assert same.delta == 0.0 and same.p_value == 1.0
    shifted = paired_bootstrap([v + 0.1 for v in VALUES], VALUES, seed=0, n_resamples=999)
    assert shifted.delta == pytest.approx(0.1)
    assert shifted.p_value == pytest.approx(1 / 1000)
    assert shifted.low == pytest.approx(0.1) and shifted.high == pytest.approx(0.1)
    with pytest.raises(MetricInputError, match="differ in length"):
        paired_bootstrap([1.0, 2.0], [1.0], seed=0)
    with pytest.raises(MetricInputError, match="alpha"):
        paired_bootstrap([1.0], [1.0], seed=0, alpha=1.5)


def test_mean_accumulator_merge_equals_functional_core() -> None:
    left, right = MeanAccumulator(), MeanAccumulator()
    left.update(VALUES[:3])
    for v in VALUES[3:]:
        right.update(v)
    got = left.merge(right).compute()
    ref = mean_std(VALUES)
    assert got.n == ref.n and got.ddof == ref.ddof
    assert got.mean == pytest.approx(ref.mean, abs=1e-12)
    assert got.std == pytest.approx(ref.std, abs=1e-12)
    assert MeanAccumulator().merge(MeanAccumulator()).count == 0
    with pytest.raises(MetricInputError, match="no values"):
        MeanAccumulator().compute()


def test_paired_accumulator() -> None:
    a = np.array(VALUES)
    acc = PairedAccumulator().update(a[:4], a[:4] - 0.01)
    acc.merge(PairedAccumulator().update(a[4:], a[4:] - 0.01))
    assert acc.compute(seed=5, n_resamples=500) == paired_bootstrap(
        a, a - 0.01, seed=5, n_resamples=500)
    with pytest.raises(MetricInputError):
        PairedAccumulator().update([1.0, 2.0], [1.0])
