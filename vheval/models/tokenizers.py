"""Tokenizer families for tiny checkpoints, trained offline, saved in the files a hub repo ships.

``word`` is :func:`vheval.models.tiny.train_tokenizer` (program verbs and objects whole). The
other three are the algorithms real APMs use, trained on the given texts at a vocabulary small
enough that ``<kitchen_cabinet>`` splits into pieces:

=============  ==========================================  ================================
family         like                                        files
=============  ==========================================  ================================
``bpe``        BART / RoBERTa / GPT-2 (byte-level, ``Ġ``)    vocab.json, merges.txt
``wordpiece``  BERT, BLIP's text decoder (``##``, lower)   vocab.txt
``unigram``    T5 (SentencePiece, ``▁``)                    spiece.model
=============  ==========================================  ================================

plus ``tokenizer.json``, ``tokenizer_config.json`` and ``special_tokens_map.json``. Special
token ids are the tiny models' (pad 0, bos/cls 1, eos/sep 2, unk 3, mask 4). Since WordPiece
loses spaces and SentencePiece (as in T5) newlines on decode, :func:`program_text` restores
the canonical program layout per family (the identity for ``word`` and ``bpe``).
"""

from __future__ import annotations

import json
import re
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from vheval.errors import ConfigError

__all__ = ["FAMILIES", "family_of", "program_text", "train_family_tokenizer"]

FAMILIES = ("word", "bpe", "wordpiece", "unigram")
#: default vocabulary of the sub-word families (objects split at this size on the demo)
DEFAULT_VOCAB = 2000
_BERT_SPECIALS = ("[PAD]", "[CLS]", "[SEP]", "[UNK]", "[MASK]")
_MAX_LENGTH = 512


def _fast(tok: Any, **special: str) -> Any:
    import importlib

    cls: Any = importlib.import_module("transformers").PreTrainedTokenizerFast
    return cls(tokenizer_object=tok, model_max_length=_MAX_LENGTH, **special)


def _roberta_like(**_: str) -> dict[str, str]:
    return {"pad_token": "<pad>", "bos_token": "<s>", "eos_token": "</s>", "unk_token": "<unk>",
            "mask_token": "<mask>", "cls_token": "<s>", "sep_token": "</s>"}


def _bpe(texts: list[str], vocab: int, out: Path, prefix_bos: bool) -> Any:
    from tokenizers import ByteLevelBPETokenizer, processors

    from .tiny import SPECIALS

    bpe = ByteLevelBPETokenizer(add_prefix_space=False)
    bpe.train_from_iterator(texts, vocab_size=vocab, min_frequency=2,
                            special_tokens=list(SPECIALS), show_progress=False)
    bpe.save_model(str(out))  # vocab.json + merges.txt
    tok = bpe._tokenizer
    tok.post_processor = processors.TemplateProcessing(
        single="<s> $A </s>", pair="<s> $A </s> </s> $B </s>",
        special_tokens=[("<s>", 1), ("</s>", 2)])
    return _fast(tok, **_roberta_like())


def _wordpiece(texts: list[str], vocab: int, out: Path, prefix_bos: bool) -> Any:
    from tokenizers import BertWordPieceTokenizer, processors

    wp = BertWordPieceTokenizer(lowercase=True)  # as bert-base-uncased
    wp.train_from_iterator(texts, vocab_size=vocab, min_frequency=2,
                           special_tokens=list(_BERT_SPECIALS), show_progress=False)
    wp.save_model(str(out))  # vocab.txt
    tok = wp._tokenizer
    tok.post_processor = processors.TemplateProcessing(
        single="[CLS] $A [SEP]", pair="[CLS] $A [SEP] $B [SEP]",
        special_tokens=[("[CLS]", 1), ("[SEP]", 2)])
    return _fast(tok, pad_token="[PAD]", bos_token="[CLS]", eos_token="[SEP]",
                 unk_token="[UNK]", mask_token="[MASK]", cls_token="[CLS]", sep_token="[SEP]")


