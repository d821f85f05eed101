"""Which references CIDEr's IDF (document frequencies) is computed over in a run's scores.

CIDEr-D weights each n-gram by ``log(N / df)`` over the N reference documents scored together
(pycocoevalcap's ``CiderScorer`` takes ``df`` and ``N`` from the references of one
``compute_score`` call). Two scopes (the run setting ``cider_scope``):

- ``split`` (default): one corpus, the whole evaluated split of the run (every episode of one
  decoding seed); each cell (environment, split) is the mean of its episodes' CIDEr-D item scores
  in that corpus. An environment with a single test episode then scores its gold program 10
  (x100: 1000) like any other, instead of ``log(1) = 0``.
- ``env``: each cell's own references (per environment in the per-environment rows), the
  paper's per-environment reading. A cell with fewer than :data:`MIN_IDF_DOCUMENTS` documents
  is ``null`` (tables: n/a with a footnote): at N = 1 every IDF is ``log(1) = 0`` (CIDEr 0 for
  the gold program), and below 10 documents the set's own IDF moves the cell's CIDEr by more
  than half of its value (median over random sets of vh7 env1 episodes,
  ``scripts/cider_idf_documents.py``): the cell then says which few episodes share the
  environment more than how good the hypothesis is (docs/design/metrics.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

__all__ = ["CIDER_SCOPES", "DEFAULT_CIDER_SCOPE", "MIN_IDF_DOCUMENTS", "describe", "env_na_reason",
           "split_cell"]

CIDER_SCOPES: tuple[str, ...] = ("split", "env")
DEFAULT_CIDER_SCOPE = "split"
#: ``env`` scope: fewest reference documents (episodes) a cell needs for a CIDEr value
MIN_IDF_DOCUMENTS = 10

_DESCRIPTION = {
    "split": "IDF over the whole evaluated split; each cell the mean of its episodes' CIDEr-D",
    "env": "IDF over each cell's own episodes (per environment); n/a below "
           f"{MIN_IDF_DOCUMENTS} episodes",
}


def describe(scope: str) -> str:
    """One line saying what ``scope`` means (captions, notes, the run summary)."""
    return _DESCRIPTION[scope]


def env_na_reason() -> str:
    """Why an ``env``-scope CIDEr cell is null (scores.json ``unavailable``)."""
    return (f"CIDEr is n/a where a cell has fewer than {MIN_IDF_DOCUMENTS} episodes "
            "(cider_scope = env: IDF over so few documents weighs n-grams by which episodes "
            "share the environment; use cider_scope = split)")


def split_cell(items: Mapping[str, float], ids: Sequence[str]) -> float:
    """A cell's CIDEr under the ``split`` scope: the mean of its episodes' item scores (each
    computed with the split's IDF), summed in ``ids`` order.

    Raises:
        KeyError: an episode id without an item score (the split corpus must hold every cell's
            episodes).
    """
    if not ids:
        raise ValueError("a cell without episodes has no CIDEr")
    return sum(items[i] for i in ids) / len(ids)
