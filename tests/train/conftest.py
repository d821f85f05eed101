"""Tiny seq2seq models and a word-level tokenizer for the training tests (built in memory)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from vheval.models.train.data import ApmExample

from .train_helpers import make_examples


def _texts() -> list[str]:
    return [e.source for e in make_examples()] + [e.target for e in make_examples()]


@pytest.fixture()
def examples() -> list[ApmExample]:
    return make_examples()


@pytest.fixture(scope="session")
def tiny_factory(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """``(arch, seed) -> folder`` of a tiny checkpoint built by vheval.models.tiny (cached)."""
    from vheval.models.tiny import build_tiny

    built: dict[tuple[str, int], Path] = {}

    def make(arch: str = "bart", seed: int = 0) -> Path:
        if (arch, seed) not in built:
            out = tmp_path_factory.mktemp(f"tiny-{arch}-{seed}")
            built[(arch, seed)] = build_tiny(arch, out, texts=_texts(), seed=seed)
        return built[(arch, seed)]

    return make


@pytest.fixture()
def tokenizer(tiny_factory: Callable[..., Path]) -> Any:
    from transformers import AutoTokenizer

    return AutoTokenizer.from_pretrained(tiny_factory())


@pytest.fixture()
def model_factory(tiny_factory: Callable[..., Path]) -> Callable[..., Any]:
    """``(seed=0, dropout=0.0) -> tiny BART`` loaded through ``from_pretrained``."""

    def make(*, seed: int = 0, dropout: float = 0.0) -> Any:
        from transformers import BartForConditionalGeneration

        return BartForConditionalGeneration.from_pretrained(tiny_factory("bart", seed),
                                                            dropout=dropout)

    return make
