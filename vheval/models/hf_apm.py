"""Hugging Face seq2seq models as APMs: ``bart``, ``t5``, ``bert``, ``roberta``, ``hf``.

The input is :func:`vheval.models.prompt.apm_input` (summary + task + history); the output is the
decoded text, raw and untrusted. ``bert`` / ``roberta`` load an ``EncoderDecoderModel``
checkpoint (bert2bert / roberta2roberta); given a plain BERT/RoBERTa checkpoint (such as the
defaults ``google-bert/bert-base-uncased`` / ``FacebookAI/roberta-base``) they warm-start one
with both halves from it, whose cross-attention is untrained (zero-shot means "untrained" there).
"""

from __future__ import annotations

import json
import pickle
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from vheval.errors import AdapterError

from . import _hf
from .checkpoint import Checkpoint, resolve_checkpoint
from .prompt import TEMPLATE_VERSION, apm_input
from .types import ActionRequest, Decoding

if TYPE_CHECKING:
    from vheval.data.episode import Episode

__all__ = [
    "APM_DECODING",
    "MAX_INPUT_TOKENS",
    "HFSeq2Seq",
    "build_bart",
    "build_bert",
    "build_hf",
    "build_roberta",
    "build_t5",
]

#: default decoding for APMs: greedy, programs run to ~10 lines of ~8 tokens
APM_DECODING = Decoding(max_new_tokens=128)
#: distinct inputs generated together at most (more are bucketed by length)
BUCKET = 32
#: inputs are truncated to this many tokens (the tiny models have 512 positions)
MAX_INPUT_TOKENS = 512

_CLASSES = {
    "bart": "BartForConditionalGeneration",
    "t5": "T5ForConditionalGeneration",
    "bert": "EncoderDecoderModel",
    "roberta": "EncoderDecoderModel",
    "hf": "AutoModelForSeq2SeqLM",
}


