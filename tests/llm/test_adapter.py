"""The adapter's batching logic with a scripted client (the endpoint itself is exercised for
real in test_endpoint.py): concurrency bound, one refused request, no request asked twice."""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any

from vheval.models.llm.adapter import OpenAIPlanner
from vheval.models.llm.client import Reply, RequestRejected, Usage
from vheval.models.llm.settings import LLMSettings
from vheval.models.types import ActionRequest
from vheval.pipeline.cache import OutputCache
from vheval.pipeline.calls import guarded_batch


class Scripted:
    """Answers ``[WALK] <kitchen> (1)``, refuses prompts that mention ``refuse``."""

    base_url = "http://scripted/v1"

    def __init__(self) -> None:
        self.usage = Usage()
        self.calls = 0
        self.now = self.peak = 0
        self.lock = threading.Lock()

    def preflight(self) -> list[str]:
        return ["m"]

    def complete(self, messages: Sequence[Mapping[str, str]], params: Mapping[str, Any]) -> Reply:
        with self.lock:
            self.calls += 1
            self.now += 1
            self.peak = max(self.peak, self.now)
        try:
            time.sleep(0.05)
            if "refuse" in messages[-1]["content"]:
                raise RequestRejected("prompt too long")
            return Reply("Here you go:\n```\n[WALK] <kitchen> (1)\n```", 10, 5, "stop")
        finally:
            with self.lock:
                self.now -= 1


def _requests(n: int, refuse: int | None = None) -> list[ActionRequest]:
    return [ActionRequest(f"e{i}", "env1", "refuse" if i == refuse else f"Task {i}", "", "s")
            for i in range(n)]


def test_concurrency_bound_and_a_refused_request_asked_once() -> None:
    planner, client = OpenAIPlanner("m"), Scripted()
    planner.configure(LLMSettings(base_url="http://scripted/v1", max_concurrency=3),
                      OutputCache(None, enabled=False), client=client)  # type: ignore[arg-type]
    out = guarded_batch(planner.predict, _requests(8, refuse=5), cap=1000)
    assert client.calls == 8 and client.peak == 3  # the item-by-item retry asked nothing again
    assert [o.category for o in out] == [None] * 5 + ["apm:request_rejected"] + [None] * 2
    assert out[0].text == "[WALK] <kitchen> (1)"


def test_replies_come_from_the_store_on_a_rerun(tmp_path) -> None:  # type: ignore[no-untyped-def]
    store = OutputCache(tmp_path / "c.sqlite")
    first, second = Scripted(), Scripted()
    for client in (first, second):
        planner = OpenAIPlanner("m")
        planner.configure(LLMSettings(base_url="http://scripted/v1"), store,
                          client=client)  # type: ignore[arg-type]
        assert planner.predict(_requests(4)) == ["[WALK] <kitchen> (1)"] * 4
    assert (first.calls, second.calls) == (4, 0)
    assert planner.usage()["cached_replies"] == 4
