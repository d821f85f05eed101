"""The ``openai`` APM: any OpenAI-compatible chat-completions endpoint as the action planner.

``vheval run --apm openai=MODEL --base-url URL``: each request becomes a prompt
(:mod:`.prompts`), the prompt a reply (:mod:`.client`, at most ``max_concurrency`` in flight),
the reply a program (:mod:`.replies`). Replies are cached one by one as they arrive, keyed by
(base URL, model, the full messages, the request parameters), in the run's output cache, so a
rerun or an interrupted run sends no request twice. See docs/design/models.md, "LLM planners".
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from typing import TYPE_CHECKING, Any, Protocol

from vheval.errors import ConfigError
from vheval.models.types import ActionRequest, Decoding, OutputUnavailable

from .client import ChatClient, RequestRejected
from .prompts import (
    Example,
    PromptTemplate,
    get_template,
    pick_examples,
    render_messages,
    template_inputs,
)
from .replies import parse_reply, unparsable_text, vh_json_schema
from .settings import LLMSettings

if TYPE_CHECKING:
    from vheval.data.episode import Episode

__all__ = ["PARSER_VERSION", "OpenAIPlanner", "ReplyStore", "build", "configure_predictor"]

#: bump when what a reply is turned into changes (part of ``describe()``, so of cache keys)
PARSER_VERSION = 1
_REPLY_KEY_VERSION = 1


class ReplyStore(Protocol):
    """Where replies are cached (:class:`vheval.pipeline.cache.OutputCache`)."""

    def get_many(self, keys: Sequence[str | None]) -> dict[str, Any]: ...

    def put_many(self, items: Mapping[str | None, Any], *, adapter: str = "") -> None: ...


class _NoStore:
    def get_many(self, keys: Sequence[str | None]) -> dict[str, Any]:
        return {}

    def put_many(self, items: Mapping[str | None, Any], *, adapter: str = "") -> None:
        return None


def reply_key(base_url: str, model: str, messages: Sequence[Mapping[str, str]],
              params: Mapping[str, Any]) -> str:
    """The cache key of one request: SHA-256 over the endpoint, model, every message and every
    request parameter (never the API key)."""
    blob = json.dumps({"v": _REPLY_KEY_VERSION, "kind": "llm-reply", "base_url": base_url,
                       "model": model, "messages": list(messages), "params": dict(params)},
                      sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


class OpenAIPlanner:
    """An :class:`~vheval.models.types.ActionPredictor` over a chat-completions endpoint.

    Built by the registry with defaults; :meth:`configure` (called by the runner before any
    work) gives it the run's :class:`LLMSettings` and cache and checks the endpoint.
    """

    name = "openai"
    fit_on = "train"

    def __init__(self, model: str) -> None:
        if not model.strip():
            raise ConfigError("--apm openai needs a model name: --apm openai=MODEL")
        self.model = model.strip()
        self.settings = LLMSettings().resolved()
        self.template: PromptTemplate = get_template(self.settings.prompt)
        self.examples: list[Example] = []
        self.decoding = self._decoding()
        self.output_depends_on = template_inputs(self.template)
        self._store: ReplyStore = _NoStore()
        self._client: ChatClient | None = None
        self._rejected: dict[str, str] = {}
        self._memo: dict[str, str] = {}
        """Replies of the latest batch: the pipeline retries a failed batch item by item, and
        with ``--no-cache`` nothing else would keep those items from being asked again."""

    # -- setup -------------------------------------------------------------------------------

    def configure(self, settings: LLMSettings, store: ReplyStore | None, *,
                  preflight: bool = True, client: ChatClient | None = None) -> None:
        """Use ``settings`` and cache replies in ``store``; check URL, key and model.

        ``client`` replaces the :class:`ChatClient` built from ``settings`` (anything with its
        ``complete``, ``preflight``, ``usage`` and ``base_url``).

        Raises:
            ConfigError: a bad prompt, or ``--guided json-schema`` with a line-format prompt.
            AdapterError: the endpoint is unreachable, refuses the key or lacks the model.
        """
        self.settings = settings.resolved()
        self.template = get_template(self.settings.prompt).with_shots(self.settings.shots)
        if self.settings.guided == "json-schema" and self.template.reply_format == "vh-lines":
            raise ConfigError(f"--guided json-schema needs a prompt with a JSON reply; "
                              f"{self.template.name!r} asks for program lines",
                              hint="use --prompt vh-json (or eai-action-sequencing)")
        self.decoding = self._decoding()
        self.output_depends_on = template_inputs(self.template)
        self._store = store if store is not None else _NoStore()
        self._client = client if client is not None else ChatClient(self.model, self.settings)
        if preflight:
            self._client.preflight()

    def _decoding(self) -> Decoding:
        s = self.settings
        if s.temperature > 0:
            return Decoding("sample", 1, s.max_tokens, seed=0, temperature=s.temperature)
        return Decoding("greedy", 1, s.max_tokens)

    def describe(self) -> dict[str, Any]:
        """Endpoint, model, the whole prompt template (with digest) and how replies are asked
        for and parsed: the manifest entry and the pipeline's cache identity (no key)."""
        s = self.settings
        return {
            "name": self.name,
            "args": {"model": self.model, "base_url": s.base_url},
            "checkpoint_digest": None,
            "prompt": {**self.template.to_json(), "shots_seed": s.shots_seed},
            "request": self.request_params(seed=self.decoding.seed),
            "reply_format": self.template.reply_format,
            "guided": s.guided,
            "parser_version": PARSER_VERSION,
            "api_key_env": s.api_key_env,
        }

    def request_params(self, *, seed: int | None) -> dict[str, Any]:
        """The chat-completions parameters every request carries (recorded, cache-keyed)."""
        s = self.settings
        params: dict[str, Any] = {"temperature": s.temperature, "top_p": s.top_p,
                                  "max_tokens": s.max_tokens}
        if s.temperature > 0 and seed is not None:
            params["seed"] = seed
        if s.stop:
            params["stop"] = list(s.stop)
        if s.guided == "json-schema":
            schema = (vh_json_schema() if self.template.reply_format == "vh-json"
                      else _eai_schema())
            params["response_format"] = {"type": "json_schema", "json_schema": {
                "name": self.template.reply_format.replace("-", "_"), "schema": schema,
                "strict": self.template.reply_format == "vh-json"}}
        return params

    def fit(self, episodes: Sequence[Episode]) -> None:
        """Pick the few-shot examples (the template's ``shots``) from the training split."""
        self.examples = pick_examples(episodes, self.template.shots, self.settings.shots_seed)

    # -- inference ---------------------------------------------------------------------------

    def messages(self, request: ActionRequest) -> list[dict[str, str]]:
        """The chat messages sent for ``request``."""
        return render_messages(self.template, request, self.examples)

    def predict(self, requests: Sequence[ActionRequest]) -> list[str]:
        """One program text per request (canonical lines, ``[END]``, "" for an empty reply, or
        the commented-out reply when it holds no step: the pipeline's ``parse_error``).

        Raises:
            OutputUnavailable: ``apm:request_rejected`` (the endpoint refused a request).
            BudgetExhausted, EndpointLost: the run must stop (replies so far are cached).
        """
        client = self._require_client()
        params = self.request_params(seed=self.decoding.seed)
        asks = [self.messages(r) for r in requests]
        keys = [reply_key(client.base_url, self.model, m, params) for m in asks]
        for key in keys:
            if key in self._rejected:
                raise OutputUnavailable("apm:request_rejected", self._rejected[key])
        texts = self._replies(client, asks, keys, params)
        return [self._program(texts[k], r.mode) for k, r in zip(keys, requests, strict=True)]

    def _replies(self, client: ChatClient, asks: list[list[dict[str, str]]], keys: list[str],
                 params: Mapping[str, Any]) -> dict[str, str]:
        if not set(keys) <= set(self._memo) | set(self._rejected):
            self._memo = {}  # a new batch, not the item-by-item retry of the last one
        texts = {k: self._memo[k] for k in keys if k in self._memo}
        found = self._store.get_many([k for k in keys if k not in texts])
        for key in keys:
            value = found.get(key)
            if isinstance(value, dict) and isinstance(value.get("text"), str):
                texts[key] = value["text"]
        client.usage.cached_replies += len(found)
        todo = {k: m for k, m in zip(keys, asks, strict=True) if k not in texts}
        if not todo:
            return texts
        stop: BaseException | None = None
        workers = max(1, min(self.settings.max_concurrency, len(todo)))
        with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="vheval-llm") as pool:
            pending: dict[Future[Any], str] = {
                pool.submit(client.complete, m, params): k for k, m in todo.items()}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    key = pending.pop(fut)
                    try:
                        reply = fut.result()
                    except RequestRejected as exc:
                        self._rejected[key] = str(exc)
                        continue
                    except BaseException as exc:  # noqa: BLE001 - kept; raised once all are in
                        stop = stop or exc
                        continue
                    texts[key] = self._memo[key] = reply.text
                    # stored as each reply arrives (in this thread: one SQLite connection)
                    self._store.put_many({key: reply.to_json()}, adapter=self.name)
        if stop is not None:
            raise stop
        rejected = [k for k in keys if k in self._rejected]
        if rejected:
            raise OutputUnavailable("apm:request_rejected", self._rejected[rejected[0]])
        return texts

    def _program(self, text: str, mode: str) -> str:
        if not text.strip():
            return ""
        parsed = parse_reply(self.template.reply_format, text, mode)
        if parsed.program is None:
            return unparsable_text(text, parsed.problem or "no program step")
        return parsed.program

    def usage(self) -> dict[str, int]:
        """This session's requests, retries, cached replies and tokens."""
        return self._client.usage.to_json() if self._client is not None else {}

    def _require_client(self) -> ChatClient:
        if self._client is None:  # built outside a run (tests, scripts): default settings
            self.configure(self.settings, None)
        assert self._client is not None
        return self._client