def _unigram(texts: list[str], vocab: int, out: Path, prefix_bos: bool) -> Any:
    import sentencepiece as spm
    from tokenizers import (
        Regex,
        Tokenizer,
        decoders,
        models,
        normalizers,
        pre_tokenizers,
        processors,
    )

    lines = [" ".join(t.split()) for t in texts if t.strip()]  # T5's spiece sees no newlines
    spm.SentencePieceTrainer.train(
        sentence_iterator=iter(lines), model_prefix=str(out / "spiece"), vocab_size=vocab,
        model_type="unigram", pad_id=0, bos_id=1, eos_id=2, unk_id=3,
        user_defined_symbols=["<mask>"], character_coverage=1.0, hard_vocab_limit=False,
        normalization_rule_name="identity", minloglevel=2, num_threads=1,
    )
    (out / "spiece.vocab").unlink(missing_ok=True)  # a trainer by-product, not a hub file
    sp = spm.SentencePieceProcessor(model_file=str(out / "spiece.model"))
    pieces = [(sp.id_to_piece(i), float(sp.get_score(i))) for i in range(sp.get_piece_size())]
    tok = Tokenizer(models.Unigram(pieces, unk_id=3, byte_fallback=False))
    tok.normalizer = normalizers.Sequence([normalizers.NFKC(),
                                           normalizers.Replace(Regex(r"\s+"), " ")])
    tok.pre_tokenizer = pre_tokenizers.Metaspace(replacement="\u2581", prepend_scheme="always")
    tok.decoder = decoders.Metaspace(replacement="\u2581", prepend_scheme="always")
    head = "<s> " if prefix_bos else ""
    tok.post_processor = processors.TemplateProcessing(
        single=f"{head}$A </s>", pair=f"{head}$A </s> $B </s>",
        special_tokens=[("<s>", 1), ("</s>", 2)])
    return _fast(tok, pad_token="<pad>", bos_token="<s>", eos_token="</s>", unk_token="<unk>",
                 mask_token="<mask>")


_TRAINERS: dict[str, Callable[[list[str], int, Path, bool], Any]] = {
    "bpe": _bpe, "wordpiece": _wordpiece, "unigram": _unigram}


def train_family_tokenizer(family: str, texts: Iterable[str], out_dir: str | Path | None = None,
                           *, vocab_size: int = DEFAULT_VOCAB, prefix_bos: bool = False) -> Any:
    """Train a ``family`` tokenizer on ``texts``; with ``out_dir``, save the hub files there.

    Raises:
        ConfigError: unknown family.
    """
    if family not in FAMILIES:
        raise ConfigError(f"unknown tokenizer family {family!r}",
                          hint=f"choose one of: {', '.join(FAMILIES)}")
    items = list(texts)
    if family == "word":
        from .tiny import train_tokenizer

        tokenizer = train_tokenizer(items, prefix_bos=prefix_bos)
        if out_dir is not None:
            tokenizer.save_pretrained(str(out_dir))
        return tokenizer
    with tempfile.TemporaryDirectory(prefix="vheval-tok-") as tmp:
        folder = Path(out_dir) if out_dir is not None else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        tokenizer = _TRAINERS[family](items, vocab_size, folder, prefix_bos)
        if out_dir is not None:
            tokenizer.save_pretrained(str(folder))
            _special_tokens_map(tokenizer, folder)
    return tokenizer


def _special_tokens_map(tokenizer: Any, folder: Path) -> None:
    """Write ``special_tokens_map.json`` (transformers 5 no longer does)."""
    path = folder / "special_tokens_map.json"
    if not path.exists():
        names = ("bos_token", "eos_token", "unk_token", "sep_token", "pad_token", "cls_token",
                 "mask_token")
        data = {n: str(getattr(tokenizer, n)) for n in names if getattr(tokenizer, n, None)}
        path.write_text(json.dumps(data, indent=2) + "\n")


def family_of(tokenizer: Any) -> str:
    """``word``, ``bpe``, ``wordpiece`` or ``unigram``, from the tokenizer's backend model."""
    backend = getattr(tokenizer, "backend_tokenizer", None)
    model = type(getattr(backend, "model", None)).__name__
    return {"WordLevel": "word", "BPE": "bpe", "WordPiece": "wordpiece",
            "Unigram": "unigram"}.get(model, "word")


_SPACED = (
    (re.compile(r"\[\s*([A-Za-z_]+)\s*\]"), lambda m: f"[{m.group(1).upper()}]"),
    (re.compile(r"<\s*([^<>]*?)\s*>"), lambda m: "<" + re.sub(r"\s+", "", m.group(1)) + ">"),
    (re.compile(r"\(\s*([\d.\s]+?)\s*\)"), lambda m: "(" + re.sub(r"\s+", "", m.group(1)) + ")"),
)
_STEP_START = re.compile(r"\s*(?=\[[A-Z_]+\])")


def _wordpiece_text(text: str) -> str:
    for pattern, repl in _SPACED:
        text = pattern.sub(repl, text)
    return _unigram_text(text)


def _unigram_text(text: str) -> str:
    lines = [line.strip() for line in _STEP_START.split(text)]
    return "\n".join(" ".join(line.split()) for line in lines if line)


_PROGRAM_TEXT: dict[str, Callable[[str], str]] = {
    "word": lambda t: t, "bpe": lambda t: t, "wordpiece": _wordpiece_text,
    "unigram": _unigram_text}


def program_text(tokenizer: Any, text: str) -> str:
    """The decoded ``text`` in the canonical program layout of its tokenizer family: WordPiece
    decodes ``[ walk ] < kitchen _ cabinet > ( 1 )``, SentencePiece puts all steps on one
    line; BPE and the word-level tokenizer decode exactly (returned unchanged)."""
    return _PROGRAM_TEXT[family_of(tokenizer)](text)
