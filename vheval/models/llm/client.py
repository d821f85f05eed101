"""The chat-completions client: the official ``openai`` package, with vheval's own retry loop,
budgets, usage accounting and key redaction.

- The API key comes only from the environment variable the settings name; it is never stored
  on anything that is written out, and :func:`redact` scrubs it (and anything shaped like an
  ``sk-`` key) from every message that leaves this module.
- Retries (the client's own are off, so each attempt is counted and budgeted): 408, 409, 429,
  5xx and connection errors and timeouts, up to ``max_retries`` times, waiting
  :func:`backoff_delay` (exponential, full jitter, never less than ``Retry-After``).
- Budgets (``max_requests``, ``max_tokens_total``) are checked before every attempt; one that is
  reached raises :class:`BudgetExhausted`, which stops the run (records kept).
See docs/design/models.md, "LLM planners".
"""

from __future__ import annotations

import email.utils
import os
import random
import re
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from vheval.errors import EXIT_INPUT, EXIT_RUNTIME, AdapterError, ConfigError, RunStopped

from .settings import LLMSettings

__all__ = [
    "BudgetExhausted",
    "ChatClient",
    "EndpointLost",
    "Reply",
    "RequestRejected",
    "Usage",
    "backoff_delay",
    "redact",
    "retry_after_s",
]

_RETRY_STATUS = frozenset({408, 409, 429})
_KEY_SHAPE = re.compile(r"\b(sk|rk|pk)-[A-Za-z0-9_*\-]{4,}")
#: the longest wait one retry honours from a server's Retry-After (a longer one stops the run)
MAX_RETRY_AFTER_S = 120.0
_BASE_DELAY_S = 0.5
_MAX_DELAY_S = 30.0


class BudgetExhausted(RunStopped):
    """``--max-requests`` / ``--max-tokens-total`` reached: the run stops, its records stay."""

    exit_code = EXIT_INPUT


class EndpointLost(RunStopped):
    """The endpoint stopped answering (retries spent) or stopped accepting the key mid-run:
    the run stops rather than scoring the missing replies as the model's failures."""

    exit_code = EXIT_RUNTIME


class RequestRejected(Exception):
    """The endpoint refused one request for a reason of its own (HTTP 400/404/413/422: prompt
    too long, bad parameter): that episode fails with ``apm:request_rejected``."""


def redact(text: str, secret: str | None) -> str:
    """``text`` without ``secret`` and without anything shaped like an API key."""
    if secret:
        text = text.replace(secret, "[redacted]")
    return _KEY_SHAPE.sub("[redacted]", text)


def backoff_delay(attempt: int, retry_after: float | None, rng: random.Random, *,
                  base: float = _BASE_DELAY_S, cap: float = _MAX_DELAY_S) -> float:
    """Seconds to wait before retry ``attempt`` (0-based): full jitter over
    ``min(cap, base * 2**attempt)``, and never less than the server's ``Retry-After``."""
    jitter = rng.uniform(0.0, min(cap, base * 2 ** attempt))
    return max(jitter, retry_after or 0.0)


def retry_after_s(headers: Mapping[str, str] | None, now: datetime | None = None) -> float | None:
    """``Retry-After`` (seconds or an HTTP date) or ``retry-after-ms``, in seconds; None when
    absent or unreadable."""
    if not headers:
        return None
    lowered = {str(k).lower(): str(v) for k, v in headers.items()}
    try:
        if "retry-after-ms" in lowered:
            return max(0.0, float(lowered["retry-after-ms"]) / 1000.0)
        value = lowered.get("retry-after")
        if value is None:
            return None
        try:
            return max(0.0, float(value))
        except ValueError:
            when = email.utils.parsedate_to_datetime(value)
            if when.tzinfo is None:
                when = when.replace(tzinfo=UTC)
            return max(0.0, (when - (now or datetime.now(UTC))).total_seconds())
    except (TypeError, ValueError, OverflowError):
        return None


@dataclass(frozen=True, slots=True)
class Reply:
    """One completion."""

    text: str
    """The message content ("" when the server sent none)."""
    prompt_tokens: int
    """Prompt tokens the server counted (0 when it did not say)."""
    completion_tokens: int
    """Completion tokens the server counted."""
    finish_reason: str | None
    """``stop``, ``length``..."""

    def to_json(self) -> dict[str, Any]:
        return {"text": self.text, "prompt_tokens": self.prompt_tokens,
                "completion_tokens": self.completion_tokens, "finish_reason": self.finish_reason}

    @classmethod
    def from_json(cls, value: Any) -> Reply | None:
        if not isinstance(value, dict) or not isinstance(value.get("text"), str):
            return None
        return cls(value["text"], _int(value.get("prompt_tokens")),
                   _int(value.get("completion_tokens")),
                   value.get("finish_reason") if isinstance(value.get("finish_reason"), str)
                   else None)