def _eai_schema() -> dict[str, Any]:
    from .eai_prompt import eai_schema

    return eai_schema()


def build(arg: str | None, *, device: str = "cpu", allow_pickle: bool = False,
          trust_remote_code: bool = False, decoding: Decoding | None = None) -> OpenAIPlanner:
    """Registry factory: ``openai=MODEL`` (device, pickle and remote-code options do not apply:
    nothing is loaded locally)."""
    if not arg:
        raise ConfigError("--apm openai needs a model name",
                          hint="--apm openai=MODEL --base-url http://127.0.0.1:8000/v1")
    return OpenAIPlanner(arg)


def configure_predictor(predictor: object, settings: LLMSettings | None, store: ReplyStore,
                        *, num_beams: int = 1, id_mode: str = "class") -> None:
    """Give an LLM planner the run's settings and cache (checking its endpoint); refuse LLM
    settings for an APM that does not read them.

    Raises:
        ConfigError: LLM settings with another APM, ``--num-beams`` with an LLM, or EAI's
            reply format (graph node ids) without ``--id-mode node``.
        AdapterError: the endpoint check failed.
    """
    configure = getattr(predictor, "configure", None)
    if not isinstance(predictor, OpenAIPlanner) or not callable(configure):
        if settings is not None and not settings.is_default():
            raise ConfigError(
                f"LLM settings (--base-url, --prompt, --temperature, ...) are only read by "
                f"--apm openai=MODEL, not by {getattr(predictor, 'name', predictor)!r}",
                hint="drop them, or use --apm openai=MODEL")
        return
    if num_beams > 1:
        raise ConfigError("--num-beams does not apply to an LLM endpoint",
                          hint="use --temperature and --seeds for sampled trials")
    settings = settings or LLMSettings()
    template = get_template(settings.prompt)
    if template.reply_format == "eai-json" and id_mode != "node":
        raise ConfigError(f"the prompt {template.name!r} asks for EAI's reply format, which "
                          "names objects by graph node id",
                          hint="add --id-mode node (EAI's reading of an id)")
    configure(settings, store)
