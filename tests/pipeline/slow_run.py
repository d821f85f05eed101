"""``vheval`` with one extra APM, ``slow=SECONDS``: retrieval that sleeps per request.

Used as a subprocess by the resume test, so a run can be SIGKILLed while it is writing records.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any

from vheval.models import PREDICTORS
from vheval.models.retrieval import build as build_retrieval


class SlowRetrieval:
    """Delegates to the retrieval baseline, sleeping ``delay`` seconds per request."""

    def __init__(self, delay: float, **kwargs: Any) -> None:
        self.inner = build_retrieval(None, **kwargs)
        self.delay = delay
        self.name = "slow"
        self.decoding = self.inner.decoding

    def describe(self) -> dict[str, Any]:
        return {**self.inner.describe(), "name": "slow", "args": {"delay": self.delay}}

    def fit(self, episodes: Sequence[Any]) -> None:
        self.inner.fit(episodes)

    def predict(self, requests: Sequence[Any]) -> list[str]:
        time.sleep(self.delay * len(requests))
        return self.inner.predict(requests)


def build_slow(arg: str | None, **kwargs: Any) -> SlowRetrieval:
    return SlowRetrieval(float(arg or 0.0), **kwargs)


def register() -> None:
    if "slow" not in PREDICTORS:
        PREDICTORS.add("slow", build_slow, help="retrieval with a delay (tests)")


if __name__ == "__main__":
    register()
    from vheval_cli.app import app

    app(sys.argv[1:])