def _int(value: Any) -> int:
    return value if isinstance(value, int) and not isinstance(value, bool) and value >= 0 else 0


@dataclass(slots=True)
class Usage:
    """What this session asked of the endpoint (thread-safe counters)."""

    requests: int = 0
    """HTTP chat requests sent (retries included)."""
    replies: int = 0
    """Completions received."""
    retries: int = 0
    """Attempts that were retries."""
    rejected: int = 0
    """Requests the endpoint refused (``apm:request_rejected``)."""
    cached_replies: int = 0
    """Replies served from the cache instead of a request."""
    prompt_tokens: int = 0
    """Prompt tokens of the replies received."""
    completion_tokens: int = 0
    """Completion tokens of the replies received."""
    cut_at_max_tokens: int = 0
    """Replies the server ended at ``max_tokens`` (``finish_reason: length``): their last step
    may be cut off (raise ``--max-tokens``)."""
    max_in_flight: int = 0
    """Most requests in flight at once."""
    in_flight: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def to_json(self) -> dict[str, int]:
        return {"requests": self.requests, "replies": self.replies, "retries": self.retries,
                "rejected": self.rejected, "cached_replies": self.cached_replies,
                "prompt_tokens": self.prompt_tokens,
                "completion_tokens": self.completion_tokens,
                "total_tokens": self.prompt_tokens + self.completion_tokens,
                "cut_at_max_tokens": self.cut_at_max_tokens,
                "max_in_flight": self.max_in_flight}


