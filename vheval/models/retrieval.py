"""The ``retrieval`` APM: the nearest training example by TF-IDF, its program re-grounded.

``fit(train_episodes)`` indexes, for each episode, its reference summary (``meta["summary"]``,
``meta["reference_summary"]`` or ``meta["reference_summaries"]``, when the benchmark provides one)
plus its task title and description. A request's query is its summary plus task title and
description. Similarity is the cosine of sublinear-TF x smoothed-IDF vectors (the scikit-learn
``TfidfVectorizer(sublinear_tf=True)`` formula); ties go to the earlier training episode.

The winner's program is re-grounded in ``request.graph`` by class names (see ``_ground``). In
``next_step`` mode the nearest example whose program starts with the history (same verbs and
classes) is chosen, and its line ``len(history)`` (or ``[END]``) is returned.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from vheval.errors import AdapterError

from ._ground import REF, normalise_class, reground_program
from .gold import next_step, program_lines
from .types import ActionRequest, Decoding

if TYPE_CHECKING:
    from vheval.data.episode import Episode

__all__ = ["RetrievalPredictor", "TfidfIndex", "build", "episode_text"]

_WORD = re.compile(r"[a-z0-9]+")


def _tokens(text: str) -> list[str]:
    return _WORD.findall(text.lower())


def episode_text(ep: Episode) -> str:
    """What ``fit`` indexes for one training episode: reference summary + title + description."""
    meta = ep.meta or {}
    summary = meta.get("summary") or meta.get("reference_summary") or ""
    refs = meta.get("reference_summaries")
    if not summary and isinstance(refs, Sequence) and not isinstance(refs, str) and refs:
        summary = str(refs[0])
    return f"{summary} {ep.task_title} {ep.description}"


@dataclass(slots=True)
class TfidfIndex:
    """A small exact TF-IDF index (pure Python; training sets here are hundreds of items)."""

    idf: dict[str, float]
    vectors: list[dict[str, float]]

    @classmethod
    def build(cls, texts: Sequence[str]) -> TfidfIndex:
        docs = [Counter(_tokens(t)) for t in texts]
        n = len(docs)
        df: Counter[str] = Counter()
        for doc in docs:
            df.update(doc.keys())
        idf = {w: math.log((1 + n) / (1 + c)) + 1.0 for w, c in df.items()}
        return cls(idf, [cls._weigh(doc, idf) for doc in docs])

    @staticmethod
    def _weigh(counts: Mapping[str, int], idf: Mapping[str, float]) -> dict[str, float]:
        vec = {w: (1.0 + math.log(c)) * idf[w] for w, c in counts.items() if w in idf}
        norm = math.sqrt(sum(v * v for v in vec.values()))
        return {w: v / norm for w, v in vec.items()} if norm else {}

    def rank(self, text: str) -> list[tuple[float, int]]:
        """``(similarity, index)`` for every document, best first (ties: lower index first)."""
        query = self._weigh(Counter(_tokens(text)), self.idf)
        scores = [
            (sum(v * doc.get(w, 0.0) for w, v in query.items()), i)
            for i, doc in enumerate(self.vectors)
        ]
        return sorted(scores, key=lambda s: (-s[0], s[1]))


def _signature(line: str) -> tuple[str, tuple[str, ...]]:
    """(verb, classes) of a program line, ignoring ids and spelling of the verb."""
    verb = re.match(r"\s*\[\s*([A-Za-z_]+)\s*\]", line)
    classes = tuple(normalise_class(m.group(1)) for m in REF.finditer(line))
    return (verb.group(1).upper() if verb else line.strip().upper(), classes)


@dataclass(slots=True)
class RetrievalPredictor:
    """ActionPredictor returning the nearest training program, grounded in the current scene."""

    equivalence: Mapping[str, Sequence[str]] | None = None
    name: str = "retrieval"
    decoding: Decoding = field(default_factory=Decoding)
    output_depends_on: ClassVar[frozenset[str]] = frozenset(
        {"task", "summary", "history", "mode", "state", "training"})
    """The query (summary, title, description), the index (the training episodes), the history
    and mode, and the state the program is re-grounded in."""
    _programs: list[str] = field(default_factory=list)
    _index: TfidfIndex | None = None
    _fit_ids: list[str] = field(default_factory=list)

    def describe(self) -> dict[str, Any]:
        fitted = hashlib.sha256("\n".join(self._fit_ids).encode()).hexdigest()[:16]
        return {"name": self.name, "args": {"n_train": len(self._programs)},
                "checkpoint_digest": f"retrieval-v1:{fitted}", "decoding": None}

    def fit(self, episodes: Sequence[Episode]) -> None:
        usable = [ep for ep in episodes if program_lines(ep.program_text)]
        self._programs = [ep.program_text for ep in usable]
        self._fit_ids = [ep.id for ep in usable]
        self._index = TfidfIndex.build([episode_text(ep) for ep in usable])

    def _query(self, req: ActionRequest) -> str:
        return f"{req.summary} {req.task_title} {req.description}"

    def predict(self, requests: Sequence[ActionRequest]) -> list[str]:
        if self._index is None or not self._programs:
            raise AdapterError(
                "the retrieval APM has no training episodes",
                hint="call fit() with the training split (it needs at least one gold program)",
            )
        out = []
        for req in requests:
            ranked = self._index.rank(self._query(req))
            if req.mode == "program":
                best = self._programs[ranked[0][1]]
                text = "\n".join(program_lines(best))
                out.append(reground_program(text, req.graph, equivalence=self.equivalence)
                           if req.graph is not None else text)
                continue
            done = [_signature(h) for h in req.history]
            pick = ranked[0][1]
            for _, i in ranked:
                lines = program_lines(self._programs[i])
                if [_signature(x) for x in lines[: len(done)]] == done:
                    pick = i
                    break
            lines = program_lines(self._programs[pick])
            if req.graph is not None:
                lines = reground_program("\n".join(lines), req.graph,
                                         equivalence=self.equivalence).split("\n")
            out.append(next_step(lines, req.history))
        return out


def build(
    arg: str | None, *, device: str = "cpu", allow_pickle: bool = False,
    trust_remote_code: bool = False, decoding: Decoding | None = None,
) -> RetrievalPredictor:
    """``--apm retrieval`` or ``--apm retrieval=RESOURCES`` (a class_name_equivalence.json)."""
    if arg is None:
        return RetrievalPredictor()
    import json
    from pathlib import Path

    path = Path(arg).expanduser()
    if path.is_dir():
        path = path / "class_name_equivalence.json"
    try:
        table = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise AdapterError(f"cannot read class-name equivalence {str(path)!r}: {exc}") from exc
    if not isinstance(table, dict):
        raise AdapterError(f"{path} must hold an object: class -> [equivalent classes]")
    return RetrievalPredictor(equivalence={str(k): [str(x) for x in v] for k, v in table.items()
                                           if isinstance(v, list)})
