"""Building the decoding grammar of a training run and rebuilding it from a card.

:func:`build_grammar` (training: the token-trie grammar for any tokenizer),
:func:`grammar_from_card` (inference: the grammar a card declares, version 2 or the legacy
surface-form grammar of older cards) and :func:`generation_budget` (``max_new_tokens`` from
the targets' token lengths).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from vheval.errors import ConfigError

from .card import read_card
from .data import TargetMode
from .grammar import ProgramGrammar, arities_from_programs, navigation_verbs_from_programs
from .token_grammar import GRAMMAR_VERSION, StepTrieGrammar, ids_from_programs

__all__ = ["build_grammar", "generation_budget", "grammar_from_card"]


def build_grammar(tokenizer: Any, vocab_size: int, targets: Sequence[str], *,
                  mode: TargetMode = "program", reached: bool = True,
                  objects: Sequence[str] = ()) -> StepTrieGrammar:
    """The decoding grammar for ``tokenizer`` (tries of its own pieces, any tokenizer family):
    verb arities, script ids and (with ``reached``) the navigation verbs learned from
    ``targets``; ``objects`` are the classes allowed when a request has no scene graph (the
    targets' objects are always included).

    Raises:
        ConfigError: the grammar cannot produce some target token for token (named).
    """
    seen = {m.lower() for t in targets for m in _OBJECT_NAMES.findall(t)}
    grammar = StepTrieGrammar.build(
        tokenizer, vocab_size=vocab_size, eos_id=int(tokenizer.eos_token_id),
        special_ids=tokenizer.all_special_ids, arities=arities_from_programs(targets),
        ids=ids_from_programs(targets), objects=sorted(seen | {o.lower() for o in objects}),
        max_steps=1 if mode == "next_step" else None,
        navigation=navigation_verbs_from_programs(targets) if reached and mode == "program"
        else None)
    bad = grammar.check_targets(targets[:64])
    if bad:
        raise ConfigError(f"the decoding grammar cannot produce {len(bad)} training target(s) "
                          f"with this tokenizer, e.g. {bad[0]!r}",
                          hint="train without the grammar (--no-grammar) or with another "
                          "tokenizer family")
    return grammar


_OBJECT_NAMES = re.compile(r"<([^<>]+)>")


def generation_budget(tokenizer: Any, targets: Sequence[str], *, floor: int = 96,
                      ceiling: int = 500) -> int:
    """``max_new_tokens`` for decoding programs: 1.25 x the longest target in this tokenizer's
    pieces (+1 for the end), at least ``floor`` (the word-level default; sub-word programs
    are 1.5-2x longer in tokens and would otherwise be cut off), at most ``ceiling`` (the tiny
    models have 512 positions; vh7 has a 643-piece BPE program)."""
    longest = max((len(tokenizer(t, add_special_tokens=False)["input_ids"]) for t in targets),
                  default=0)
    return min(ceiling, max(floor, -(-longest * 5 // 4) + 1))


def grammar_from_card(folder: str | Path, tokenizer: Any,
                      vocab_size: int) -> ProgramGrammar | StepTrieGrammar | None:
    """The decoding grammar a trained checkpoint was validated with (from its card's
    ``decoding`` block), or None when the card is missing or trained without one. Cards with
    ``grammar_version`` 2 get the token-trie grammar (any tokenizer); older cards (the bundled
    word-level checkpoints) the surface-form grammar they were trained with, so their outputs
    stay what they were. For inference adapters: pass it to :class:`GrammarLogitsProcessor`
    with each request's ``grammar.object_mask(scene_classes(request.graph))``."""
    card = read_card(folder)
    decoding = (card or {}).get("decoding") or {}
    if not decoding.get("grammar"):
        return None
    nav = decoding.get("navigation_verbs")
    arities = {k: tuple(v) for k, v in decoding.get("arities", {}).items()}
    if decoding.get("grammar_version") == GRAMMAR_VERSION:
        return StepTrieGrammar.build(
            tokenizer, vocab_size=vocab_size, eos_id=int(tokenizer.eos_token_id),
            special_ids=tokenizer.all_special_ids, arities=arities,
            ids=list(decoding.get("ids") or ()), objects=list(decoding.get("objects") or ()),
            max_steps=decoding.get("max_steps"), navigation=None if nav is None else list(nav))
    if decoding.get("grammar_version") is not None:
        raise ConfigError(f"{folder}: unknown decoding grammar_version "
                          f"{decoding.get('grammar_version')!r} in the training card",
                          hint=f"this vheval reads version {GRAMMAR_VERSION} (or none)")
    return ProgramGrammar.from_vocab(
        tokenizer.get_vocab(), vocab_size=vocab_size, eos_id=int(tokenizer.eos_token_id),
        special_ids=tokenizer.all_special_ids, arities=arities,
        max_steps=decoding.get("max_steps"), navigation=None if nav is None else list(nav))
