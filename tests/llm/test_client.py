"""Client pieces that need no server: backoff, Retry-After, redaction, settings, config."""

from __future__ import annotations

import random
from datetime import UTC, datetime, timedelta
from email.utils import format_datetime

import pytest

from vheval.errors import ConfigError, RunStopped
from vheval.models.llm.client import BudgetExhausted, backoff_delay, redact, retry_after_s
from vheval.models.llm.settings import LLMSettings
from vheval.pipeline.calls import guarded_batch
from vheval.pipeline.config import RunConfig


def test_backoff_is_jittered_exponential_capped_and_honours_retry_after() -> None:
    rng = random.Random(0)
    for attempt in range(8):
        delays = [backoff_delay(attempt, None, rng) for _ in range(200)]
        assert 0 <= min(delays) and max(delays) <= min(30.0, 0.5 * 2 ** attempt)
        assert len(set(delays)) > 100  # jitter, not a fixed schedule
    assert all(backoff_delay(0, 7.5, rng) >= 7.5 for _ in range(50))


def test_retry_after_seconds_ms_and_http_date() -> None:
    now = datetime(2026, 1, 1, tzinfo=UTC)
    assert retry_after_s({"Retry-After": "3"}) == 3.0
    assert retry_after_s({"retry-after-ms": "250"}) == 0.25
    date = format_datetime(now + timedelta(seconds=20), usegmt=True)
    assert retry_after_s({"Retry-After": date}, now=now) == pytest.approx(20.0)
    assert retry_after_s({"Retry-After": "soon"}) is None
    assert retry_after_s({}) is None and retry_after_s(None) is None


def test_redact_removes_the_key_and_key_shapes() -> None:
    key = "sk-proj-abcdefghijklmnop"
    text = f"Incorrect API key provided: {key}; also sk-other***wxyz and {key[3:]}"
    out = redact(text, key)
    assert key not in out and "sk-other" not in out
    assert redact("nothing secret", None) == "nothing secret"


def test_settings_validate_and_only_replies_matter_for_identity() -> None:
    a = LLMSettings(base_url="http://h:1/v1/", max_concurrency=2, max_requests=5)
    b = LLMSettings(base_url="http://h:1/v1", max_concurrency=16, timeout_s=3)
    assert a.base_url == "http://h:1/v1" and a.identity() == b.identity()
    assert a.identity() != LLMSettings(base_url="http://h:1/v1", temperature=0.5).identity()
    for bad in ({"base_url": "h:1"}, {"temperature": -1}, {"top_p": 0}, {"max_tokens": 0},
                {"stop": ("a", "b", "c", "d", "e")}, {"guided": "regex"},
                {"api_key_env": "MY KEY"}, {"max_requests": 0}, {"temperature": float("nan")}):
        with pytest.raises(ConfigError):
            LLMSettings(**bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="unknown LLM setting"):
        LLMSettings.from_mapping({"api_key": "sk-x"})  # a key is never a setting


def test_run_config_llm_identity_defaults_and_refusals(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    plain = RunConfig(sum="oracle", apm="retrieval")
    assert "llm" not in plain.identity()  # earlier runs keep their hashes
    llm = RunConfig(sum="oracle", apm="openai=m")
    assert llm.llm is not None and llm.llm.base_url == "https://api.openai.com/v1"
    monkeypatch.setenv("OPENAI_BASE_URL", "http://127.0.0.1:9/v1")
    moved = RunConfig(sum="oracle", apm="openai=m")
    assert moved.config_hash() != llm.config_hash()  # another endpoint is another run
    fast = RunConfig.from_mapping({"sum": "oracle", "apm": "openai=m",
                                   "llm": {"max_concurrency": 32, "max_requests": 9}})
    assert fast.config_hash() == moved.config_hash()
    with pytest.raises(ConfigError, match="only read by --apm openai"):
        RunConfig.from_mapping({"apm": "retrieval", "llm": {"temperature": 0.7}})


def test_toml_llm_table_and_flags_merge(tmp_path) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "run.toml"
    f.write_text('sum = "oracle"\napm = "openai=m"\n[llm]\nbase_url = "http://h:1/v1"\n'
                 'temperature = 0.5\n')
    cfg = RunConfig.from_toml(f, llm={"max_tokens": 64})
    assert cfg.llm is not None
    assert (cfg.llm.base_url, cfg.llm.temperature, cfg.llm.max_tokens) == ("http://h:1/v1", 0.5, 64)


def test_run_stopped_is_not_confined_to_an_episode() -> None:
    def stop(items: list[int]) -> list[str]:
        raise BudgetExhausted("spent")

    def boom(items: list[int]) -> list[str]:
        raise ValueError("bad")

    with pytest.raises(RunStopped):
        guarded_batch(stop, [1, 2], cap=10)
    assert [o.category for o in guarded_batch(boom, [1, 2], cap=10)] == ["adapter_error"] * 2
