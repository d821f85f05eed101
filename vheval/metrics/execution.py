"""Execution metrics over interpreter results: execution rate, executability, success, GCR, errors.

Every episode counts. Denominators are always *all* episodes given; nothing is dropped silently
(unlike EAI, which drops tasks whose gold program fails, or LID, which drops simulator failures):

- ``exec_rate``: mean over episodes of the step-level rate ``n_executed / n_steps`` (an episode
  with no parsable step has rate 0.0, as the interpreter reports it).
- ``executable``: fraction of episodes whose whole program executed.
- ``success``: fraction of episodes with ``success is True``. ``success is None`` (no goal known
  for the episode) counts as *not* successful here; the filtered view ``filtered["success"]``
  gives the rate over episodes with a known goal, labelled with its ``n``.
- ``gcr``: mean goal-condition recall, ``None`` counted as 0.0; ``filtered["gcr"]`` likewise.
- ``errors``: fraction of all episodes per ``error_category`` (a failed episode without a category
  is ``"unknown"``); ``error_counts`` the raw counts.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

from vheval.errors import MetricInputError

__all__ = ["EXECUTION_METRICS", "execution_summary"]

#: the scalar keys of :func:`execution_summary` (each a fraction in [0, 1], or None when n == 0)
EXECUTION_METRICS = ("exec_rate", "executable", "success", "gcr")


def _fraction(rec: Mapping[str, Any], key: str, i: int, *, optional: bool) -> float | None:
    value = rec.get(key)
    if value is None:
        if optional:
            return None
        raise MetricInputError(f"record {i} has no {key!r} (expected a number in [0, 1])")
    if isinstance(value, bool):
        return 1.0 if value else 0.0
    if not isinstance(value, int | float) or math.isnan(value) or not 0.0 <= value <= 1.0:
        raise MetricInputError(f"record {i}: {key!r} must be in [0, 1], got {value!r}")
    return float(value)


def execution_summary(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Summarise interpreter results (one record per episode and seed).

    Args:
        records: mappings with ``executable`` (bool), ``exec_rate`` (float), ``success``
            (bool or None), ``gcr`` (float or None), ``error_category`` (str or None), e.g.
            the lines of ``records.jsonl`` or ``ExecutionResult.to_json()`` dicts.

    Returns:
        ``{"n", "exec_rate", "executable", "success", "gcr", "errors", "error_counts",
        "filtered"}``; ``filtered`` maps ``"success"``/``"gcr"`` to ``{"value", "n", "where"}``.
        Scalars are None when ``n == 0``.

    Raises:
        MetricInputError: a record lacks ``executable``/``exec_rate`` or has an out-of-range value.

    Example:
        >>> s = execution_summary([
        ...     {"executable": True, "exec_rate": 1.0, "success": True, "gcr": 1.0,
        ...      "error_category": None},
        ...     {"executable": False, "exec_rate": 0.5, "success": None, "gcr": None,
        ...      "error_category": "precondition:not_close"}])
        >>> s["exec_rate"], s["success"], s["filtered"]["success"]["n"], s["errors"]
        (0.75, 0.5, 1, {'precondition:not_close': 0.5})
    """
    n = len(records)
    rates: list[float] = []
    execs: list[float] = []
    succ: list[float | None] = []
    gcrs: list[float | None] = []
    counts: Counter[str] = Counter()
    for i, rec in enumerate(records):
        if not isinstance(rec, Mapping):
            raise MetricInputError(f"record {i} must be a mapping, got {type(rec).__name__}")
        if "executable" not in rec or not isinstance(rec["executable"], bool):
            raise MetricInputError(f"record {i}: 'executable' must be true or false, "
                                   f"got {rec.get('executable')!r}")
        rates.append(_fraction(rec, "exec_rate", i, optional=False) or 0.0)  # None raised above
        execs.append(1.0 if rec["executable"] else 0.0)
        succ.append(_fraction(rec, "success", i, optional=True))
        gcrs.append(_fraction(rec, "gcr", i, optional=True))
        category = rec.get("error_category")
        if category is not None:
            counts[str(category)] += 1
        elif not rec["executable"]:
            counts["unknown"] += 1

    def mean(xs: Sequence[float | None]) -> float | None:
        return sum(0.0 if x is None else x for x in xs) / len(xs) if xs else None

    def known(xs: Sequence[float | None], key: str) -> dict[str, Any]:
        kept = [x for x in xs if x is not None]
        return {"value": mean(kept), "n": len(kept), "where": f"{key} is not None"}

    return {
        "n": n,
        "exec_rate": mean(rates),
        "executable": mean(execs),
        "success": mean(succ),
        "gcr": mean(gcrs),
        "errors": {c: k / n for c, k in sorted(counts.items())},
        "error_counts": dict(sorted(counts.items())),
        "filtered": {"success": known(succ, "success"), "gcr": known(gcrs, "gcr")},
    }
