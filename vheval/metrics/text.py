"""Caption/program text metrics: pycocoevalcap's BLEU-1..4, METEOR, ROUGE-L, CIDEr(-D) and SPICE.

pycocoevalcap 1.2 is the engine (its PTB tokenizer and scorers, called one by one); vheval adds
input checks, line-separator normalisation, one tokenizer pass and one METEOR JVM for a whole
grid of cells, and per-item scores for paired tests. See docs/design/metrics.md.

CIDEr's IDF is computed from the references scored together: in :func:`score_grid` that is *each
cell's own references* (``CIDER_SCOPE = "cell"``). Which documents form one corpus is the
caller's choice: a run's scores use the whole evaluated split by default and per-environment
cells on request (:mod:`vheval.pipeline.cider_scope`).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

from vheval.errors import ConfigError, JavaError, MetricInputError
from vheval.limits import TEXT_CHARS
from vheval.metrics import java as _java
from vheval.metrics import spice as _spice

__all__ = [
    "CIDER_SCOPE",
    "METRIC_KEYS",
    "TextScores",
    "normalize_text",
    "resolve_metrics",
    "score_grid",
    "score_grid_detailed",
    "score_text",
]

log = logging.getLogger(__name__)

#: output keys, in table order (fractions, as pycocoevalcap returns them)
METRIC_KEYS: tuple[str, ...] = (
    "Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "METEOR", "ROUGE_L", "CIDEr", "SPICE",
)
#: CIDEr's document-frequency scope in :func:`score_grid`: the references of the cell itself
CIDER_SCOPE = "cell"

_ALIASES = {"bleu": ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4"), "rouge": ("ROUGE_L",),
            "cider": ("CIDEr",), "cider-d": ("CIDEr",), "meteor": ("METEOR",),
            "spice": ("SPICE",), "rouge-l": ("ROUGE_L",)}
_LOWER_KEYS = {k.lower(): k for k in METRIC_KEYS}

# Every separator that Java's PTB lexer or Python's str.splitlines() treats as a line break.
# pycocoevalcap only replaces "\n", so any other one shifts every later hypothesis by one id.
_LINE_BREAKS = re.compile("[\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029]")

K = TypeVar("K", bound=Hashable)
Refs = Mapping[str, Sequence[str]]
Hyps = Mapping[str, "str | Sequence[str]"]


@dataclass(frozen=True, slots=True)
class TextScores:
    """Scores of one cell (one set of refs/hyps scored together)."""

    corpus: dict[str, float | None]
    """metric key -> corpus-level value (pycocoevalcap's aggregate); None when unavailable"""
    items: dict[str, tuple[float, ...]]
    """metric key -> per-item (sentence-level) scores, aligned with :attr:`ids`"""
    ids: tuple[str, ...]
    """item ids in scoring order (the order of the refs mapping)"""
    unavailable: dict[str, str] = field(default_factory=dict)
    """metric key -> why it is None (SPICE without CoreNLP, METEOR timed out...)"""
    cider_scope: str = CIDER_SCOPE
    """which references CIDEr's IDF was computed over"""

    @property
    def n(self) -> int:
        """Number of scored items."""
        return len(self.ids)


def normalize_text(text: str) -> str:
    """Replace every line/paragraph separator by a space (what pycocoevalcap does for ``\\n``)."""
    return _LINE_BREAKS.sub(" ", text)


def resolve_metrics(metrics: Sequence[str] | str | None) -> tuple[str, ...]:
    """Expand ``"Bleu,METEOR"``-style names to output keys, in :data:`METRIC_KEYS` order.

    Raises:
        ConfigError: an unknown metric name.
    """
    if metrics is None:
        return METRIC_KEYS
    names = [m.strip() for m in metrics.split(",")] if isinstance(metrics, str) else list(metrics)
    wanted: set[str] = set()
    for name in names:
        if not name:
            continue
        if name in METRIC_KEYS:
            wanted.add(name)
        elif name.lower() in _LOWER_KEYS:
            wanted.add(_LOWER_KEYS[name.lower()])
        elif name.lower() in _ALIASES:
            wanted.update(_ALIASES[name.lower()])
        else:
            raise ConfigError(f"unknown metric {name!r}; expected some of "
                              "Bleu, Bleu_1..Bleu_4, METEOR, ROUGE_L, CIDEr, SPICE")
    if not wanted:
        raise ConfigError("no metric selected")
    return tuple(k for k in METRIC_KEYS if k in wanted)


# --------------------------------------------------------------------------- input checks


def _check_cell(cell: object, refs: Refs, hyps: Hyps) -> tuple[list[str], dict[str, str]]:
    where = "" if cell is None else f" in cell {cell!r}"
    if not isinstance(refs, Mapping) or not isinstance(hyps, Mapping):
        raise MetricInputError(f"refs and hyps must be mappings id -> text{where}, got "
                               f"{type(refs).__name__} and {type(hyps).__name__}")
    extra = [k for k in hyps if k not in refs]
    if extra:
        raise MetricInputError(f"{len(extra)} hypothesis id(s) have no references{where}: "
                               f"{_show(extra)}")
    missing = [k for k in refs if k not in hyps]
    if missing:
        raise MetricInputError(f"{len(missing)} reference id(s) have no hypothesis{where}: "
                               f"{_show(missing)}")
    if not refs:
        raise MetricInputError(f"nothing to score{where}: refs and hyps are empty")
    one_hyp: dict[str, str] = {}
    for k in refs:
        r, h = refs[k], hyps[k]
        if isinstance(r, str) or not isinstance(r, Sequence) or not r:
            raise MetricInputError(f"references of id {k!r}{where} must be a non-empty list of "
                                   f"strings, got {r!r:.80}")
        if not all(isinstance(x, str) for x in r):
            raise MetricInputError(f"references of id {k!r}{where} must all be strings")
        if not isinstance(h, str):
            if isinstance(h, Sequence) and len(h) == 1 and isinstance(h[0], str):
                h = h[0]
            else:
                raise MetricInputError(f"hypothesis of id {k!r}{where} must be one string "
                                       f"(or a one-element list), got {h!r:.80}")
        for text in (*r, h):
            _check_encodable(text, k, where)
            too_long = TEXT_CHARS.exceeded(len(text), f"a text of id {k!r}{where}")
            if too_long:  # ROUGE-L's LCS table grows with the product of the lengths
                raise MetricInputError(too_long)
        one_hyp[k] = h
    return list(refs), one_hyp


def _check_encodable(text: str, key: str, where: str) -> None:
    """A lone surrogate ("\\ud800") is no character: Java cannot be handed it, so refuse it."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise MetricInputError(
            f"text of id {key!r}{where} holds a lone surrogate U+{ord(text[exc.start]):04X} "
            f"at character {exc.start}, which cannot be scored; remove it or use a valid pair"
        ) from None


def _show(ids: Sequence[object], limit: int = 10) -> str:
    shown = ", ".join(repr(i) for i in ids[:limit])
    return shown + (f", ... ({len(ids) - limit} more)" if len(ids) > limit else "")


# --------------------------------------------------------------------------- scoring


@dataclass(slots=True)
class _Cell:
    ids: list[str]
    gts: dict[str, list[str]]
    res: dict[str, list[str]]


def _tokenize_cells(prepared: list[tuple[list[str], Refs, dict[str, str]]]) -> list[_Cell]:
    """One PTB tokenizer JVM for every sentence of every cell, then split back per cell."""
    lines: list[str] = []
    for ids, refs, hyps in prepared:
        for k in ids:
            lines.extend(normalize_text(r) for r in refs[k])
            lines.append(normalize_text(hyps[k]))
    tokens = _java.ptb_tokenize(lines)
    cells: list[_Cell] = []
    pos = 0
    for ids, refs, _ in prepared:
        gts: dict[str, list[str]] = {}
        res: dict[str, list[str]] = {}
        for k in ids:
            n = len(refs[k])
            gts[k] = tokens[pos: pos + n]
            res[k] = [tokens[pos + n]]
            pos += n + 1
        cells.append(_Cell(ids, gts, res))
    return cells


def _bleu_rouge_cider(cell: _Cell, keys: tuple[str, ...]) -> tuple[dict[str, float | None],
                                                                   dict[str, tuple[float, ...]]]:
    corpus: dict[str, float | None] = {}
    items: dict[str, tuple[float, ...]] = {}
    if any(k.startswith("Bleu_") for k in keys):
        from pycocoevalcap.bleu.bleu import Bleu

        score, scores = Bleu(4).compute_score(cell.gts, cell.res, verbose=0)
        for n in range(4):
            key = f"Bleu_{n + 1}"
            if key in keys:
                corpus[key] = float(score[n])
                items[key] = tuple(float(x) for x in scores[n])
    if "ROUGE_L" in keys:
        from pycocoevalcap.rouge.rouge import Rouge

        score, scores = Rouge().compute_score(cell.gts, cell.res)
        corpus["ROUGE_L"] = float(score)
        items["ROUGE_L"] = tuple(float(x) for x in scores)
    if "CIDEr" in keys:
        if not any(r for refs in cell.gts.values() for r in refs):
            # every reference tokenized to nothing: pycocoevalcap fails on max() of an empty
            # document frequency; every tf-idf vector is empty, so every similarity is 0
            corpus["CIDEr"] = 0.0
            items["CIDEr"] = tuple(0.0 for _ in cell.ids)
        else:
            from pycocoevalcap.cider.cider import Cider

            score, scores = Cider().compute_score(cell.gts, cell.res)
            corpus["CIDEr"] = float(score)
            items["CIDEr"] = tuple(float(x) for x in scores)
    return corpus, items


def score_grid_detailed(
    cells: Mapping[K, tuple[Refs, Hyps]],
    *,
    metrics: Sequence[str] | str | None = None,
    meteor: _java.MeteorProcess | None = None,
    strict: bool = False,
) -> dict[K, TextScores]:
    """Score many cells with one tokenizer pass, one METEOR JVM and (if available) one SPICE run.

    Args:
        cells: cell key -> ``(refs, hyps)`` with ``refs: {id: [ref, ...]}`` and
            ``hyps: {id: hyp}`` (a one-element list is accepted too).
        metrics: names or keys to compute (default all, see :func:`resolve_metrics`).
        meteor: the METEOR process to use (default: the shared :func:`~.java.meteor_session`).
        strict: a metric that fails at run time (METEOR's JVM dies, runs out of memory or
            times out) raises instead of coming back ``None`` (``vheval score``: a failed metric
            is never an ``n/a`` with exit 0).

    Returns:
        cell key -> :class:`TextScores` (corpus and per-item scores; ``None`` + reason for a
        metric that is unavailable, e.g. SPICE without CoreNLP).

    Raises:
        MetricInputError: ids on one side only (named), empty or malformed inputs, or a text
            over the cap of characters (``vheval.limits.TEXT_CHARS``).
        JavaError: no ``java`` (the tokenizer needs it), the tokenizer failed, or (``strict``)
            METEOR failed.
    """
    keys = resolve_metrics(metrics)
    if not cells:
        return {}
    prepared = []
    for key, pair in cells.items():
        if not (isinstance(pair, tuple | list) and len(pair) == 2):
            raise MetricInputError(f"cell {key!r} must be a (refs, hyps) pair")
        refs, hyps = pair
        ids, one = _check_cell(key if len(cells) > 1 else None, refs, hyps)
        prepared.append((ids, refs, one))
    tokenized = _tokenize_cells(prepared)

    out: dict[K, TextScores] = {}
    results: list[tuple[dict[str, float | None], dict[str, tuple[float, ...]], dict[str, str]]] = []
    for cell in tokenized:
        corpus, items = _bleu_rouge_cider(cell, keys)
        results.append((corpus, items, {}))

    if "METEOR" in keys:
        proc = meteor if meteor is not None else _java.meteor_session()
        for cell, (corpus, items, why) in zip(tokenized, results, strict=True):
            try:
                total, scores = proc.score([(cell.res[k][0], cell.gts[k]) for k in cell.ids])
            except JavaError as exc:  # timed out / died twice: report it, keep the other metrics
                if strict:
                    raise JavaError(f"METEOR failed, so no METEOR score can be given: "
                                    f"{exc.message}", hint="rerun without METEOR (--metrics "
                                    "Bleu,ROUGE_L,CIDEr,SPICE) or on smaller inputs") from None
                log.warning("METEOR unavailable for a cell: %s", exc.message)
                corpus["METEOR"], why["METEOR"] = None, exc.message
                continue
            corpus["METEOR"] = total
            items["METEOR"] = tuple(scores)

    if "SPICE" in keys:
        spice = _spice.score_spice([(c.ids, c.gts, c.res) for c in tokenized])
        for (corpus, items, why), got in zip(results, spice, strict=True):
            if isinstance(got, str):
                corpus["SPICE"], why["SPICE"] = None, got
            else:
                corpus["SPICE"], items["SPICE"] = got

    for key, cell, (corpus, items, why) in zip(cells, tokenized, results, strict=True):
        ordered = {k: corpus.get(k) for k in keys}
        out[key] = TextScores(ordered, {k: items[k] for k in keys if k in items},
                              tuple(cell.ids), why)
    return out


def score_grid(
    cells: Mapping[K, tuple[Refs, Hyps]],
    *,
    metrics: Sequence[str] | str | None = None,
) -> dict[K, dict[str, float | None]]:
    """Corpus scores of every cell (see :func:`score_grid_detailed`); ``None`` = unavailable.

    Example:
        >>> score_grid({"env1": ({"a": ["walk to kitchen"]}, {"a": "walk kitchen"})},
        ...            metrics="ROUGE_L")  # doctest: +SKIP
        {'env1': {'ROUGE_L': 0.8...}}
    """
    return {k: v.corpus for k, v in score_grid_detailed(cells, metrics=metrics).items()}


def score_text(
    refs: Refs,
    hyps: Hyps,
    *,
    metrics: Sequence[str] | str | None = None,
) -> dict[str, float | None]:
    """Corpus scores of one set of refs/hyps (one cell), keyed ``Bleu_1`` ... ``SPICE``.

    Raises:
        MetricInputError: ids on one side only (named), empty or malformed inputs.
        JavaError: no ``java``.
    """
    return score_grid_detailed({None: (refs, hyps)}, metrics=metrics)[None].corpus