@dataclass(slots=True)
class HFSeq2Seq:
    """ActionPredictor over a Hugging Face encoder-decoder."""

    name: str
    checkpoint: Checkpoint
    model: Any
    tokenizer: Any
    device: str = "cpu"
    decoding: Decoding = field(default_factory=lambda: APM_DECODING)
    warm_start: bool = False
    grammar: Any = None
    """A :class:`vheval.models.train.grammar.ProgramGrammar` from the checkpoint's training card
    (``vheval train apm``): decoding is then constrained to well-formed steps over the
    request's scene objects. None: unconstrained."""
    dtype: str = "float32"
    """The weights' precision (:meth:`set_dtype`; ``--dtype``)."""
    bucket: int = BUCKET
    """Distinct inputs generated together at most: more are sorted by input length and
    generated in buckets of this size (less padding); outputs come back in input order."""

    @property
    def output_depends_on(self) -> frozenset[str]:
        """The prompt (:func:`~vheval.models.prompt.apm_input`: task, summary, history, mode),
        plus the state when decoding is constrained to the scene's objects."""
        deps = {"task", "summary", "history", "mode"}
        return frozenset(deps | {"state"} if self.grammar is not None else deps)

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "args": {"checkpoint": self.checkpoint.source, "warm_start": self.warm_start,
                     "template": TEMPLATE_VERSION},
            "checkpoint_digest": self.checkpoint.digest, "decoding": self.decoding.to_dict()}
        out.update(_hf.placement(self.device, self.dtype))
        generation = _hf.file_generation(self.model)
        if generation:
            # what the checkpoint's generation config adds (forced BOS, no-repeat n-grams...);
            # absent when it sets nothing, so the tiny checkpoints' cache keys stay as they were
            out["decoding"]["from_checkpoint"] = generation
        if self.grammar is not None:
            # only present when constrained, so unconstrained cache keys stay as they were
            out["decoding"]["grammar"] = {**self.grammar.to_dict(), "scene_objects": "graph",
                                          "reached_rule": self.grammar.navigation is not None}
        return out

    def set_dtype(self, dtype: str) -> None:
        """Cast the weights to ``dtype`` (a :data:`vheval.models.devices.DTYPES` name)."""
        self.dtype = _hf.cast_model(self.model, dtype)

    def fit(self, episodes: Sequence[Episode]) -> None:
        """No-op: neural APMs are trained with ``vheval train apm``."""

    def predict(self, requests: Sequence[ActionRequest]) -> list[str]:
        """Programs for ``requests``, in their order: each distinct (input, scene) generated
        once; more than :attr:`bucket` distinct inputs are sorted by token length and
        generated in buckets of that size (less padding); the KV cache is on
        (``generate``'s default)."""
        if not requests:
            return []
        texts = [apm_input(r) for r in requests]
        masks = self._object_masks(requests)
        keys = [(text, self._scene_key(r)) for text, r in zip(texts, requests, strict=True)]
        first: dict[tuple[str, tuple[str, ...] | None], int] = {}
        for i, key in enumerate(keys):
            first.setdefault(key, i)
        unique = list(first.values())
        size = max(1, self.bucket)
        order = unique if len(unique) <= size else length_order(
            unique, self.tokenizer([texts[i] for i in unique])["input_ids"])
        decoded: dict[int, str] = {}
        for b in range(0, len(order), size):
            rows = order[b : b + size]
            for i, text in zip(rows, self._generate([texts[i] for i in rows],
                                                    None if masks is None
                                                    else [masks[i] for i in rows]),
                               strict=True):
                decoded[i] = text
        return [decoded[first[key]] for key in keys]

    def _scene_key(self, request: ActionRequest) -> tuple[str, ...] | None:
        """What the grammar constrains a request by (its scene's classes), None without one."""
        if self.grammar is None or request.graph is None:
            return None
        from vheval.models.train.data import scene_classes

        return scene_classes(request.graph)

    def _generate(self, texts: list[str], masks: list[Any] | None) -> list[str]:
        limit = min(MAX_INPUT_TOKENS, int(getattr(self.tokenizer, "model_max_length", 512)))
        enc = self.tokenizer(texts, padding=True, truncation=True, max_length=limit,
                             return_tensors="pt", return_token_type_ids=False).to(self.device)

        def run(rows: slice, kwargs: dict[str, Any]) -> Any:
            if masks is not None:
                from vheval.models.train.grammar import GrammarLogitsProcessor

                kwargs = {**kwargs, "logits_processor": [
                    GrammarLogitsProcessor(self.grammar, masks[rows])]}
            return self.model.generate(input_ids=enc["input_ids"][rows],
                                       attention_mask=enc["attention_mask"][rows], **kwargs)

        out = _hf.generate(run, len(texts), self.decoding, [t.encode() for t in texts])
        from .tokenizers import program_text

        return [program_text(self.tokenizer, t.strip())
                for t in self.tokenizer.batch_decode(out, skip_special_tokens=True)]

    def predict_embeds(self, requests: Sequence[ActionRequest], latents: Sequence[Any]
                       ) -> list[str]:
        """Like :meth:`predict`, with each request's summary replaced by ``latents[i]``
        (``[n_i, d_model]`` vectors in the encoder's embedding space; ``--coupling latent``,
        :mod:`vheval.models.latent`)."""
        if not requests:
            return []
        from .latent import apm_embeds

        limit = min(MAX_INPUT_TOKENS, int(getattr(self.tokenizer, "model_max_length", 512)))
        embeds, mask = apm_embeds(self.model, self.tokenizer, requests, latents, max_length=limit)
        masks = self._object_masks(requests)
        encoder = self.model.get_encoder()

        def run(rows: slice, kwargs: dict[str, Any]) -> Any:
            if masks is not None:
                from vheval.models.train.grammar import GrammarLogitsProcessor

                kwargs = {**kwargs, "logits_processor": [
                    GrammarLogitsProcessor(self.grammar, masks[rows])]}
            enc = encoder(inputs_embeds=embeds[rows], attention_mask=mask[rows], return_dict=True)
            return self.model.generate(encoder_outputs=enc, attention_mask=mask[rows], **kwargs)

        keys = [apm_input(r).encode() + b"\0latent" for r in requests]
        out = _hf.generate(run, len(requests), self.decoding, keys)
        return [t.strip() for t in self.tokenizer.batch_decode(out, skip_special_tokens=True)]

    def _object_masks(self, requests: Sequence[ActionRequest]) -> list[Any] | None:
        """One object mask per request (its scene's classes; None = every object), or None
        when decoding is unconstrained."""
        if self.grammar is None:
            return None
        from vheval.models.train.data import scene_classes

        return [None if r.graph is None else self.grammar.object_mask(scene_classes(r.graph))
                for r in requests]


def length_order(rows: Sequence[int], ids: Sequence[Sequence[int]]) -> list[int]:
    """``rows`` sorted by their token count ``len(ids[k])`` (stable: ties keep input order)."""
    return [row for _, row in sorted(zip((len(x) for x in ids), rows, strict=True),
                                     key=lambda pair: pair[0])]


def _model_type(ckpt: Checkpoint) -> str:
    try:
        return str(json.loads((ckpt.path / "config.json").read_text()).get("model_type", ""))
    except (OSError, ValueError) as exc:
        raise AdapterError(f"checkpoint {ckpt.source!r} has an unreadable config.json: {exc}") from exc


