"""Calling untrusted adapters: cached, batched, length-capped, one bad episode isolated.

An adapter may raise, return the wrong number of outputs, return non-text, or return megabytes.
:func:`guarded_batch` turns each of those into a per-item :class:`Outcome` so the run goes on:
when a batch call fails it retries the items one by one, so only the culprit is marked failed.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from vheval.errors import RunStopped
from vheval.models.types import OutputUnavailable
from vheval.pipeline.cache import OutputCache

__all__ = ["InputFailure", "Outcome", "cached_batch", "guarded_batch"]

T = TypeVar("T")
_log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class Outcome:
    """One adapter output: text (capped) or the error that replaced it."""

    text: str | None
    """The output, cut to the cap; None when the adapter failed on this item."""
    error: str | None = None
    """Why there is no text (exception type and message, or a bad return value)."""
    truncated: bool = False
    """True when the output was longer than the cap and was cut."""
    category: str | None = None
    """Error category when ``text`` is None: ``adapter_error``, the input's failure category, or
    the adapter's own (``sum:...`` / ``apm:...``, from :class:`OutputUnavailable`)."""

    def to_cache(self) -> dict[str, Any]:
        return {"text": self.text, "truncated": self.truncated}

    @classmethod
    def from_cache(cls, value: Any) -> Outcome | None:
        if isinstance(value, dict) and isinstance(value.get("text"), str):
            return cls(value["text"], None, bool(value.get("truncated", False)))
        return None


def _describe(exc: BaseException) -> str:
    text = str(exc) if isinstance(exc, OutputUnavailable) else f"{type(exc).__name__}: {exc}"
    return text if len(text) <= 500 else text[:497] + "..."


def _failed(exc: BaseException) -> Outcome:
    """The outcome of an item whose call raised: the adapter's own category when it said why
    (:class:`OutputUnavailable`), else ``adapter_error``."""
    category = exc.category if isinstance(exc, OutputUnavailable) else "adapter_error"
    return Outcome(None, _describe(exc), category=category)


def _check(outputs: object, n: int, cap: int) -> list[Outcome]:
    if not isinstance(outputs, (list, tuple)):
        raise TypeError(f"adapter returned {type(outputs).__name__}, expected a list of {n} texts")
    if len(outputs) != n:
        raise ValueError(f"adapter returned {len(outputs)} outputs for {n} inputs")
    result = []
    for out in outputs:
        if not isinstance(out, str):
            result.append(Outcome(None, f"adapter returned {type(out).__name__}, expected str",
                                  category="adapter_error"))
        elif len(out) > cap:
            result.append(Outcome(out[:cap], None, True))
        else:
            result.append(Outcome(out))
    return result


def guarded_batch(fn: Callable[[list[T]], object], items: Sequence[T], *,
                  cap: int) -> list[Outcome]:
    """``fn(items)`` with every failure confined to the items that caused it.

    Args:
        fn: the adapter's batch method (``summarize`` / ``predict``).
        items: inputs, in order.
        cap: maximum characters kept per output.
    """
    if not items:
        return []
    try:
        return _check(fn(list(items)), len(items), cap)
    except RunStopped:  # the whole run stops (a spent budget, a lost endpoint): not data
        raise
    except Exception as exc:  # noqa: BLE001 - adapters are third-party code: failures are data
        if len(items) == 1:
            return [_failed(exc)]
        log = _log.debug if isinstance(exc, OutputUnavailable) else _log.warning
        log("adapter batch of %d failed (%s); retrying one by one", len(items), exc)
    out: list[Outcome] = []
    for item in items:
        try:
            out.extend(_check(fn([item]), 1, cap))
        except RunStopped:
            raise
        except Exception as exc:  # noqa: BLE001 - see above
            out.append(_failed(exc))
    return out


def cached_batch(
    fn: Callable[[list[T]], object],
    keys: Sequence[str | None],
    make_input: Callable[[int], T],
    cache: OutputCache,
    *,
    cap: int,
    adapter: str,
) -> list[Outcome]:
    """Outputs for ``len(keys)`` items: cache hits first, then one guarded call for the misses.

    Args:
        fn: the adapter's batch method.
        keys: the cache key of each item (None = not cacheable).
        make_input: builds the input of item ``i`` (only called for misses); it may raise an
            exception carrying a ``category`` attribute, which becomes that item's error.
        cache: the output cache (possibly disabled).
        cap: maximum characters kept per output.
        adapter: name stored alongside cache rows.
    """
    found = cache.get_many(keys)
    results: list[Outcome | None] = [None] * len(keys)
    todo: list[int] = []
    inputs: list[T] = []
    first: dict[str, int] = {}  # equal keys in one batch are computed once
    copies: list[tuple[int, int]] = []
    for i, key in enumerate(keys):
        hit = Outcome.from_cache(found.get(key)) if key is not None else None
        if hit is not None:
            results[i] = hit
            continue
        if key is not None and key in first:
            copies.append((i, first[key]))
            continue
        try:
            inputs.append(make_input(i))
        except InputFailure as exc:
            results[i] = Outcome(None, str(exc), category=exc.category)
            continue
        if key is not None:
            first[key] = i
        todo.append(i)
    fresh = guarded_batch(fn, inputs, cap=cap)
    store: dict[str | None, Any] = {}
    for i, outcome in zip(todo, fresh, strict=True):
        results[i] = outcome
        if outcome.text is not None:
            store[keys[i]] = outcome.to_cache()
    for i, j in copies:
        results[i] = results[j]
    cache.put_many(store, adapter=adapter)
    return [r if r is not None else Outcome(None, "no output", category="adapter_error")
            for r in results]


class InputFailure(Exception):
    """Raised by ``make_input`` when an item's input cannot be built (recorded, not fatal)."""

    def __init__(self, category: str, message: str) -> None:
        super().__init__(message)
        self.category = category
