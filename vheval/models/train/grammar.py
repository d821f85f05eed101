"""Grammar-constrained decoding for program-generating APMs.

A VirtualHome program is a sequence of steps ``[VERB] <obj> (id) [<obj> (id)]``. Tiny models
trained from scratch drift off that structure (and invent objects the scene does not hold); a
mask over the next token enforces it: after a verb comes an object, after an object its id,
after the last argument a new verb or the end; objects come only from the scene. The same mask
is applied during sampling (REINFORCE) and when scoring sampled sequences, so the policy whose
gradient is taken is the constrained one. See docs/design/training.md.

This module's :class:`ProgramGrammar` classifies tokens by their surface form (``[WALK]``
verbs, ``<cup>`` objects, ``(1)`` ids: the word-level tokenizer of :mod:`vheval.models.tiny`
keeps them whole); it is kept for the checkpoints trained with it (cards without
``grammar_version``, the bundled ones), whose outputs must not change. New training uses
:class:`vheval.models.train.token_grammar.StepTrieGrammar`, which constrains over token
sequences and works for any tokenizer. :class:`GrammarLogitsProcessor` drives either (the
:class:`DecodingGrammar` protocol). Nothing here imports torch at module level.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, Protocol

from vheval.errors import ConfigError

if TYPE_CHECKING:
    import torch

__all__ = [
    "DecodingGrammar",
    "Expect",
    "GrammarLogitsProcessor",
    "Kind",
    "ProgramGrammar",
    "arities_from_programs",
    "format_program_tokens",
    "navigation_verbs_from_programs",
]

_VERB = re.compile(r"^\[([A-Za-z_]+)\]$")
_OBJECT = re.compile(r"^<([^<>\s]+)>$")
_ID = re.compile(r"^\(\d+(?:\.\d+)?\)$")
_DIGITS = re.compile(r"^\d+$")
_STEP = re.compile(r"\[([A-Za-z_]+)\]((?:\s*<[^<>]+>\s*\([\d.]+\))*)")
_ARG = re.compile(r"<[^<>]+>\s*\([\d.]+\)")
#: word-start markers of sentencepiece/Metaspace ("\u2581") and byte-level BPE ("\u0120")
_MARKERS = "\u2581\u0120 "

#: token kinds: a whole verb/object/id, the pieces of a split id, a line separator, the end
Kind = Literal["verb", "object", "id", "open", "digit", "dot", "close", "sep", "end"]
Expect = frozenset[Kind]


class DecodingGrammar(Protocol):
    """What the decoding code needs of a grammar (both grammars implement it)."""

    @property
    def navigation(self) -> Any:
        """None when the reached-objects rule is off."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """Summary for cards and ``describe()``."""
        ...

    def object_mask(self, names: Iterable[str] | None) -> Any:
        """The per-request constraint for a scene holding ``names`` (None: unconstrained)."""
        ...

    def allowed_mask(self, generated: Sequence[int], objects: Any = None) -> torch.Tensor:
        """Boolean mask of the tokens allowed after ``generated``."""
        ...

    def sequence_masks(self, sequences: torch.Tensor, objects: Sequence[Any]) -> torch.Tensor:
        """``[B, T-1, V]`` masks for teacher-forced scoring."""
        ...


def arities_from_programs(programs: Iterable[str]) -> dict[str, tuple[int, ...]]:
    """Verb -> the argument counts seen for it in ``programs`` (``{"WALK": (1,), "PUTIN": (2,)}``).

    Learned from the training targets rather than hard-coded, so a data set with other verbs
    (or one-argument ``PUTBACK`` spellings) gets a matching grammar.
    """
    seen: dict[str, set[int]] = {}
    for text in programs:
        for match in _STEP.finditer(text):
            verb = match.group(1).upper()
            seen.setdefault(verb, set()).add(len(_ARG.findall(match.group(2))))
    return {verb: tuple(sorted(n)) for verb, n in sorted(seen.items())}


def navigation_verbs_from_programs(programs: Iterable[str]) -> frozenset[str]:
    """Verbs that name an object no earlier step named, somewhere in ``programs``.

    Every other verb only ever acts on objects already reached; on the demo and on all 518
    scene-1 programs this yields ``WALK``/``FIND``-like verbs and the rule holds for every
    gold program (docs/design/training.md).
    """
    nav: set[str] = set()
    for text in programs:
        seen: set[str] = set()
        for match in _STEP.finditer(text):
            names = re.findall(r"<([^<>]+)>", match.group(2))
            if any(n not in seen for n in names):
                nav.add(match.group(1).upper())
            seen.update(names)
    return frozenset(nav)


def format_program_tokens(text: str) -> str:
    """Put each ``[VERB]`` of a decoded (whitespace-joined) program on its own line."""
    steps = [m.group(0).strip() for m in re.finditer(r"\[[^\[\]]*\][^\[]*", text)]
    return "\n".join(" ".join(s.split()) for s in steps if s)


def _surface(token: str) -> str:
    return token.lstrip(_MARKERS) or token


def _kind_of(token: str) -> tuple[Kind | None, str]:
    """The token's kind and its payload (verb or object name)."""
    s = _surface(token)
    if m := _VERB.match(s):
        return "verb", m.group(1).upper()
    if m := _OBJECT.match(s):
        return "object", m.group(1).lower()
    if _ID.match(s):
        return "id", ""
    if s == "(":
        return "open", ""
    if _DIGITS.match(s):
        return "digit", ""
    if s == ".":
        return "dot", ""
    if s == ")":
        return "close", ""
    if token.strip(_MARKERS) == "" and "\n" in token or s in ("\n", "\u010a"):
        return "sep", ""
    return None, ""


