"""Execution metrics: every episode counts; None success/gcr handled as documented."""

from __future__ import annotations

from typing import Any

import pytest

from vheval.errors import MetricInputError
from vheval.metrics import execution_summary


def rec(executable: bool, exec_rate: float, success: bool | None = None, gcr: float | None = None,
        error_category: str | None = None) -> dict[str, Any]:
    return {"executable": executable, "exec_rate": exec_rate, "success": success, "gcr": gcr,
            "error_category": error_category}


RECORDS = [
    rec(True, 1.0, True, 1.0),
    rec(True, 1.0, False, 0.5, "missing_step"),
    rec(False, 0.5, False, 0.25, "precondition:not_close"),
    rec(False, 0.0, None, None, "parse_error"),
    rec(False, 0.25, None, None),
]


def test_summary_by_definition() -> None:
    s = execution_summary(RECORDS)
    assert s["n"] == 5
    assert s["exec_rate"] == pytest.approx((1 + 1 + 0.5 + 0 + 0.25) / 5)
    assert s["executable"] == pytest.approx(2 / 5)
    assert s["success"] == pytest.approx(1 / 5)  # None counts as not successful
    assert s["gcr"] == pytest.approx((1 + 0.5 + 0.25) / 5)  # None counts as 0
    assert s["filtered"]["success"] == {"value": pytest.approx(1 / 3), "n": 3,
                                        "where": "success is not None"}
    assert s["filtered"]["gcr"]["n"] == 3
    assert s["filtered"]["gcr"]["value"] == pytest.approx(1.75 / 3)
    assert s["error_counts"] == {"missing_step": 1, "parse_error": 1,
                                 "precondition:not_close": 1, "unknown": 1}
    assert s["errors"]["unknown"] == pytest.approx(1 / 5)


def test_empty_and_validation() -> None:
    s = execution_summary([])
    assert s["n"] == 0 and s["exec_rate"] is None and s["errors"] == {}
    with pytest.raises(MetricInputError, match="record 1.*executable"):
        execution_summary([rec(True, 1.0), {"exec_rate": 1.0}])
    with pytest.raises(MetricInputError, match="record 0.*exec_rate"):
        execution_summary([rec(True, 1.5)])
    with pytest.raises(MetricInputError, match="record 0.*gcr"):
        execution_summary([rec(True, 1.0, True, -0.1)])
    with pytest.raises(MetricInputError, match="no 'exec_rate'"):
        execution_summary([{"executable": True}])
