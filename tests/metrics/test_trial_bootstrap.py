"""trial_bootstrap: episodes paired, trials resampled per side."""

from __future__ import annotations

import numpy as np
import pytest

from vheval.errors import MetricInputError
from vheval.metrics.stats import paired_bootstrap, trial_bootstrap


def test_one_trial_per_side_is_the_paired_bootstrap() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.random(40), rng.random(40)
    one = trial_bootstrap([a], [b], seed=3, n_resamples=500)
    ref = paired_bootstrap(a, b, seed=3, n_resamples=500)
    assert (one.delta, one.low, one.high, one.p_value) == (ref.delta, ref.low, ref.high,
                                                           ref.p_value)


def test_delta_is_the_mean_over_trials_and_items() -> None:
    a = np.array([[1.0, 0.0, 1.0, 1.0], [0.0, 0.0, 1.0, 1.0]])
    b = np.array([[0.5, 0.5, 0.5, 0.5]])
    res = trial_bootstrap(a, b, seed=0, n_resamples=300)
    assert res.delta == pytest.approx(a.mean() - 0.5) and res.n == 4
    assert res.low <= res.delta <= res.high


def test_trial_spread_widens_the_interval() -> None:
    rng = np.random.default_rng(1)
    items = rng.random(50)
    tight = np.stack([items, items, items])
    spread = np.stack([items - 0.2, items, items + 0.2])
    base = np.stack([items])
    w_tight = trial_bootstrap(tight, base, seed=0, n_resamples=2000)
    w_spread = trial_bootstrap(spread, base, seed=0, n_resamples=2000)
    assert w_tight.high - w_tight.low == pytest.approx(0.0)  # identical items, identical trials
    assert w_spread.high - w_spread.low > 0.2


def test_bad_shapes_are_errors() -> None:
    with pytest.raises(MetricInputError, match="differ in items"):
        trial_bootstrap([[1.0, 2.0]], [[1.0]], seed=0)
    with pytest.raises(MetricInputError, match="matrix"):
        trial_bootstrap([1.0, 2.0], [[1.0, 2.0]], seed=0)
    with pytest.raises(MetricInputError, match="NaN"):
        trial_bootstrap([[np.nan]], [[1.0]], seed=0)
