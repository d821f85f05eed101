"""LLM planners: any OpenAI-compatible chat-completions endpoint as the APM.

Modules: ``settings`` (what a run asks and how hard), ``prompts`` (named, versioned
templates, few-shot examples), ``replies`` (untrusted reply -> program), ``client`` (the
official ``openai`` client with retries, budgets, usage, redaction), ``adapter`` (the
``openai`` registry entry). Nothing here imports ``openai`` until a client is built.
See docs/design/models.md, "LLM planners".
"""

from .settings import LLMSettings

__all__ = ["LLMSettings"]
