"""``LLMSettings``: how an LLM planner is asked (endpoint, prompt, decoding) and how hard
(concurrency, timeouts, retries, budgets). Validated on construction (``ConfigError``).

Only :meth:`LLMSettings.identity` (what changes replies: endpoint, prompt, decoding, guided
decoding) is part of a run's identity and cache keys; concurrency, timeouts, retries and
budgets change how fast or how far a run gets, never what it computes.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from vheval.errors import ConfigError

__all__ = ["DEFAULT_BASE_URL", "GUIDED", "LLMSettings"]

#: the official client's default endpoint, used when neither --base-url nor $OPENAI_BASE_URL
DEFAULT_BASE_URL = "https://api.openai.com/v1"
GUIDED = ("none", "json-schema")
_IDENTITY = ("base_url", "prompt", "shots", "shots_seed", "temperature", "top_p", "max_tokens",
             "stop", "guided")


@dataclass(frozen=True, slots=True)
class LLMSettings:
    """Settings of the ``openai`` APM (``vheval run --apm openai=MODEL ...``)."""

    base_url: str | None = None
    """The API root (``http://127.0.0.1:8000/v1``); None = ``$OPENAI_BASE_URL``, else
    :data:`DEFAULT_BASE_URL` (resolved by :meth:`resolved`)."""
    api_key_env: str = "OPENAI_API_KEY"
    """The environment variable holding the API key (the key itself is never a setting, so it
    never reaches a manifest, a log, a cache key or an error message)."""
    prompt: str = "vh-program"
    """Template name (``vh-program``, ``vh-fewshot``, ``vh-json``, ``eai-action-sequencing``) or
    a template file (``.toml``)."""
    shots: int | None = None
    """Few-shot examples from the training split (None = the template's own number)."""
    shots_seed: int = 0
    """Which examples (fixed by this seed, independent of the run seeds)."""
    temperature: float = 0.0
    """0 = greedy (no seed sent); > 0 samples with the run's seed (``--seeds``) as ``seed``."""
    top_p: float = 1.0
    """Nucleus sampling mass (sent as is)."""
    max_tokens: int = 256
    """Most completion tokens per reply."""
    stop: tuple[str, ...] = ()
    """Stop sequences (at most 4, the API's limit)."""
    guided: str = "none"
    """``json-schema``: send the reply's JSON schema as ``response_format`` (templates with a
    JSON reply format; servers that do not support it ignore it or refuse the request)."""
    max_concurrency: int = 8
    """Requests in flight at once (at most the batch size: raise ``--batch-size`` too)."""
    timeout_s: float = 120.0
    """Seconds one HTTP request may take."""
    max_retries: int = 5
    """Retries of one request on 408/409/429/5xx and connection errors (exponential backoff
    with full jitter, at least the server's ``Retry-After``)."""
    max_requests: int | None = None
    """Budget: most chat requests this session sends (retries included); None = no limit."""
    max_tokens_total: int | None = None
    """Budget: most prompt + completion tokens this session spends; None = no limit."""

    def __post_init__(self) -> None:
        if isinstance(self.stop, list):
            object.__setattr__(self, "stop", tuple(self.stop))
        if self.base_url is not None:
            url = str(self.base_url).strip().rstrip("/")
            if not url.startswith(("http://", "https://")):
                raise ConfigError(f"--base-url must be an http(s) URL, got {self.base_url!r}",
                                  hint="e.g. --base-url http://127.0.0.1:8000/v1")
            object.__setattr__(self, "base_url", url)
        if not self.api_key_env or not self.api_key_env.replace("_", "").isalnum():
            raise ConfigError(f"--api-key-env must name an environment variable, got "
                              f"{self.api_key_env!r}")
        if self.guided not in GUIDED:
            raise ConfigError(f"--guided must be one of {', '.join(GUIDED)}, got {self.guided!r}")
        for key, low in (("temperature", 0.0), ("top_p", 0.0), ("timeout_s", 0.0)):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < low:
                raise ConfigError(f"{key} must be a finite number >= {low:g}, got {value!r}")
        if not 0 < self.top_p <= 1:
            raise ConfigError(f"top_p must be in (0, 1], got {self.top_p!r}")
        if not self.timeout_s > 0:
            raise ConfigError(f"timeout_s must be > 0, got {self.timeout_s!r}")
        for key in ("max_tokens", "max_concurrency"):
            _positive(key, getattr(self, key))
        for key in ("max_requests", "max_tokens_total"):
            if getattr(self, key) is not None:
                _positive(key, getattr(self, key))
        for key in ("max_retries", "shots_seed"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"{key} must be a non-negative integer, got {value!r}")
        if self.shots is not None and (isinstance(self.shots, bool) or self.shots < 0):
            raise ConfigError(f"shots must be a non-negative integer, got {self.shots!r}")
        if len(self.stop) > 4 or not all(isinstance(s, str) and s for s in self.stop):
            raise ConfigError(f"stop takes at most 4 non-empty strings, got {list(self.stop)!r}")

    @classmethod
    def from_mapping(cls, raw: Mapping[str, Any], *, source: str = "flags") -> LLMSettings:
        """From loose values (a TOML ``[llm]`` table or flags; ``None`` = not given).

        Raises:
            ConfigError: an unknown key (named with ``source``) or a bad value.
        """
        known = {f.name for f in fields(cls)}
        values: dict[str, Any] = {}
        for key, value in raw.items():
            name = key.replace("-", "_")
            if name not in known:
                raise ConfigError(f"unknown LLM setting {key!r} in {source}",
                                  hint=f"known: {', '.join(sorted(known))}")
            if value is None:
                continue
            if name == "stop" and isinstance(value, str):
                value = (value,)
            if name in ("temperature", "top_p", "timeout_s") and isinstance(value, str):
                try:
                    value = float(value)
                except ValueError:
                    raise ConfigError(f"{key} in {source} must be a number, got {value!r}") \
                        from None
            values[name] = value
        return cls(**values)

    def resolved(self) -> LLMSettings:
        """These settings with ``base_url`` filled in (``$OPENAI_BASE_URL`` or the default)."""
        if self.base_url is not None:
            return self
        from dataclasses import replace

        return replace(self, base_url=os.environ.get("OPENAI_BASE_URL") or DEFAULT_BASE_URL)

    def identity(self) -> dict[str, Any]:
        """What changes the replies (run identity, cache keys)."""
        out = {k: v for k, v in asdict(self.resolved()).items() if k in _IDENTITY}
        out["stop"] = list(self.stop)
        return out

    def to_json(self) -> dict[str, Any]:
        """Every setting, JSON-ready (the manifest; holds no secret)."""
        out = asdict(self.resolved())
        out["stop"] = list(self.stop)
        return out

    def is_default(self) -> bool:
        """True when nothing was set (a non-LLM run then carries no ``llm`` identity)."""
        return self == LLMSettings()


def _positive(key: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{key} must be a positive integer, got {value!r}")
