"""Untrusted adapter calls: exceptions, wrong shapes, non-text and huge outputs are per item."""

from __future__ import annotations

from pathlib import Path

from vheval.pipeline.cache import OutputCache
from vheval.pipeline.calls import InputFailure, cached_batch, guarded_batch


def _upper(items: list[str]) -> list[str]:
    return [s.upper() for s in items]


def test_exception_fails_only_the_culprit() -> None:
    def flaky(items: list[str]) -> list[str]:
        if "boom" in items:
            raise RuntimeError("adapter exploded")
        return _upper(items)

    out = guarded_batch(flaky, ["a", "boom", "c"], cap=100)
    assert [o.text for o in out] == ["A", None, "C"]
    assert out[1].category == "adapter_error" and "adapter exploded" in (out[1].error or "")


def test_wrong_shapes_and_types() -> None:
    out = guarded_batch(lambda items: ["only one"], ["a", "b"], cap=100)
    # the batch is retried one by one: each single call returns one output
    assert [o.text for o in out] == ["only one", "only one"]
    out = guarded_batch(lambda items: [None for _ in items], ["a"], cap=100)
    assert out[0].text is None and "NoneType" in (out[0].error or "")
    out = guarded_batch(lambda items: "not a list", ["a"], cap=100)
    assert out[0].text is None and out[0].category == "adapter_error"


def test_megabytes_are_capped() -> None:
    out = guarded_batch(lambda items: ["x" * 5_000_000 for _ in items], ["a"], cap=1000)
    assert out[0].text == "x" * 1000 and out[0].truncated


def test_cached_batch_calls_the_model_only_for_misses(tmp_path: Path) -> None:
    calls: list[list[str]] = []

    def model(items: list[str]) -> list[str]:
        calls.append(list(items))
        return _upper(items)

    def make(i: int) -> str:
        if i == 2:
            raise InputFailure("observation:missing", "no image")
        return "abcd"[i]

    cache = OutputCache(tmp_path / "c.sqlite")
    keys = ["ka", "kb", "kc", None]
    first = cached_batch(model, keys, make, cache, cap=10, adapter="m")
    assert [o.text for o in first] == ["A", "B", None, "D"]
    assert first[2].category == "observation:missing"
    second = cached_batch(model, keys, make, cache, cap=10, adapter="m")
    assert [o.text for o in second] == ["A", "B", None, "D"]
    assert calls == [["a", "b", "d"], ["d"]]  # None key is never cached


def test_equal_keys_in_one_batch_are_computed_once(tmp_path: Path) -> None:
    calls: list[list[str]] = []

    def model(items: list[str]) -> list[str]:
        calls.append(list(items))
        return _upper(items)

    with OutputCache(tmp_path / "c.sqlite") as cache:
        out = cached_batch(model, ["k", "k", "j"], lambda i: "xxy"[i], cache, cap=10, adapter="m")
    assert [o.text for o in out] == ["X", "X", "Y"]
    assert calls == [["x", "y"]]
