"""Statistics around the numbers: mean ± std, bootstrap CIs, a paired bootstrap test.

A functional core (pure functions over sequences / numpy arrays) and thin accumulators on top
(``update`` / ``compute`` / ``merge``, as torchmetrics does) so ``vheval score``, runs and reports
share one implementation. Every resampling takes an explicit seed or ``np.random.Generator``.

Bootstraps resample *items* (episodes): over per-item scores they estimate the mean of
sentence-level scores. For ROUGE_L, CIDEr and SPICE that is the corpus value itself; corpus BLEU
and METEOR are not means of their sentence scores (see docs/design/metrics.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from vheval.errors import MetricInputError

__all__ = [
    "BootstrapResult",
    "MeanAccumulator",
    "MeanStd",
    "PairedAccumulator",
    "PairedBootstrapResult",
    "bootstrap_ci",
    "mean_std",
    "paired_bootstrap",
    "trial_bootstrap",
]

Seed = int | np.random.Generator
Values = Sequence[float] | NDArray[np.floating]
_CHUNK = 1 << 22  # resampled cells per chunk: bounds memory for large n * n_resamples


@dataclass(frozen=True, slots=True)
class MeanStd:
    """Mean and standard deviation of a sample."""

    mean: float
    """arithmetic mean"""
    std: float | None
    """standard deviation with ``ddof`` (None when ``n <= ddof``)"""
    n: int
    """sample size"""
    ddof: int
    """delta degrees of freedom used for ``std`` (1 = sample std, the tables' default)"""


@dataclass(frozen=True, slots=True)
class BootstrapResult:
    """A percentile bootstrap confidence interval."""

    estimate: float
    """the statistic on the original sample"""
    low: float
    """lower bound (``alpha / 2`` percentile of the bootstrap distribution)"""
    high: float
    """upper bound (``1 - alpha / 2`` percentile)"""
    n: int
    """sample size"""
    n_resamples: int
    """number of bootstrap resamples"""
    alpha: float
    """1 - confidence level"""


@dataclass(frozen=True, slots=True)
class PairedBootstrapResult:
    """Paired bootstrap comparison of two configurations on the same items."""

    delta: float
    """``mean(a) - mean(b)``"""
    low: float
    """lower CI bound of the delta"""
    high: float
    """upper CI bound of the delta"""
    p_value: float
    """two-sided p-value of "no difference" (shift method, add-one smoothed)"""
    n: int
    """number of paired items"""
    n_resamples: int
    """number of bootstrap resamples"""
    alpha: float
    """1 - confidence level"""


def _array(values: Values, what: str = "values") -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1:
        raise MetricInputError(f"{what} must be one-dimensional, got shape {arr.shape}")
    if arr.size == 0:
        raise MetricInputError(f"{what} is empty")
    if not np.all(np.isfinite(arr)):
        raise MetricInputError(f"{what} contains NaN or infinite values")
    return arr


def _rng(seed: Seed) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise MetricInputError(f"seed must be an int or a numpy Generator, got {seed!r}")
    return np.random.default_rng(int(seed))


def _check(n_resamples: int, alpha: float) -> None:
    if n_resamples < 1:
        raise MetricInputError(f"n_resamples must be >= 1, got {n_resamples}")
    if not 0.0 < alpha < 1.0:
        raise MetricInputError(f"alpha must be in (0, 1), got {alpha}")


def mean_std(values: Values, ddof: int = 1) -> MeanStd:
    """Mean and std (``ddof=1``: sample std over seeds/trials, as the paper's tables report).

    Example:
        >>> mean_std([1.0, 2.0, 3.0])
        MeanStd(mean=2.0, std=1.0, n=3, ddof=1)
    """
    arr = _array(values)
    std = float(np.std(arr, ddof=ddof)) if arr.size > ddof else None
    return MeanStd(float(np.mean(arr)), std, int(arr.size), ddof)


def _resampled_means(arr: NDArray[np.float64], rng: np.random.Generator,
                     n_resamples: int) -> NDArray[np.float64]:
    n = arr.size
    out = np.empty(n_resamples, dtype=np.float64)
    step = max(1, _CHUNK // n)
    for start in range(0, n_resamples, step):
        stop = min(n_resamples, start + step)
        idx = rng.integers(0, n, size=(stop - start, n))
        out[start:stop] = arr[idx].mean(axis=1)
    return out


def bootstrap_ci(values: Values, *, seed: Seed, n_resamples: int = 10_000, alpha: float = 0.05,
                 statistic: Callable[[NDArray[np.float64]], float] | None = None
                 ) -> BootstrapResult:
    """Percentile bootstrap CI of the mean (or of ``statistic``) of ``values``.

    Args:
        values: one number per item (episode).
        seed: an int or ``np.random.Generator``; the same seed gives the same interval.
        n_resamples: bootstrap resamples.
        alpha: 0.05 for a 95% interval.
        statistic: a function of a 1-D array (default: the mean, vectorised).
    """
    _check(n_resamples, alpha)
    arr = _array(values)
    rng = _rng(seed)
    if statistic is None:
        est = float(np.mean(arr))
        boots = _resampled_means(arr, rng, n_resamples)
    else:
        est = float(statistic(arr))
        boots = np.array([statistic(arr[rng.integers(0, arr.size, size=arr.size)])
                          for _ in range(n_resamples)], dtype=np.float64)
    low, high = np.quantile(boots, [alpha / 2, 1 - alpha / 2])
    return BootstrapResult(est, float(low), float(high), int(arr.size), n_resamples, alpha)


def paired_bootstrap(a: Values, b: Values, *, seed: Seed, n_resamples: int = 10_000,
                     alpha: float = 0.05) -> PairedBootstrapResult:
    """Paired bootstrap test of ``mean(a) - mean(b)`` over the same items.

    Items are resampled jointly (the same indices for ``a`` and ``b``). The p-value is two-sided
    by the shift method: the bootstrap distribution of the delta, centred on zero, is compared
    with the observed delta, ``p = (1 + #{|d* - d| >= |d|}) / (1 + n_resamples)``.
    """
    _check(n_resamples, alpha)
    xa, xb = _array(a, "a"), _array(b, "b")
    if xa.size != xb.size:
        raise MetricInputError(f"paired samples differ in length: {xa.size} vs {xb.size}")
    diff = xa - xb
    delta = float(np.mean(diff))
    boots = _resampled_means(diff, _rng(seed), n_resamples)
    low, high = np.quantile(boots, [alpha / 2, 1 - alpha / 2])
    extreme = int(np.count_nonzero(np.abs(boots - delta) >= abs(delta)))
    p = (1 + extreme) / (1 + n_resamples)
    return PairedBootstrapResult(delta, float(low), float(high), min(1.0, p), int(xa.size),
                                 n_resamples, alpha)


def _matrix(values: Values | Sequence[Sequence[float]], what: str) -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise MetricInputError(f"{what} must be a non-empty trials x items matrix, got shape "
                               f"{arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise MetricInputError(f"{what} contains NaN or infinite values")
    return arr


def trial_bootstrap(a: Values | Sequence[Sequence[float]], b: Values | Sequence[Sequence[float]],
                    *, seed: Seed, n_resamples: int = 10_000,
                    alpha: float = 0.05) -> PairedBootstrapResult:
    """Bootstrap of ``mean(a) - mean(b)`` over items *and* trials.

    ``a`` and ``b`` are (trials x items) matrices over the same items (episodes) in the same
    column order; the trials of each side are independent training runs (their counts may
    differ). Each resample draws one set of item indices for both sides (items stay paired)
    and, independently per side, trial indices with replacement; the statistic is the mean
    over the drawn trials and items. With one trial per side this is :func:`paired_bootstrap`
    (same resampled item indices for a given seed). The p-value uses the shift method as there.

    Example:
        >>> r = trial_bootstrap([[1.0, 0.0, 1.0]], [[0.0, 0.0, 1.0]], seed=0, n_resamples=200)
        >>> round(r.delta, 4), r.n
        (0.3333, 3)
    """
    _check(n_resamples, alpha)
    xa, xb = _matrix(a, "a"), _matrix(b, "b")
    if xa.shape[1] != xb.shape[1]:
        raise MetricInputError(f"paired samples differ in items: {xa.shape[1]} vs {xb.shape[1]}")
    ta, n = xa.shape
    tb = xb.shape[0]
    rng = _rng(seed)
    if ta == 1 and tb == 1:
        delta = float(np.mean(xa[0] - xb[0]))
        boots = _resampled_means(xa[0] - xb[0], rng, n_resamples)
    else:
        delta = float(xa.mean() - xb.mean())
        boots = np.empty(n_resamples, dtype=np.float64)
        step = max(1, _CHUNK // (n * max(ta, tb)))
        for start in range(0, n_resamples, step):
            stop = min(n_resamples, start + step)
            r = stop - start
            idx = rng.integers(0, n, size=(r, n))
            counts = np.zeros((r, n))
            np.add.at(counts, (np.repeat(np.arange(r), n), idx.ravel()), 1.0)
            wa = rng.multinomial(ta, np.full(ta, 1.0 / ta), size=r) / ta
            wb = rng.multinomial(tb, np.full(tb, 1.0 / tb), size=r) / tb
            ma = ((wa @ xa) * counts).sum(axis=1) / n
            mb = ((wb @ xb) * counts).sum(axis=1) / n
            boots[start:stop] = ma - mb
    low, high = np.quantile(boots, [alpha / 2, 1 - alpha / 2])
    extreme = int(np.count_nonzero(np.abs(boots - delta) >= abs(delta)))
    p = (1 + extreme) / (1 + n_resamples)
    return PairedBootstrapResult(delta, float(low), float(high), min(1.0, p), int(n),
                                 n_resamples, alpha)


# --------------------------------------------------------------------------- accumulators


@dataclass(slots=True)
class MeanAccumulator:
    """Running mean/std with mergeable state (count, mean, M2; Chan et al. 1979).

    ``update`` adds values, ``merge`` combines two partial states (e.g. per-worker), ``compute``
    returns :class:`MeanStd`, equal to :func:`mean_std` on the concatenated values.
    """

    ddof: int = 1
    count: int = 0
    mean: float = 0.0
    m2: float = 0.0

    def update(self, values: Values | float) -> MeanAccumulator:
        """Add one value or many."""
        arr = _array(np.atleast_1d(np.asarray(values, dtype=np.float64)))
        other = MeanAccumulator(self.ddof, int(arr.size), float(arr.mean()),
                                float(((arr - arr.mean()) ** 2).sum()))
        return self.merge(other)

    def merge(self, other: MeanAccumulator) -> MeanAccumulator:
        """Fold ``other``'s state into this one (in place; returns self)."""
        if other.count == 0:
            return self
        total = self.count + other.count
        d = other.mean - self.mean
        self.m2 += other.m2 + d * d * self.count * other.count / total
        self.mean += d * other.count / total
        self.count = total
        return self

    def compute(self) -> MeanStd:
        """The mean and std so far."""
        if self.count == 0:
            raise MetricInputError("no values accumulated")
        std = math.sqrt(self.m2 / (self.count - self.ddof)) if self.count > self.ddof else None
        return MeanStd(self.mean, std, self.count, self.ddof)


@dataclass(slots=True)
class PairedAccumulator:
    """Collects paired per-item scores of two configurations, then runs :func:`paired_bootstrap`."""

    a: list[float] = field(default_factory=list)
    b: list[float] = field(default_factory=list)

    def update(self, a: Values | float, b: Values | float) -> PairedAccumulator:
        """Add aligned items (same length on both sides)."""
        xa, xb = np.atleast_1d(np.asarray(a, dtype=np.float64)), np.atleast_1d(
            np.asarray(b, dtype=np.float64))
        if xa.shape != xb.shape:
            raise MetricInputError(f"paired update differs in length: {xa.size} vs {xb.size}")
        self.a.extend(float(x) for x in xa)
        self.b.extend(float(x) for x in xb)
        return self

    def merge(self, other: PairedAccumulator) -> PairedAccumulator:
        """Append ``other``'s items (in place; returns self)."""
        self.a.extend(other.a)
        self.b.extend(other.b)
        return self

    def compute(self, *, seed: Seed, n_resamples: int = 10_000,
                alpha: float = 0.05) -> PairedBootstrapResult:
        """The paired bootstrap test over everything accumulated."""
        return paired_bootstrap(self.a, self.b, seed=seed, n_resamples=n_resamples, alpha=alpha)