def _warm_start(ckpt: Checkpoint, tokenizer: Any, *, device: str, trust_remote_code: bool) -> Any:
    import importlib

    encoder_decoder: Any = importlib.import_module("transformers").EncoderDecoderModel
    _hf.check_device(device)
    _hf.quiet()
    path = str(ckpt.path)
    common = {"local_files_only": True, "use_safetensors": ckpt.safetensors,
              "trust_remote_code": trust_remote_code, "weights_only": True}
    try:
        model = encoder_decoder.from_encoder_decoder_pretrained(
            path, path, **{f"encoder_{k}": v for k, v in common.items()},
            **{f"decoder_{k}": v for k, v in common.items()},
        )
    except pickle.UnpicklingError as exc:
        raise _hf.refused_pickle(ckpt, exc) from None
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        raise AdapterError(f"cannot warm-start an EncoderDecoderModel from {ckpt.source!r}: {exc}") from exc
    start = tokenizer.cls_token_id if tokenizer.cls_token_id is not None else tokenizer.bos_token_id
    end = tokenizer.sep_token_id if tokenizer.sep_token_id is not None else tokenizer.eos_token_id
    for cfg in (model.config, model.generation_config):
        cfg.decoder_start_token_id, cfg.pad_token_id, cfg.eos_token_id = start, tokenizer.pad_token_id, end
    return model.to(device).eval()


def _build(
    name: str, arg: str | None, *, device: str, allow_pickle: bool, trust_remote_code: bool,
    decoding: Decoding | None,
) -> HFSeq2Seq:
    ckpt = resolve_checkpoint(name, arg, role="apm", allow_pickle=allow_pickle,
                              trust_remote_code=trust_remote_code)
    tokenizer = _hf.load_tokenizer(ckpt, trust_remote_code=trust_remote_code)
    warm = name in ("bert", "roberta") and _model_type(ckpt) in ("bert", "roberta")
    if warm:
        model = _warm_start(ckpt, tokenizer, device=device, trust_remote_code=trust_remote_code)
    else:
        model = _hf.load_pretrained(_CLASSES[name], ckpt, device=device,
                                    trust_remote_code=trust_remote_code)
    grammar = None if warm else _card_grammar(ckpt, model, tokenizer)
    chosen = decoding or _default_decoding(ckpt, model)
    return HFSeq2Seq(name, ckpt, model, tokenizer, device, chosen, warm, grammar)


def _default_decoding(ckpt: Checkpoint, model: Any) -> Decoding:
    """Without ``--num-beams``: a training card's decoding (greedy, the one its validation
    numbers were measured with), else what the checkpoint's generation config asks for
    (BART's 4 beams), else :data:`APM_DECODING`."""
    from vheval.models.train.card import read_card

    card = read_card(ckpt.path)
    if card is not None and (card.get("decoding") or {}).get("strategy") == "greedy":
        return _card_decoding(ckpt)
    return _hf.checkpoint_decoding(model, _card_decoding(ckpt))


def _card_decoding(ckpt: Checkpoint) -> Decoding:
    """:data:`APM_DECODING`, with the card's ``max_new_tokens`` when larger (sub-word
    programs are longer in tokens; cards without it keep the default)."""
    from vheval.models.train.card import read_card

    budget = ((read_card(ckpt.path) or {}).get("decoding") or {}).get("max_new_tokens")
    if isinstance(budget, int) and budget > APM_DECODING.max_new_tokens:
        return Decoding(max_new_tokens=budget)
    return APM_DECODING


def _card_grammar(ckpt: Checkpoint, model: Any, tokenizer: Any) -> Any:
    """The grammar a ``vheval train apm`` card declares (None without a card or grammar)."""
    from vheval.models.train.card import read_card

    if read_card(ckpt.path) is None:
        return None
    from vheval.models.train.apm import grammar_from_card

    vocab_size = int(model.get_output_embeddings().weight.shape[0])
    return grammar_from_card(ckpt.path, tokenizer, vocab_size)


def build_bart(arg: str | None, **kw: Any) -> HFSeq2Seq:
    """``--apm bart[=PATH]`` (default facebook/bart-base)."""
    return _build("bart", arg, **kw)


def build_t5(arg: str | None, **kw: Any) -> HFSeq2Seq:
    """``--apm t5[=PATH]`` (default google-t5/t5-small)."""
    return _build("t5", arg, **kw)


def build_bert(arg: str | None, **kw: Any) -> HFSeq2Seq:
    """``--apm bert[=PATH]``: bert2bert EncoderDecoderModel (or warm start from a BERT)."""
    return _build("bert", arg, **kw)


def build_roberta(arg: str | None, **kw: Any) -> HFSeq2Seq:
    """``--apm roberta[=PATH]``: roberta2roberta EncoderDecoderModel (or warm start)."""
    return _build("roberta", arg, **kw)


def build_hf(arg: str | None, **kw: Any) -> HFSeq2Seq:
    """``--apm hf=PATH|org/name``: any AutoModelForSeq2SeqLM checkpoint."""
    return _build("hf", arg, **kw)