class ChatClient:
    """One endpoint and model, with budgets and retries; safe to call from several threads.

    Raises:
        ConfigError: the ``openai`` package is not installed.
    """

    def __init__(self, model: str, settings: LLMSettings, *, rng: random.Random | None = None,
                 sleep: Any = time.sleep) -> None:
        try:
            import openai
        except ImportError:
            raise ConfigError("--apm openai needs the openai package",
                              hint="pip install 'vheval[llm]'") from None
        self._openai = openai
        self.model = model
        self.settings = settings.resolved()
        self.base_url = str(self.settings.base_url)
        self._key = os.environ.get(self.settings.api_key_env) or None
        self.key_set = self._key is not None
        self.usage = Usage()
        self._rng = rng or random.Random()
        self._sleep = sleep
        self._client = openai.OpenAI(base_url=self.base_url, api_key=self._key or "not-set",
                                     max_retries=0, timeout=self.settings.timeout_s)

    # -- before any work ---------------------------------------------------------------------

    def preflight(self) -> list[str]:
        """Check the URL, the key and the model (``GET /models``); returns the served model ids.

        Raises:
            AdapterError: unreachable URL, refused key, not an API root, unknown model (exit 2;
                the message names the URL and model, never the key).
        """
        openai = self._openai
        where = f"the OpenAI-compatible endpoint {self.base_url}"
        for attempt in range(self.settings.max_retries + 1):
            try:
                ids = [str(m.id) for m in self._client.models.list().data]
                break
            except openai.APIConnectionError as exc:
                raise AdapterError(
                    f"cannot reach {where} to run model {self.model!r}: {self._clean(exc)}",
                    hint="start the server, or fix --base-url (the API root, usually ending "
                         "in /v1)") from None
            except openai.APIStatusError as exc:
                status = exc.status_code
                if status in (401, 403):
                    env = self.settings.api_key_env
                    said = "" if self.key_set else f" (${env} is not set)"
                    raise AdapterError(
                        f"{where} refused the API key from ${env}{said} (HTTP {status}) for "
                        f"model {self.model!r}",
                        hint=f"export {env}=<your key>, or name the variable that holds it "
                             "with --api-key-env") from None
                if status == 404:
                    raise AdapterError(
                        f"{self.base_url}/models answered HTTP 404: {self.base_url} is not an "
                        f"OpenAI-compatible API root (model {self.model!r})",
                        hint="the base URL usually ends in /v1, e.g. "
                             "--base-url http://127.0.0.1:8000/v1") from None
                if _retryable_status(status) and attempt < self.settings.max_retries:
                    self._sleep(backoff_delay(attempt, retry_after_s(_headers(exc)), self._rng))
                    continue
                raise AdapterError(f"{where} answered HTTP {status} to GET /models for model "
                                   f"{self.model!r}: {self._clean(exc)}") from None
        if self.model not in ids:
            shown = ", ".join(sorted(ids)[:20]) or "none"
            raise AdapterError(f"{where} does not serve model {self.model!r}; it lists: {shown}",
                               hint="name one of those: --apm openai=NAME")
        return ids

    # -- requests ----------------------------------------------------------------------------

    def complete(self, messages: Sequence[Mapping[str, str]], params: Mapping[str, Any]) -> Reply:
        """One chat completion, retried on transient errors, within the budgets.

        Raises:
            BudgetExhausted: a budget is reached before the request could be sent.
            EndpointLost: retries spent, or the key refused mid-run.
            RequestRejected: the endpoint refused this request (400/404/413/422).
        """
        openai = self._openai
        last = ""
        for attempt in range(self.settings.max_retries + 1):
            self._spend(retry=attempt > 0)
            try:
                response = self._client.chat.completions.create(
                    model=self.model, messages=list(messages), **params)
            except openai.APIStatusError as exc:
                status, last = exc.status_code, f"HTTP {exc.status_code}: {self._clean(exc)}"
                if status in (401, 403):
                    raise EndpointLost(
                        f"{self.base_url} refused the API key from ${self.settings.api_key_env} "
                        f"(HTTP {status}) mid-run for model {self.model!r}; the records written "
                        "so far are kept", hint="fix the key and rerun the same command to "
                                                "resume") from None
                if not _retryable_status(status):
                    with self.usage._lock:
                        self.usage.rejected += 1
                    raise RequestRejected(f"{self.base_url} rejected the request for model "
                                          f"{self.model!r} ({last})") from None
                wait = retry_after_s(_headers(exc))
            except openai.APIConnectionError as exc:  # includes timeouts
                last, wait = f"{type(exc).__name__}: {self._clean(exc)}", None
            else:
                return self._received(response)
            finally:
                with self.usage._lock:
                    self.usage.in_flight -= 1
            if attempt == self.settings.max_retries:
                break
            if wait is not None and wait > MAX_RETRY_AFTER_S:
                last += f" (Retry-After {wait:.0f} s is over the {MAX_RETRY_AFTER_S:.0f} s vheval waits)"
                break
            self._sleep(backoff_delay(attempt, wait, self._rng))
        raise EndpointLost(
            f"{self.base_url} did not answer model {self.model!r} after "
            f"{self.settings.max_retries} retries ({last}); the records written so far are kept",
            hint="rerun the same command to resume once the endpoint answers (replies already "
                 "received are cached)")

    def _spend(self, *, retry: bool) -> None:
        """Count one attempt, or raise :class:`BudgetExhausted` if a budget forbids it."""
        s, u = self.settings, self.usage
        with u._lock:
            if s.max_requests is not None and u.requests >= s.max_requests:
                raise BudgetExhausted(
                    f"the request budget (--max-requests {s.max_requests}) is spent: "
                    f"{u.requests} requests sent to {self.base_url}",
                    hint="rerun the same command with a larger budget (or none) to go on: "
                         "records and replies so far are kept")
            total = u.prompt_tokens + u.completion_tokens
            if s.max_tokens_total is not None and total >= s.max_tokens_total:
                raise BudgetExhausted(
                    f"the token budget (--max-tokens-total {s.max_tokens_total}) is spent: "
                    f"{total} tokens used with {self.base_url}",
                    hint="rerun the same command with a larger budget (or none) to go on: "
                         "records and replies so far are kept")
            u.requests += 1
            u.retries += int(retry)
            u.in_flight += 1
            u.max_in_flight = max(u.max_in_flight, u.in_flight)

    def _received(self, response: Any) -> Reply:
        choice = response.choices[0] if getattr(response, "choices", None) else None
        message = getattr(choice, "message", None)
        content = getattr(message, "content", None)
        usage = getattr(response, "usage", None)
        reply = Reply(content if isinstance(content, str) else "",
                      _int(getattr(usage, "prompt_tokens", 0)),
                      _int(getattr(usage, "completion_tokens", 0)),
                      getattr(choice, "finish_reason", None))
        with self.usage._lock:
            self.usage.replies += 1
            self.usage.prompt_tokens += reply.prompt_tokens
            self.usage.completion_tokens += reply.completion_tokens
            self.usage.cut_at_max_tokens += int(reply.finish_reason == "length")
        return reply

    def _clean(self, exc: BaseException) -> str:
        text = str(exc) or type(exc).__name__
        text = redact(text, self._key)
        return text if len(text) <= 300 else text[:297] + "..."

    def close(self) -> None:
        self._client.close()


def _retryable_status(status: int) -> bool:
    return status in _RETRY_STATUS or status >= 500


def _headers(exc: Any) -> Mapping[str, str] | None:
    response = getattr(exc, "response", None)
    headers = getattr(response, "headers", None)
    return headers if headers is not None else None