@dataclass(frozen=True, slots=True)
class ProgramGrammar:
    """The step grammar over one tokenizer's vocabulary.

    Handles tokenizers that keep ``(1)`` whole and ones that split it into ``(``, digits and
    ``)`` (the tiny tokenizer does, so ids are unbounded); line separators are allowed between
    steps (once). Build it with :meth:`from_vocab`; query :meth:`expect` / :meth:`allowed_mask`.
    """

    vocab_size: int
    """Size of the model's output layer (masks have this length)."""
    verbs: Mapping[int, tuple[int, ...]]
    """Verb token id -> allowed argument counts (0 allowed for e.g. ``[STANDUP]``)."""
    objects: Mapping[str, int]
    """Object class name (lower case, without brackets) -> token id."""
    kinds: Mapping[int, Kind]
    """Token id -> kind, for every program token (verbs and objects included)."""
    eos_id: int
    """End-of-sequence token id."""
    skip: frozenset[int]
    """Special tokens ignored when reading a prefix (bos, pad, decoder start)."""
    min_steps: int = 1
    """The end is allowed only after this many complete steps."""
    max_steps: int | None = None
    """Only the end is allowed after this many steps (1 for next-step prediction)."""
    navigation: frozenset[int] | None = None
    """Verb token ids whose arguments may be any scene object (``[WALK]``, ``[FIND]``); the
    arguments of every other verb must have been named by an earlier step (the agent has to
    reach an object before using it). None disables this "reached objects" rule."""
    _cache: dict[Any, Any] = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def from_vocab(
        cls,
        vocab: Mapping[str, int],
        *,
        vocab_size: int,
        eos_id: int,
        special_ids: Iterable[int],
        arities: Mapping[str, Sequence[int]],
        min_steps: int = 1,
        max_steps: int | None = None,
        navigation: Iterable[str] | None = None,
    ) -> ProgramGrammar:
        """Classify the vocabulary by surface form.

        Args:
            vocab: token string -> id (``tokenizer.get_vocab()``).
            vocab_size: logits width (``model.config.vocab_size``; may exceed ``len(vocab)``).
            eos_id: the end token.
            special_ids: ids never to treat as verbs/objects (``<s>``, ``<pad>`` look like objects).
            arities: verb -> argument counts (:func:`arities_from_programs`); verbs missing
                here are not generated.
            min_steps: complete steps required before the end.
            max_steps: steps after which only the end is allowed (None: unbounded).
            navigation: verbs exempt from the reached-objects rule
                (:func:`navigation_verbs_from_programs`); None disables the rule.

        Raises:
            ConfigError: the vocabulary holds no verb, object or id token (a sub-word tokenizer
                that splits ``[WALK]``; use the word-level tiny tokenizer).
        """
        special = frozenset(special_ids) | {eos_id}
        upper = {v.upper(): tuple(sorted(set(n))) for v, n in arities.items()}
        verbs: dict[int, tuple[int, ...]] = {}
        objects: dict[str, int] = {}
        kinds: dict[int, Kind] = {}
        for token, idx in sorted(vocab.items(), key=lambda kv: kv[1]):
            if idx in special or idx >= vocab_size:
                continue
            kind, name = _kind_of(token)
            if kind == "verb":
                if name not in upper:
                    continue
                verbs[idx] = upper[name]
            elif kind == "object":
                if name in objects:
                    if _surface(token) == token:
                        continue  # prefer the word-start spelling ("\u2581<cup>") when both exist
                    kinds.pop(objects[name], None)
                objects[name] = idx
            if kind is not None:
                kinds[idx] = kind
        has = set(kinds.values())
        has_ids = "id" in has or {"open", "digit", "close"} <= has
        if not verbs or not objects or not has_ids:
            raise ConfigError(
                "the tokenizer has no whole-word program tokens "
                f"(verbs {len(verbs)}, objects {len(objects)}, ids {has_ids})",
                hint="grammar-constrained decoding needs a tokenizer that keeps `[WALK]` and "
                "`<kitchen>` whole (vheval.models.tiny's word-level tokenizer)",
            )
        nav = None
        if navigation is not None:
            names = {n.upper() for n in navigation}
            nav = frozenset(idx for tok, idx in vocab.items()
                            if idx in verbs and _kind_of(tok)[1] in names)
        return cls(vocab_size, verbs, objects, kinds, eos_id, special - {eos_id},
                   min_steps, max_steps, nav)

    def to_dict(self) -> dict[str, Any]:
        """Summary for cards (the tokens themselves come from the tokenizer)."""
        return {"min_steps": self.min_steps, "max_steps": self.max_steps,
                "n_verbs": len(self.verbs), "n_objects": len(self.objects)}

    def expect(self, generated: Sequence[int]) -> Expect:
        """The token kinds allowed after ``generated`` (decoder tokens after the start token)."""
        return self._state(generated)[0]

    def _state(self, generated: Sequence[int]) -> tuple[Expect, frozenset[int] | None, bool]:
        """(allowed kinds, objects the next object slot is limited to or None, whether only
        navigation / argument-free verbs may start the next step)."""
        steps, n_args = 0, 0
        arity: tuple[int, ...] = (0,)
        state = "boundary"
        after_sep, dotted = True, False
        reached: set[int] = set()
        step_objects: list[int] = []
        free_verb = True  # the current verb is a navigation verb (or the rule is off)
        for tok in generated:
            if tok in self.skip:
                continue
            if tok == self.eos_id:
                return frozenset(("end",)), None, False
            kind = self.kinds.get(tok)
            if kind in ("verb", "sep") and step_objects:
                reached.update(step_objects)
                step_objects = []
            if state == "object_or_boundary" and kind in ("verb", "sep"):
                steps, state = steps + 1, "boundary"  # the optional argument was left out
            if kind == "verb":
                arity, n_args, after_sep = self.verbs[tok], 0, False
                free_verb = self.navigation is None or tok in self.navigation
                if max(arity) == 0:
                    steps, state = steps + 1, "boundary"
                else:
                    state = "object"
            elif kind == "sep":
                after_sep = True
            elif state in ("object", "object_or_boundary") and kind == "object":
                state = "id"
                step_objects.append(tok)
            elif state == "id" and kind == "id" or state == "id_more" and kind == "close":
                n_args += 1
                if n_args >= max(arity):
                    steps, state = steps + 1, "boundary"
                else:
                    state = "object_or_boundary" if n_args in arity else "object"
            elif state == "id" and kind == "open":
                state, dotted = "id_digit", False
            elif state == "id_digit" and kind == "digit":
                state = "id_more"
            elif state == "id_more" and kind == "dot" and not dotted:
                state, dotted = "id_digit", True
            # anything else (an off-grammar prefix from an unconstrained model): keep the state
        limit = None if free_verb else frozenset(reached)
        nav_only = self.navigation is not None and not reached and not step_objects
        if state == "object":
            return frozenset(("object",)), limit, nav_only
        if state == "id":
            whole: frozenset[Kind] = frozenset(("id", "open"))
            return whole & self._kinds_present(), limit, nav_only
        if state == "id_digit":
            return frozenset(("digit",)), limit, nav_only
        if state == "id_more":
            more: set[Kind] = {"digit", "close"} if dotted else {"digit", "close", "dot"}
            return frozenset(more), limit, nav_only
        done = steps + (1 if state == "object_or_boundary" else 0)
        out: set[Kind] = {"object"} if state == "object_or_boundary" else set()
        if self.max_steps is not None and done >= self.max_steps:
            return frozenset(out | {"end"}), limit, nav_only
        out.add("verb")
        if not after_sep and steps > 0:
            out.add("sep")
        if done >= self.min_steps:
            out.add("end")
        return frozenset(out) & (self._kinds_present() | {"end", "object"}), limit, nav_only

    def _kinds_present(self) -> frozenset[Kind]:
        if "present" not in self._cache:
            self._cache["present"] = frozenset(self.kinds.values())
        present: frozenset[Kind] = self._cache["present"]
        return present

    def _kind_mask(self, kinds: frozenset[Kind]) -> torch.Tensor:
        key = ("kinds", kinds)
        if key not in self._cache:
            import torch

            m = torch.zeros(self.vocab_size, dtype=torch.bool)
            idx = [i for i, k in self.kinds.items() if k in kinds]
            if "end" in kinds:
                idx.append(self.eos_id)
            m[idx] = True
            self._cache[key] = m
        mask: torch.Tensor = self._cache[key]
        return mask

    def object_mask(self, names: Iterable[str] | None) -> torch.Tensor | None:
        """Mask of the object tokens whose class is in ``names`` (``None``: every object).

        Falls back to every object when none of ``names`` is in the vocabulary, so the
        constraint never leaves an empty choice.
        """
        if names is None:
            return None
        import torch

        idx = [self.objects[n.lower()] for n in names if n.lower() in self.objects]
        if not idx:
            return None
        m = torch.zeros(self.vocab_size, dtype=torch.bool)
        m[idx] = True
        return m

    def allowed_mask(self, generated: Sequence[int],
                     objects: torch.Tensor | None = None) -> torch.Tensor:
        """Boolean mask (``vocab_size``) of the tokens allowed after ``generated``."""
        kinds, limit, nav_only = self._state(generated)
        mask = self._kind_mask(kinds - {"object"}).clone()
        if "verb" in kinds and nav_only:
            mask &= ~self._non_navigation_mask()
        if "object" in kinds:
            obj = self._kind_mask(frozenset(("object",))) if objects is None else objects
            if limit is not None:
                limited = obj & self._ids_mask(limit)
                if bool(limited.any()):
                    obj = limited
            mask |= obj
        return mask

    def _ids_mask(self, ids: frozenset[int]) -> torch.Tensor:
        import torch

        m = torch.zeros(self.vocab_size, dtype=torch.bool)
        if ids:
            m[list(ids)] = True
        return m

    def _non_navigation_mask(self) -> torch.Tensor:
        """Verbs that take arguments and are not navigation verbs (banned before any object
        has been reached)."""
        key = "non_nav"
        if key not in self._cache:
            nav = self.navigation or frozenset()
            self._cache[key] = self._ids_mask(frozenset(
                v for v, ar in self.verbs.items() if v not in nav and max(ar) > 0))
        mask: torch.Tensor = self._cache[key]
        return mask

    def sequence_masks(self, sequences: torch.Tensor,
                       objects: Sequence[torch.Tensor | None]) -> torch.Tensor:
        """Masks for teacher-forced scoring: ``[B, T-1, V]``, row ``t`` allows ``seq[t+1]``.

        ``sequences`` start with the decoder start token (as ``generate`` returns them);
        ``objects`` holds one object mask per example, rows are split evenly among examples.
        """
        import torch

        rows, length = sequences.shape
        per = max(1, rows // max(1, len(objects)))
        out = torch.ones(rows, max(0, length - 1), self.vocab_size, dtype=torch.bool)
        seqs = sequences.tolist()
        for r, seq in enumerate(seqs):
            obj = objects[min(r // per, len(objects) - 1)] if objects else None
            for t in range(length - 1):
                out[r, t] = self.allowed_mask(seq[1 : t + 1], obj)
        return out


class GrammarLogitsProcessor:
    """A ``transformers`` logits processor applying a :class:`DecodingGrammar` in ``generate``.

    Rows of ``input_ids`` are split evenly among the examples (beam search and
    ``num_return_sequences`` expand each example into consecutive rows).
    """

    def __init__(self, grammar: DecodingGrammar, objects: Sequence[Any]) -> None:
        self.grammar = grammar
        self.objects = list(objects)

    def __call__(self, input_ids: torch.Tensor, scores: torch.Tensor) -> torch.Tensor:
        import torch

        rows = input_ids.shape[0]
        per = max(1, rows // max(1, len(self.objects)))
        allowed = torch.zeros_like(scores, dtype=torch.bool)
        for r, seq in enumerate(input_ids.tolist()):
            obj = self.objects[min(r // per, len(self.objects) - 1)] if self.objects else None
            mask = self.grammar.allowed_mask(seq[1:], obj)
            allowed[r, : mask.shape[0]] = mask[: scores.shape[1]]
        masked = scores.masked_fill(~allowed, float("-inf"))
        # another processor (forced eos at max length) may have left nothing the grammar
        # allows: keep its choice rather than an all -inf row
        empty = torch.isinf(masked).all(dim=-1, keepdim=True)
        return torch.where(empty, scores, masked)
