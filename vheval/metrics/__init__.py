"""Metrics: pycocoevalcap text metrics over whole grids, execution metrics, statistics.

Design notes: docs/design/metrics.md.
"""

from vheval.metrics.execution import execution_summary
from vheval.metrics.stats import (
    BootstrapResult,
    MeanAccumulator,
    MeanStd,
    PairedAccumulator,
    PairedBootstrapResult,
    bootstrap_ci,
    mean_std,
    paired_bootstrap,
)
from vheval.metrics.text import (
    CIDER_SCOPE,
    METRIC_KEYS,
    TextScores,
    normalize_text,
    resolve_metrics,
    score_grid,
    score_grid_detailed,
    score_text,
)

__all__ = [
    "CIDER_SCOPE",
    "METRIC_KEYS",
    "BootstrapResult",
    "MeanAccumulator",
    "MeanStd",
    "PairedAccumulator",
    "PairedBootstrapResult",
    "TextScores",
    "bootstrap_ci",
    "execution_summary",
    "mean_std",
    "normalize_text",
    "paired_bootstrap",
    "resolve_metrics",
    "score_grid",
    "score_grid_detailed",
    "score_text",
]
