"""Grammar-constrained decoding for program-generating APMs.

A VirtualHome program is a sequence of steps ``[VERB] <obj> (id) [<obj> (id)]``. Tiny models
trained from scratch drift off that structure (and invent objects the scene does not hold); a
mask over the next token enforces it: after a verb comes an object, after an object its id,
after the last argument a new verb or the end; objects come only from the scene. The same mask
is applied during sampling (REINFORCE) and when scoring sampled sequences, so the policy whose
gradient is taken is the constrained one. See docs/design/training.md.

Tokens are classified by their surface form: ``[WALK]`` verbs, ``<cup>`` objects, ``(1)`` ids
(the word-level tokenizer of :mod:`vheval.models.tiny` keeps them whole). Nothing here imports
torch at module level.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

from vheval.errors import ConfigError

if TYPE_CHECKING:
    import torch

__all__ = [
    "Expect",
    "GrammarLogitsProcessor",
    "ProgramGrammar",
    "arities_from_programs",
    "format_program_tokens",
]

_VERB = re.compile(r"^\[([A-Za-z_]+)\]$")
_OBJECT = re.compile(r"^<([^<>\s]+)>$")
_ID = re.compile(r"^\(\d+(?:\.\d+)?\)$")
_STEP = re.compile(r"\[([A-Za-z_]+)\]((?:\s*<[^<>]+>\s*\([\d.]+\))*)")
_ARG = re.compile(r"<[^<>]+>\s*\([\d.]+\)")

Expect = Literal["verb_or_end", "verb", "object", "id", "object_or_end", "end"]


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


def format_program_tokens(text: str) -> str:
    """Put each ``[VERB]`` of a decoded (whitespace-joined) program on its own line."""
    steps = [m.group(0).strip() for m in re.finditer(r"\[[^\[\]]*\][^\[]*", text)]
    return "\n".join(" ".join(s.split()) for s in steps if s)


@dataclass(frozen=True, slots=True)
class ProgramGrammar:
    """The step grammar over one tokenizer's vocabulary.

    Build it with :meth:`from_vocab`; query :meth:`expect` / :meth:`allowed_mask`.
    """

    vocab_size: int
    """Size of the model's output layer (masks have this length)."""
    verbs: Mapping[int, tuple[int, ...]]
    """Verb token id -> allowed argument counts (0 allowed for e.g. ``[STANDUP]``)."""
    objects: Mapping[str, int]
    """Object class name (lower case, without brackets) -> token id."""
    ids: frozenset[int]
    """Token ids of ``(n)`` argument ids."""
    eos_id: int
    """End-of-sequence token id."""
    skip: frozenset[int]
    """Special tokens ignored when reading a prefix (bos, pad, decoder start)."""
    min_steps: int = 1
    """The end is allowed only after this many complete steps."""
    _cache: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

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

        Raises:
            ConfigError: the vocabulary holds no verb, object or id token (a sub-word tokenizer
                that splits ``[WALK]``; use the word-level tiny tokenizer).
        """
        special = frozenset(special_ids) | {eos_id}
        upper = {v.upper(): tuple(sorted(set(n))) for v, n in arities.items()}
        verbs: dict[int, tuple[int, ...]] = {}
        objects: dict[str, int] = {}
        ids: set[int] = set()
        for token, idx in vocab.items():
            if idx in special or idx >= vocab_size:
                continue
            if (m := _VERB.match(token)) and m.group(1).upper() in upper:
                verbs[idx] = upper[m.group(1).upper()]
            elif m := _OBJECT.match(token):
                objects[m.group(1).lower()] = idx
            elif _ID.match(token):
                ids.add(idx)
        if not verbs or not objects or not ids:
            raise ConfigError(
                "the tokenizer has no whole-word program tokens "
                f"(verbs {len(verbs)}, objects {len(objects)}, ids {len(ids)})",
                hint="grammar-constrained decoding needs a tokenizer that keeps `[WALK]`, "
                "`<kitchen>` and `(1)` whole (vheval.models.tiny's word-level tokenizer)",
            )
        return cls(vocab_size, verbs, objects, frozenset(ids), eos_id, special - {eos_id},
                   min_steps)

    def to_dict(self) -> dict[str, Any]:
        """What a card records to rebuild this grammar (arities; tokens come from the tokenizer)."""
        return {"min_steps": self.min_steps, "n_verbs": len(self.verbs),
                "n_objects": len(self.objects), "n_ids": len(self.ids)}

    def expect(self, generated: Sequence[int]) -> Expect:
        """What may come next after ``generated`` (decoder tokens after the start token)."""
        state: Expect = "verb_or_end" if self.min_steps <= 0 else "verb"
        arity: tuple[int, ...] = ()
        n_args = 0
        steps = 0
        for tok in generated:
            if tok in self.skip:
                continue
            if tok == self.eos_id:
                return "end"
            if tok in self.verbs:
                arity, n_args = self.verbs[tok], 0
                if max(arity) == 0:
                    steps += 1
                    state = "verb_or_end" if steps >= self.min_steps else "verb"
                else:
                    state = "object"
            elif state in ("object", "object_or_end") and tok not in self.ids:
                state = "id"
            elif state == "id" and tok in self.ids:
                n_args += 1
                if n_args >= max(arity):
                    steps += 1
                    state = "verb_or_end" if steps >= self.min_steps else "verb"
                elif n_args in arity:
                    state = "object_or_end"
                else:
                    state = "object"
            # any other token (off-grammar prefix from an unconstrained model): keep the state
        if state == "object_or_end" and steps + 1 < self.min_steps:
            return "object"
        return state

    def _base_masks(self) -> dict[str, torch.Tensor]:
        if "masks" not in self._cache:
            import torch

            def mask(idx: Iterable[int]) -> torch.Tensor:
                m = torch.zeros(self.vocab_size, dtype=torch.bool)
                m[list(idx)] = True
                return m

            verbs = mask(self.verbs)
            end = mask([self.eos_id])
            self._cache["masks"] = {
                "verb": verbs,
                "verb_or_end": verbs | end,
                "id": mask(self.ids),
                "object": mask(self.objects.values()),
                "end": end,
            }
        return dict(self._cache["masks"])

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
        base = self._base_masks()
        state = self.expect(generated)
        if state == "object_or_end":
            obj = base["object"] if objects is None else objects
            return obj | base["verb_or_end"]
        if state == "object":
            return base["object"] if objects is None else objects
        return base[state]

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
    """A ``transformers`` logits processor applying :class:`ProgramGrammar` during ``generate``.

    Rows of ``input_ids`` are split evenly among the examples (beam search and
    ``num_return_sequences`` expand each example into consecutive rows).
    """

    def __init__(self, grammar: ProgramGrammar, objects: Sequence[torch.Tensor | None]) -> None:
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
